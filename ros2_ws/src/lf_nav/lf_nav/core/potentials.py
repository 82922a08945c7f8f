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

Only the gradients run (the controller never needs a potential's value); they are analytic,
compiled, and take x_i explicitly (the controller passes x_i = 0 in robot i's body frame), so
tests/core_oracles.py can check them against finite differences of the potentials written
there. Domain: Phi_col is the paper's rational function on [d_c, d_n]; outside it (states
excluded by (2) and (32)) z is clamped to the interval, so value and slope are those of the
nearest end. Phi_obs and Phi_los are clamped the same way below d_o and d_l.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ._jit import INF, inline, kernel
from .geometry import as_points
from .params import Params

__all__ = [
    "dphi_col", "dphi_obs", "dphi_los", "grad_psi_obs", "grad_psi_los", "follower_direction",
    "follower_direction_kernel",
]

F = NDArray[np.float64]


# ---------------------------------------------------------------------------------------------
# Phi' of (27) and of the Phi_obs / Phi_los barriers (Sec. IV-B, Fig. 3)

@inline
def dphi_col_z(z: float, d_c: float, d_n: float, d_r: float, kappa1: float, kappa2: float
               ) -> float:
    """dPhi_col/dz of (27) at z [1/m], z clamped to [d_c, d_n].

    Phi_col(z) = n1 / d1 + n2 / d2, n1 = (z - d_r)^2 (d_n - z), d1 = a (z - d_c) + b (d_n - z),
    n2 = (z - d_c) (z - d_r)^2, d2 = a (d_n - z) + e (z - d_c), with a = (d_n - d_c)^2,
    b = (d_r - d_c)^2 / kappa1, e = (d_n - d_r)^2 / kappa2 (so Phi_col(d_c) = kappa1,
    Phi_col(d_r) = 0, Phi_col(d_n) = kappa2).
    """
    z = min(max(z, d_c), d_n)
    a = (d_n - d_c) ** 2
    b = (d_r - d_c) ** 2 / kappa1
    e = (d_n - d_r) ** 2 / kappa2
    zr, zc, nz = z - d_r, z - d_c, d_n - z
    zr2 = zr * zr
    d1 = a * zc + b * nz
    d2 = a * nz + e * zc
    return (((2.0 * zr * nz - zr2) * d1 - zr2 * nz * (a - b)) / (d1 * d1)
            + ((zr2 + 2.0 * zc * zr) * d2 - zc * zr2 * (e - a)) / (d2 * d2))


@inline
def dbarrier(z: float, d0: float, dr: float, delta: float) -> float:
    """dPhi/dz of the barrier Phi(z) = (1 / w - 1 / (1 + delta))^2 / 2 for z < dr (0 beyond),
    w = (z - d0) / (dr - d0) + delta, z clamped below at d0 [1/m]: Phi_obs (d0, dr) =
    (d_o, d_or), Phi_los (d0, dr) = (d_l, d_lr)."""
    if z >= dr:
        return 0.0
    w = (max(z, d0) - d0) / (dr - d0) + delta
    return -(1.0 / w - 1.0 / (1.0 + delta)) / (w * w * (dr - d0))


@kernel
def _dphi_many(z: np.ndarray, which: int, prm: np.ndarray) -> np.ndarray:
    """dphi_col_z (which 0), dbarrier of Phi_obs (1) or of Phi_los (2) at each z (n,)."""
    p = prm[0]
    out = np.empty(z.shape[0])
    for k in range(z.shape[0]):
        if which == 0:
            out[k] = dphi_col_z(z[k], p.d_c, p.d_n, p.d_r, p.kappa1, p.kappa2)
        elif which == 1:
            out[k] = dbarrier(z[k], p.d_o, p.d_or, p.delta)
        else:
            out[k] = dbarrier(z[k], p.d_l, p.d_lr, p.delta)
    return out


def _dphi(z: F, which: int, params: Params) -> F:
    z = np.asarray(z, dtype=np.float64)
    return _dphi_many(np.ascontiguousarray(z.reshape(-1)), which, params.kernel).reshape(z.shape)


def dphi_col(z: F, params: Params) -> F:
    """Return dPhi_col/dz of (27) at z [m] (any shape) [1/m] (`dphi_col_z`)."""
    return _dphi(z, 0, params)


def dphi_obs(z: F, params: Params) -> F:
    """Return dPhi_obs/dz at z [m] [1/m]: 0 for z >= d_or (`dbarrier`)."""
    return _dphi(z, 1, params)


def dphi_los(z: F, params: Params) -> F:
    """Return dPhi_los/dz at z [m] [1/m]: 0 for z >= d_lr (`dbarrier`)."""
    return _dphi(z, 2, params)


# ---------------------------------------------------------------------------------------------
# gradients of (28) and (29)

@inline
def grad_psi_obs_xy(xx: float, xy: float, ox: float, oy: float, d_o: float, d_or: float,
                    delta: float) -> tuple[float, float]:
    """grad_{x_i} Psi_obs (28) with o_obs fixed [1/m]."""
    dx, dy = xx - ox, xy - oy
    z = math.hypot(dx, dy)
    k = dbarrier(z, d_o, d_or, delta) / z
    return k * dx, k * dy


@inline
def grad_psi_los_xy(xx: float, xy: float, jx: float, jy: float, ox: float, oy: float,
                    d_l: float, d_lr: float, delta: float) -> tuple[float, float]:
    """grad_{x_i} Psi_los (29) with x_j* and o fixed [1/m]; see `grad_psi_los`."""
    px, py = xx - ox, xy - oy
    qx, qy = xx - jx, xy - jy
    g = qx * py - qy * px                                   # p^T H q
    nq = math.hypot(qx, qy)
    wx, wy = qx - px, qy - py                               # o - x_j
    sg = (g > 0.0) - (g < 0.0)
    k = dbarrier(abs(g) / nq, d_l, d_lr, delta)
    c1, c2 = k * sg / nq, k * abs(g) / nq ** 3.0
    return -c1 * wy - c2 * qx, c1 * wx - c2 * qy


@kernel
def _grad_psi(which: int, x_i: np.ndarray, x_j: np.ndarray, o: np.ndarray, prm: np.ndarray
              ) -> np.ndarray:
    p = prm[0]
    out = np.empty(2)
    if which == 0:
        out[0], out[1] = grad_psi_obs_xy(x_i[0], x_i[1], o[0], o[1], p.d_o, p.d_or, p.delta)
    else:
        out[0], out[1] = grad_psi_los_xy(x_i[0], x_i[1], x_j[0], x_j[1], o[0], o[1], p.d_l,
                                         p.d_lr, p.delta)
    return out


def _v2(a: F) -> F:
    return np.ascontiguousarray(a, dtype=np.float64).reshape(2)


def grad_psi_obs(x_i: F, o_obs: F, params: Params) -> F:
    """Return grad_{x_i} Psi_obs with o_obs (28) fixed [1/m]."""
    return _grad_psi(0, _v2(x_i), _v2(x_i), _v2(o_obs), params.kernel)


def grad_psi_los(x_i: F, x_j: F, o: F, params: Params) -> F:
    """Return grad_{x_i} Psi_los with x_j* and o fixed [1/m].

    With p = x_i - o, q = x_i - x_j, g = p^T H q: grad g = H (o - x_j) and
    grad ||phi(p, q)|| = sign(g) H (o - x_j) / ||q|| - |g| q / ||q||^3.
    """
    return _grad_psi(1, _v2(x_i), _v2(x_j), _v2(o), params.kernel)


# ---------------------------------------------------------------------------------------------
# v_i (25)-(31)

@kernel
def follower_direction_kernel(robots: np.ndarray, r: np.ndarray, sigma: np.ndarray,
                              points: np.ndarray, prm: np.ndarray) -> np.ndarray:
    """v_i = -grad Psi_i (25)-(26) at x_i = 0; see `follower_direction`."""
    p = prm[0]
    gx, gy = 0.0, 0.0
    n_sig = 0
    sx, sy = 0.0, 0.0
    for j in range(robots.shape[0]):                                   # (27) over N_i^sigma
        if sigma[j]:
            n_sig += 1
            w = dphi_col_z(r[j], p.d_c, p.d_n, p.d_r, p.kappa1, p.kappa2) / r[j]
            sx += w * robots[j, 0]
            sy += w * robots[j, 1]
    if n_sig:
        gx, gy = gx - p.c1 * sx, gy - p.c1 * sy
    if points.shape[0]:
        kb, d2b = 0, INF
        for o in range(points.shape[0]):                               # (28): nearest point
            d2 = points[o, 0] * points[o, 0] + points[o, 1] * points[o, 1]
            if d2 < d2b:
                kb, d2b = o, d2
        if d2b < p.d_or * p.d_or:
            ox, oy = grad_psi_obs_xy(0.0, 0.0, points[kb, 0], points[kb, 1], p.d_o, p.d_or,
                                     p.delta)
            gx, gy = gx + p.c2 * ox, gy + p.c2 * oy
        if n_sig:
            # (29), (30): the smallest ||phi(x_oi, x_ji)|| over x_o in D_ij (16), j in
            # N_i^sigma; ties go to the first (o, j) in o-major order. Per j, then over j;
            # only values below d_lr matter (the gradient is 0 beyond).
            # a point of D_ij within d_lr of the line has ||x_oi||^2 < ||x_ji||^2 + d_lr^2:
            # farther points are skipped on one comparison (1e-9 m^2 of margin)
            on2 = np.empty(points.shape[0])
            for o in range(points.shape[0]):
                on2[o] = points[o, 0] * points[o, 0] + points[o, 1] * points[o, 1]
            best, ot, jt = p.d_lr, points.shape[0], -1
            for j in range(robots.shape[0]):
                if not sigma[j]:
                    continue
                jx, jy, rj = robots[j, 0], robots[j, 1], r[j]
                r2 = jx * jx + jy * jy
                reach2 = r2 + p.d_lr * p.d_lr + 1e-9
                bj, oj = p.d_lr, -1
                for o in range(points.shape[0]):
                    if on2[o] >= reach2:
                        continue
                    ox, oy = points[o, 0], points[o, 1]
                    proj = ox * jx + oy * jy
                    if proj > 0.0 and proj < r2:                                  # (16)
                        g = abs(ox * -jy + oy * jx)
                        if g < bj * rj * (1.0 + 1e-12):   # else |g| / r_j >= bj, exactly
                            dist = g / rj                                         # (17)
                            if dist < bj:
                                bj, oj = dist, o
                if oj >= 0 and (bj < best or (bj == best and oj < ot)):
                    best, ot, jt = bj, oj, j
            if jt >= 0 and best < p.d_lr:
                lx, ly = grad_psi_los_xy(0.0, 0.0, robots[jt, 0], robots[jt, 1],
                                         points[ot, 0], points[ot, 1], p.d_l, p.d_lr,
                                         p.delta)
                gx, gy = gx + p.c3 * lx, gy + p.c3 * ly
    elif robots.shape[0]:                                              # (31), O_i empty
        fx, fy = 0.0, 0.0
        far = False
        for j in range(robots.shape[0]):
            if r[j] > p.d_n:
                far = True
                w = (r[j] - p.d_n) / r[j]
                fx += w * robots[j, 0]
                fy += w * robots[j, 1]
        if far:
            gx, gy = gx - p.c4 * fx, gy - p.c4 * fy
    out = np.empty(2)
    out[0], out[1] = -gx, -gy
    return out


def follower_direction(robots: F, r: F, sigma: NDArray[np.bool_], points: F,
                       params: Params) -> F:
    """Return v_i = -grad Psi_i, (25)-(31), at x_i = 0 in robot i's body frame.

    robots (n,2) x_ji of S_i; r (n,) their norms; sigma (n,) N_i^sigma mask; points (p,2)
    O_i; all [m; body frame of robot i].
    """
    return follower_direction_kernel(
        as_points(robots), np.ascontiguousarray(r, dtype=np.float64),
        np.ascontiguousarray(sigma, dtype=bool), as_points(points), params.kernel)
