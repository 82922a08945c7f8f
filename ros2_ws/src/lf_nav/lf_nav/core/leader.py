"""The leader's direction along its target path (Sec. IV-B, after [20]; Remark 3).

The target path is a polyline (K,2). The leader projects itself on the path (closest point;
ties go to the larger arc length), aims at the point `leader_lookahead` further along the path
(clamped at its end) and sets v = u_max_leader times the unit vector to it; v = 0 once the
projection reaches the end of the path. The magnitude is then bounded by the same (36)-(50) as
for the followers (Sec. IV-C), with u_max_leader in (49). `leader_lookahead` > u_max keeps one
step from passing the target point.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .geometry import rotation
from .params import Params

__all__ = ["path_to_body", "arc_length_of", "project_on_path", "point_at_arc_length",
           "leader_direction"]

F = NDArray[np.float64]
_TIE = 1e-12


def path_to_body(path_world: F, x_world: F, yaw: float) -> F:
    """Return the path (K,2) in the body frame of a robot at `x_world` [m] with heading `yaw`."""
    path = np.asarray(path_world, dtype=np.float64).reshape(-1, 2)
    return (path - np.asarray(x_world, dtype=np.float64).reshape(1, 2)) @ rotation(yaw)


def _segments(path: F) -> tuple[F, F, F, F]:
    a, b = path[:-1], path[1:]
    seg = b - a
    length = np.sqrt(np.sum(seg * seg, axis=1))
    s0 = np.concatenate([[0.0], np.cumsum(length)])
    return a, seg, length, s0


def project_on_path(point: F, path: F) -> tuple[float, float]:
    """Return (arc length, distance) of the closest point of the polyline to `point`.

    Ties (within 1e-12 m) go to the larger arc length. A one-point path has arc length 0.
    """
    path = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    point = np.asarray(point, dtype=np.float64).reshape(2)
    if path.shape[0] == 1:
        return 0.0, float(np.linalg.norm(point - path[0]))
    a, seg, length, s0 = _segments(path)
    l2 = length * length
    safe = np.where(l2 > 0.0, l2, 1.0)
    t = np.where(l2 > 0.0, np.clip(np.sum((point - a) * seg, axis=1) / safe, 0.0, 1.0), 0.0)
    d = np.linalg.norm(a + t[:, None] * seg - point, axis=1)
    arc = s0[:-1] + t * length
    best = np.flatnonzero(d <= d.min() + _TIE)
    k = best[np.argmax(arc[best])]
    return float(arc[k]), float(d[k])


def arc_length_of(point: F, path: F) -> float:
    """Return the arc length [m] of the projection of `point` on the polyline `path`."""
    return project_on_path(point, path)[0]


def point_at_arc_length(path: F, s: float) -> F:
    """Return the point of the polyline at arc length s (clamped to [0, total])."""
    path = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    if path.shape[0] == 1:
        return path[0].copy()
    a, seg, length, s0 = _segments(path)
    s = min(max(s, 0.0), float(s0[-1]))
    k = int(np.clip(np.searchsorted(s0, s, side="right") - 1, 0, a.shape[0] - 1))
    if length[k] == 0.0:
        return a[k].copy()
    return a[k] + (s - s0[k]) / length[k] * seg[k]


def leader_direction(path_body: F, params: Params) -> F:
    """Return the leader's v (2,) [m; body frame]: u_max_leader towards the lookahead point.

    Parameters
    ----------
    path_body : NDArray[np.float64], shape (K, 2)
        Target path in the leader's body frame (the leader is the origin) [m].
    params : Params
        Uses leader_lookahead and u_max_leader.
    """
    path = np.asarray(path_body, dtype=np.float64).reshape(-1, 2)
    origin = np.zeros(2)
    s_star, _ = project_on_path(origin, path)
    total = float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)))
    if s_star >= total - _TIE:
        return np.zeros(2)
    target = point_at_arc_length(path, s_star + params.leader_lookahead)
    dist = math.hypot(float(target[0]), float(target[1]))
    if dist <= _TIE:
        return np.zeros(2)
    return (params.u_max_leader / dist) * target
