"""Numpy statements of the paper's formulas, used only as test oracles.

The core runs compiled kernels (`lf_nav.core`); these are the same sets and potentials written
the vectorized way, from the paper: the potentials' values (26)-(31) whose finite differences
check the compiled gradients, and the sets T (18)-(19) and T-bar (22) (Remark 2) that
`deactivation.deactivated` must agree with.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from lf_nav.core.geometry import ROUNDOFF, cross2
from lf_nav.core.params import Params

F = NDArray[np.float64]


# ---------------------------------------------------------------------------------------------
# potentials (26)-(31)

def _col_terms(z: F, p: Params) -> tuple[F, F]:
    z = np.clip(np.asarray(z, dtype=np.float64), p.d_c, p.d_n)
    a = (p.d_n - p.d_c) ** 2
    b = (p.d_r - p.d_c) ** 2 / p.kappa1
    e = (p.d_n - p.d_r) ** 2 / p.kappa2
    n1 = (z - p.d_r) ** 2 * (p.d_n - z)
    d1 = a * (z - p.d_c) + b * (p.d_n - z)
    n2 = (z - p.d_c) * (z - p.d_r) ** 2
    d2 = a * (p.d_n - z) + e * (z - p.d_c)
    dn1 = 2.0 * (z - p.d_r) * (p.d_n - z) - (z - p.d_r) ** 2
    dn2 = (z - p.d_r) ** 2 + 2.0 * (z - p.d_c) * (z - p.d_r)
    val = n1 / d1 + n2 / d2
    der = (dn1 * d1 - n1 * (a - b)) / d1 ** 2 + (dn2 * d2 - n2 * (e - a)) / d2 ** 2
    return val, der


def phi_col(z: F, params: Params) -> F:
    """Return Phi_col(z) of (27): kappa1 at d_c, 0 at d_r, kappa2 at d_n. z [m]."""
    return _col_terms(z, params)[0]


def dphi_col_numpy(z: F, params: Params) -> F:
    """dPhi_col/dz of (27) [1/m], numpy (the oracle of the kernel `potentials.dphi_col_z`)."""
    return _col_terms(z, params)[1]


def _barrier(z: F, d0: float, dr: float, delta: float) -> tuple[F, F]:
    z = np.maximum(np.asarray(z, dtype=np.float64), d0)
    w = (z - d0) / (dr - d0) + delta
    h = 1.0 / w - 1.0 / (1.0 + delta)
    inside = z < dr
    val = np.where(inside, 0.5 * h * h, 0.0)
    der = np.where(inside, -h / (w * w * (dr - d0)), 0.0)
    return val, der


def dbarrier_numpy(z: F, d0: float, dr: float, delta: float) -> F:
    """dPhi/dz of the barrier, numpy (oracle of `potentials.dbarrier`)."""
    return _barrier(z, d0, dr, delta)[1]


def phi_obs(z: F, params: Params) -> F:
    """Return Phi_obs(z) (Sec. IV-B): 0 for z >= d_or, rising towards d_o. z [m]."""
    return _barrier(z, params.d_o, params.d_or, params.delta)[0]


def phi_los(z: F, params: Params) -> F:
    """Return Phi_los(z) (Sec. IV-B): 0 for z >= d_lr, rising towards d_l. z [m]."""
    return _barrier(z, params.d_l, params.d_lr, params.delta)[0]


def phi_coh(z: F, params: Params, obstacles_detected: bool = False) -> F:
    """Return Phi_coh(z) of (31): (z - d_n)^2 / 2 if z > d_n and O_i is empty, else 0."""
    z = np.asarray(z, dtype=np.float64)
    if obstacles_detected:
        return np.zeros_like(z)
    return np.where(z > params.d_n, 0.5 * (z - params.d_n) ** 2, 0.0)


def dphi_coh(z: F, params: Params, obstacles_detected: bool = False) -> F:
    """Return dPhi_coh/dz of (31) [-]."""
    z = np.asarray(z, dtype=np.float64)
    if obstacles_detected:
        return np.zeros_like(z)
    return np.where(z > params.d_n, z - params.d_n, 0.0)


def _radial_sum(x_i: F, pts: F, dfun: F) -> F:
    """Return sum_k dfun_k (x_i - pts_k) / ||x_i - pts_k|| (the gradient of sum f(||.||))."""
    diff = x_i[None, :] - pts
    z = np.sqrt(np.sum(diff * diff, axis=1))
    return np.sum((dfun / z)[:, None] * diff, axis=0)


def psi_col(x_i: F, x_js: F, params: Params) -> float:
    """Return Psi_col (27) of robot i at x_i for preserved neighbours x_js (k,2) [-]."""
    return float(np.sum(phi_col(np.linalg.norm(x_i[None] - x_js, axis=1), params)))


def grad_psi_col(x_i: F, x_js: F, params: Params) -> F:
    """Return grad_{x_i} Psi_col (27) [1/m]."""
    if x_js.shape[0] == 0:
        return np.zeros(2)
    z = np.linalg.norm(x_i[None] - x_js, axis=1)
    return _radial_sum(x_i, x_js, _col_terms(z, params)[1])


def psi_obs(x_i: F, o_obs: F, params: Params) -> float:
    """Return Psi_obs = Phi_obs(||x_i - o_obs||) for the closest detected point o_obs (28)."""
    return float(phi_obs(np.linalg.norm(x_i - o_obs), params))


def psi_los(x_i: F, x_j: F, o: F, params: Params) -> float:
    """Return Psi_los = Phi_los(||phi(x_i - o, x_i - x_j)||) for j = j*, o = o_ij*^los."""
    p, q = x_i - o, x_i - x_j
    return float(phi_los(abs(float(cross2(q, p))) / float(np.sqrt(q @ q)), params))


def psi_coh(x_i: F, x_js: F, params: Params, obstacles_detected: bool) -> float:
    """Return Psi_coh (31) over all sensed robots x_js (S_i) [m^2]."""
    z = np.linalg.norm(x_i[None] - x_js, axis=1)
    return float(np.sum(phi_coh(z, params, obstacles_detected)))


def grad_psi_coh(x_i: F, x_js: F, params: Params, obstacles_detected: bool) -> F:
    """Return grad_{x_i} Psi_coh (31) [-]."""
    if obstacles_detected or x_js.shape[0] == 0:
        return np.zeros(2)
    z = np.linalg.norm(x_i[None] - x_js, axis=1)
    return _radial_sum(x_i, x_js, dphi_coh(z, params))


# ---------------------------------------------------------------------------------------------
# T (18)-(19) and T-bar (22)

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


# ---------------------------------------------------------------------------------------------
# analytic gradients of (28) and (29) by numpy (oracles of the compiled ones)

def grad_psi_obs_numpy(x_i: F, o_obs: F, params: Params) -> F:
    """grad_{x_i} Phi_obs(||x_i - o_obs||) = Phi_obs'(z) (x_i - o_obs) / z."""
    d = np.asarray(x_i, float) - np.asarray(o_obs, float)
    z = float(np.hypot(*d))
    return _barrier(z, params.d_o, params.d_or, params.delta)[1] * d / z


def grad_psi_los_numpy(x_i: F, x_j: F, o: F, params: Params) -> F:
    """grad_{x_i} Phi_los(||phi(x_i - o, x_i - x_j)||) with x_j and o fixed: with p = x_i - o,
    q = x_i - x_j, g = p^T H q = cross(q, p): grad |g| / ||q|| = sign(g) H (o - x_j) / ||q||
    - |g| q / ||q||^3, H the rotation by +pi/2 (17)."""
    x_i, x_j, o = (np.asarray(a, float) for a in (x_i, x_j, o))
    p, q = x_i - o, x_i - x_j
    g = float(cross2(q, p))
    nq = float(np.hypot(*q))
    w = o - x_j
    h_w = np.array([-w[1], w[0]])
    grad_z = np.sign(g) * h_w / nq - abs(g) * q / nq ** 3
    return _barrier(abs(g) / nq, params.d_l, params.d_lr, params.delta)[1] * grad_z


# ---------------------------------------------------------------------------------------------
# the LOS geometry of (16), (17) and the choice (29)-(30)

def los_geometry(x_js: F, points: F) -> tuple[NDArray[np.bool_], F, F]:
    """For each detected point o (p) and preserved neighbour j (k), body frame (x_i = 0):
    in_D (p, k): x_o in D_ij (16); g (p, k): x_oi^T H x_ji (signed); dist (p, k):
    ||phi(x_oi, x_ji)|| = |g| / ||x_ji|| (17), the distance of x_o from the line of L_ij."""
    x_js = np.asarray(x_js, float).reshape(-1, 2)
    points = np.asarray(points, float).reshape(-1, 2)
    proj = points @ x_js.T
    r2 = (x_js * x_js).sum(axis=1)
    g = points[:, None, 1] * x_js[None, :, 0] - points[:, None, 0] * x_js[None, :, 1]
    return (proj > 0.0) & (proj < r2), g, np.abs(g) / np.sqrt(r2)


def los_target(in_d: NDArray[np.bool_], dist: F) -> tuple[int, int] | None:
    """(j*, o index) of (29)-(30): the smallest dist where in_D, first in o-major order."""
    if not np.any(in_d):
        return None
    o, j = np.unravel_index(np.argmin(np.where(in_d, dist, np.inf)), dist.shape)
    return int(j), int(o)
