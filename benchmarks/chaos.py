"""Chaos: break the ROS stack in every way #14 names, at random times, and print what happened.

Not a test (tests/test_faults.py and tests/test_bad_input_*.py are the fast checks). Run from
the repository root:

    source scripts/env.sh && python benchmarks/chaos.py [--reps 2] [--seed 0] [--out DIR]

Scenarios (world ``worlds/short_corridor.yaml``, 3 robots, free-running at real time, T = 0.5 s,
cmd_vel watchdog t_w = 0.6 s):

- nodes started by hand (`lf_sim.faults.Stack`): SIGKILL of a follower's controller, of the
  leader's, of a follower's in lockstep, of the sensor and of the mocap, each at a random
  instant of a straight drive; and
  malformed messages on every input topic. Per scenario: the affected robots at rest within
  their stop budget (`lf_sim.faults.stop_budget`), the killed controller's robot inside its last
  planned step (ground truth), the other controllers still planning;
- ``scripts/spawn_robots.sh``: SIGINT and SIGTERM to the script at a random wall time after
  t = 0 (exit 130 / 143, the outcome line, the "logs in" / "bag in" lines, outcome.txt, a bag
  that reads to its end), and SIGKILL of its recorder (the script reports it and exits 2; the
  bag is then recovered with ``python -m lf_sim.bag.recover`` and read).

Every scenario also counts the processes of the run left afterwards. The table goes to stdout
(Markdown) and, with ``--out``, to DIR/chaos.md with every run's folder kept in DIR.
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from lf_sim import faults
from lf_sim.launch_tools import leased_domain

REPO = Path(__file__).resolve().parents[1]
WORLD = REPO / "worlds" / "short_corridor.yaml"
HEADER = ("| scenario | robots stopped within budget | step bound kept | survivors planned | "
          "bag complete | processes left | ok |\n|---|---|---|---|---|---|---|")


def row(out: faults.Outcome, bag: str, left: int) -> str:
    return (f"| {out.scenario} | {out.robots_stopped} | {out.step_bound_kept} | "
            f"{out.survivors_planned} | {bag} | {left} | {'yes' if out.ok and not left else 'NO'}"
            f"{' - ' + out.notes if out.notes else ''} |")


def by_hand(kind: str, run_dir: Path, rng: np.random.Generator) -> str:
    import rclpy
    with leased_domain() as domain:
        ctx = rclpy.Context()
        rclpy.init(context=ctx, domain_id=domain)
        lockstep = kind.startswith("lockstep ")
        kind = kind.removeprefix("lockstep ")
        stack = faults.Stack(str(WORLD), run_dir, domain, n=3, lockstep=lockstep)
        mon = faults.Monitor(ctx, stack.names)
        try:
            if kind == "inject":
                out = faults.inject_scenario(stack, mon, ctx)
            else:
                out = faults.kill_scenario(stack, mon, kind, rng=rng)
            if lockstep:
                out.scenario += " (lockstep)"
        finally:
            mon.close()
            stack.close()
            rclpy.try_shutdown(context=ctx)
        return row(out, "n/a (no recorder)", stack.leftover())


def _run_pids(run: Path) -> list[int]:
    """The process-group leaders spawn_robots.sh listed in RUN/pids.txt."""
    pids = run / "pids.txt"
    return [int(line.split()[1]) for line in (pids.read_text().splitlines()
                                               if pids.exists() else []) if line.strip()]


def _bag_reads(bag: Path) -> tuple[bool, str]:
    from lf_sim.bag.reader import BagReader
    try:
        with BagReader(bag) as r:
            n = sum(1 for _ in r.messages())
        return True, f"{n} messages"
    except Exception as e:                       # noqa: BLE001 - reported in the table
        return False, f"{type(e).__name__}: {str(e)[:60]}"


def scripted(kind: str, run_dir: Path, rng: np.random.Generator) -> str:
    """SIGINT / SIGTERM to spawn_robots.sh, or SIGKILL to its recorder."""
    run = run_dir / "run"
    proc = subprocess.Popen([str(REPO / "scripts" / "spawn_robots.sh"), "3", "--world",
                             str(WORLD), "--rtf", "1", "--duration", "120", "--out", str(run)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True, env=dict(os.environ, ROS_DOMAIN_ID=""),
                            # a shell cannot trap a signal ignored on entry (this benchmark
                            # may run in the background): restore SIGINT's default first
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    log = run / "simulator.log"
    deadline = time.monotonic() + 120.0
    while time.monotonic() < deadline and proc.poll() is None:
        if log.exists() and "starting at t = 0" in log.read_text(errors="replace"):
            break
        time.sleep(0.2)
    time.sleep(float(rng.uniform(1.0, 5.0)))       # the random instant of the fault
    if kind in ("SIGINT", "SIGTERM"):
        proc.send_signal(getattr(signal, kind))
    else:                                          # the recorder
        pid = next(int(line.split()[1]) for line in (run / "pids.txt").read_text().splitlines()
                   if line.startswith("recorder "))
        os.killpg(pid, signal.SIGKILL)
    try:
        text, _ = proc.communicate(timeout=90.0)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        text, _ = proc.communicate()
    left = faults.groups_alive(_run_pids(run))   # counted before anything of ours cleans up
    faults.kill_groups(_run_pids(run), signal.SIGKILL)
    rc = proc.returncode
    expected = {"SIGINT": 130, "SIGTERM": 143}.get(kind, 2)
    said = all(re.search(p, text) for p in (r"outcome=", r"logs in", r"bag in"))
    notes = []
    bag = run / "bag"
    if kind == "recorder":
        fixed = subprocess.run([sys.executable, "-m", "lf_sim.bag.recover", str(bag)],
                               capture_output=True, text=True)
        notes.append(f"recover exit {fixed.returncode}")
        said = "recorder" in text
    complete, what = _bag_reads(bag)
    wrote = (run / "outcome.txt").exists()
    ok = rc == expected and said and complete and (wrote or kind == "recorder")
    if rc != expected:
        notes.append(f"exit {rc}, expected {expected}")
    if not said:
        notes.append("missing outcome / logs / bag lines" if kind != "recorder"
                     else "the recorder's death not reported")
    label = {"SIGINT": "SIGINT to spawn_robots.sh", "SIGTERM": "SIGTERM to spawn_robots.sh",
             "recorder": "kill -9 recorder (spawn_robots.sh), then recover"}[kind]
    out = faults.Outcome(label, "n/a", "n/a", "n/a", "; ".join(notes), ok)
    return row(out, f"{'yes' if complete else 'no'} ({what})", left)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--reps", type=int, default=1, help="runs of each scenario (>= 1)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the random instants")
    ap.add_argument("--out", help="keep every run's folder here and write chaos.md")
    args = ap.parse_args()
    if args.reps < 1:
        ap.error("--reps must be >= 1")
    rng = np.random.default_rng(args.seed)
    base = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="lf-chaos-"))
    base.mkdir(parents=True, exist_ok=True)
    print(f"load average {os.getloadavg()[0]:.2f}; runs in {base}", flush=True)
    rows = [HEADER]
    print(HEADER, flush=True)
    scenarios = [("follower", by_hand), ("leader", by_hand), ("lockstep follower", by_hand),
                 ("sensor", by_hand),
                 ("mocap", by_hand), ("inject", by_hand), ("SIGINT", scripted),
                 ("SIGTERM", scripted), ("recorder", scripted)]
    for rep in range(args.reps):
        for kind, run in scenarios:
            line = run(kind, base / f"{kind.replace(' ', '-')}-{rep}", rng)
            rows.append(line)
            print(line, flush=True)
    print(f"load average {os.getloadavg()[0]:.2f} at the end", flush=True)
    if args.out:
        (base / "chaos.md").write_text("\n".join(rows) + "\n")


if __name__ == "__main__":
    main()
