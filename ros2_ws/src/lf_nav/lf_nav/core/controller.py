"""One robot's step: link deactivation, direction and magnitude (Sec. IV of the paper).

Step 1: sigma_ij by (24) (`deactivation.preserved_neighbors`). Step 2: v_i by (25)-(31) for a
follower (`potentials.follower_direction`) or along the target path for the leader
(`leader.leader_direction`). Step 3: ||u_i|| by (36)-(50) (`bounds`), identical for leader and
followers (Sec. IV-C) except u_max_leader in (49) (Remark 3). Everything is computed from the
local observation in robot i's body frame (Remark 1). The three steps run in one compiled call,
`_kernels.control_step`, built from the kernels behind those public functions.

`group_inputs` runs one synchronous step of a whole group (the batch simulator): sensing and
every robot's `control_step` in one compiled call (`_kernels.batch_inputs`), the same kernels
as `sensing.observe_from` + `compute_input` per robot (tested equal).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from . import _kernels
from .geometry import ROUNDOFF
from .leader import VERTEX_TOL, leader_direction, path_to_body
from .observation import LocalObservation
from .params import Params
from .sensing import LOS_ROUNDOFF, Obstacles, los_reach

__all__ = ["ControlResult", "compute_input", "group_inputs", "BOUND_KEYS"]

BOUND_KEYS = ("u_bar_con1", "u_bar_con2", "u_bar_col", "u_bar_obs", "u_bar_los", "u_bar")
_ON_CIRCLE_TOL = 1e-9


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


def _checked(value: object, cols: int, name: str, min_rows: int = 0) -> NDArray[np.float64]:
    if (type(value) is np.ndarray and value.dtype == np.float64 and value.ndim == 2
            and value.shape[1] == cols and value.shape[0] >= min_rows
            and value.flags.c_contiguous):                # the kernels' layout
        # fast path: NaN/inf propagate through the sum; a huge finite sum re-checks exactly
        if value.size == 0 or math.isfinite(float(value.sum())) or np.isfinite(value).all():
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
                  use_circles: bool = False, vertex_tolerance: float = VERTEX_TOL
                  ) -> ControlResult:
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

    Returns
    -------
    ControlResult

    Raises
    ------
    ValueError
        On NaN/inf, a wrong shape, a robot at the origin or a circle radius <= 0; the message
        names the field. A robot never moves on malformed data.
    """
    robots = _checked(obs.robots, 2, "obs.robots")
    points = _checked(obs.obstacle_points, 2, "obs.obstacle_points")
    p = params
    if path_body is not None:
        path = _checked(path_body, 2, "path_body", min_rows=1)
        v_leader, limit = leader_direction(path, p, vertex_tolerance), p.u_max_leader
    else:
        v_leader, limit = np.zeros(0), p.u_max
    if use_circles:
        circles = _checked(obs.obstacle_circles, 3, "obs.obstacle_circles")
        if circles.shape[0] and np.any(circles[:, 2] <= 0.0):
            raise ValueError("obs.obstacle_circles radii must be > 0")
    else:
        circles = np.zeros((0, 3))
    # (11), (12) N_i; (24) sigma; (25)-(31) v (follower); (36)-(48) bounds; (49), (50) u
    status, u, v, neighbors, sigma, b = _kernels.control_step(
        robots, points, circles, use_circles, deactivation, v_leader, limit, _ON_CIRCLE_TOL,
        ROUNDOFF, p.d_n, p.d_c, p.d_o, p.d_l, p.d_del, p.eps_n, p.eps_c, p.c1, p.c2, p.c3,
        p.c4, p.d_r, p.kappa1, p.kappa2, p.d_or, p.d_lr, p.delta, p.u_obs_resolution)
    if status == 1:
        raise ValueError("obs.robots contains a robot at the origin (x_ji = 0)")
    if status == 2:
        raise FloatingPointError(f"direction v is not finite: {v}")
    if status == 3:
        raise FloatingPointError(f"input u is not finite: {u}")
    return ControlResult(u=u, v=v, neighbors=neighbors, sigma=sigma,
                         bounds=dict(zip(BOUND_KEYS, b.tolist())))


def group_inputs(positions: NDArray[np.float64], yaws: NDArray[np.float64],
                 obstacles: Obstacles, params: Params, *, leader: int,
                 path_world: NDArray[np.float64], n_rays: int, use_circles: bool = False,
                 deactivation: bool = True) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Return every robot's u_i (N, 2) [m; world frame] and the keep matrix (N, N) of a step.

    The same as, for each robot i, `sensing.observe_from` with S_i from
    `sensing.sensing_graph` (no obstacles for a robot farther than d_s from all of them),
    then `compute_input` (the leader with `path_world` in its body frame), u rotated to the
    world frame by R(yaw_i) (Remark 1) -- in one compiled call. keep[i, j] is j in N_i^sigma.

    Parameters
    ----------
    positions : (N, 2) [m; world frame]; yaws : (N,) [rad; world frame];
    obstacles : world frame; params : validated Params; leader : index of the leader;
    path_world : (K, 2) the leader's target path [m; world frame]; n_rays : evenly spaced
    rays; use_circles : Appendix D obstacle model; deactivation : rule (24) on.

    Raises
    ------
    ValueError, FloatingPointError
        As `compute_input`, naming the robot.
    """
    x = np.ascontiguousarray(positions, dtype=np.float64).reshape(-1, 2)
    yaw = np.ascontiguousarray(yaws, dtype=np.float64).reshape(-1)
    p = params
    v_leader = leader_direction(path_to_body(path_world, x[leader], float(yaw[leader])), p)
    status, u, keep = _kernels.batch_inputs(
        x, yaw, obstacles.circles, obstacles.segments, int(leader), v_leader, int(n_rays),
        bool(use_circles), bool(deactivation), LOS_ROUNDOFF, los_reach(p), _ON_CIRCLE_TOL,
        ROUNDOFF, p.d_s, p.d_n, p.d_c, p.d_o, p.d_l, p.d_del, p.eps_n, p.eps_c, p.c1, p.c2,
        p.c3, p.c4, p.d_r, p.kappa1, p.kappa2, p.d_or, p.d_lr, p.delta, p.u_obs_resolution,
        p.u_max, p.u_max_leader)
    bad = np.flatnonzero(status)
    if bad.size:
        i = int(bad[0])
        if status[i] == 1:
            raise ValueError(f"robot {i}: obs.robots contains a robot at the origin (x_ji = 0)")
        raise FloatingPointError(f"robot {i}: {'direction v' if status[i] == 2 else 'input u'}"
                                 " is not finite")
    return u, keep
