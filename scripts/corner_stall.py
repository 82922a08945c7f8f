#!/usr/bin/env python3
"""Why is a stuck batch run stuck? The leader and its preserved neighbours at one sample.

    scripts/corner_stall.py RUN_DIR [--world W.yaml] [--step K] [--moved-tol 1e-4]

RUN_DIR is an ``experiment run --out`` folder (trajectory.npz, metrics.json). Printed, at
sample K (default: the last), for the leader and each of its preserved neighbours:
- the last step at which the robot moved more than --moved-tol [m] in one step;
- its distance to the obstacles, and the leader's distance to its path;
- each preserved link of the leader: length and line-of-sight clearance to the obstacles
  (``lf_sim.model.metrics.check_step``, the definition the run's metrics use);
- its input recomputed from its own observation (``sensing.observe_from`` +
  ``controller.compute_input``) with the paper's method and with the run's: u, the angle of v
  in the world frame and every bound of (36)-(49) [mm].
docs/BEYOND.md ("What limits it at the narrowest widths") quotes this output. The world is the
one recorded in trajectory.npz unless --world is given. Exit 2 on a folder that is not a run.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run", type=Path, help="an `experiment run --out` folder")
    ap.add_argument("--world", type=Path, help="the run's world file (default: the one the "
                    "run recorded)")
    ap.add_argument("--step", type=int, default=-1, help="the sample k (default -1: the last)")
    ap.add_argument("--moved-tol", type=float, default=1e-4,
                    help="a step longer than this [m] counts as moving (default 1e-4)")
    a = ap.parse_args(argv)
    npz = a.run / "trajectory.npz"
    if not npz.is_file():
        print(f"corner_stall: {npz}: no such file (RUN_DIR must be an `experiment run --out` "
              "folder)", file=sys.stderr)
        return 2
    if not (math.isfinite(a.moved_tol) and a.moved_tol > 0):
        print(f"corner_stall: --moved-tol must be a finite number > 0 (got {a.moved_tol})",
              file=sys.stderr)
        return 2

    from lf_nav.core.controller import compute_input
    from lf_nav.core.leader import path_to_body, project_on_path
    from lf_nav.core.sensing import observe_from, sensing_graph
    from lf_sim.model.metrics import check_step
    from lf_sim.model.world import WorldError, load_world

    z = np.load(npz)
    world_path = a.world or Path(str(z["world"]))
    try:
        world = load_world(world_path)
    except (OSError, WorldError) as e:
        print(f"corner_stall: {world_path}: {e}", file=sys.stderr)
        return 2
    positions = z["positions"]
    n_samples, n = positions.shape[:2]
    if not -n_samples <= a.step < n_samples:
        print(f"corner_stall: --step must be in [{-n_samples}, {n_samples - 1}] "
              f"(got {a.step})", file=sys.stderr)
        return 2
    k = a.step % n_samples
    x, sigma = positions[k], z["sigma"][k]
    yaws = z["yaws"] if z["yaws"].ndim == 1 else z["yaws"][k]
    names = [str(s) for s in z["names"]]
    leader = int(z["leader"])
    moved = np.linalg.norm(np.diff(positions[: k + 1], axis=0), axis=-1) > a.moved_tol
    metrics = a.run / "metrics.json"
    if metrics.is_file():
        m = json.loads(metrics.read_text())
        print(f"run: {m.get('outcome')} at step {m.get('steps')} (stop {m.get('stop')}), "
              f"method {world.method}; sample k = {k}")
    check = check_step(x, sigma, world.obstacles)
    d_path = project_on_path(x[leader], world.path)[1]
    print(f"leader {names[leader]} at ({x[leader, 0]:.3f}, {x[leader, 1]:.3f}) m, "
          f"{d_path * 100:.2f} cm from its path")
    for li, (i, j) in enumerate(check.links):
        if leader in (i, j):
            print(f"  link {names[i]}-{names[j]}: {check.link_length[li]:.3f} m long, "
                  f"line of sight {check.link_clearance[li]:.4f} m from the obstacles")
    sensed = sensing_graph(x, world.obstacles, world.params)
    methods = [("paper", 0)] + ([(world.method, world.ext)] if world.ext else [])
    rows = [leader] + [j for j in range(n) if sigma[leader, j] and j != leader]
    for i in rows:
        last = np.flatnonzero(moved[:, i])
        print(f"{names[i]}: at ({x[i, 0]:.3f}, {x[i, 1]:.3f}) m, "
              f"{check.obstacle_distance[i]:.4f} m from the obstacles, last moved at step "
              f"{int(last[-1]) if last.size else 'never'}")
        s_i = np.flatnonzero(sensed[i] & (np.arange(n) != i)).astype(np.int64)
        obs = observe_from(x, yaws, i, s_i, world.obstacles, world.params, world.n_rays,
                           circles=world.circles_mode)
        body = path_to_body(world.path, x[i], float(yaws[i])) if i == leader else None
        c, s = math.cos(float(yaws[i])), math.sin(float(yaws[i]))
        for label, ext in methods:
            r = compute_input(obs, world.params, path_body=body,
                              use_circles=world.circles_mode, ext=ext)
            vx, vy = c * r.v[0] - s * r.v[1], s * r.v[0] + c * r.v[1]
            bounds = ", ".join(f"{key} {val * 1e3:.3f}" for key, val in r.bounds.items())
            print(f"  {label:>8}: |u| {np.hypot(*r.u) * 1e3:.3f} mm, v at "
                  f"{math.degrees(math.atan2(vy, vx)):.1f} deg (world); bounds [mm]: {bounds}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
