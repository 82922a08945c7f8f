"""Where a batch step's time goes, per part of the control law (a benchmark, not a test).

    python benchmarks/bench_parts.py [--steps 600] [--every 3] [--repeat 5]

Records the benchmark run of ``bench_batch.py`` (Fig. 7 world, 2 eta = 0.3 m, seed 0, 10
robots, points mode; ``--width``, ``--seed`` pick another Fig. 7 world) for ``--steps`` steps, then times each part of a robot-step on every
``--every``-th recorded state, calling that part's compiled entry point once per robot
(best of ``--repeat``):

* sensing: robot i's local view (`sensing.observe_kernel`: the evenly spaced and the targeted
  rays, the body frame), given S_i;
* deactivation: rule (24) on N_i (`deactivation.deactivated`);
* direction: v_i, (25)-(31) for a follower (`potentials.follower_direction_kernel`), the carrot
  for the leader (`leader.leader_direction_kernel`);
* bounds: (36)-(48) and (50) (`bounds`);
* group step: the whole compiled step of the group (`controller.group_step`), per robot;
* metrics: `lf_sim.model.metrics.step_metrics` of every step, per robot;
* Python overhead: what `batch.simulate` spends beyond the group step and the metrics (the
  loop, the stuck rule, the success test), per robot.

Each per-part figure includes one Python-to-kernel call (the "empty call" row) that the fused
group step does not pay, so the parts add up to more than the group step. The load average is
printed beside the figures (a loaded machine slows all of them).

The script also runs on the layout before issue 11 (one ``lf_nav.core._kernels`` module, the
kernels taking positional parameters), for the before/after table of docs/ARCHITECTURE.md:

    git worktree add /tmp/before 2231c74
    PYTHONPATH=/tmp/before/ros2_ws/src/lf_nav:/tmp/before/ros2_ws/src/lf_sim \
        NUMBA_CACHE_DIR=/tmp/before-cache .venv/bin/python benchmarks/bench_parts.py
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
try:                          # the built workspace (scripts/env.sh)
    import lf_nav.core  # noqa: F401
except ImportError:           # or straight from the sources
    sys.path[:0] = [str(ROOT / "ros2_ws/src/lf_nav"), str(ROOT / "ros2_ws/src/lf_sim")]

from lf_nav.core import controller, leader, sensing  # noqa: E402
from lf_nav.core.geometry import ROUNDOFF  # noqa: E402
from lf_sim.model.batch import simulate  # noqa: E402
from lf_sim.model.envgen import Fig6Spec, fig6_world  # noqa: E402
from lf_sim.model.metrics import step_metrics  # noqa: E402
from lf_sim.model.world import world_from_mapping  # noqa: E402

try:
    from lf_nav.core import _kernels as LEGACY  # the layout before issue 11
except ImportError:
    LEGACY = None


class Parts:
    """The per-part entry points of the current layout (the kernels in their modules)."""

    def __init__(self, world):
        from lf_nav.core import bounds, deactivation, potentials
        self.b, self.d, self.pt = bounds, deactivation, potentials
        self.w, self.p, self.prm = world, world.params, world.params.kernel
        self.dirs = sensing.ray_table(world.n_rays)

    def observe(self, x, i, idx):
        ob = self.w.obstacles
        return sensing.observe_kernel(x, i, idx, self.w.yaws[i], ob.circles, ob.segments,
                                      self.dirs, False, True, self.prm)

    def deactivated(self, xn, pts):
        return self.d.deactivated(xn, pts, self.prm)

    def follower(self, robots, r, sigma, pts):
        return self.pt.follower_direction_kernel(robots, r, sigma, pts, self.prm)

    def leader(self, x, i):
        path = leader.path_to_body_kernel(self.w.path, x[i, 0], x[i, 1], self.w.yaws[i])
        return leader.leader_direction_kernel(path, self.prm, leader.VERTEX_TOL)

    def bounds(self, robots, kept, pts, v):
        p, b = self.p, self.b
        b.u_bar_con1(kept, v, p.d_n)
        b.u_bar_con2(kept, v)
        b.u_bar_col(robots, v, p.d_c)
        b.u_bar_obs_points(pts, v, p.d_o, p.u_obs_resolution)
        b.u_bar_los(kept, pts, v, p.d_l)
        b.input_from_bound(v, p.u_max)

    def empty(self, v):
        self.b.u_bar_con2(np.zeros((0, 2)), v)


class LegacyParts(Parts):
    """The same parts in the layout before issue 11 (`lf_nav.core._kernels`)."""

    def __init__(self, world):
        self.w, self.p, self.n_rays = world, world.params, world.n_rays

    def observe(self, x, i, idx):
        p, ob = self.p, self.w.obstacles
        return LEGACY.observe(x, i, idx, self.w.yaws[i], ob.circles, ob.segments, p.d_s, p.d_n,
                              p.d_l, self.n_rays, False, True, sensing.los_reach(p))

    def deactivated(self, xn, pts):
        p = self.p
        return LEGACY.deactivated(xn, pts, p.d_n, p.d_c, p.d_l, p.d_del, p.eps_n, p.eps_c,
                                  ROUNDOFF)

    def follower(self, robots, r, sigma, pts):
        p = self.p
        return LEGACY.follower_direction(robots, r, sigma, pts, p.c1, p.c2, p.c3, p.c4, p.d_c,
                                         p.d_n, p.d_r, p.kappa1, p.kappa2, p.d_o, p.d_or, p.d_l,
                                         p.d_lr, p.delta)

    def leader(self, x, i):
        return leader.leader_direction(
            leader.path_to_body(self.w.path, x[i], float(self.w.yaws[i])), self.p)

    def bounds(self, robots, kept, pts, v):
        p = self.p
        LEGACY.con_col_bounds(robots, kept, v, p.d_n, p.d_c)      # kept: the sigma mask here
        LEGACY.obs_points_bound(pts, v, p.d_o, p.u_obs_resolution)
        LEGACY.los_bound(robots[kept], pts, v, p.d_l)
        LEGACY.input_from_bound(float(v[0]), float(v[1]), p.u_max)

    def empty(self, v):
        LEGACY.input_from_bound(float(v[0]), float(v[1]), 0.0)


def best_of(f, repeat: int) -> float:
    """Smallest wall time of ``repeat`` calls of f() [s]."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> int:
    """Record the run, time the parts, print the table."""
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=600, help="recorded steps (default 600)")
    ap.add_argument("--every", type=int, default=3, help="time every k-th state (default 3)")
    ap.add_argument("--repeat", type=int, default=5, help="best of (default 5)")
    ap.add_argument("--width", type=float, default=0.3,
                    help="Fig. 7 passage width 2 eta [m] (default 0.3)")
    ap.add_argument("--seed", type=int, default=0, help="initial group (default 0)")
    args = ap.parse_args()

    world = world_from_mapping(fig6_world(Fig6Spec(eta=args.width / 2), count=10,
                                          seed=args.seed))
    p, ob = world.params, world.obstacles
    parts = LegacyParts(world) if LEGACY is not None else Parts(world)
    simulate(world, record=False, max_steps=1)                  # load the kernels
    t_sim = best_of(lambda: simulate(world, record=False, max_steps=args.steps), args.repeat)
    run = simulate(world, record=True, max_steps=args.steps)
    states = run.positions[::args.every]
    sigmas = run.sigma[::args.every]

    views, cases = [], []
    for x in states:
        e_s = sensing.sensing_graph(x, ob, p)
        for i in range(x.shape[0]):
            idx = np.flatnonzero(e_s[i])
            robots, pts, _ = parts.observe(x, i, idx)
            r = np.hypot(robots[:, 0], robots[:, 1])
            nb = r * r <= (p.d_n + ROUNDOFF) ** 2
            sigma = nb.copy()
            xn = np.ascontiguousarray(robots[nb])
            if nb.sum() >= 2:
                sigma[np.flatnonzero(nb)[parts.deactivated(xn, pts)]] = False
            v = (parts.leader(x, i) if i == world.leader
                 else parts.follower(robots, r, sigma, pts))
            kept = sigma if LEGACY is not None else np.ascontiguousarray(robots[sigma])
            views.append((x, i, idx))
            cases.append((robots, pts, r, xn, sigma, kept, v))
    n = len(cases)

    def sense():
        for x, i, idx in views:
            parts.observe(x, i, idx)

    def deact():
        for c in cases:
            if c[3].shape[0] >= 2:
                parts.deactivated(c[3], c[1])

    def direction():
        for (x, i, _), c in zip(views, cases):
            if i == world.leader:
                parts.leader(x, i)
            else:
                parts.follower(c[0], c[2], c[4], c[1])

    def bound():
        for c in cases:
            parts.bounds(c[0], c[5], c[1], c[6])

    def group():
        for x in states:
            controller.group_inputs(x, world.yaws, ob, p, leader=world.leader,
                                    path_world=world.path, n_rays=world.n_rays)

    def metrics():
        for k in range(len(states) - 1):
            step_metrics(states[k], sigmas[k], ob, p, states[k + 1])

    def empty():
        for c in cases:
            parts.empty(c[6])

    us = 1e6
    rows = [("sensing (observe_kernel)", best_of(sense, args.repeat) / n),
            ("deactivation (deactivated)", best_of(deact, args.repeat) / n),
            ("direction (follower / leader)", best_of(direction, args.repeat) / n),
            ("bounds (36)-(50)", best_of(bound, args.repeat) / n),
            ("empty call (dispatch only)", best_of(empty, args.repeat) / n)]
    t_group = best_of(group, args.repeat) / n
    t_metrics = best_of(metrics, args.repeat) / (n * (len(states) - 1) / len(states))
    per_robot_step = t_sim / ((args.steps + 1) * len(world.robots))
    rows += [("group step (all of the above, fused: `group_inputs`)", t_group),
             ("metrics (step_metrics)", t_metrics),
             ("Python overhead (simulate - group step - metrics)",
              per_robot_step - t_group - t_metrics),
             ("simulate, per robot-step", per_robot_step)]
    load = " ".join(f"{v:.2f}" for v in os.getloadavg())
    print(f"# {'before issue 11 (_kernels)' if LEGACY is not None else 'current layout'}: "
          f"Fig. 7 world 2 eta = {args.width:g} m, seed {args.seed}; {n} robot-states of "
          f"{args.steps} recorded steps (every {args.every}), best of {args.repeat}; load "
          f"average {load}")
    print("| part | µs per robot-step |\n|---|---:|")
    for name, t in rows:
        print(f"| {name} | {t * us:.2f} |")
    print(f"\nrobot-steps per second of simulate: {1.0 / per_robot_step:,.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
