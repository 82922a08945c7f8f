"""The leader's direction along its target path (Sec. IV-B, after [20]; Remark 3).

The target path is a polyline (K,2). The leader projects itself on the path (closest point;
ties go to the larger arc length) at arc length s*, and aims at the carrot: the point at
s* + `leader_lookahead` along the path, clamped at the first vertex ahead of s* (and at the
end of the path). Its direction is v = min(u_max_leader, ||c||) c / ||c|| for the carrot c
(body frame): never a step past the carrot, so the leader reaches each vertex on the path and
turns there instead of cutting the corner (pure pursuit with an unclamped carrot cuts a 90 deg
corner by 0.061 m at a 0.2 m lookahead, which brings the leader within d_o of the Fig. 6
inside-corner obstacles, placed eta from the path, and deadlocks it). A vertex closer to the
leader than the actuation's resolution counts as reached (the carrot moves on to the next
segment), so the leader cannot creep towards it for ever: `VERTEX_TOL` = 1e-9 m for model (1),
which executes every step exactly; a base that cannot execute steps below some length (the
controller node's rotate-then-drive, `lf_nav.drive.vertex_tolerance`) passes its own, larger
``vertex_tolerance``, and then cuts a corner by at most that much. v = 0 once s* reaches the end
of the path.
The magnitude is then bounded by the same (36)-(50) as for the followers (Sec. IV-C), with
u_max_leader in (49). On the path, the leader moves along it: its direction only turns at the
vertices, and it never leaves the path by more than it started off it.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ._jit import INF, kernel
from .geometry import as_points
from .params import Params

__all__ = ["path_to_body", "arc_length_of", "arc_lengths_of", "project_on_path",
           "point_at_arc_length", "leader_direction", "leader_direction_kernel",
           "path_to_body_kernel", "VERTEX_TOL"]

F = NDArray[np.float64]
#: Ties of the projection within this distance [m] go to the larger arc length.
TIE = 1e-12

#: A vertex closer than this to the leader [m] is reached: the carrot moves past it. The
#: default suits model (1), whose steps land exactly; see `leader_direction`'s
#: ``vertex_tolerance``.
VERTEX_TOL = 1e-9


@kernel
def path_to_body_kernel(path: np.ndarray, x: float, y: float, yaw: float) -> np.ndarray:
    """The path (K, 2) [m; world frame] in the body frame of a robot at (x, y), heading yaw:
    R(-yaw) (p - x) per vertex."""
    c, s = math.cos(yaw), math.sin(yaw)
    out = np.empty(path.shape)
    for k in range(path.shape[0]):
        rx, ry = path[k, 0] - x, path[k, 1] - y
        out[k, 0], out[k, 1] = rx * c + ry * s, rx * -s + ry * c
    return out


@kernel
def project_on_polyline(points: np.ndarray, path: np.ndarray, tie: float
                        ) -> tuple[np.ndarray, np.ndarray]:
    """(arc length, distance) (n,) each of the closest point of the polyline path (K >= 2,
    2) to each point (n, 2); ties (within ``tie`` [m]) go to the larger arc length."""
    n_seg = path.shape[0] - 1
    length = np.empty(n_seg)
    s0 = np.empty(n_seg)
    total = 0.0
    for k in range(n_seg):
        sx, sy = path[k + 1, 0] - path[k, 0], path[k + 1, 1] - path[k, 1]
        length[k] = math.sqrt(sx * sx + sy * sy)
        s0[k] = total
        total += length[k]
    arcs = np.empty(points.shape[0])
    dists = np.empty(points.shape[0])
    d = np.empty(n_seg)
    arc = np.empty(n_seg)
    for i in range(points.shape[0]):
        px, py = points[i, 0], points[i, 1]
        dmin = INF
        for k in range(n_seg):
            ax, ay = path[k, 0], path[k, 1]
            sx, sy = path[k + 1, 0] - ax, path[k + 1, 1] - ay
            l2 = length[k] * length[k]
            t = 0.0
            if l2 > 0.0:
                t = min(max(((px - ax) * sx + (py - ay) * sy) / l2, 0.0), 1.0)
            dx, dy = (ax + t * sx) - px, (ay + t * sy) - py
            d[k] = math.sqrt(dx * dx + dy * dy)
            arc[k] = s0[k] + t * length[k]
            dmin = min(dmin, d[k])
        kb = -1
        for k in range(n_seg):
            if d[k] <= dmin + tie and (kb < 0 or arc[k] > arc[kb]):
                kb = k
        arcs[i], dists[i] = arc[kb], d[kb]
    return arcs, dists


@kernel
def _vertex_arcs(path: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Arc length (K,) of each vertex and length (K - 1,) of each segment [m]."""
    s0 = np.empty(path.shape[0])
    length = np.empty(path.shape[0] - 1)
    s0[0] = 0.0
    for k in range(path.shape[0] - 1):
        length[k] = math.hypot(path[k + 1, 0] - path[k, 0], path[k + 1, 1] - path[k, 1])
        s0[k + 1] = s0[k] + length[k]
    return s0, length


@kernel
def point_on(path: np.ndarray, s0: np.ndarray, length: np.ndarray, s: float
             ) -> tuple[float, float]:
    """The point of the polyline (K >= 2) at arc length s (clamped to [0, total]); s0, length
    from `_vertex_arcs`. At a vertex: the end of the segment before it."""
    s = min(max(s, 0.0), s0[-1])
    for k in range(path.shape[0] - 1):
        ln = length[k]
        if s <= s0[k] + ln and ln > 0.0:
            f = (s - s0[k]) / ln
            return (path[k, 0] + f * (path[k + 1, 0] - path[k, 0]),
                    path[k, 1] + f * (path[k + 1, 1] - path[k, 1]))
    return path[-1, 0], path[-1, 1]


@kernel
def _carrot_arc(s_star: float, s0: np.ndarray, lookahead: float) -> float:
    """Arc length of the carrot: s* + lookahead, clamped at the first vertex beyond s* (+TIE)."""
    k = s0.shape[0] - 1
    for m in range(s0.shape[0]):
        if s0[m] > s_star + TIE:
            k = m
            break
    return min(s_star + lookahead, s0[k])


@kernel
def leader_direction_kernel(path: np.ndarray, prm: np.ndarray, vertex_tol: float
                            ) -> np.ndarray:
    """The leader's v (2,) [m; body frame] for its path (K, 2) in its body frame; see
    `leader_direction`."""
    p = prm[0]
    v = np.zeros(2)
    n_seg = path.shape[0] - 1
    if n_seg < 1:
        return v
    s0, length = _vertex_arcs(path)
    total = s0[-1]
    best_d, best_s = INF, 0.0                 # s*: projection of the origin (ties: larger s)
    for k in range(n_seg):
        ax, ay = path[k, 0], path[k, 1]
        ex, ey = path[k + 1, 0] - ax, path[k + 1, 1] - ay
        ln = length[k]
        t = 0.0
        if ln > 0.0:
            t = min(max(-(ax * ex + ay * ey) / (ln * ln), 0.0), 1.0)
        d = math.hypot(ax + t * ex, ay + t * ey)
        s = s0[k] + t * ln
        if d < best_d - TIE or (d <= best_d + TIE and s > best_s):
            best_d, best_s = min(d, best_d), s
    if best_s >= total - TIE:                                         # end of the path
        return v
    s_c = _carrot_arc(best_s, s0, p.leader_lookahead)
    cx, cy = point_on(path, s0, length, s_c)
    if math.hypot(cx, cy) <= vertex_tol and s_c < total - TIE:        # vertex reached: turn
        cx, cy = point_on(path, s0, length, _carrot_arc(s_c, s0, p.leader_lookahead))
    dist = math.hypot(cx, cy)
    if dist <= TIE:
        return v
    k = min(p.u_max_leader, dist) / dist
    v[0], v[1] = k * cx, k * cy
    return v


def path_to_body(path_world: F, x_world: F, yaw: float) -> F:
    """Return the path (K,2) in the body frame of a robot at `x_world` [m] with heading `yaw`."""
    x = np.asarray(x_world, dtype=np.float64).reshape(2)
    return path_to_body_kernel(as_points(path_world), float(x[0]), float(x[1]), float(yaw))


def project_on_path(point: F, path: F) -> tuple[float, float]:
    """Return (arc length, distance) of the closest point of the polyline to `point`.

    Ties (within `TIE`) go to the larger arc length. A one-point path has arc length 0.
    """
    path = as_points(path)
    point = np.asarray(point, dtype=np.float64).reshape(2)
    if path.shape[0] == 1:
        return 0.0, float(np.linalg.norm(point - path[0]))
    arc, dist = project_on_polyline(point.reshape(1, 2), path, TIE)
    return float(arc[0]), float(dist[0])


def arc_length_of(point: F, path: F) -> float:
    """Return the arc length [m] of the projection of `point` on the polyline `path`."""
    return project_on_path(point, path)[0]


def arc_lengths_of(points: F, path: F) -> F:
    """Return `arc_length_of` for each of the points (n,2) at once: (n,) [m]."""
    pts = as_points(points)
    path = as_points(path)
    if path.shape[0] == 1:
        return np.zeros(pts.shape[0])
    return project_on_polyline(pts, path, TIE)[0]


def point_at_arc_length(path: F, s: float) -> F:
    """Return the point of the polyline at arc length s (clamped to [0, total]) (`point_on`)."""
    path = as_points(path)
    if path.shape[0] == 1:
        return path[0].copy()
    return np.array(point_on(path, *_vertex_arcs(path), float(s)))


def leader_direction(path_body: F, params: Params, vertex_tolerance: float = VERTEX_TOL) -> F:
    """Return the leader's v (2,) [m; body frame]: towards the carrot, at most u_max_leader.

    Parameters
    ----------
    path_body : NDArray[np.float64], shape (K, 2)
        Target path in the leader's body frame (the leader is the origin) [m].
    params : Params
        Uses leader_lookahead and u_max_leader.
    vertex_tolerance : float
        A vertex closer than this [m] counts as reached: the resolution of the actuation
        (`VERTEX_TOL` for model (1); `lf_nav.drive.vertex_tolerance` for the Kobuki drive).

    Returns
    -------
    NDArray[np.float64], shape (2,)
        min(u_max_leader, ||c||) c / ||c|| for the carrot c (module docstring); zeros at the
        end of the path or for a path of fewer than two points (`leader_direction_kernel`).
    """
    return leader_direction_kernel(as_points(path_body), params.kernel, float(vertex_tolerance))
