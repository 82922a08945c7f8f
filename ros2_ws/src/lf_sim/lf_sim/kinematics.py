"""Unicycle kinematics of a Kobuki-like base, and the contact geometry of the ROS simulator.

Pure numpy, no ROS. The simulator node holds one `UnicycleState` for its N robots and calls
`step` once per physics tick:

1. the commanded velocities are clipped to the base's limits |v| <= v_max [m/s] and
   |w| <= w_max [rad/s];
2. the Kobuki velocity smoother is modelled as a rate limiter: the actual velocity moves toward
   the command by at most a_max dt [m/s] and alpha_max dt [rad/s] per tick;
3. the pose is integrated exactly for the (v, w) held constant over the tick (a circular arc, or
   a straight line when w = 0).

Contacts (`robot_contacts`, `obstacle_contacts`) are the physical ones: two robot discs overlap
(centre distance < a robot diameter) or a robot disc touches an obstacle (its centre is inside the
obstacle or closer than a robot radius to its boundary). They are not the paper's d_c / d_o
constraints, which the simulator counts separately.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Sequence

import numpy as np
from numpy.typing import NDArray

from lf_nav.drive import KOBUKI

__all__ = [
    "KobukiLimits", "UnicycleState", "step", "pairwise_distances", "robot_contacts",
    "points_inside_obstacles", "obstacle_contacts", "world_to_odom", "commands_in_effect",
    "KOBUKI_DIAMETER",
]

#: Diameter of a Kobuki base [m] (the default contact distance between two robot centres).
KOBUKI_DIAMETER = 0.35


@dataclass(frozen=True)
class KobukiLimits:
    """Velocity and acceleration limits of the base.

    Attributes
    ----------
    v_max : float
        Linear speed limit [m/s] (Kobuki: 0.7).
    w_max : float
        Angular speed limit [rad/s] (Kobuki: pi).
    a_max : float
        Linear acceleration limit [m/s^2] (Kobuki velocity smoother: 0.3); inf = none.
    alpha_max : float
        Angular acceleration limit [rad/s^2] (Kobuki velocity smoother: 3.5); inf = none.
    """

    v_max: float = KOBUKI.v_max
    w_max: float = KOBUKI.w_max
    a_max: float = KOBUKI.a_max
    alpha_max: float = KOBUKI.alpha_max

    def __post_init__(self) -> None:
        """Check that every limit is > 0 (inf allowed for the accelerations)."""
        for name in ("v_max", "w_max", "a_max", "alpha_max"):
            value = getattr(self, name)
            if not value > 0.0 or math.isnan(value):
                raise ValueError(f"KobukiLimits.{name} must be > 0, got {value!r}")
        for name in ("v_max", "w_max"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"KobukiLimits.{name} must be finite")


def _zeros(n: int) -> NDArray[np.float64]:
    return np.zeros(n, dtype=np.float64)


@dataclass(frozen=True)
class UnicycleState:
    """State of N robots.

    Attributes
    ----------
    x, y : NDArray[np.float64], shape (N,)
        Positions [m; world frame].
    yaw : NDArray[np.float64], shape (N,)
        Headings [rad; world frame], wrapped to (-pi, pi].
    v, w : NDArray[np.float64], shape (N,)
        Actual linear [m/s] and angular [rad/s] velocities (after the limiter) [body frame].
    distance : NDArray[np.float64], shape (N,)
        Distance travelled so far, |v| integrated [m].
    """

    x: NDArray[np.float64]
    y: NDArray[np.float64]
    yaw: NDArray[np.float64]
    v: NDArray[np.float64] = field(default_factory=lambda: _zeros(0))
    w: NDArray[np.float64] = field(default_factory=lambda: _zeros(0))
    distance: NDArray[np.float64] = field(default_factory=lambda: _zeros(0))

    def __post_init__(self) -> None:
        """Convert to float64 arrays; missing velocities and distances start at zero."""
        n = np.asarray(self.x).size
        for name in ("x", "y", "yaw", "v", "w", "distance"):
            arr = np.asarray(getattr(self, name), dtype=np.float64).reshape(-1)
            if arr.size == 0 and name in ("v", "w", "distance"):
                arr = _zeros(n)
            if arr.size != n:
                raise ValueError(f"UnicycleState.{name} must have {n} entries, got {arr.size}")
            object.__setattr__(self, name, arr)

    @classmethod
    def at_rest(cls, poses: NDArray[np.float64]) -> "UnicycleState":
        """Robots at rest at ``poses`` (N, 3) rows [x, y, yaw] [m, m, rad; world frame]."""
        p = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
        return cls(x=p[:, 0].copy(), y=p[:, 1].copy(), yaw=_wrap(p[:, 2]))

    @property
    def positions(self) -> NDArray[np.float64]:
        """Positions (N, 2) [m; world frame]."""
        return np.column_stack([self.x, self.y])

    def __len__(self) -> int:
        """Return the number of robots."""
        return int(self.x.size)


def _wrap(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """Wrap angles to (-pi, pi]."""
    return np.pi - np.mod(np.pi - np.asarray(a, dtype=np.float64), 2.0 * np.pi)


def _rate_limit(current: NDArray[np.float64], target: NDArray[np.float64],
                max_change: float) -> NDArray[np.float64]:
    return current + np.clip(target - current, -max_change, max_change)


def step(state: UnicycleState, cmd_v: NDArray[np.float64], cmd_w: NDArray[np.float64],
         dt: float, limits: KobukiLimits) -> UnicycleState:
    """Advance every robot by one physics tick.

    Parameters
    ----------
    state : UnicycleState
        State at t.
    cmd_v, cmd_w : NDArray[np.float64], shape (N,)
        Commanded linear [m/s] and angular [rad/s] velocities [body frame]; a robot whose
        command timed out is given 0, 0. Non-finite commands are treated as 0.
    dt : float
        Tick length [s], > 0.
    limits : KobukiLimits
        Speed and acceleration limits.

    Returns
    -------
    UnicycleState
        State at t + dt: (v, w) after clipping and rate limiting, held over the tick; the pose
        integrated exactly along the resulting arc.
    """
    if not dt > 0.0:
        raise ValueError(f"dt must be > 0, got {dt!r}")
    n = len(state)
    cv = np.nan_to_num(np.asarray(cmd_v, dtype=np.float64).reshape(n), nan=0.0, posinf=0.0,
                       neginf=0.0)
    cw = np.nan_to_num(np.asarray(cmd_w, dtype=np.float64).reshape(n), nan=0.0, posinf=0.0,
                       neginf=0.0)
    cv = np.clip(cv, -limits.v_max, limits.v_max)
    cw = np.clip(cw, -limits.w_max, limits.w_max)
    v = _rate_limit(state.v, cv, limits.a_max * dt)
    w = _rate_limit(state.w, cw, limits.alpha_max * dt)
    th0 = state.yaw
    dth = w * dt
    # Exact arc: x += v/w (sin(th0 + w dt) - sin th0); the series form near w = 0 avoids 0/0.
    small = np.abs(dth) < 1e-9
    safe_w = np.where(small, 1.0, w)
    dx = np.where(small, v * dt * np.cos(th0 + 0.5 * dth),
                  v / safe_w * (np.sin(th0 + dth) - np.sin(th0)))
    dy = np.where(small, v * dt * np.sin(th0 + 0.5 * dth),
                  -v / safe_w * (np.cos(th0 + dth) - np.cos(th0)))
    return replace(state, x=state.x + dx, y=state.y + dy, yaw=_wrap(th0 + dth), v=v, w=w,
                   distance=state.distance + np.abs(v) * dt)


def commands_in_effect(cmd: NDArray[np.float64], cmd_ns: NDArray[np.int64], t_ns: int,
                       timeout_ns: int) -> NDArray[np.float64]:
    """The commands the bases apply at t: the base's cmd_vel watchdog t_w (Kobuki 0.6 s).

    Parameters
    ----------
    cmd : NDArray[np.float64], shape (N, 2)
        Each robot's last command [v m/s, w rad/s; body frame].
    cmd_ns : NDArray[np.int64], shape (N,)
        When it arrived [ns; the caller's clock]; negative: no command yet.
    t_ns : int
        Now [ns; the same clock].
    timeout_ns : int
        t_w [ns]: a command older than this is zero (the base then brakes through `step`).

    Returns
    -------
    NDArray[np.float64], shape (N, 2)
        ``cmd``, with zero rows for the robots without a command or with a stale one.
    """
    stale = (cmd_ns < 0) | (t_ns - cmd_ns > timeout_ns)
    return np.where(stale[:, None], 0.0, cmd)


def world_to_odom(state: UnicycleState, origin: NDArray[np.float64]
                  ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Express the poses in each robot's odometry frame (origin = its initial pose).

    Parameters
    ----------
    state : UnicycleState
        Current state [world frame].
    origin : NDArray[np.float64], shape (N, 3)
        Initial poses [x, y, yaw] [m, m, rad; world frame].

    Returns
    -------
    x, y, yaw : NDArray[np.float64], shape (N,)
        Poses in ``<robot>/odom`` [m, m, rad]: R(-yaw0) (p - p0) and yaw - yaw0.
    """
    o = np.asarray(origin, dtype=np.float64).reshape(-1, 3)
    dx, dy = state.x - o[:, 0], state.y - o[:, 1]
    c, s = np.cos(o[:, 2]), np.sin(o[:, 2])
    return c * dx + s * dy, -s * dx + c * dy, _wrap(state.yaw - o[:, 2])


def pairwise_distances(positions: NDArray[np.float64]) -> NDArray[np.float64]:
    """Return the (N, N) matrix of centre distances [m]; the diagonal is inf."""
    x = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    d = np.linalg.norm(x[:, None, :] - x[None, :, :], axis=-1)
    np.fill_diagonal(d, np.inf)
    return d


def robot_contacts(positions: NDArray[np.float64], contact_distance: float
                   ) -> list[tuple[int, int, float]]:
    """Return the pairs (i, j, distance), i < j, whose centres are closer than contact_distance."""
    d = pairwise_distances(positions)
    i, j = np.nonzero(np.triu(d < contact_distance, k=1))
    return [(int(a), int(b), float(d[a, b])) for a, b in zip(i, j)]


def _inside_polygon(points: NDArray[np.float64], polygon: NDArray[np.float64]
                    ) -> NDArray[np.bool_]:
    """Even-odd rule: True for the points (n, 2) strictly inside the closed polygon (V, 2)."""
    px, py = points[:, 0:1], points[:, 1:2]
    a = np.asarray(polygon, dtype=np.float64)
    b = np.roll(a, -1, axis=0)
    ax, ay, bx, by = a[None, :, 0], a[None, :, 1], b[None, :, 0], b[None, :, 1]
    crosses = (ay > py) != (by > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_at = ax + (py - ay) * (bx - ax) / (by - ay)
    return np.count_nonzero(crosses & (px < x_at), axis=1) % 2 == 1


def points_inside_obstacles(points: NDArray[np.float64], circles: NDArray[np.float64],
                            polygons: Sequence[NDArray[np.float64]]) -> NDArray[np.bool_]:
    """Return True for each point (n, 2) inside a circle (C, 3) or a polygon [world frame]."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    inside = np.zeros(p.shape[0], dtype=bool)
    c = np.asarray(circles, dtype=np.float64).reshape(-1, 3)
    if c.shape[0]:
        inside |= np.any(np.linalg.norm(p[:, None, :] - c[None, :, :2], axis=-1)
                         < c[None, :, 2], axis=1)
    for poly in polygons:
        inside |= _inside_polygon(p, poly)
    return inside


def obstacle_contacts(boundary_distance: NDArray[np.float64], inside: NDArray[np.bool_],
                      robot_radius: float) -> NDArray[np.int64]:
    """Return the indices of the robots touching an obstacle.

    Parameters
    ----------
    boundary_distance : NDArray[np.float64], shape (N,)
        Distance of each robot centre to the obstacle boundaries [m] (the core's
        ``point_obstacle_distance``).
    inside : NDArray[np.bool_], shape (N,)
        Whether each centre lies inside an obstacle (`points_inside_obstacles`).
    robot_radius : float
        Radius of the robot disc [m].
    """
    d = np.asarray(boundary_distance, dtype=np.float64)
    return np.flatnonzero((d < robot_radius) | np.asarray(inside, dtype=bool)).astype(np.int64)
