"""Magnitude of the input, (36)-(50) and Appendix D (104)-(108) of the paper.

All in robot i's body frame (x_i = 0): x_ji = robots, x_oi = obstacle points, v = v_i. Every
bound is a length [m]; an empty set gives +inf for that bound.

- (36) u_bar_con1 = (d_n - max_{j in N_ib} ||x_ji||) / 2, N_ib (38): j in N_i^sigma with
  v^T x_ji <= 0.
- (37)/(40) u_bar_con2 = min_{j in N_if} v^T x_ji / ||v||, N_if (39): v^T x_ji > 0.
- (43) u_bar_col = (min_{j in S_if} ||x_ji|| - d_c) / 2, S_if (42) over all sensed robots.
- (44) u_bar_obs: the largest s ||v|| such that ||x_oi - s' v|| >= d_o for every detected
  point and every s' in [0, s] (the first contact; the proof of Theorem 2, (81)-(82), needs
  the whole segment). Exact: Appendix D with r = 0. Discretized: see `u_bar_obs_points`.
- (104)-(108) u_bar_obs for circles.
- (45)-(48) u_bar_los = min_j (||phi(o_bar - x_i, x_ji)|| - d_l) / sin theta_ij.
- (49) u_bar = min of all and u_max (u_max_leader for the leader, Remark 3).
- (50) u = u_bar v / ||v|| if ||v|| > u_bar else v (u = 0 when v = 0).

(36)-(48) run compiled (`_kernels`). Bounds are clamped at 0 from below (a negative value
means the constraint is already broken; the robot then does not move in that direction).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from . import _kernels

__all__ = [
    "u_bar_con1", "u_bar_con2", "u_bar_col", "u_bar_obs_points", "u_bar_obs_circles",
    "u_bar_los", "input_from_bound",
]

F = NDArray[np.float64]
INF = math.inf


def _rows(a: F) -> F:
    """Points as a C-contiguous float64 (n, 2) array (the kernels' layout)."""
    return np.ascontiguousarray(a, dtype=np.float64).reshape(-1, 2)


def _vec(v: F) -> F:
    return np.ascontiguousarray(v, dtype=np.float64).reshape(2)


def u_bar_con1(x_js: F, v: F, d_n: float) -> float:
    """Return (36) over N_ib (38) for preserved neighbours x_js (k,2) [m]."""
    x = _rows(x_js)
    return _kernels.con_col_bounds(x, np.ones(x.shape[0], dtype=bool), _vec(v), d_n, 0.0)[0]


def u_bar_con2(x_js: F, v: F) -> float:
    """Return (40) over N_if (39) for preserved neighbours x_js (k,2) [m]."""
    x = _rows(x_js)
    return _kernels.con_col_bounds(x, np.ones(x.shape[0], dtype=bool), _vec(v), 0.0, 0.0)[1]


def u_bar_col(robots: F, v: F, d_c: float) -> float:
    """Return (43) over S_if (42), all sensed robots (n,2) [m]."""
    x = _rows(robots)
    return _kernels.con_col_bounds(x, np.zeros(x.shape[0], dtype=bool), _vec(v), 0.0, d_c)[2]


def u_bar_obs_points(points: F, v: F, d_o: float, resolution: float = 0.0) -> float:
    """Return (44) for detected points (p,2) [m].

    Exact (``resolution == 0``): with e = v / ||v||, b = x_oi^T e and l^2 = ||x_oi||^2 - b^2,
    a point with b > 0 and l < d_o is reached at distance b - sqrt(d_o^2 - l^2) (Appendix D,
    (108), with r = 0); other points never come closer than d_o along the ray.

    Discretized (``resolution = h > 0``): s ||v|| on the grid {0, h, 2h, ...}; the result is
    the largest grid value t_k such that every t in [0, t_k] is feasible, i.e.
    floor(exact / h) h. This is never larger than the exact value (conservative), and is
    exact up to h.
    """
    return _kernels.obs_points_bound(_rows(points), _vec(v), d_o, resolution)


def u_bar_obs_circles(circles: F, v: F, d_o: float) -> float:
    """Return (104)-(108) for circles (c,3) rows [x, y, r] [m].

    l_c = ||phi(x_C - x_i, v)|| (106); finite iff (x_C - x_i)^T v > 0 and l_c - r < d_o (107);
    then l_v - sqrt((d_o + r)^2 - l_c^2) with l_v = (x_C - x_i)^T v / ||v|| (108).
    """
    c = np.ascontiguousarray(circles, dtype=np.float64).reshape(-1, 3)
    return _kernels.obs_circles_bound(c, _vec(v), d_o)


def u_bar_los(x_js: F, points: F, v: F, d_l: float,
              los: tuple[NDArray[np.bool_], F, F] | None = None) -> float:
    """Return (47)-(48) over preserved neighbours x_js (k,2) and detected points (p,2) [m].

    O_ijf^los (45): points in D_ij with v^T phi(x_oi, x_ji) > 0, i.e. on the side of L_ij
    towards which v moves; o_bar (46) the closest of them to the line; (48) divides the
    clearance beyond d_l by sin theta_ij = |cross(x_ji, v)| / (||x_ji|| ||v||). theta = 0
    (moving along L_ij) leaves O_ijf empty, so u_bar_ij = inf.

    `los` is accepted for compatibility and not needed: the compiled kernel
    (`_kernels.los_bound`) evaluates the geometry of `potentials.los_geometry` itself.
    """
    return _kernels.los_bound(_rows(x_js), _rows(points), _vec(v), d_l)


def input_from_bound(v: F, u_bar: float) -> F:
    """Return u of (50): u_bar v / ||v|| if ||v|| > u_bar, else v [m]."""
    return np.array(_kernels.input_from_bound(float(v[0]), float(v[1]), float(u_bar)))
