"""Sensing model of the paper, (7)-(12), in the world frame.

- Robot i senses robot j (x_ji (6), j in S_i) iff ||x_i - x_j|| <= d_s (7) and every point of
  the segment L_ij (5) keeps a clearance >= d_l from every obstacle point (8). This is E_s.
- E_n (11) keeps the E_s edges with ||x_i - x_j|| <= d_n; N_i (12) are i's E_n neighbours.
- Robot i detects an obstacle point x_o iff ||x_o - x_i|| <= d_s (9) and no obstacle point is
  closer on the ray from x_i through x_o (10); `ray_cast` samples this set O_i with rays.

Obstacles are circles and segments (polygon edges are passed as segments) in the world frame;
the obstacle set O of (3) is their boundary, so distances are to the boundary (a point inside
a circle is at distance r - ||p - c|| from it).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from .geometry import (point_segment_distance, rotation, segments_circles_distance,
                       segments_segments_distance)
from .observation import LocalObservation
from .params import Params

__all__ = [
    "Obstacles", "point_obstacle_distance", "segment_obstacle_distance", "sensing_graph",
    "neighbor_graph", "ray_cast", "observe", "observe_indexed", "sensed_row",
]


def _as_array(value: object, shape_tail: tuple[int, ...], name: str) -> NDArray[np.float64]:
    arr = np.asarray(value, dtype=np.float64)
    if arr.size == 0:
        arr = arr.reshape((0,) + shape_tail)
    if arr.ndim != 1 + len(shape_tail) or arr.shape[1:] != shape_tail:
        raise ValueError(f"{name} must have shape (n, {', '.join(map(str, shape_tail))}), "
                         f"got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite")
    return arr


@dataclass(frozen=True)
class Obstacles:
    """Static obstacles [m; world frame].

    Attributes
    ----------
    circles : NDArray[np.float64], shape (C, 3)
        Rows [x, y, r], r > 0.
    segments : NDArray[np.float64], shape (S, 2, 2)
        Rows [[x0, y0], [x1, y1]]; polygon edges are passed as segments.
    """

    circles: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 3)))
    segments: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2, 2)))

    def __post_init__(self) -> None:
        """Convert to float64 arrays and check shapes, finiteness and radii."""
        circles = _as_array(self.circles, (3,), "Obstacles.circles")
        if np.any(circles[:, 2] <= 0.0):
            raise ValueError("Obstacles.circles radii must be > 0")
        object.__setattr__(self, "circles", circles)
        object.__setattr__(self, "segments", _as_array(self.segments, (2, 2),
                                                       "Obstacles.segments"))

    @property
    def empty(self) -> bool:
        """Return True when there is no obstacle."""
        return self.circles.shape[0] == 0 and self.segments.shape[0] == 0


def point_obstacle_distance(points: NDArray[np.float64],
                            obstacles: Obstacles) -> NDArray[np.float64]:
    """Return the exact distance of each point (n,2) to the obstacle boundaries: (n,) [m].

    ``inf`` when there is no obstacle.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    d = np.full(points.shape[0], np.inf)
    if obstacles.circles.shape[0]:
        c = obstacles.circles
        dc = np.abs(np.linalg.norm(points[:, None, :] - c[None, :, :2], axis=-1) - c[None, :, 2])
        d = np.minimum(d, dc.min(axis=1))
    if obstacles.segments.shape[0]:
        s = obstacles.segments
        d = np.minimum(d, point_segment_distance(points, s[:, 0], s[:, 1]).min(axis=1))
    return d


def _segments_clearance(p: NDArray[np.float64], q: NDArray[np.float64],
                        obstacles: Obstacles) -> NDArray[np.float64]:
    """Return the distance of each segment L(p_k, q_k) (K) to the obstacles: (K,)."""
    d = np.full(p.shape[0], np.inf)
    if p.shape[0] == 0:
        return d
    if obstacles.circles.shape[0]:
        d = np.minimum(d, segments_circles_distance(p, q, obstacles.circles).min(axis=1))
    if obstacles.segments.shape[0]:
        s = obstacles.segments
        d = np.minimum(d, segments_segments_distance(p, q, s[:, 0], s[:, 1]).min(axis=1))
    return d


def segment_obstacle_distance(p: NDArray[np.float64], q: NDArray[np.float64],
                              obstacles: Obstacles) -> float:
    """Return the exact distance between the segment L(p, q) (4) and the obstacles [m].

    ``inf`` when there is no obstacle.
    """
    p = np.asarray(p, dtype=np.float64).reshape(1, 2)
    q = np.asarray(q, dtype=np.float64).reshape(1, 2)
    return float(_segments_clearance(p, q, obstacles)[0])


def sensing_graph(positions: NDArray[np.float64], obstacles: Obstacles,
                  params: Params) -> NDArray[np.bool_]:
    """Return E_s as an (N,N) symmetric boolean matrix, (7) and (8).

    Parameters
    ----------
    positions : NDArray[np.float64], shape (N, 2)
        x_i [m; world frame].
    obstacles : Obstacles
        World-frame obstacles.
    params : Params
        Uses d_s and d_l.
    """
    x = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    n = x.shape[0]
    iu, ju = np.triu_indices(n, 1)
    near = np.linalg.norm(x[ju] - x[iu], axis=1) <= params.d_s            # (7)
    iu, ju = iu[near], ju[near]
    clear = _segments_clearance(x[iu], x[ju], obstacles) >= params.d_l    # (8)
    es = np.zeros((n, n), dtype=bool)
    es[iu[clear], ju[clear]] = True
    return es | es.T


def neighbor_graph(positions: NDArray[np.float64], E_s: NDArray[np.bool_],
                   params: Params) -> NDArray[np.bool_]:
    """Return E_n (11): the E_s edges of length <= d_n, as an (N,N) boolean matrix."""
    x = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    dist = np.linalg.norm(x[:, None, :] - x[None, :, :], axis=-1)
    return np.asarray(E_s, dtype=bool) & (dist <= params.d_n)


def _circle_roots(b: NDArray[np.float64], cc: NDArray[np.float64]) -> NDArray[np.float64]:
    """First boundary hit t >= 0 of a unit ray with b = d.(o - c), cc = ||o - c||^2 - r^2."""
    disc = b * b - cc
    sq = np.sqrt(np.maximum(disc, 0.0))
    t1, t2 = -b - sq, -b + sq
    tc = np.where(t1 >= 0.0, t1, np.where(t2 >= 0.0, t2, np.inf))
    return np.where(disc >= 0.0, tc, np.inf)


def _ray_circles(origin: NDArray[np.float64], circles: NDArray[np.float64],
                 d: NDArray[np.float64], d_s: float, t: NDArray[np.float64],
                 which: NDArray[np.int64]) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Update (t, which) with the circles; only rays in each circle's angular window."""
    n_rays = d.shape[0]
    step = 2.0 * np.pi / n_rays
    oc = origin[None, :] - circles[:, :2]
    dist = np.sqrt((oc * oc).sum(axis=1))
    r = circles[:, 2]
    near = np.abs(dist - r) <= d_s                                         # boundary in range
    outside = near & (dist > r)
    inside = np.flatnonzero(near & ~outside)
    tmat_cols = []
    idx_out = np.flatnonzero(outside)
    if idx_out.size:
        # rays whose angle is within asin(r / dist) of the centre direction (plus one ray of
        # margin for rounding); other rays cannot meet the circle
        half = np.arcsin(np.minimum(r[idx_out] / dist[idx_out], 1.0))
        theta = np.arctan2(-oc[idx_out, 1], -oc[idx_out, 0])
        k_lo = np.floor((theta - half) / step).astype(np.int64) - 1
        k_hi = np.ceil((theta + half) / step).astype(np.int64) + 1
        count = np.minimum(k_hi - k_lo + 1, n_rays)
        total = int(count.sum())
        grp = np.repeat(np.arange(idx_out.size), count)
        start = np.cumsum(count) - count
        k = (np.repeat(k_lo, count) + (np.arange(total) - np.repeat(start, count))) % n_rays
        o = oc[idx_out[grp]]
        rr = r[idx_out[grp]]
        bb = (d[k] * o).sum(axis=1)
        tp = _circle_roots(bb, (o * o).sum(axis=1) - rr * rr)
        dense = np.full((n_rays, idx_out.size), np.inf)
        dense[k, grp] = tp
        tmat_cols.append((dense, idx_out))
    if inside.size:                                                        # origin in a disc
        oi = oc[inside]
        tin = _circle_roots(d @ oi.T, (oi * oi).sum(axis=1) - r[inside] ** 2)
        tmat_cols.append((tin, inside))
    for tc, ids in tmat_cols:
        kk = np.argmin(tc, axis=1)
        tk = tc[np.arange(n_rays), kk]
        better = tk < t
        t = np.where(better, tk, t)
        which = np.where(better, ids[kk], which)
    return t, which


def _ray_hits(origin: NDArray[np.float64], obstacles: Obstacles, d_s: float,
              n_rays: int) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Return the hit distance t of every ray (inf = no hit) and the circle index hit (or -1)."""
    if n_rays <= 0:
        return np.zeros(0), np.zeros(0, dtype=np.int64)
    ang = np.arange(n_rays) * (2.0 * np.pi / n_rays)
    d = np.stack([np.cos(ang), np.sin(ang)], axis=1)                       # (R,2)
    t = np.full(n_rays, np.inf)
    which = np.full(n_rays, -1, dtype=np.int64)
    circles = obstacles.circles
    if circles.shape[0]:
        t, which = _ray_circles(origin, circles, d, d_s, t, which)
    segs = obstacles.segments
    if segs.shape[0]:
        a, bb = segs[:, 0], segs[:, 1]
        near = point_segment_distance(origin[None, :], a, bb)[0] <= d_s
        if np.any(near):
            a, bb = a[near], bb[near]
            e = bb - a                                                     # (S,2)
            w = a - origin[None, :]                                        # (S,2)
            den = d[:, None, 0] * e[None, :, 1] - d[:, None, 1] * e[None, :, 0]   # cross(d,e)
            cwe = w[:, 0] * e[:, 1] - w[:, 1] * e[:, 0]                    # cross(w,e) (S,)
            cwd = w[None, :, 0] * d[:, None, 1] - w[None, :, 1] * d[:, None, 0]   # cross(w,d)
            with np.errstate(divide="ignore", invalid="ignore"):
                ts = cwe[None, :] / den
                ss = cwd / den
            ok = (den != 0.0) & (ts >= 0.0) & (ss >= 0.0) & (ss <= 1.0)
            ts = np.where(ok, ts, np.inf).min(axis=1)
            better = ts < t
            t = np.where(better, ts, t)
            which = np.where(better, -1, which)
    t = np.where(t <= d_s, t, np.inf)                                      # (9)
    return t, which


def ray_cast(origin: NDArray[np.float64], obstacles: Obstacles, d_s: float,
             n_rays: int) -> NDArray[np.float64]:
    """Return the detected obstacle points O_i, (9) and (10), sampled by rays [m; world frame].

    Parameters
    ----------
    origin : NDArray[np.float64], shape (2,)
        x_i [m; world frame].
    obstacles : Obstacles
        World-frame obstacles.
    d_s : float
        Sensing range [m].
    n_rays : int
        Number of rays, at world-frame angles 2 pi k / n_rays, k = 0 .. n_rays-1 (starting at
        angle 0, deterministic).

    Returns
    -------
    NDArray[np.float64], shape (P, 2)
        The first boundary point hit by each ray within d_s, in ray order; rays that hit
        nothing give no point.
    """
    origin = np.asarray(origin, dtype=np.float64).reshape(2)
    if n_rays <= 0:
        return np.zeros((0, 2))
    t, _ = _ray_hits(origin, obstacles, d_s, int(n_rays))
    hit = np.isfinite(t)
    ang = np.arange(n_rays)[hit] * (2.0 * np.pi / n_rays)
    return origin[None, :] + t[hit, None] * np.stack([np.cos(ang), np.sin(ang)], axis=1)


def sensed_row(positions: NDArray[np.float64], i: int, obstacles: Obstacles,
               params: Params) -> NDArray[np.int64]:
    """Return the indices j of S_i (row i of E_s), ascending."""
    x = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    rel = x - x[i]
    cand = np.nonzero(np.linalg.norm(rel, axis=1) <= params.d_s)[0]        # (7)
    cand = cand[cand != i]
    clear = _segments_clearance(np.repeat(x[i][None], cand.size, axis=0), x[cand],
                                obstacles) >= params.d_l                   # (8)
    return cand[clear]


def observe_indexed(positions: NDArray[np.float64], yaws: NDArray[np.float64], i: int,
                    obstacles: Obstacles, params: Params, n_rays: int,
                    circles: bool = False) -> tuple[LocalObservation, NDArray[np.int64]]:
    """Return `observe(...)` and the world indices of its ``robots`` rows (for analysis only)."""
    x = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    yaw = float(np.asarray(yaws, dtype=np.float64).reshape(-1)[i])
    rot_t = rotation(yaw)            # body -> world; row vectors times R give world -> body
    idx = sensed_row(x, i, obstacles, params)
    robots = (x[idx] - x[i]) @ rot_t                                       # x_ji, body frame
    t, which = _ray_hits(x[i], obstacles, params.d_s, int(n_rays))
    hit = np.isfinite(t)
    ang = np.flatnonzero(hit) * (2.0 * np.pi / max(int(n_rays), 1)) - yaw
    pts = t[hit, None] * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    if circles and obstacles.circles.shape[0]:
        ids = np.unique(which[hit & (which >= 0)])
        c = obstacles.circles[ids]
        circ = np.column_stack([(c[:, :2] - x[i]) @ rot_t, c[:, 2]])
    else:
        circ = np.zeros((0, 3))
    return LocalObservation(robots=robots, obstacle_points=pts, obstacle_circles=circ), idx


def observe(positions: NDArray[np.float64], yaws: NDArray[np.float64], i: int,
            obstacles: Obstacles, params: Params, n_rays: int,
            circles: bool = False) -> LocalObservation:
    """Return robot i's local observation in its body frame (Remark 1).

    Parameters
    ----------
    positions : NDArray[np.float64], shape (N, 2)
        x_j [m; world frame].
    yaws : NDArray[np.float64], shape (N,)
        Headings [rad; world frame]; body = R(-yaw_i) (world - x_i).
    i : int
        The observing robot.
    obstacles : Obstacles
        World-frame obstacles.
    params : Params
        Uses d_s, d_l.
    n_rays : int
        Rays of `ray_cast` (world-frame angles 2 pi k / n_rays).
    circles : bool
        If True, ``obstacle_circles`` lists every circle hit by at least one ray (body-frame
        centre, radius); otherwise it is empty (0, 3).

    Returns
    -------
    LocalObservation
        ``robots`` = x_ji for j in S_i (ascending world index), ``obstacle_points`` = the ray
        hits O_i, both [m; body frame of robot i].
    """
    return observe_indexed(positions, yaws, i, obstacles, params, n_rays, circles)[0]
