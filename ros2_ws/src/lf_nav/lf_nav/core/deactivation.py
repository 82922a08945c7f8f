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

`preserved_neighbors` runs compiled (`_kernels.deactivated`); `triple_geometry`, `in_T`,
`in_T_bar` are the vectorized statements of the same sets, for tests and analysis.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from . import _kernels
from .geometry import ROUNDOFF, cross2, within_d_n
from .params import Params

__all__ = ["preserved_neighbors", "in_T", "in_T_bar", "triple_geometry"]


def triple_geometry(x_ji: NDArray[np.float64], x_mi: NDArray[np.float64], params: Params
                    ) -> tuple[NDArray[np.bool_], NDArray[np.bool_], NDArray[np.bool_],
                               NDArray[np.bool_], NDArray[np.float64]]:
    """Evaluate the geometric parts of (18) and (22) for broadcast arrays of x_ji and x_mi.

    Parameters
    ----------
    x_ji, x_mi : NDArray[np.float64], shape (..., 2)
        x_j - x_i and x_m - x_i [m; any frame centred at x_i].
    params : Params
        Uses d_del, d_n, d_c, eps_n, eps_c.

    Returns
    -------
    T_ijm, T_jim, Tbar_ijm, Tbar_jim : NDArray[np.bool_]
        (18) for (i, j, m) and (j, i, m); Remark 2's (22) for (i, j, m) and (j, i, m).
    d_jm : NDArray[np.float64]
        ||x_jm|| [m], needed for (19).
    """
    cr = cross2(x_ji, x_mi)                       # cross(x_im, x_jm): sin alpha_m sign
    dot = (x_ji * x_mi).sum(axis=-1)
    r_j2 = (x_ji * x_ji).sum(axis=-1)
    r_m2 = (x_mi * x_mi).sum(axis=-1)
    r_j, r_m = np.sqrt(r_j2), np.sqrt(r_m2)
    d_jm = np.sqrt(np.maximum(r_j2 + r_m2 - 2.0 * dot, 0.0))
    near = (np.abs(cr) <= params.d_del * r_j) & (dot > 0.0) & (dot < r_j2)   # (18), (16)
    T_ijm = near & (cr > 0.0)
    T_jim = near & (cr < 0.0)
    lo_n = params.d_n - params.eps_n
    hi_c = params.d_c + params.eps_c
    hi_n = params.d_n + ROUNDOFF
    ij_long = (r_j >= lo_n) & (r_j <= hi_n)
    Tbar_ijm = (ij_long & (d_jm >= lo_n) & (d_jm <= hi_n) & (r_m > params.d_c)
                & (r_m < hi_c) & (cr > 0.0))
    Tbar_jim = (ij_long & (r_m >= lo_n) & (r_m <= hi_n) & (d_jm > params.d_c)
                & (d_jm < hi_c) & (cr < 0.0))
    return T_ijm, T_jim, Tbar_ijm, Tbar_jim, d_jm


def _edges_n(x_i: NDArray[np.float64], x_j: NDArray[np.float64], x_m: NDArray[np.float64],
             params: Params) -> bool:
    d = [np.linalg.norm(x_i - x_j), np.linalg.norm(x_j - x_m), np.linalg.norm(x_m - x_i)]
    return bool(max(d) <= params.d_n + ROUNDOFF)


def in_T(x_i: NDArray[np.float64], x_j: NDArray[np.float64], x_m: NDArray[np.float64],
         params: Params) -> bool:
    """Return (i, j, m) in T, (18) and (19), for positions in one frame without obstacles [m]."""
    x_i, x_j, x_m = (np.asarray(v, dtype=np.float64) for v in (x_i, x_j, x_m))
    t_ijm = triple_geometry(x_j - x_i, x_m - x_i, params)[0]
    return bool(t_ijm) and _edges_n(x_i, x_j, x_m, params)


def in_T_bar(x_i: NDArray[np.float64], x_j: NDArray[np.float64], x_m: NDArray[np.float64],
             params: Params) -> bool:
    """Return (i, j, m) in T-bar, Remark 2's (22) and (19), without obstacles [m]."""
    x_i, x_j, x_m = (np.asarray(v, dtype=np.float64) for v in (x_i, x_j, x_m))
    tb_ijm = triple_geometry(x_j - x_i, x_m - x_i, params)[2]
    return bool(tb_ijm) and _edges_n(x_i, x_j, x_m, params)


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
    p = params
    xn = np.ascontiguousarray(robots[idx], dtype=np.float64)
    pts = np.ascontiguousarray(obstacle_points, dtype=np.float64).reshape(-1, 2)
    drop = _kernels.deactivated(xn, pts, p.d_n, p.d_c, p.d_l, p.d_del, p.eps_n, p.eps_c,
                                ROUNDOFF)                      # (18), (19), (21)-(24)
    sigma[idx[drop]] = False
    return sigma
