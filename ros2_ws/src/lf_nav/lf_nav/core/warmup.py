"""Compile the core's numba kernels once and fill numba's on-disk cache.

``python -m lf_nav.core.warmup`` (run by ``scripts/setup.sh`` after the build) calls every
public entry point that reaches a kernel on a tiny scene with circles and segments, leader and
follower, points and circles mode, with the argument types the simulator and the nodes use, so
that tests and ROS nodes load compiled code instead of compiling at first use. The cache lives
in ``NUMBA_CACHE_DIR`` (``scripts/env.sh`` sets ``.venv/numba_cache``), in a sub-directory
keyed by the core's sources (`_jit`); the caches of older sources are removed.
"""

from __future__ import annotations

import shutil
import sys
import time

import numpy as np

from . import _jit

from .bounds import (input_from_bound, u_bar_col, u_bar_con1, u_bar_con2, u_bar_los,
                     u_bar_obs_circles, u_bar_obs_points)
from .controller import compute_input, group_inputs
from .deactivation import preserved_neighbors
from .geometry import (point_segment_distance, segments_circles_distance,
                       segments_segments_distance)
from .leader import arc_lengths_of, leader_direction, project_on_path
from .params import PRESETS
from .potentials import (dphi_col, dphi_los, dphi_obs, follower_direction, grad_psi_los,
                         grad_psi_obs)
from .sensing import (Obstacles, observe_indexed, point_obstacle_distance, ray_cast,
                      segment_obstacle_distance, sensing_graph)


def prune() -> list[str]:
    """Remove the cache directories of other core sources; return their names."""
    base = _jit.cache_dir()
    gone = []
    if base.is_dir():
        for d in base.glob(_jit.CACHE_PREFIX + "*"):
            if d.name != _jit.CACHE_PREFIX + _jit.SOURCE_HASH and d.is_dir():
                shutil.rmtree(d, ignore_errors=True)
                gone.append(d.name)
    return gone


def warm() -> float:
    """Run every kernel once on a tiny case; return the time taken [s]."""
    t0 = time.perf_counter()
    p = PRESETS["simulation"]
    obstacles = Obstacles(circles=[[1.0, 0.6, 0.3]], segments=[[[-1.0, -0.4], [2.0, -0.4]]])
    x = np.array([[0.0, 0.0], [0.45, 0.1], [-0.4, 0.2], [0.2, -0.1]])
    yaws = np.array([0.1, -0.2, 0.0, 1.0])
    path = np.array([[0.0, 0.0], [3.0, 0.0]])
    long_path = np.column_stack([np.linspace(0.0, 3.0, 40), np.zeros(40)])
    for circles in (False, True):
        for i in range(x.shape[0]):
            obs, _ = observe_indexed(x, yaws, i, obstacles, p, 36, circles=circles)
            for path_body in (None, path - x[i]):
                for deactivation in (True, False):
                    compute_input(obs, p, path_body=path_body, deactivation=deactivation,
                                  use_circles=circles)
    for circles in (False, True):
        for deactivation in (True, False):
            group_inputs(x, yaws, obstacles, p, leader=0, path_world=path, n_rays=36,
                         use_circles=circles, deactivation=deactivation)
    group_inputs(x, yaws, Obstacles(), p, leader=0, path_world=path, n_rays=36)
    leader_direction(long_path, p)
    leader_direction(path, p, 1e-3)
    project_on_path(x[0], path)
    arc_lengths_of(x, path)
    ray_cast(x[0], obstacles, p.d_s, 36, targeted=True, partners=x[1:], reach=0.3)
    sensing_graph(x, obstacles, p)
    point_obstacle_distance(x, obstacles)
    segment_obstacle_distance(x[0], x[1], obstacles)
    point_segment_distance(x, x[:2], x[2:])
    segments_segments_distance(x[:2], x[2:], x[:1], x[3:])
    segments_circles_distance(x[:2], x[2:], obstacles.circles)
    grad_psi_obs(x[0], x[1], p)
    grad_psi_los(x[0], x[1], x[2], p)
    body, pts, v = x[1:] - x[0], x + 0.05, np.array([0.01, 0.002])
    sigma = preserved_neighbors(body, pts, p)
    follower_direction(body, np.hypot(body[:, 0], body[:, 1]), sigma, pts, p)
    for f in (u_bar_con1, u_bar_col):
        f(body, v, 0.5)
    u_bar_con2(body, v)
    u_bar_obs_points(x, v, 0.2)
    u_bar_obs_circles(obstacles.circles, v, 0.2)
    u_bar_los(body, x, v, 0.05)
    input_from_bound(v, 0.005)
    for f in (dphi_col, dphi_obs, dphi_los):
        f(np.linspace(0.1, 1.0, 5), p)
    return time.perf_counter() - t0


if __name__ == "__main__":
    pruned = prune()
    print(f"numba kernels ready ({warm():.1f} s; cache {_jit.SOURCE_HASH}"
          f"{f', removed {len(pruned)} stale' if pruned else ''})", file=sys.stderr)
