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
``vertex_tolerance``, and then cuts a corner by at most that much. v = 0 once s* reaches the end of the path.
The magnitude is then bounded by the same (36)-(50) as for the followers (Sec. IV-C), with
u_max_leader in (49). On the path, the leader moves along it: its direction only turns at the
vertices, and it never leaves the path by more than it started off it.
"""

from __future__ import annotations

import bisect
import math

import numpy as np
from numpy.typing import NDArray

from . import _kernels
from .geometry import rotation
from .params import Params

__all__ = ["path_to_body", "arc_length_of", "arc_lengths_of", "project_on_path",
           "point_at_arc_length", "leader_direction", "VERTEX_TOL"]

F = NDArray[np.float64]
_TIE = 1e-12


def path_to_body(path_world: F, x_world: F, yaw: float) -> F:
    """Return the path (K,2) in the body frame of a robot at `x_world` [m] with heading `yaw`."""
    path = np.asarray(path_world, dtype=np.float64).reshape(-1, 2)
    return (path - np.asarray(x_world, dtype=np.float64).reshape(1, 2)) @ rotation(yaw)


def _segments(path: F) -> tuple[F, F, F, F]:
    a = path[:-1]
    seg = path[1:] - a
    length = np.sqrt((seg * seg).sum(axis=1))
    s0 = np.empty(length.size + 1)
    s0[0] = 0.0
    np.cumsum(length, out=s0[1:])
    return a, seg, length, s0


def project_on_path(point: F, path: F) -> tuple[float, float]:
    """Return (arc length, distance) of the closest point of the polyline to `point`.

    Ties (within 1e-12 m) go to the larger arc length. A one-point path has arc length 0.
    """
    path = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    point = np.asarray(point, dtype=np.float64).reshape(2)
    if path.shape[0] == 1:
        return 0.0, float(np.linalg.norm(point - path[0]))
    arc, dist = _kernels.project_on_polyline(point.reshape(1, 2), path, _TIE)
    return float(arc[0]), float(dist[0])


def arc_length_of(point: F, path: F) -> float:
    """Return the arc length [m] of the projection of `point` on the polyline `path`."""
    return project_on_path(point, path)[0]


def arc_lengths_of(points: F, path: F) -> F:
    """Return `arc_length_of` for each of the points (n,2) at once: (n,) [m]."""
    pts = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 2)
    path = np.ascontiguousarray(path, dtype=np.float64).reshape(-1, 2)
    if path.shape[0] == 1:
        return np.zeros(pts.shape[0])
    return _kernels.project_on_polyline(pts, path, _TIE)[0]


def _point_at(a: F, seg: F, length: F, s0: F, s: float) -> F:
    s = min(max(s, 0.0), float(s0[-1]))
    k = min(max(int(np.searchsorted(s0, s, side="right")) - 1, 0), a.shape[0] - 1)
    if length[k] == 0.0:
        return a[k].copy()
    return a[k] + ((s - s0[k]) / length[k]) * seg[k]


def point_at_arc_length(path: F, s: float) -> F:
    """Return the point of the polyline at arc length s (clamped to [0, total])."""
    path = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    if path.shape[0] == 1:
        return path[0].copy()
    return _point_at(*_segments(path), s)


_SMALL_PATH = 32

#: A vertex closer than this to the leader [m] is reached: the carrot moves past it. The
#: default suits model (1), whose steps land exactly; see `leader_direction`'s
#: ``vertex_tolerance``.
VERTEX_TOL = 1e-9


def _carrot_arc(s_star: float, s0: list[float] | F, lookahead: float) -> float:
    """Arc length of the carrot: s* + lookahead, clamped at the first vertex beyond s*."""
    k = min(bisect.bisect_right(s0, s_star + _TIE), len(s0) - 1)
    return min(s_star + lookahead, float(s0[k]))


def _direction_small(path: list[list[float]], lookahead: float, vertex_tol: float
                     ) -> tuple[float, float] | None:
    """Plain-Python projection + clamped carrot for short polylines (same rules as numpy)."""
    best_d, best_s, total = math.inf, 0.0, 0.0
    segs = []
    s0 = [0.0]
    for (ax, ay), (bx, by) in zip(path[:-1], path[1:]):
        ex, ey = bx - ax, by - ay
        ln = math.hypot(ex, ey)
        t = 0.0
        if ln > 0.0:
            t = min(max(-(ax * ex + ay * ey) / (ln * ln), 0.0), 1.0)
        d = math.hypot(ax + t * ex, ay + t * ey)
        s = total + t * ln
        if d < best_d - _TIE or (d <= best_d + _TIE and s > best_s):
            best_d, best_s = min(d, best_d), s
        segs.append((ax, ay, ex, ey, ln, total))
        total += ln
        s0.append(total)
    if best_s >= total - _TIE:
        return None

    def point(s: float) -> tuple[float, float]:
        for ax, ay, ex, ey, ln, start in segs:
            if s <= start + ln and ln > 0.0:
                f = (s - start) / ln
                return ax + f * ex, ay + f * ey
        ax, ay, ex, ey, _, _ = segs[-1]
        return ax + ex, ay + ey

    s_c = _carrot_arc(best_s, s0, lookahead)
    cx, cy = point(s_c)
    if math.hypot(cx, cy) <= vertex_tol and s_c < total - _TIE:     # vertex reached: turn
        cx, cy = point(_carrot_arc(s_c, s0, lookahead))
    return cx, cy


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
        end of the path or for a path of fewer than two points.
    """
    path = np.asarray(path_body, dtype=np.float64).reshape(-1, 2)
    if path.shape[0] < 2:
        return np.zeros(2)
    if path.shape[0] <= _SMALL_PATH:
        tgt = _direction_small(path.tolist(), params.leader_lookahead, vertex_tolerance)
        if tgt is None:
            return np.zeros(2)
        tx, ty = tgt
    else:
        geo = _segments(path)
        s0 = geo[3]
        total = float(s0[-1])
        s_star = arc_length_of(np.zeros(2), path)
        if s_star >= total - _TIE:
            return np.zeros(2)
        s_c = _carrot_arc(s_star, s0, params.leader_lookahead)
        c = _point_at(*geo, s_c)
        if math.hypot(c[0], c[1]) <= vertex_tolerance and s_c < total - _TIE:
            c = _point_at(*geo, _carrot_arc(s_c, s0, params.leader_lookahead))
        tx, ty = float(c[0]), float(c[1])
    dist = math.hypot(tx, ty)
    if dist <= _TIE:
        return np.zeros(2)
    k = min(params.u_max_leader, dist) / dist
    return np.array([k * tx, k * ty])
