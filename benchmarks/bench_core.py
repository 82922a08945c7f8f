"""Benchmark one robot-step, `lf_nav.core.compute_input`, vs neighbours and obstacle points.

Not a test. Run from the repository root:

    PYTHONPATH=ros2_ws/src/lf_nav python benchmarks/bench_core.py [--calls 2000] [--leader]

Each case is one fixed, realistic observation (simulation preset): n robots at 0.35-1.9 m
(about half within d_n, so deactivation, Psi_col and the con/LOS bounds all work), and p
obstacle points on two walls 0.25 m left and right of the robot (like the corridors of Fig. 6),
clipped to d_s. Every call is timed on its own with time.perf_counter_ns (wall) and
time.thread_time_ns (CPU of this thread, which excludes time spent descheduled).

Shared machines are noisy, so the calls of each case are split into ``--rounds`` rounds,
interleaved over all cases; the table gives the smallest per-round median (the least
disturbed round) and the 90th percentile over all calls. The header prints the load average
and the median time of one tiny numpy op, to judge how loaded the machine was.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

from lf_nav.core import PRESETS, LocalObservation, compute_input

NEIGHBOURS = (0, 5, 9, 20)
POINTS = (0, 90, 360, 720)


def observation(n: int, p: int, rng: np.random.Generator) -> LocalObservation:
    """Return a fixed observation with n robots and p obstacle points [m; body frame]."""
    r = np.concatenate([rng.uniform(0.35, 1.0, (n + 1) // 2), rng.uniform(1.0, 1.9, n // 2)])
    a = rng.uniform(-np.pi, np.pi, n)
    robots = np.column_stack([r * np.cos(a), r * np.sin(a)])
    half = p // 2
    x = np.linspace(-1.9, 1.9, max(half, 1))[:half]
    walls = np.vstack([np.column_stack([x, np.full(half, 0.25)]),
                       np.column_stack([x, np.full(p - half, -0.25)[: p - half]
                                        if p - half == half else
                                        np.full(p - half, -0.25)])]) if p else np.zeros((0, 2))
    if p and walls.shape[0] != p:
        walls = np.vstack([walls, [[0.0, -0.3]]])[:p]
    return LocalObservation(robots=robots, obstacle_points=walls)


def time_calls(obs: LocalObservation, calls: int, leader: bool) -> tuple[np.ndarray, ...]:
    """Return the wall and thread-CPU times of `calls` single calls [us]."""
    params = PRESETS["simulation"]
    path = np.array([[0.0, 0.0], [10.0, 0.0]]) if leader else None
    for _ in range(20):
        compute_input(obs, params, path_body=path)
    wall = np.empty(calls)
    cpu = np.empty(calls)
    for k in range(calls):
        t0, c0 = time.perf_counter_ns(), time.thread_time_ns()
        compute_input(obs, params, path_body=path)
        c1, t1 = time.thread_time_ns(), time.perf_counter_ns()
        wall[k], cpu[k] = (t1 - t0) / 1e3, (c1 - c0) / 1e3
    return wall, cpu


def reference_op_ns() -> float:
    """Median time of one tiny numpy op (np.add on 2-vectors) [ns]: a load indicator."""
    a, b = np.ones(2), np.ones(2)
    t = np.empty(2000)
    for k in range(t.size):
        t0 = time.perf_counter_ns()
        np.add(a, b)
        t[k] = time.perf_counter_ns() - t0
    return float(np.median(t))


def main() -> None:
    """Print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=2000, help="timed calls per case")
    ap.add_argument("--rounds", type=int, default=5, help="interleaved rounds per case")
    ap.add_argument("--leader", action="store_true", help="time the leader (path) branch")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    print(f"# {platform.python_implementation()} {platform.python_version()}, numpy "
          f"{np.__version__}, {platform.machine()}, {os.cpu_count()} CPUs, load average "
          f"{os.getloadavg()[0]:.1f}; {args.calls} calls per case in {args.rounds} rounds; "
          f"{'leader' if args.leader else 'follower'}; reference np.add(2-vectors) "
          f"{reference_op_ns():.0f} ns")
    print("| neighbours | obstacle points | wall median [us] | wall p90 [us] "
          "| CPU median [us] | CPU p90 [us] |")  # median: best round; p90: all calls
    print("|---:|---:|---:|---:|---:|---:|")
    cases = [(n, p, observation(n, p, rng)) for n in NEIGHBOURS for p in POINTS]
    per_round = max(args.calls // args.rounds, 1)
    walls: dict[tuple[int, int], list[np.ndarray]] = {(n, p): [] for n, p, _ in cases}
    cpus: dict[tuple[int, int], list[np.ndarray]] = {(n, p): [] for n, p, _ in cases}
    for _ in range(args.rounds):
        for n, p, obs in cases:
            w, c = time_calls(obs, per_round, args.leader)
            walls[(n, p)].append(w)
            cpus[(n, p)].append(c)
    for n, p, _ in cases:
        w, c = walls[(n, p)], cpus[(n, p)]
        print(f"| {n} | {p} | {min(np.median(x) for x in w):.1f} | "
              f"{np.percentile(np.concatenate(w), 90):.1f} | "
              f"{min(np.median(x) for x in c):.1f} | "
              f"{np.percentile(np.concatenate(c), 90):.1f} |")


if __name__ == "__main__":
    main()
