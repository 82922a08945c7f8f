"""Link deactivation, (16)-(24) of the paper, with the tolerances of Remark 2.

Robot i decides sigma_ij for each neighbour j in N_i from its own observation only (body frame,
x_i = 0, x_ji = robots[j]).

- D_ij (16): the open slab {q | (q - x_i)^T x_ji > 0, (q - x_j)^T x_ji < 0}.
- T (18)-(19): (i, j, m) with ||phi(x_mi, x_ji)|| <= d_del, x_m in D_ij and sin alpha_m > 0,
  alpha_m the counter-clockwise angle from x_im = x_i - x_m to x_jm = x_j - x_m. With
  cross(a, b) = a_x b_y - a_y b_x one has cross(x_im, x_jm) = cross(x_ji, x_mi), so
  sin alpha_m > 0 <=> cross(x_ji, x_mi) > 0 (i, j, m counter-clockwise). For the swapped
  triple (j, i, m) the sign flips. D_ji = D_ij and the distance to the line is the same, so
  (21) drops (i, j) when some m near L_ij is strictly off the line on either side.
- T-bar (22) is taken from Remark 2, not from the printed (22) (which asks ||x_im|| = d_n and
  ||x_mi|| = d_c at once): d_n - eps_n <= ||x_ij|| <= d_n, d_n - eps_n <= ||x_jm|| <= d_n,
  d_c < ||x_mi|| < d_c + eps_c and sin alpha_m > 0 (an isosceles triangle with apex j). The
  orientation condition is kept in both (18) and (22): without it, both long edges of the
  same isosceles triangle would be dropped and its apex isolated.
- (19) from i's view: (i, j) and (m, i) are in E_n when j and m are in N_i (i senses them,
  within d_n). (j, m) in E_n is accepted only if ||x_jm|| <= d_n AND the triangle
  co{x_i, x_j, x_m} keeps a clearance >= d_l from every obstacle point i detects (O_i). This
  is sound under occlusion: an obstacle point p within d_l of L_jm that i cannot see lies
  behind the first obstacle point q on the segment from x_i to p; q is detected (9)-(10)
  (||q|| <= ||p|| <= d_n + d_l <= d_s) and is within d_l of the triangle (q = t p, t in
  (0, 1], is t ||p - s|| < d_l from t s, s in L_jm). So i accepts (j, m) only when it truly is
  in E_n, every link i drops is one the paper's rule (with true E_n) drops, and G_sigma
  contains the paper's G_sigma (Theorem 1). The sensor makes this hold with ray-sampled O_i
  too: `sensing.targeted_points` (c) aims a ray at each obstacle within d_l of a candidate
  L_jm. The argument and its cost: docs/CONTROL_LAW.md, "Theorem 1 under occlusion".
- (23)/(24): sigma_ij = 0 if (i, j, m) or (j, i, m) is in T or in T-bar for some m.

`deactivated` is the compiled rule; `preserved_neighbors` its Python entry point. The
vectorized statements of T and T-bar that the tests check it against are in
tests/core_oracles.py.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ._jit import kernel
from .geometry import ROUNDOFF, as_points, point_triangle_dist, within_d_n
from .params import Params

__all__ = ["preserved_neighbors", "deactivated"]


@kernel
def deactivated(xn: np.ndarray, points: np.ndarray, prm: np.ndarray) -> np.ndarray:
    """For the neighbours xn (k, 2) of N_i, True where sigma_ij = 0 by (21), (23), (24).

    Row a is j, column b is m; ``prm`` is `Params.kernel` (d_n, d_c, d_l, d_del, eps_n,
    eps_c). (18): ||phi(x_mi, x_ji)|| <= d_del, x_m in D_ij (16), strictly off the line
    (either orientation, (i, j, m) or (j, i, m)); Remark 2's (22) for both triples; (19):
    ||x_jm|| <= d_n (+ ROUNDOFF) and, for (j, m) in E_n as judged by i, the triangle
    co{x_i, x_j, x_m} at least d_l from every detected point (sound under occlusion, see the
    module docstring). A point farther than d_l (+ 1e-9 m) from the triangle's bounding box
    is skipped before the exact test (it cannot be within d_l).
    """
    p = prm[0]
    d_l = p.d_l
    k = xn.shape[0]
    r2 = np.empty(k)
    for a in range(k):
        r2[a] = xn[a, 0] * xn[a, 0] + xn[a, 1] * xn[a, 1]
    lo_n2, hi_c2 = (p.d_n - p.eps_n) ** 2, (p.d_c + p.eps_c) ** 2
    d_n2, d_c2 = (p.d_n + ROUNDOFF) ** 2, p.d_c * p.d_c
    dd2 = p.d_del * p.d_del
    box = d_l + 1e-9
    drop = np.zeros(k, dtype=np.bool_)
    for a in range(k):
        rj2 = r2[a]
        long_a = rj2 >= lo_n2                           # ||x_ij|| in [d_n - eps_n, d_n]
        for b in range(k):
            dot = xn[a, 0] * xn[b, 0] + xn[a, 1] * xn[b, 1]          # x_ji . x_mi
            cr = xn[a, 0] * xn[b, 1] - xn[a, 1] * xn[b, 0]            # sin alpha_m sign
            d2 = (rj2 + r2[b]) - 2.0 * dot                            # ||x_jm||^2
            cand = cr * cr <= dd2 * rj2 and dot > 0.0 and dot < rj2 and cr != 0.0   # (18)
            if not cand and long_a:                                   # (22), both triples
                cand = ((cr > 0.0 and d2 >= lo_n2 and r2[b] > d_c2 and r2[b] < hi_c2)
                        or (cr < 0.0 and r2[b] >= lo_n2 and d2 > d_c2 and d2 < hi_c2))
            if not cand or not d2 <= d_n2:                            # (19): ||x_jm|| <= d_n
                continue
            ax, ay, bx, by = xn[a, 0], xn[a, 1], xn[b, 0], xn[b, 1]
            lo_x, hi_x = min(0.0, ax, bx) - box, max(0.0, ax, bx) + box
            lo_y, hi_y = min(0.0, ay, by) - box, max(0.0, ay, by) + box
            clear = True              # (19), occlusion-sound: co{x_i, x_j, x_m} clear by d_l
            for o in range(points.shape[0]):
                ox, oy = points[o, 0], points[o, 1]
                if ox < lo_x or ox > hi_x or oy < lo_y or oy > hi_y:
                    continue
                if point_triangle_dist(ox, oy, ax, ay, bx, by) < d_l:
                    clear = False
                    break
            if clear:
                drop[a] = True                                        # (21), (23), (24)
                break
    return drop


def preserved_neighbors(robots: NDArray[np.float64], obstacle_points: NDArray[np.float64],
                        params: Params,
                        neighbors: NDArray[np.bool_] | None = None) -> NDArray[np.bool_]:
    """Return sigma_ij for every sensed robot j, rule (24), from robot i's view.

    Parameters
    ----------
    robots : NDArray[np.float64], shape (n, 2)
        x_ji of S_i [m; body frame of robot i].
    obstacle_points : NDArray[np.float64], shape (p, 2)
        O_i [m; body frame of robot i]; used for (j, m) in E_n of (19).
    params : Params
        Uses d_n, d_c, d_l, d_del, eps_n, eps_c.
    neighbors : NDArray[np.bool_], shape (n,), optional
        N_i (12); default ``||x_ji|| <= d_n``.

    Returns
    -------
    NDArray[np.bool_], shape (n,)
        True for j in N_i^sigma (13): j in N_i and no m makes (i, j, m) or (j, i, m) a member
        of T (21) or T-bar (23).
    """
    if neighbors is None:
        neighbors = within_d_n((robots * robots).sum(axis=1), params.d_n)
    sigma = np.array(neighbors, dtype=bool, copy=True)
    idx = np.flatnonzero(sigma)
    if idx.size < 2:
        return sigma
    xn = np.ascontiguousarray(robots[idx], dtype=np.float64)
    pts = as_points(obstacle_points)
    drop = deactivated(xn, pts, params.kernel)                # (18), (19), (21)-(24)
    sigma[idx[drop]] = False
    return sigma
