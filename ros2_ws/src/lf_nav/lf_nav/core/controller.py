"""One robot's step: link deactivation, direction and magnitude (Sec. IV of the paper).

Step 1: sigma_ij by (24) (`deactivation.deactivated`). Step 2: v_i by (25)-(31) for a follower
(`potentials.follower_direction_kernel`) or along the target path for the leader
(`leader.leader_direction_kernel`). Step 3: ||u_i|| by (36)-(50) (`bounds`), identical for
leader and followers (Sec. IV-C) except u_max_leader in (49) (Remark 3). Everything is computed
from the local observation in robot i's body frame (Remark 1). `control_step` is the compiled
step; `compute_input` (the controller node) and `group_step` (the batch simulator: sensing,
every robot's `control_step`, the leader's direction and the integration x + u of a whole
group in one call) both run it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ._jit import kernel
from .bounds import (input_from_bound_xy, u_bar_col, u_bar_con1, u_bar_con2, u_bar_los,
                     u_bar_obs_circles, u_bar_obs_points)
from .deactivation import deactivated
from .extended import (ANYLINK, DETOUR, DETOUR_ANGLES, FALLBACK, MARGIN, MARGIN_FRACTION, PAPER,
                       TURN, TURN_ANGLES, extended_direction, leader_limit)
from .geometry import ROUNDOFF, as_points
from .leader import (TIE, VERTEX_TOL, leader_direction_kernel, path_to_body_kernel,
                     project_on_polyline)
from .observation import LocalObservation
from .params import Params
from .potentials import follower_direction_kernel
from .sensing import Obstacles, observe_kernel, points_clearance, ray_table, sensing_edges

__all__ = ["ControlResult", "compute_input", "group_inputs", "group_step", "control_step",
           "BOUND_KEYS", "ON_CIRCLE_TOL"]

BOUND_KEYS = ("u_bar_con1", "u_bar_con2", "u_bar_col", "u_bar_obs", "u_bar_los", "u_bar")
#: A detected point within this distance [m] of a circle's boundary lies on it (Appendix D:
#: such points are covered by (104)-(108) and left out of (44)).
ON_CIRCLE_TOL = 1e-9


@kernel
def control_step(robots: np.ndarray, points: np.ndarray, circles: np.ndarray,
                 use_circles: bool, deactivation: bool, v_leader: np.ndarray, limit: float,
                 ext: int, prm: np.ndarray):
    """One robot's step (Sec. IV) from its body-frame view; see `compute_input`.

    ``v_leader`` (2,) is the leader's direction, or empty (0,) for a follower; ``limit`` is
    u_max or u_max_leader (49); ``ext`` the extended method's flags (0: the paper;
    `extended`); ``prm`` is `Params.kernel`. Returns (status, u (2,), v (2,),
    neighbors (n,), sigma (n,), bounds: a 6-tuple in `BOUND_KEYS` order); status 0 = ok,
    1 = a robot at the origin, 2 = v not finite, 3 = u not finite, 4 / 5 / 6 = NaN or inf in
    robots / points / circles, 7 = a circle radius <= 0 (the caller raises; a robot never
    moves on malformed data).
    """
    p = prm[0]
    n = robots.shape[0]
    r = np.empty(n)
    neighbors = np.zeros(n, dtype=np.bool_)
    u = np.zeros(2)
    v = np.zeros(2)
    inf = math.inf
    bounds = (inf, inf, inf, inf, inf, inf)
    for o in range(points.shape[0]):
        if not (math.isfinite(points[o, 0]) and math.isfinite(points[o, 1])):
            return 5, u, v, neighbors, neighbors.copy(), bounds
    if use_circles:
        for c in range(circles.shape[0]):
            if not (math.isfinite(circles[c, 0]) and math.isfinite(circles[c, 1])
                    and math.isfinite(circles[c, 2])):
                return 6, u, v, neighbors, neighbors.copy(), bounds
            if not circles[c, 2] > 0.0:
                return 7, u, v, neighbors, neighbors.copy(), bounds
    lim2 = (p.d_n + ROUNDOFF) ** 2
    n_nb = 0
    for j in range(n):
        if not (math.isfinite(robots[j, 0]) and math.isfinite(robots[j, 1])):
            return 4, u, v, neighbors, neighbors.copy(), bounds
        r2 = robots[j, 0] * robots[j, 0] + robots[j, 1] * robots[j, 1]
        if r2 == 0.0:
            return 1, u, v, neighbors, neighbors.copy(), bounds
        r[j] = math.sqrt(r2)
        neighbors[j] = r2 <= lim2                                     # (11), (12)
        n_nb += neighbors[j]
    sigma = neighbors.copy()
    if deactivation and n_nb >= 2:                                    # (24)
        idx = np.flatnonzero(neighbors)
        drop = deactivated(robots[idx], points, prm)
        for a in range(idx.size):
            if drop[a]:
                sigma[idx[a]] = False
    if v_leader.shape[0] == 2:
        v[0], v[1] = v_leader[0], v_leader[1]
        if ext:                                                       # extended: WAIT
            limit = leader_limit(robots, sigma, points, v, limit, ext, prm)
    else:                                                             # (25)-(31)
        v = follower_direction_kernel(robots, r, sigma, points, prm)
    if not (math.isfinite(v[0]) and math.isfinite(v[1])):
        return 2, u, v, neighbors, sigma, bounds
    kept = robots[sigma]                                              # N_i^sigma
    margin_o = MARGIN_FRACTION * p.d_o if ext & MARGIN else 0.0
    # (44) is over the detected points off the circles in circles mode (Appendix D), all else
    pts44 = points_off_circles(points, circles) if use_circles else points
    bounds = input_bounds(robots, kept, points, pts44, circles, use_circles, v, limit,
                          margin_o, prm)
    if ext and v_leader.shape[0] != 2:                                # extended direction
        w = extended_direction(robots, r, sigma, points, v, ext, prm)
        b_w = input_bounds(robots, kept, points, pts44, circles, use_circles, w, limit,
                           margin_o, prm)
        # the extended direction unless it is blocked where the paper's is not (FALLBACK)
        if b_w[5] >= FALLBACK * bounds[5] and math.hypot(w[0], w[1]) > 0.0:
            v, bounds = w, b_w
        if ext & DETOUR and bounds[5] < FALLBACK * limit:            # extended: DETOUR
            best = bounds[5]                       # progress along v: u_bar(d) cos(angle)
            v0x, v0y = v[0], v[1]
            for a in DETOUR_ANGLES:
                c, s = math.cos(a), math.sin(a)
                d = np.empty(2)
                d[0], d[1] = c * v0x - s * v0y, s * v0x + c * v0y
                b_d = input_bounds(robots, kept, points, pts44, circles, use_circles, d, limit,
                                   margin_o, prm)
                if b_d[5] * c > best:
                    best, v, bounds = b_d[5] * c, d, b_d
            if bounds[5] < 0.01 * limit:            # still blocked: towards a taut link
                for j in range(n):                  # (ANYLINK: towards any preserved one)
                    if sigma[j] and (ext & ANYLINK or r[j] > p.d_n - limit):
                        d = np.empty(2)
                        d[0], d[1] = robots[j, 0], robots[j, 1]
                        b_d = input_bounds(robots, kept, points, pts44, circles, use_circles,
                                           d, limit, margin_o, prm)
                        if b_d[5] > bounds[5]:
                            v, bounds = d, b_d
    elif ext & TURN and bounds[5] < FALLBACK * limit:                 # extended: TURN
        best = bounds[5]
        v0x, v0y = v[0], v[1]
        for a in TURN_ANGLES:
            c, s = math.cos(a), math.sin(a)
            w = np.empty(2)
            w[0], w[1] = c * v0x - s * v0y, s * v0x + c * v0y
            b_w = input_bounds(robots, kept, points, pts44, circles, use_circles, w, limit,
                               margin_o, prm)
            if b_w[5] > best:
                best, v, bounds = b_w[5], w, b_w
    u_bar = bounds[5]
    u[0], u[1] = input_from_bound_xy(v[0], v[1], u_bar)               # (50)
    if not (math.isfinite(u[0]) and math.isfinite(u[1])):
        return 3, u, v, neighbors, sigma, bounds
    return 0, u, v, neighbors, sigma, bounds


@kernel
def points_off_circles(points: np.ndarray, circles: np.ndarray) -> np.ndarray:
    """The detected points farther than `ON_CIRCLE_TOL` from every circle's boundary (the
    ones (104)-(108) do not cover, Appendix D)."""
    keep = np.ones(points.shape[0], dtype=np.bool_)
    for o in range(points.shape[0]):
        for c in range(circles.shape[0]):
            gap = abs(math.sqrt((points[o, 0] - circles[c, 0]) ** 2
                                + (points[o, 1] - circles[c, 1]) ** 2) - circles[c, 2])
            if gap <= ON_CIRCLE_TOL:
                keep[o] = False
                break
    return points[keep]


@kernel
def input_bounds(robots: np.ndarray, kept: np.ndarray, points: np.ndarray,
                 pts44: np.ndarray, circles: np.ndarray, use_circles: bool, v: np.ndarray,
                 limit: float, margin_o: float, prm: np.ndarray):
    """(36)-(49) for the direction v: the 6-tuple of `BOUND_KEYS` [m]; kept = N_i^sigma,
    points = O_i (LOS bound), pts44 the points of (44) (`points_off_circles` in circles mode,
    else O_i), with d_o + margin_o (0: the paper; `extended.MARGIN`)."""
    p = prm[0]
    con1 = u_bar_con1(kept, v, p.d_n)                                 # (36)
    con2 = u_bar_con2(kept, v)                                        # (40)
    col = u_bar_col(robots, v, p.d_c)                                 # (43)
    b_obs = u_bar_obs_points(pts44, v, p.d_o + margin_o, p.u_obs_resolution)   # (44)
    if use_circles:                                                   # (104)-(108)
        b_obs = min(u_bar_obs_circles(circles, v, p.d_o), b_obs)
    b_los = u_bar_los(kept, points, v, p.d_l)                         # (45)-(48)
    u_bar = min(con1, con2, col, b_obs, b_los, limit)                 # (49)
    return con1, con2, col, b_obs, b_los, u_bar


@kernel
def group_step(x: np.ndarray, yaws: np.ndarray, circles: np.ndarray, segs: np.ndarray,
               dirs: np.ndarray, leader: int, path: np.ndarray, vertex_tol: float,
               use_circles: bool, deactivation: bool, ext: int, prm: np.ndarray):
    """One synchronous step of a whole group of model (1); see `group_inputs`.

    E_s (7)-(8) by `sensing.sensing_edges`; for each robot i its `observe_kernel` (no
    obstacles for a robot farther than d_s from all of them: every ray, d_s long, would miss)
    and its `control_step` (the leader with `leader_direction_kernel` of its path in its body
    frame); u_i = R(yaw_i) ^i u_i (Remark 1); x(k + 1) = x(k) + u(k). Returns (status (N,),
    u (N, 2) [m; world], keep (N, N) with keep[i, j] = j in N_i^sigma, x(k + 1) (N, 2),
    arc (N,): the arc length of each x_i(k) on the path [m]); status as `control_step`.
    """
    p = prm[0]
    n = x.shape[0]
    e_s = sensing_edges(x, circles, segs, p.d_s, p.d_l)
    near = points_clearance(x, circles, segs) <= p.d_s
    none_c = np.zeros((0, 3))
    none_s = np.zeros((0, 2, 2))
    status = np.zeros(n, dtype=np.int64)
    u = np.zeros((n, 2))
    keep = np.zeros((n, n), dtype=np.bool_)
    x_next = x.copy()
    follower = np.zeros(0)
    for i in range(n):
        idx = np.flatnonzero(e_s[i])
        if near[i]:
            robots, pts, circ = observe_kernel(x, i, idx, yaws[i], circles, segs, dirs,
                                               use_circles, True, prm)
        else:
            robots, pts, circ = observe_kernel(x, i, idx, yaws[i], none_c, none_s, dirs,
                                               use_circles, True, prm)
        if i == leader:
            v_l = leader_direction_kernel(path_to_body_kernel(path, x[i, 0], x[i, 1], yaws[i]),
                                          prm, vertex_tol)
            st, ub, _, _, sigma, _ = control_step(robots, pts, circ, use_circles, deactivation,
                                                  v_l, p.u_max_leader, ext, prm)
        else:
            st, ub, _, _, sigma, _ = control_step(robots, pts, circ, use_circles, deactivation,
                                                  follower, p.u_max, ext, prm)
        status[i] = st
        c, s = math.cos(yaws[i]), math.sin(yaws[i])                  # u_i = R(yaw_i) ^i u_i
        u[i, 0] = c * ub[0] - s * ub[1]
        u[i, 1] = s * ub[0] + c * ub[1]
        x_next[i, 0] += u[i, 0]
        x_next[i, 1] += u[i, 1]
        for a in range(idx.shape[0]):
            if sigma[a]:
                keep[i, idx[a]] = True
    if path.shape[0] >= 2:
        arc = project_on_polyline(x, path, TIE)[0]
    else:
        arc = np.zeros(n)
    return status, u, keep, x_next, arc


@dataclass(frozen=True)
class ControlResult:
    """Result of `compute_input` for robot i.

    Attributes
    ----------
    u : NDArray[np.float64], shape (2,)
        Displacement u_i(k) for this step (50) [m; body frame of robot i].
    v : NDArray[np.float64], shape (2,)
        Direction vector v_i (25) (leader: along the path) [m; body frame of robot i].
    neighbors : NDArray[np.bool_], shape (n,)
        neighbors[j] is j in N_i (12), rows of ``obs.robots``.
    sigma : NDArray[np.bool_], shape (n,)
        sigma[j] is j in N_i^sigma (13).
    bounds : dict[str, float]
        u_bar_con1 (36), u_bar_con2 (40), u_bar_col (43), u_bar_obs (44)/(104),
        u_bar_los (47), u_bar (49) [m]; +inf for an empty set.
    """

    u: NDArray[np.float64]
    v: NDArray[np.float64]
    neighbors: NDArray[np.bool_]
    sigma: NDArray[np.bool_]
    bounds: dict[str, float]


_F64 = np.dtype(np.float64)


def _checked(value: object, cols: int, name: str, min_rows: int = 0, finite: bool = True
             ) -> NDArray[np.float64]:
    """``value`` as a C-contiguous float64 (n, cols) array with n >= min_rows, else ValueError
    naming ``name``. ``finite=False``: the caller's kernel checks NaN/inf itself."""
    if (type(value) is np.ndarray and value.dtype is _F64 and value.ndim == 2
            and value.shape[1] == cols and value.shape[0] >= min_rows
            and value.flags.c_contiguous):                # the kernels' layout
        if not finite or np.isfinite(value).all():
            return value
        raise ValueError(f"{name} contains NaN or inf")
    try:
        arr = np.ascontiguousarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a numeric array of shape (n, {cols})") from None
    if arr.size == 0 and min_rows == 0:
        return arr.reshape(0, cols)
    if arr.ndim != 2 or arr.shape[1] != cols or arr.shape[0] < min_rows:
        raise ValueError(f"{name} must have shape (n, {cols}) with n >= {min_rows}, "
                         f"got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} contains NaN or inf")
    return arr


def compute_input(obs: LocalObservation, params: Params, *, path_body: NDArray[np.float64]
                  | None = None, deactivation: bool = True,
                  use_circles: bool = False, vertex_tolerance: float = VERTEX_TOL,
                  ext: int = PAPER) -> ControlResult:
    """Return robot i's input for this step from its local observation.

    Parameters
    ----------
    obs : LocalObservation
        x_ji of S_i, O_i and optionally circles [m; body frame of robot i].
    params : Params
        Validated parameters (see `params.check`).
    path_body : NDArray[np.float64], shape (K, 2), optional
        The leader's target path in its body frame [m]; None for a follower.
    deactivation : bool
        False keeps every E_n edge (sigma = N_i), the paper's Fig. 7 comparison.
    use_circles : bool
        If True, u_bar_obs uses Appendix D (104)-(108) for ``obs.obstacle_circles`` and (44)
        only for the detected points that do not lie on one of those circles. The potentials
        (28)-(29), (31) and the LOS bound always use the points O_i.
    vertex_tolerance : float
        The leader's: a path vertex closer than this [m] counts as reached
        (`leader.leader_direction`; the default suits model (1)).
    ext : int
        The method: 0 (`extended.PAPER`) is the paper; other values are the extended
        method's terms (`extended.method_flags`, docs/BEYOND.md).

    Returns
    -------
    ControlResult

    Raises
    ------
    ValueError
        On NaN/inf, a wrong shape, a robot at the origin or a circle radius <= 0; the message
        names the field. A robot never moves on malformed data.
    """
    robots = _checked(obs.robots, 2, "obs.robots", finite=False)          # control_step checks
    points = _checked(obs.obstacle_points, 2, "obs.obstacle_points", finite=False)
    p = params
    if path_body is not None:
        path = _checked(path_body, 2, "path_body", min_rows=1)
        v_leader = leader_direction_kernel(path, p.kernel, float(vertex_tolerance))
        limit = p.u_max_leader
    else:
        v_leader, limit = _FOLLOWER, p.u_max
    circles = (_checked(obs.obstacle_circles, 3, "obs.obstacle_circles", finite=False)
               if use_circles else _NO_CIRCLES)
    # (11), (12) N_i; (24) sigma; (25)-(31) v (follower); (36)-(48) bounds; (49), (50) u
    status, u, v, neighbors, sigma, b = control_step(robots, points, circles, use_circles,
                                                     deactivation, v_leader, limit, int(ext),
                                                     p.kernel)
    if status:
        _raise(int(status), u, v)
    # ControlResult(...) without the frozen dataclass's per-field object.__setattr__ (0.4 us
    # of a 10 us step); the instance is the same: frozen, same fields, eq and repr
    res = object.__new__(ControlResult)
    res.__dict__.update(u=u, v=v, neighbors=neighbors, sigma=sigma,
                        bounds=dict(zip(BOUND_KEYS, b)))
    return res


_INPUT_ERRORS = {1: "obs.robots contains a robot at the origin (x_ji = 0)",
                 4: "obs.robots contains NaN or inf",
                 5: "obs.obstacle_points contains NaN or inf",
                 6: "obs.obstacle_circles contains NaN or inf",
                 7: "obs.obstacle_circles radii must be > 0"}


def _raise(status: int, u: NDArray[np.float64] | None = None,
           v: NDArray[np.float64] | None = None, prefix: str = "") -> None:
    """Raise the error of a `control_step` status (ValueError on bad input, FloatingPointError
    when v or u is not finite)."""
    if status in _INPUT_ERRORS:
        raise ValueError(prefix + _INPUT_ERRORS[status])
    what, value = ("direction v", v) if status == 2 else ("input u", u)
    raise FloatingPointError(f"{prefix}{what} is not finite"
                             + ("" if value is None else f": {value}"))


_FOLLOWER = np.zeros(0)
_NO_CIRCLES = np.zeros((0, 3))


def group_inputs(positions: NDArray[np.float64], yaws: NDArray[np.float64],
                 obstacles: Obstacles, params: Params, *, leader: int,
                 path_world: NDArray[np.float64], n_rays: int, use_circles: bool = False,
                 deactivation: bool = True, vertex_tolerance: float = VERTEX_TOL,
                 ext: int = PAPER
                 ) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.float64],
                            NDArray[np.float64]]:
    """Return one synchronous step of model (1) for a group, in one compiled call.

    The same as, for each robot i, `sensing.observe_from` with S_i from
    `sensing.sensing_graph`, then `compute_input` (the leader with `path_world` in its body
    frame, `leader.path_to_body`), u rotated to the world frame by R(yaw_i) (Remark 1)
    (`group_step`; tests/test_core_group_inputs.py checks the two paths agree bit for bit).

    Parameters
    ----------
    positions : (N, 2) x(k) [m; world frame]; yaws : (N,) [rad; world frame];
    obstacles : world frame; params : validated Params; leader : index of the leader;
    path_world : (K, 2) the leader's target path [m; world frame]; n_rays : evenly spaced
    rays; use_circles : Appendix D obstacle model; deactivation : rule (24) on;
    vertex_tolerance : see `leader.leader_direction`; ext : the method (`compute_input`).

    Returns
    -------
    u : (N, 2) u_i(k) [m; world frame]; keep : (N, N) bool, keep[i, j] = j in N_i^sigma;
    x_next : (N, 2) x(k + 1) = x(k) + u(k) [m]; arc : (N,) arc length of each x_i(k) on the
    path [m].

    Raises
    ------
    ValueError, FloatingPointError
        As `compute_input`, naming the robot.
    """
    x = as_points(positions)
    yaw = np.ascontiguousarray(yaws, dtype=np.float64).reshape(-1)
    path = as_points(path_world)
    status, u, keep, x_next, arc = group_step(
        x, yaw, obstacles.circles, obstacles.segments, ray_table(int(n_rays)), int(leader),
        path, float(vertex_tolerance), bool(use_circles), bool(deactivation), int(ext),
        params.kernel)
    if status.any():
        i = int(np.flatnonzero(status)[0])
        _raise(int(status[i]), prefix=f"robot {i}: ")
    return u, keep, x_next, arc
