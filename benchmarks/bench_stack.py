#!/usr/bin/env python3
"""Benchmark of the ROS 2 stack (not a test): real-time factor, latency, CPU and memory.

    python benchmarks/bench_stack.py [--n 1 5 10 20] [--duration S] [--out DIR] [--bag]
        [--modes lockstep rtf1 lockstep_composed rtf1_composed] [--spawn-args 'ARGS']

For every N and mode it runs ``scripts/spawn_robots.sh N --no-bag`` (``--bag``: with a bag;
``--lockstep`` or ``--rtf 1``; ``*_composed``: with ``--composed``; plus ``--spawn-args``) on an
open world with a generated group (Sec. VI parameters, a straight 30 m path, no obstacles: the load is the stack
itself) for ``--duration`` seconds of sim time, and measures:

* achieved real-time factor: sim time / wall time from t = 0 to the end (the simulator's
  status.json);
* pose -> observation -> cmd_vel latency of robot_1, from a probe node on the run's domain:
  the DDS source timestamps (publication times) of ``/mocap/robot_1/pose`` stamped t, of
  ``/robot_1/observation`` stamped t, and of the first ``/robot_1/cmd_vel`` published after
  that observation (percentiles 50/90/99); and the controller's response, from each
  ``/robot_1/odom`` to the first ``/robot_1/cmd_vel`` published after it;
* the simulator's free-running catch-up from its status (``caught_up_ticks``,
  ``longest_catch_up``, ``drops``, ``dropped_time``);
* CPU [% of one core] and resident memory [MiB] of every process, from /proc/<pid>/stat and
  /proc/<pid>/status (no psutil), over the run (utime + stime deltas / wall).

Prints a table and writes DIR/bench.json. The machine's load average is recorded with it.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CLK_TCK = os.sysconf("SC_CLK_TCK")
PAGE = os.sysconf("SC_PAGE_SIZE")


def bench_world(n: int, path: Path) -> Path:
    """An open world: N robots generated behind the start of a straight 30 m path."""
    from lf_sim.model.world import dump_world
    dump_world({"name": f"bench_{n}", "params": "experiment",
                "robots": {"generate": {"count": n, "seed": 1}},
                "path": [[0.0, 0.0], [30.0, 0.0]], "finish": {"arc_length": 29.0},
                "max_steps": 100000, "sensing": {"n_rays": 360}}, path)
    return path


def pss_mib(pid: int) -> float | None:
    """Proportional set size [MiB] of a process (shared pages split between their users: what
    the processes of a run add up to), or None when it is gone."""
    try:
        with open(f"/proc/{pid}/smaps_rollup") as f:
            for line in f:
                if line.startswith("Pss:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def proc_sample(pid: int) -> tuple[float, float] | None:
    """(cpu seconds, rss MiB) of a process, or None when it is gone."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        cpu = (int(fields[11]) + int(fields[12])) / CLK_TCK        # utime, stime
        with open(f"/proc/{pid}/statm") as f:
            rss = int(f.read().split()[1]) * PAGE / 2 ** 20
        return cpu, rss
    except (OSError, IndexError, ValueError):
        return None


class Probe:
    """Subscribes robot_1's pose, observation, odom and cmd_vel; records their DDS source
    timestamps."""

    def __init__(self, domain: int) -> None:
        import rclpy
        from geometry_msgs.msg import PoseStamped, Twist
        from lf_msgs.msg import LocalObservation
        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node("bench_probe", context=self.context)
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self.pose: dict[int, float] = {}
        self.obs: dict[int, float] = {}
        self.cmd: list[float] = []
        self.odom: list[float] = []
        ns = lambda s: s.sec * 1_000_000_000 + s.nanosec  # noqa: E731
        # The publishers' DDS source timestamps (system clock) [s]: exact, whatever the
        # probe's own scheduling delay.
        src = lambda info: info["source_timestamp"] * 1e-9  # noqa: E731
        self.node.create_subscription(
            PoseStamped, "/mocap/robot_1/pose",
            lambda m, info: self.pose.setdefault(ns(m.header.stamp), src(info)), qos)
        self.node.create_subscription(
            LocalObservation, "/robot_1/observation",
            lambda m, info: self.obs.setdefault(ns(m.header.stamp), src(info)), qos)
        self.node.create_subscription(Twist, "/robot_1/cmd_vel",
                                      lambda m, info: self.cmd.append(src(info)), qos)
        self.node.create_subscription(Odometry, "/robot_1/odom",
                                      lambda m, info: self.odom.append(src(info)), qos)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        while not self.stop.is_set():
            self.executor.spin_once(timeout_sec=0.05)

    def close(self) -> dict[str, list[float]]:
        self.stop.set()
        self.thread.join(timeout=5)
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.context)
        cmd = np.array(sorted(self.cmd))
        pose_obs, obs_cmd = [], []
        for stamp, t_obs in self.obs.items():
            if stamp in self.pose:
                pose_obs.append(t_obs - self.pose[stamp])
                k = np.searchsorted(cmd, t_obs)
                if k < len(cmd):
                    obs_cmd.append(cmd[k] - t_obs)
        odom = np.array(sorted(self.odom))
        k = np.searchsorted(cmd, odom)
        odom_cmd = [float(cmd[j] - t) for j, t in zip(k, odom) if j < len(cmd)]
        return {"pose_to_observation": pose_obs, "observation_to_cmd_vel": obs_cmd,
                "pose_to_cmd_vel": [a + b for a, b in zip(pose_obs, obs_cmd)],
                "odom_to_cmd_vel": odom_cmd}


def ready_after(simulator_log: Path, launched: float) -> float | None:
    """Wall seconds from the spawn command to t = 0: the stamp of the simulator's "starting at
    t = 0" log line (process start, imports, world checks and discovery all included)."""
    try:
        for line in simulator_log.read_text(errors="replace").splitlines():
            if "starting at t = 0" in line:
                return round(float(line.split("[")[2].split("]")[0]) - launched, 2)
    except (OSError, IndexError, ValueError):
        return None
    return None


def percentiles(values: list[float]) -> dict[str, float | None]:
    if not values:
        return {"p50": None, "p90": None, "p99": None, "count": 0}
    a = np.array(values) * 1e3
    return {"p50": round(float(np.percentile(a, 50)), 2), "p90": round(float(
        np.percentile(a, 90)), 2), "p99": round(float(np.percentile(a, 99)), 2),
        "count": len(values)}


def run_one(n: int, mode: str, duration: float, out: Path, domain: int,
            spawn_args: list[str] | None = None, bag: bool = False) -> dict:
    run = out / f"n{n}_{mode}"
    world = bench_world(n, out / f"world_{n}.yaml")
    cmd = [str(ROOT / "scripts" / "spawn_robots.sh"), str(n), "--world", str(world),
           "--out", str(run), "--duration", str(duration), "--timeout", str(60 + 20 * duration)]
    cmd += [] if bag else ["--no-bag"]
    cmd += ["--lockstep"] if mode.startswith("lockstep") else ["--rtf", "1"]
    cmd += ["--composed"] if mode.endswith("_composed") else []
    cmd += list(spawn_args or [])
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    load0 = os.getloadavg()
    probe = Probe(domain)
    launched = time.time()
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, start_new_session=True)
    pids: dict[str, int] = {}
    first: dict[str, tuple[float, float, float]] = {}
    last: dict[str, tuple[float, float, float]] = {}
    pss: dict[str, float] = {}
    while proc.poll() is None:
        pid_file = run / "pids.txt"
        if pid_file.is_file():
            for line in pid_file.read_text().split("\n"):
                if line.strip():
                    name, pid = line.split()
                    pids[name] = int(pid)
        now = time.monotonic()
        for name, pid in pids.items():
            s = proc_sample(pid)
            if s is not None and s[1] > 0.0:      # a zombie has no resident memory
                first.setdefault(name, (now, *s))
                last[name] = (now, *s)
                p = pss_mib(pid)
                if p is not None:
                    pss[name] = max(pss.get(name, 0.0), p)
        time.sleep(0.5)
    output = proc.stdout.read() if proc.stdout else ""
    latency = probe.close()
    status = json.loads((run / "status.json").read_text()) if (run / "status.json").is_file() \
        else {}
    procs = {}
    for name in sorted(last):
        t0, c0, _ = first[name]
        t1, c1, rss = last[name]
        procs[name] = {"cpu_percent": round(100.0 * (c1 - c0) / max(t1 - t0, 1e-9), 1),
                       "rss_mib": round(rss, 1), "pss_mib": round(pss.get(name, 0.0), 1)}
    controllers = [v for k, v in procs.items() if k.startswith("controller")]
    return {
        "n": n, "mode": mode, "spawn_args": list(spawn_args or []), "bag": bag,
        "sim_time": status.get("sim_time"), "rtf": status.get("rtf"),
        "wall_time": status.get("wall_time"), "outcome": status.get("outcome"),
        "catch_up": {k: status.get(k) for k in ("catch_ups", "caught_up_ticks",
                                                "longest_catch_up", "drops", "dropped_time")},
        "startup_time": status.get("startup_time"),
        "ready_after": ready_after(run / "simulator.log", launched),
        "held_periods": status.get("held_periods"), "late_commands": status.get("late_commands"),
        "max_response": status.get("max_response"), "steps": status.get("steps"),
        "violations": status.get("violations"),
        "total_pss_mib": round(sum(pss.values()), 1), "process_count": len(procs),
        "exit_code": proc.returncode, "loadavg_before": [round(x, 2) for x in load0],
        "loadavg_after": [round(x, 2) for x in os.getloadavg()],
        "latency_ms": {k: percentiles(v) for k, v in latency.items()},
        "processes": procs,
        "controller_mean": {
            "cpu_percent": round(float(np.mean([c["cpu_percent"] for c in controllers])), 1)
            if controllers else None,
            "rss_mib": round(float(np.mean([c["rss_mib"] for c in controllers])), 1)
            if controllers else None},
        "spawn_output_tail": output.strip().split("\n")[-1:],
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, nargs="+", default=[1, 5, 10, 20])
    ap.add_argument("--modes", nargs="+",
                    choices=("lockstep", "rtf1", "lockstep_composed", "rtf1_composed"),
                    default=["lockstep", "rtf1"])
    ap.add_argument("--duration", type=float, default=20.0, help="sim seconds per run")
    ap.add_argument("--out", default=None, help="output folder (default: a temp folder)")
    ap.add_argument("--domain", type=int, default=None,
                    help="ROS domain (default ROS_DOMAIN_ID or 99)")
    ap.add_argument("--spawn-args", default="", metavar="'ARGS'",
                    help="more spawn_robots.sh arguments as one string, e.g. "
                         "--spawn-args='--physics-rate 100 --exchange-rate 20'")
    ap.add_argument("--bag", action="store_true",
                    help="record a bag (the recorder's CPU is then measured too)")
    args = ap.parse_args(argv)
    args.spawn_args = shlex.split(args.spawn_args)
    out = Path(args.out or tempfile.mkdtemp(prefix="lf_bench_"))
    out.mkdir(parents=True, exist_ok=True)
    domain = args.domain if args.domain is not None else int(os.environ.get("ROS_DOMAIN_ID",
                                                                           99))
    results = []
    for n in args.n:
        for mode in args.modes:
            r = run_one(n, mode, args.duration, out, domain, args.spawn_args, args.bag)
            results.append(r)
            lat = r["latency_ms"]["pose_to_cmd_vel"]
            resp = r["latency_ms"]["odom_to_cmd_vel"]
            cu = r["catch_up"]
            sim = r["processes"].get("simulator", {})
            print(f"N={n:2d} {mode:17s} rtf={r['rtf']} sim={r['sim_time']}s "
                  f"pose->cmd p50/p90/p99={lat['p50']}/{lat['p90']}/{lat['p99']} ms "
                  f"odom->cmd p50/p90/p99={resp['p50']}/{resp['p90']}/{resp['p99']} ms "
                  f"caught up {cu['caught_up_ticks']} ticks (longest {cu['longest_catch_up']} s)"
                  f" dropped {cu['dropped_time']} s "
                  f"sim cpu={sim.get('cpu_percent')}% rss={sim.get('rss_mib')} MiB "
                  f"ctrl cpu={r['controller_mean']['cpu_percent']}% "
                  f"rss={r['controller_mean']['rss_mib']} MiB startup={r['startup_time']} s "
                  f"held={r['held_periods']} late={r['late_commands']} "
                  f"max_response={r['max_response']} s "
                  f"total pss={r['total_pss_mib']} MiB in {r['process_count']} processes "
                  f"load={r['loadavg_after'][0]}",
                  flush=True)
            (out / "bench.json").write_text(json.dumps(results, indent=1))
    print(f"wrote {out / 'bench.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
