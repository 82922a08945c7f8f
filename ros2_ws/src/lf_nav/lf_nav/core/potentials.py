"""Direction of the follower input, (25)-(31) of the paper.

    v_i = -grad_{x_i} Psi_i,                                                      (25)
    Psi_i = c1 Psi_col + c2 Psi_obs + c3 Psi_los + c4 Psi_coh                     (26)

- Psi_col = sum_{j in N_i^sigma} Phi_col(||x_i - x_j||), Phi_col of (27).
- Psi_obs = Phi_obs(||x_i - o_obs||), o_obs the detected point closest to x_i (28).
- Psi_los = Phi_los(||phi(x_i - o_los, x_i - x_j*)||) with o_ij^los of (29) and j* of (30).
  (30) as printed minimizes ||o_ij^los||; we implement its intent (29): j* is the preserved
  neighbour whose o_ij^los is closest to the line of L_ij, i.e. minimizes
  ||phi(x_oi, x_ji)||. Its gradient is taken with x_j* and o fixed while the line moves
  with x_i.
- Psi_coh = sum_{j in S_i} Phi_coh(||x_i - x_j||), Phi_coh = (z - d_n)^2 / 2 for z > d_n, only
  when O_i is empty (31).

All gradients are analytic; the hot path (`follower_direction`, the gradients of (28), (29))
runs compiled (`_kernels`). Functions take x_i explicitly (the controller passes x_i = 0 in
robot i's body frame) so they can be checked against finite differences.

Domain: Phi_col is the paper's rational function on [d_c, d_n]; outside it (states excluded by
(2) and (32)) z is clamped to the interval, so value and slope are those of the nearest end.
Phi_obs and Phi_los are clamped the same way below d_o and d_l; the push away stays finite.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from . import _kernels
from .geometry import cross2
from .params import Params

__all__ = [
    "phi_col", "dphi_col", "phi_obs", "dphi_obs", "phi_los", "dphi_los", "phi_coh",
    "dphi_coh", "psi_col", "grad_psi_col", "psi_obs", "grad_psi_obs", "psi_los",
    "grad_psi_los", "psi_coh", "grad_psi_coh", "los_geometry", "los_target",
    "follower_direction",
]

F = NDArray[np.float64]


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


def dphi_col(z: F, params: Params) -> F:
    """Return dPhi_col/dz of (27) [1/m]."""
    return _col_terms(z, params)[1]


def _barrier(z: F, d0: float, dr: float, delta: float) -> tuple[F, F]:
    z = np.maximum(np.asarray(z, dtype=np.float64), d0)
    w = (z - d0) / (dr - d0) + delta
    h = 1.0 / w - 1.0 / (1.0 + delta)
    inside = z < dr
    val = np.where(inside, 0.5 * h * h, 0.0)
    der = np.where(inside, -h / (w * w * (dr - d0)), 0.0)
    return val, der


def phi_obs(z: F, params: Params) -> F:
    """Return Phi_obs(z) (Sec. IV-B): 0 for z >= d_or, rising towards d_o. z [m]."""
    return _barrier(z, params.d_o, params.d_or, params.delta)[0]


def dphi_obs(z: F, params: Params) -> F:
    """Return dPhi_obs/dz [1/m]."""
    return _barrier(z, params.d_o, params.d_or, params.delta)[1]


def phi_los(z: F, params: Params) -> F:
    """Return Phi_los(z) (Sec. IV-B): 0 for z >= d_lr, rising towards d_l. z [m]."""
    return _barrier(z, params.d_l, params.d_lr, params.delta)[0]


def dphi_los(z: F, params: Params) -> F:
    """Return dPhi_los/dz [1/m]."""
    return _barrier(z, params.d_l, params.d_lr, params.delta)[1]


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
    return _radial_sum(x_i, x_js, dphi_col(z, params))


def psi_obs(x_i: F, o_obs: F, params: Params) -> float:
    """Return Psi_obs = Phi_obs(||x_i - o_obs||) for the closest detected point o_obs (28)."""
    return float(phi_obs(np.linalg.norm(x_i - o_obs), params))


def grad_psi_obs(x_i: F, o_obs: F, params: Params) -> F:
    """Return grad_{x_i} Psi_obs with o_obs (28) fixed [1/m]."""
    return np.array(_kernels.grad_psi_obs(float(x_i[0]), float(x_i[1]), float(o_obs[0]),
                                          float(o_obs[1]), params.d_o, params.d_or,
                                          params.delta))


def psi_los(x_i: F, x_j: F, o: F, params: Params) -> float:
    """Return Psi_los = Phi_los(||phi(x_i - o, x_i - x_j)||) for j = j*, o = o_ij*^los."""
    p, q = x_i - o, x_i - x_j
    return float(phi_los(abs(float(cross2(q, p))) / float(np.sqrt(q @ q)), params))


def grad_psi_los(x_i: F, x_j: F, o: F, params: Params) -> F:
    """Return grad_{x_i} Psi_los with x_j* and o fixed [1/m].

    With p = x_i - o, q = x_i - x_j, g = p^T H q: grad g = H (o - x_j) and
    grad ||phi(p, q)|| = sign(g) H (o - x_j) / ||q|| - |g| q / ||q||^3.
    """
    return np.array(_kernels.grad_psi_los(float(x_i[0]), float(x_i[1]), float(x_j[0]),
                                          float(x_j[1]), float(o[0]), float(o[1]), params.d_l,
                                          params.d_lr, params.delta))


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


def _rows(a: F) -> F:
    """Points as a C-contiguous float64 (n, 2) array (the kernels' layout)."""
    return np.ascontiguousarray(a, dtype=np.float64).reshape(-1, 2)


def los_geometry(x_js: F, points: F) -> tuple[NDArray[np.bool_], F, F]:
    """Return, for each detected point o and preserved neighbour j (body frame, x_i = 0),

    in_D (p,k): x_o in D_ij (16); g (p,k): x_oi^T H x_ji (signed); dist (p,k):
    ||phi(x_oi, x_ji)|| = |g| / ||x_ji|| (17), the distance of x_o from the line of L_ij [m].
    """
    return _kernels.los_matrices(_rows(x_js), _rows(points))


def los_target(in_d: NDArray[np.bool_], dist: F) -> tuple[int, int] | None:
    """Return (j*, o index) of (29)-(30) (intent of (30), see module docstring) or None."""
    if in_d.size == 0:
        return None
    o_idx, j, _ = _kernels.masked_argmin(np.ascontiguousarray(in_d, dtype=bool),
                                         np.ascontiguousarray(dist, dtype=np.float64))
    return None if j < 0 else (j, o_idx)


def follower_direction(robots: F, r: F, sigma: NDArray[np.bool_], points: F,
                       params: Params, los: tuple[NDArray[np.bool_], F, F] | None = None
                       ) -> F:
    """Return v_i = -grad Psi_i, (25)-(31), at x_i = 0 in robot i's body frame.

    Parameters
    ----------
    robots : (n,2) x_ji of S_i; r : (n,) their norms; sigma : (n,) N_i^sigma mask;
    points : (p,2) O_i; all [m; body frame of robot i].
    los : accepted for compatibility and not needed: the compiled kernel
        (`_kernels.follower_direction`) evaluates `los_geometry` itself.
    """
    p = params
    return _kernels.follower_direction(
        _rows(robots), np.ascontiguousarray(r, dtype=np.float64),
        np.ascontiguousarray(sigma, dtype=bool), _rows(points), p.c1, p.c2, p.c3, p.c4,
        p.d_c, p.d_n, p.d_r, p.kappa1, p.kappa2, p.d_o, p.d_or, p.d_l, p.d_lr, p.delta)
