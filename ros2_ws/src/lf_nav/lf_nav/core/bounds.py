"""Magnitude of the input, (36)-(50) and Appendix D (104)-(108) of the paper.

All in robot i's body frame (x_i = 0): x_ji = robots, x_oi = obstacle points, v = v_i. Every
bound is a length [m]; an empty set gives +inf for that bound. Bounds are clamped at 0 from
below (a negative value means the constraint is already broken; the robot then does not move
in that direction). Each function is the compiled kernel `controller.control_step` calls;
arrays are float64 (n, 2) rows, v a (2,) array.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import INF, inline, kernel

__all__ = [
    "u_bar_con1", "u_bar_con2", "u_bar_col", "u_bar_obs_points", "u_bar_obs_circles",
    "u_bar_los", "input_from_bound", "input_from_bound_xy",
]


@kernel
def u_bar_con1(x_js: np.ndarray, v: np.ndarray, d_n: float) -> float:
    """(36) u_bar_con1 = (d_n - max_{j in N_ib} ||x_ji||) / 2 over the preserved neighbours
    x_js (k, 2) [m], N_ib (38): v^T x_ji <= 0."""
    r2_back = -INF
    for j in range(x_js.shape[0]):
        if x_js[j, 0] * v[0] + x_js[j, 1] * v[1] <= 0.0:                   # (38)
            r2_back = max(r2_back, x_js[j, 0] * x_js[j, 0] + x_js[j, 1] * x_js[j, 1])
    return max(0.5 * (d_n - math.sqrt(r2_back)), 0.0) if r2_back > -INF else INF


@kernel
def u_bar_con2(x_js: np.ndarray, v: np.ndarray) -> float:
    """(37)/(40) u_bar_con2 = min_{j in N_if} v^T x_ji / ||v|| over the preserved neighbours
    x_js (k, 2) [m], N_if (39): v^T x_ji > 0."""
    proj_front = INF
    for j in range(x_js.shape[0]):
        proj = x_js[j, 0] * v[0] + x_js[j, 1] * v[1]                       # v^T x_ji
        if proj > 0.0:                                                     # (39)
            proj_front = min(proj_front, proj)
    return proj_front / math.hypot(v[0], v[1]) if proj_front < INF else INF


@kernel
def u_bar_col(robots: np.ndarray, v: np.ndarray, d_c: float) -> float:
    """(43) u_bar_col = (min_{j in S_if} ||x_ji|| - d_c) / 2 over all sensed robots (n, 2)
    [m], S_if (42): v^T x_ji > 0."""
    r2_front = INF
    for j in range(robots.shape[0]):
        if robots[j, 0] * v[0] + robots[j, 1] * v[1] > 0.0:                # (42)
            r2_front = min(r2_front, robots[j, 0] * robots[j, 0] + robots[j, 1] * robots[j, 1])
    return max(0.5 * (math.sqrt(r2_front) - d_c), 0.0) if r2_front < INF else INF


@kernel
def u_bar_obs_points(points: np.ndarray, v: np.ndarray, d_o: float, resolution: float = 0.0
                     ) -> float:
    """(44) u_bar_obs for detected points (p, 2) [m]: the largest s ||v|| such that
    ||x_oi - s' v|| >= d_o for every point and every s' in [0, s] (the first contact; the
    proof of Theorem 2, (81)-(82), needs the whole segment).

    Exact (``resolution == 0``): with e = v / ||v||, b = x_oi^T e and l^2 = ||x_oi||^2 - b^2,
    a point with b > 0 and l < d_o is reached at distance b - sqrt(d_o^2 - l^2) (Appendix D,
    (108), with r = 0); other points never come closer than d_o along the ray.
    Discretized (``resolution = h > 0``): floor(exact / h) h, the largest grid value t_k with
    every t in [0, t_k] feasible: never larger than the exact value, exact up to h.
    """
    nv = math.hypot(v[0], v[1])
    if points.shape[0] == 0 or nv == 0.0:
        return INF
    ex, ey = v[0] / nv, v[1] / nv
    t = INF
    for o in range(points.shape[0]):
        b = points[o, 0] * ex + points[o, 1] * ey
        l2 = (points[o, 0] * points[o, 0] + points[o, 1] * points[o, 1]) - b * b
        if b > 0.0 and l2 < d_o * d_o:
            t = min(t, b - math.sqrt(d_o * d_o - l2))
    if t == INF:
        return INF
    t = max(t, 0.0)
    if resolution > 0.0:
        t = math.floor(t / resolution) * resolution
    return t


@kernel
def u_bar_obs_circles(circles: np.ndarray, v: np.ndarray, d_o: float) -> float:
    """(104)-(108) u_bar_obs for circles (c, 3) rows [x, y, r] [m]: l_c = ||phi(x_C - x_i, v)||
    (106); finite iff (x_C - x_i)^T v > 0 and l_c - r < d_o (107); then
    l_v - sqrt((d_o + r)^2 - l_c^2) with l_v = (x_C - x_i)^T v / ||v|| (108)."""
    nv2 = v[0] * v[0] + v[1] * v[1]
    if circles.shape[0] == 0 or nv2 == 0.0:
        return INF
    nv = math.sqrt(nv2)
    ex, ey = v[0] / nv, v[1] / nv
    out = INF
    for c in range(circles.shape[0]):
        xx, xy, rc = circles[c, 0], circles[c, 1], circles[c, 2]
        lv = xx * ex + xy * ey                                        # (x_C - x_i)^T v / ||v||
        lc = abs(ex * xy - ey * xx)                                   # (106)
        if lv > 0.0 and lc - rc < d_o:                                # (107)
            out = min(out, lv - math.sqrt((d_o + rc) ** 2 - lc ** 2))  # (108)
    return max(out, 0.0) if out < INF else INF


@kernel
def u_bar_los(x_js: np.ndarray, points: np.ndarray, v: np.ndarray, d_l: float) -> float:
    """(45)-(48) u_bar_los over the preserved neighbours x_js (k, 2) and detected points (p, 2)
    [m].

    O_ijf^los (45): points in D_ij with v^T phi(x_oi, x_ji) > 0, i.e. on the side of L_ij
    towards which v moves; o_bar (46) the closest of them to the line; (48) divides the
    clearance beyond d_l by sin theta_ij = |cross(x_ji, v)| / (||x_ji|| ||v||). theta = 0
    (moving along L_ij) leaves O_ijf empty, so u_bar_ij = inf; (47) is the minimum over j.
    """
    nv2 = v[0] * v[0] + v[1] * v[1]
    if x_js.shape[0] == 0 or points.shape[0] == 0 or nv2 == 0.0:
        return INF
    out = INF
    for j in range(x_js.shape[0]):
        jx, jy = x_js[j, 0], x_js[j, 1]
        s = jx * v[1] - jy * v[0]                           # v^T H x_ji = cross(x_ji, v)
        r2 = jx * jx + jy * jy
        nj = math.sqrt(r2)
        dmin = INF
        for o in range(points.shape[0]):
            ox, oy = points[o, 0], points[o, 1]
            proj = ox * jx + oy * jy
            if proj > 0.0 and proj < r2:                    # x_o in D_ij (16)
                g = ox * -jy + oy * jx
                if g * s > 0.0 and abs(g) < dmin * nj * (1.0 + 1e-12):       # (45); else
                    dmin = min(dmin, abs(g) / nj)           # (46), (17)    # >= dmin
        if dmin < INF:
            sin_t = abs(s) / (nj * math.sqrt(nv2))
            out = min(out, max(dmin - d_l, 0.0) / sin_t)    # (48), (47)
    return out


@inline
def input_from_bound_xy(vx: float, vy: float, u_bar: float) -> tuple[float, float]:
    """(50) u = u_bar v / ||v|| if ||v|| > u_bar, else v [m] (0 for v = 0)."""
    nv = math.sqrt(vx * vx + vy * vy)
    if nv == 0.0:
        return 0.0, 0.0
    if nv > u_bar:
        k = u_bar / nv
        return k * vx, k * vy
    return vx, vy


@kernel
def input_from_bound(v: np.ndarray, u_bar: float) -> np.ndarray:
    """Return u of (50) (2,) for v (2,) [m] (`input_from_bound_xy`)."""
    u = np.empty(2)
    u[0], u[1] = input_from_bound_xy(v[0], v[1], u_bar)
    return u
