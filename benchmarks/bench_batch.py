"""Benchmark of the batch simulator (a benchmark, not a test).

    python benchmarks/bench_batch.py [--steps 600] [--profile 25] [--csv SWEEP.csv]

Run it after ``source scripts/env.sh`` (numba's kernel cache, ``NUMBA_CACHE_DIR``, is then
warm; a cold cache compiles the kernels first, outside the timed runs). Reports

* robot-steps per second on a Fig. 7 world (10 robots, 2 eta = 0.3 m, seed 0), for the first
  ``--steps`` steps, single process, best of 3, with the load average at the time (the machine
  is shared: a load above the core count slows every number);
* where the time goes: cProfile, top entries by cumulative and by internal time;
* an estimate of the full Fig. 7 sweep (10 widths x 30 seeds x 2 modes) on 2 cores: from the
  measured rate and the mean steps per run of a sweep CSV (``--csv``, e.g. a reduced sweep), or
  from ``--mean-steps`` when no CSV is given.
"""

from __future__ import annotations

import argparse
import cProfile
import csv
import io
import os
import pstats
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
try:                          # the built workspace (scripts/env.sh), whose kernels setup.sh cached
    import lf_nav.core  # noqa: F401
except ImportError:           # or straight from the sources
    sys.path[:0] = [str(ROOT / "ros2_ws/src/lf_nav"), str(ROOT / "ros2_ws/src/lf_sim")]

from lf_sim.model.batch import simulate  # noqa: E402
from lf_sim.model.envgen import Fig6Spec, fig6_world  # noqa: E402
from lf_sim.model.world import world_from_mapping  # noqa: E402

FIG7_RUNS = 10 * 30 * 2


def bench_world(width: float = 0.3, seed: int = 0):
    """The benchmark world: Fig. 7 environment, 10 robots."""
    return world_from_mapping(fig6_world(Fig6Spec(eta=width / 2), count=10, seed=seed))


def rate(steps: int, repeat: int = 3) -> tuple[float, float, float]:
    """Best-of-``repeat`` robot-steps per second (wall), seconds per robot-step (wall) and
    robot-steps per CPU-second of this process (less sensitive to a loaded machine)."""
    world = bench_world()
    best, best_cpu = float("inf"), float("inf")
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        res = simulate(world, record=False, max_steps=steps)
        best = min(best, time.perf_counter() - t0)
        best_cpu = min(best_cpu, time.process_time() - c0)
    robot_steps = (res.steps + 1) * len(world.robots)
    return robot_steps / best, best / robot_steps, robot_steps / best_cpu


def profile(steps: int, top: int) -> str:
    """cProfile text of one run of ``steps`` steps."""
    world = bench_world()
    prof = cProfile.Profile()
    prof.enable()
    simulate(world, record=False, max_steps=steps)
    prof.disable()
    buf = io.StringIO()
    st = pstats.Stats(prof, stream=buf)
    st.sort_stats("cumulative").print_stats(top)
    st.sort_stats("tottime").print_stats(top)
    return buf.getvalue()


def reference_op_ns(n: int = 20000) -> float:
    """Median time of one tiny numpy op [ns]: the machine's state (this VM alternates between
    a fast and a slow state, about 1.5x apart, whatever the load average says)."""
    a, b = np.zeros(2), np.ones(2)
    times = []
    for _ in range(n):
        t0 = time.perf_counter_ns()
        np.add(a, b)
        times.append(time.perf_counter_ns() - t0)
    return float(np.median(times))


def main() -> int:
    """Run the benchmark and print the report."""
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=600)
    ap.add_argument("--profile", type=int, default=25, help="profile entries (0: none)")
    ap.add_argument("--csv", help="a sweep CSV for the mean steps per run (e.g. fig7.csv)")
    ap.add_argument("--mean-steps", type=float, default=3000.0,
                    help="mean steps per run when no CSV is given")
    ap.add_argument("--cores", type=int, default=2)
    args = ap.parse_args()

    t0 = time.perf_counter()
    simulate(bench_world(), record=False, max_steps=1)          # load / compile the kernels
    print(f"first step (kernel load or compile): {time.perf_counter() - t0:.2f} s")
    rs, per, rs_cpu = rate(args.steps)
    print(f"robot-steps per second (1 process, {args.steps} steps, 10 robots): {rs:.0f} "
          f"({per * 1e3:.3f} ms per robot-step; {rs_cpu:.0f} per CPU-second); load average "
          f"{' '.join(f'{v:.2f}' for v in os.getloadavg())}; reference np.add(2-vectors) "
          f"{reference_op_ns():.0f} ns")
    mean_steps, source = args.mean_steps, "--mean-steps"
    if args.csv:
        rows = list(csv.DictReader(open(args.csv)))
        rows = [r for r in rows if r["study"] == "fig7"] or rows
        mean_steps = sum(int(r["steps"]) + 1 for r in rows) / len(rows)
        wall = sum(float(r["wall_s"]) for r in rows) / len(rows)
        source = f"{args.csv} ({len(rows)} runs, measured {wall:.1f} s per run)"
    est = FIG7_RUNS * mean_steps * 10 * per / args.cores
    print(f"mean steps per run: {mean_steps:.0f} from {source}")
    print(f"estimated full Fig. 7 sweep ({FIG7_RUNS} runs) on {args.cores} cores: "
          f"{est / 60:.1f} min (target 10 min); cores here: {os.cpu_count()}")
    if args.profile:
        print(profile(args.steps, args.profile))
    return 0


if __name__ == "__main__":
    sys.exit(main())
