"""Sensing model of the paper, (7)-(12), in the world frame.

- Robot i senses robot j (x_ji (6), j in S_i) iff ||x_i - x_j|| <= d_s (7) and every point of
  the segment L_ij (5) keeps a clearance >= d_l from every obstacle point (8) (less
  `LOS_ROUNDOFF` = 1e-12 m of floating-point allowance). This is E_s.
- E_n (11) keeps the E_s edges with ||x_i - x_j|| <= d_n; N_i (12) are i's E_n neighbours.
- Robot i detects an obstacle point x_o iff ||x_o - x_i|| <= d_s (9) and no obstacle point is
  closer on the ray from x_i through x_o (10); `ray_cast` samples this set O_i with rays:
  evenly spaced ones, plus (``targeted=True``) rays aimed at `targeted_points`, the points the
  control law's critical points (28), (29), (46) can be (see docs/CONTROL_LAW.md, "Sensing").

Obstacles are circles and segments (polygon edges are passed as segments) in the world frame;
the obstacle set O of (3) is their boundary, so distances are to the boundary (a point inside
a circle is at distance r - ||p - c|| from it).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from .geometry import (ROUNDOFF, point_segment_distance, rotation, segments_circles_distance,
                       segments_segments_distance, within_d_n)
from .observation import LocalObservation
from .params import Params

__all__ = [
    "Obstacles", "point_obstacle_distance", "segment_obstacle_distance", "sensing_graph",
    "neighbor_graph", "ray_cast", "targeted_points", "los_reach", "observe", "observe_from",
    "observe_indexed", "sensed_row", "SLAB_INSET", "LOS_ROUNDOFF",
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


#: Round-off allowance [m] of the line-of-sight test (8). The bound (48) is exact, so a kept
#: link can end a step at clearance d_l to the last bit (measured: d_l - 7e-17 m); without this
#: allowance such a link would drop out of E_s and G_n could split for one step.
LOS_ROUNDOFF = ROUNDOFF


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
    clear = (_segments_clearance(x[iu], x[ju], obstacles)
             >= params.d_l - LOS_ROUNDOFF)                                 # (8)
    es = np.zeros((n, n), dtype=bool)
    es[iu[clear], ju[clear]] = True
    return es | es.T


def neighbor_graph(positions: NDArray[np.float64], E_s: NDArray[np.bool_],
                   params: Params) -> NDArray[np.bool_]:
    """Return E_n (11): the E_s edges of length <= d_n, as an (N,N) boolean matrix."""
    x = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    dist = np.linalg.norm(x[:, None, :] - x[None, :, :], axis=-1)
    return np.asarray(E_s, dtype=bool) & within_d_n(dist * dist, params.d_n)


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


def _ray_segments(origin: NDArray[np.float64], segs: NDArray[np.float64],
                  d: NDArray[np.float64], d_s: float, t: NDArray[np.float64],
                  which: NDArray[np.int64]) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Update (t, which) with the segments within d_s of the origin, for unit rays d (R,2)."""
    a, bb = segs[:, 0], segs[:, 1]
    near = point_segment_distance(origin[None, :], a, bb)[0] <= d_s
    if not np.any(near):
        return t, which
    a, bb = a[near], bb[near]
    e = bb - a                                                         # (S,2)
    w = a - origin[None, :]                                            # (S,2)
    den = d[:, None, 0] * e[None, :, 1] - d[:, None, 1] * e[None, :, 0]   # cross(d,e)
    cwe = w[:, 0] * e[:, 1] - w[:, 1] * e[:, 0]                        # cross(w,e) (S,)
    cwd = w[None, :, 0] * d[:, None, 1] - w[None, :, 1] * d[:, None, 0]   # cross(w,d)
    with np.errstate(divide="ignore", invalid="ignore"):
        ts = cwe[None, :] / den
        ss = cwd / den
    ok = (den != 0.0) & (ts >= 0.0) & (ss >= 0.0) & (ss <= 1.0)
    ts = np.where(ok, ts, np.inf).min(axis=1)
    better = ts < t
    return np.where(better, ts, t), np.where(better, -1, which)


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
    if obstacles.segments.shape[0]:
        t, which = _ray_segments(origin, obstacles.segments, d, d_s, t, which)
    t = np.where(t <= d_s, t, np.inf)                                      # (9)
    return t, which


#: The slab D_ij (16) is open; LOS targets are taken in the closed slab shrunk by this much
#: [m] at both ends, so they lie strictly inside D_ij (see `targeted_points`).
SLAB_INSET = 1e-9


def _los_targets_circles(o: NDArray[np.float64], u: NDArray[np.float64],
                         ln: NDArray[np.float64], circles: NDArray[np.float64], reach: float
                         ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Per (partner, circle) pair whose boundary is within ``reach`` of L_ij, and per side of
    the line, the circle point in the inset slab closest to the line. u (m,2) unit x_ji,
    ln (m,) ||x_ji||; returns points (K,2), circle ids (K,) (indices into ``circles``)."""
    nrm = np.stack([-u[:, 1], u[:, 0]], axis=1)                            # H u
    rel = circles[None, :, :2] - o[None, None, :]                          # (m,C,2)
    qc = (rel * u[:, None, :]).sum(axis=2)                                 # proj of centre
    pc = (rel * nrm[:, None, :]).sum(axis=2)                               # perp of centre
    r = np.broadcast_to(circles[None, :, 2], qc.shape)
    # exact distance of L_ij to the circle boundary (as `segments_circles_distance`)
    dseg = np.hypot(qc - np.clip(qc, 0.0, ln[:, None]), pc)
    dmax = np.maximum(np.hypot(qc, pc), np.hypot(qc - ln[:, None], pc))
    mask = np.where(dseg >= r, dseg - r, np.where(dmax <= r, r - dmax, 0.0)) <= reach
    if not mask.any():
        return np.zeros((0, 2)), np.zeros(0, dtype=np.int64)
    mi, ci = np.nonzero(mask)                                              # the K close pairs
    q, pp, rr = qc[mi, ci], pc[mi, ci], r[mi, ci]
    lo = SLAB_INSET
    hi = ln[mi] - SLAB_INSET
    in_slab = (q >= lo) & (q <= hi)
    w2lo, w2hi = rr * rr - (lo - q) ** 2, rr * rr - (hi - q) ** 2
    wlo, whi = np.sqrt(np.maximum(w2lo, 0.0)), np.sqrt(np.maximum(w2hi, 0.0))
    # candidates (proj, perp), (K,6): the two points of the circle parallel to the line, and
    # the circle's intersections with the two (inset) boundary lines of the slab
    cq = np.stack([q, q, np.full_like(q, lo), np.full_like(q, lo), hi, hi], axis=1)
    cp = np.stack([pp - rr, pp + rr, pp + wlo, pp - wlo, pp + whi, pp - whi], axis=1)
    cv = np.stack([in_slab, in_slab, w2lo >= 0.0, w2lo >= 0.0, w2hi >= 0.0, w2hi >= 0.0],
                  axis=1) & (hi >= lo)[:, None]
    pts, ids = [], []
    rows = np.arange(q.size)
    for side in (1.0, -1.0):                       # per side, the candidate nearest the line
        score = np.where(cv & (side * cp > 0.0), side * cp, np.inf)
        k = np.argmin(score, axis=1)
        ok = np.isfinite(score[rows, k])
        kk, m_ = k[ok], mi[ok]
        qq, pq = cq[rows[ok], kk], cp[rows[ok], kk]
        pts.append(o[None, :] + qq[:, None] * u[m_] + pq[:, None] * nrm[m_])
        ids.append(ci[ok])
    return np.concatenate(pts), np.concatenate(ids).astype(np.int64)


def _los_targets_segments(o: NDArray[np.float64], u: NDArray[np.float64],
                          ln: NDArray[np.float64], segs: NDArray[np.float64],
                          mask: NDArray[np.bool_]) -> NDArray[np.float64]:
    """Per (partner, segment) pair of ``mask`` (m,S), the end(s) of the segment clipped to the
    inset slab that are closest to the line (perp is linear along it). Returns points (K,2)."""
    nrm = np.stack([-u[:, 1], u[:, 0]], axis=1)
    a = segs[None, :, 0] - o[None, None, :]                                # (m,S,2)
    b = segs[None, :, 1] - o[None, None, :]
    qa, qb = (a * u[:, None]).sum(axis=2), (b * u[:, None]).sum(axis=2)
    pa, pb = (a * nrm[:, None]).sum(axis=2), (b * nrm[:, None]).sum(axis=2)
    lo = np.full_like(qa, SLAB_INSET)
    hi = np.broadcast_to(ln[:, None] - SLAB_INSET, qa.shape)
    dq = qb - qa
    flat = dq == 0.0
    safe = np.where(flat, 1.0, dq)
    t_lo, t_hi = (lo - qa) / safe, (hi - qa) / safe
    t0 = np.where(flat, 0.0, np.maximum(0.0, np.minimum(t_lo, t_hi)))
    t1 = np.where(flat, 1.0, np.minimum(1.0, np.maximum(t_lo, t_hi)))
    ok = np.where(flat, (qa >= lo) & (qa <= hi), t0 <= t1) & (hi >= lo) & mask
    p0, p1 = pa + t0 * (pb - pa), pa + t1 * (pb - pa)
    same = p0 * p1 > 0.0
    take0 = ok & (~same | (np.abs(p0) <= np.abs(p1)))
    take1 = ok & (~same | (np.abs(p1) < np.abs(p0)))
    e = b - a
    z0 = a + t0[..., None] * e
    z1 = a + t1[..., None] * e
    return o[None, :] + np.concatenate([z0[take0], z1[take1]])


def targeted_points(origin: NDArray[np.float64], obstacles: Obstacles, d_s: float,
                    partners: NDArray[np.float64] | None = None, reach: float = 0.0
                    ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Return the boundary points the control law's critical points can be [m; world frame].

    (a) For every circle and segment within d_s of ``origin``: its point nearest to the origin
        (o_i^obs of (28) is the nearest of these), and the end points of each segment within
        d_s (polygon corners).
    (b) For every partner x_j (rows of ``partners``; pass the sensed robots within d_n, i.e.
        the candidates of N_i) and every circle/segment within ``reach`` of the segment L_ij:
        the point of the primitive in the slab D_ij (16) closest to the line through x_i and
        x_j, on each side of the line (o_ij^los of (29) and o_bar of (46) are the closest of
        these). Circle: the point centre -/+ r n (n the unit normal of the line) if it is in
        the slab, else the circle's intersections with the slab's two boundary lines. Segment:
        perp distance is linear along it, so the minimum over the segment clipped to the slab
        is at a clip end. The slab is the closed slab inset by `SLAB_INSET` at both ends, so
        every target lies strictly inside the open D_ij.

    Returns the points (K,2) and, for each, the index of its circle (-1 for a segment).
    Every point lies on an obstacle boundary; whether it is *detected* is decided by casting
    a ray at it (`ray_cast`, `targeted=True`).
    """
    o = np.asarray(origin, dtype=np.float64).reshape(2)
    pts: list[NDArray[np.float64]] = []
    ids: list[NDArray[np.int64]] = []
    circles, segs = obstacles.circles, obstacles.segments
    if circles.shape[0]:
        oc = o[None, :] - circles[:, :2]
        dist = np.sqrt((oc * oc).sum(axis=1))
        near = np.flatnonzero((np.abs(dist - circles[:, 2]) <= d_s) & (dist > 0.0))
        if near.size:
            pts.append(circles[near, :2] + (circles[near, 2] / dist[near])[:, None] * oc[near])
            ids.append(near)
    if segs.shape[0]:
        a, b = segs[:, 0], segs[:, 1]
        e = b - a
        den = (e * e).sum(axis=1)
        tt = np.clip(((o[None, :] - a) * e).sum(axis=1) / np.where(den > 0.0, den, 1.0),
                     0.0, 1.0)
        foot = a + tt[:, None] * e
        ends = np.concatenate([foot, a, b])
        ends = ends[np.sqrt(((ends - o[None, :]) ** 2).sum(axis=1)) <= d_s]
        pts.append(ends)
        ids.append(np.full(ends.shape[0], -1, dtype=np.int64))
    if partners is not None and not obstacles.empty:
        xj = np.asarray(partners, dtype=np.float64).reshape(-1, 2)
        rel = xj - o[None, :]
        ln = np.sqrt((rel * rel).sum(axis=1))
        keep = ln > 2.0 * SLAB_INSET
        xj, rel, ln = xj[keep], rel[keep], ln[keep]
        if xj.shape[0]:
            u = rel / ln[:, None]
            if circles.shape[0]:
                cand = np.flatnonzero(np.abs(dist - circles[:, 2]) <= ln.max() + reach)
                if cand.size:
                    p_, i_ = _los_targets_circles(o, u, ln, circles[cand], reach)
                    pts.append(p_)
                    ids.append(cand[i_])
            if segs.shape[0]:
                sn = segs[point_segment_distance(o[None, :], segs[:, 0], segs[:, 1])[0]
                          <= ln.max() + reach]
                if sn.shape[0]:
                    orep = np.repeat(o[None, :], xj.shape[0], axis=0)
                    close = segments_segments_distance(orep, xj, sn[:, 0], sn[:, 1]) <= reach
                    if close.any():
                        p_ = _los_targets_segments(o, u, ln, sn, close)
                        pts.append(p_)
                        ids.append(np.full(p_.shape[0], -1, dtype=np.int64))
    if not pts:
        return np.zeros((0, 2)), np.zeros(0, dtype=np.int64)
    return np.concatenate(pts), np.concatenate(ids).astype(np.int64)


def _targeted_hits(origin: NDArray[np.float64], obstacles: Obstacles, d_s: float,
                   targets: NDArray[np.float64], target_ids: NDArray[np.int64]
                   ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Cast one ray at each target: the first boundary point hit (the target itself unless a
    boundary is met strictly before it), within d_s. Returns hits (P,2), circle ids (P,)."""
    vec = targets - origin[None, :]
    dist = np.sqrt((vec * vec).sum(axis=1))
    ok = dist > 0.0
    vec, dist, ids = vec[ok], dist[ok], target_ids[ok]
    if dist.size == 0:
        return np.zeros((0, 2)), np.zeros(0, dtype=np.int64)
    d = vec / dist[:, None]
    t = np.full(dist.size, np.inf)
    which = np.full(dist.size, -1, dtype=np.int64)
    circles = obstacles.circles
    if circles.shape[0]:
        oc = origin[None, :] - circles[:, :2]
        cd = np.sqrt((oc * oc).sum(axis=1))
        near = np.flatnonzero(np.abs(cd - circles[:, 2]) <= d_s)
        if near.size:
            o_n = oc[near]
            tc = _circle_roots(d @ o_n.T, (o_n * o_n).sum(axis=1) - circles[near, 2] ** 2)
            kk = np.argmin(tc, axis=1)
            t = tc[np.arange(dist.size), kk]
            which = np.where(np.isfinite(t), near[kk], -1)
    if obstacles.segments.shape[0]:
        t, which = _ray_segments(origin, obstacles.segments, d, d_s, t, which)
    # the target is on a boundary: the ray's first hit is at most at the target (this also
    # keeps a target a grazing ray would miss by round-off, e.g. a segment end point)
    own = dist <= t
    t = np.where(own, dist, t)
    which = np.where(own, ids, which)
    hit = t <= d_s                                                         # (9)
    return origin[None, :] + t[hit, None] * d[hit], which[hit]


def _sense(origin: NDArray[np.float64], obstacles: Obstacles, d_s: float, n_rays: int,
           targeted: bool, partners: NDArray[np.float64] | None, reach: float
           ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Detected points (world frame) and their circle ids (-1 = segment): the evenly spaced
    rays in ray order, then the targeted rays."""
    if n_rays > 0:
        t, which = _ray_hits(origin, obstacles, d_s, int(n_rays))
        hit = np.isfinite(t)
        ang = np.flatnonzero(hit) * (2.0 * np.pi / n_rays)
        pts = origin[None, :] + t[hit, None] * np.stack([np.cos(ang), np.sin(ang)], axis=1)
        which = which[hit]
    else:
        pts, which = np.zeros((0, 2)), np.zeros(0, dtype=np.int64)
    if targeted and not obstacles.empty:
        tp, tid = targeted_points(origin, obstacles, d_s, partners, reach)
        if tp.shape[0]:
            hp, hw = _targeted_hits(origin, obstacles, d_s, tp, tid)
            pts = np.concatenate([pts, hp])
            which = np.concatenate([which, hw])
    return pts, which


def ray_cast(origin: NDArray[np.float64], obstacles: Obstacles, d_s: float,
             n_rays: int, *, targeted: bool = False,
             partners: NDArray[np.float64] | None = None,
             reach: float = 0.0) -> NDArray[np.float64]:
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
        Number of evenly spaced rays, at world-frame angles 2 pi k / n_rays, k = 0 ..
        n_rays-1 (starting at angle 0, deterministic); 0 casts none.
    targeted : bool
        Also cast one ray at each point of `targeted_points(origin, obstacles, d_s, partners,
        reach)` (the obstacle points the control law's critical points can be). Each such
        ray returns its first hit, like any other ray: the target itself, or the boundary
        point that occludes it. Off here by default (plain evenly spaced rays); `observe`
        turns it on.
    partners, reach
        See `targeted_points` (only used with ``targeted``).

    Returns
    -------
    NDArray[np.float64], shape (P, 2)
        The first boundary point hit by each ray within d_s: the evenly spaced rays in ray
        order, then the targeted rays in target order; rays that hit nothing give no point.
    """
    origin = np.asarray(origin, dtype=np.float64).reshape(2)
    return _sense(origin, obstacles, d_s, int(n_rays), targeted, partners, reach)[0]


def sensed_row(positions: NDArray[np.float64], i: int, obstacles: Obstacles,
               params: Params) -> NDArray[np.int64]:
    """Return the indices j of S_i (row i of E_s), ascending."""
    x = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    rel = x - x[i]
    cand = np.nonzero(np.linalg.norm(rel, axis=1) <= params.d_s)[0]        # (7)
    cand = cand[cand != i]
    clear = _segments_clearance(np.repeat(x[i][None], cand.size, axis=0), x[cand],
                                obstacles) >= params.d_l - LOS_ROUNDOFF    # (8)
    return cand[clear]


def los_reach(params: Params) -> float:
    """Distance from L_ij [m] within which obstacles get LOS-targeted rays: max(d_o, d_lr).

    Points farther than d_o from L_ij are not needed by the proof of Theorem 2, 4) (and
    never bind (48) since u_max <= d_o - d_l); up to d_lr they still shape Psi_los (29)."""
    return max(params.d_o, params.d_lr)


def observe_from(positions: NDArray[np.float64], yaws: NDArray[np.float64], i: int,
                 sensed: NDArray[np.int64], obstacles: Obstacles, params: Params,
                 n_rays: int, circles: bool = False, targeted: bool = True
                 ) -> LocalObservation:
    """Return robot i's observation given S_i = ``sensed`` (world indices, ascending).

    The one place that builds a `LocalObservation` from the world: `observe_indexed` (with
    `sensed_row`) and the batch simulator (with rows of `sensing_graph`) both call it. The
    targeted rays aim at `targeted_points` with partners = the sensed robots within d_n
    (the candidates of N_i; only N_i links can be preserved) and reach = `los_reach`.
    """
    x = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    yaw = float(np.asarray(yaws, dtype=np.float64).reshape(-1)[i])
    rot_t = rotation(yaw)            # body -> world; row vectors times R give world -> body
    idx = np.asarray(sensed, dtype=np.int64)
    rel = x[idx] - x[i]
    robots = rel @ rot_t                                                   # x_ji, body frame
    partners = None
    if targeted and idx.size:
        # a hair beyond d_n, so round-off in the body-frame norm cannot drop a neighbour
        lim = params.d_n * (1.0 + 1e-9)
        partners = x[idx[(rel * rel).sum(axis=1) <= lim * lim]]
    pts_w, which = _sense(x[i], obstacles, params.d_s, int(n_rays), targeted, partners,
                          los_reach(params))
    pts = (pts_w - x[i]) @ rot_t
    if circles and obstacles.circles.shape[0]:
        ids = np.unique(which[which >= 0])
        c = obstacles.circles[ids]
        circ = np.column_stack([(c[:, :2] - x[i]) @ rot_t, c[:, 2]])
    else:
        circ = np.zeros((0, 3))
    return LocalObservation(robots=robots, obstacle_points=pts, obstacle_circles=circ)


def observe_indexed(positions: NDArray[np.float64], yaws: NDArray[np.float64], i: int,
                    obstacles: Obstacles, params: Params, n_rays: int,
                    circles: bool = False, targeted: bool = True
                    ) -> tuple[LocalObservation, NDArray[np.int64]]:
    """Return `observe(...)` and the world indices of its ``robots`` rows (for analysis only)."""
    x = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    idx = sensed_row(x, i, obstacles, params)
    return observe_from(x, yaws, i, idx, obstacles, params, n_rays, circles, targeted), idx


def observe(positions: NDArray[np.float64], yaws: NDArray[np.float64], i: int,
            obstacles: Obstacles, params: Params, n_rays: int,
            circles: bool = False, targeted: bool = True) -> LocalObservation:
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
        Uses d_s, d_l, d_n, d_o, d_lr.
    n_rays : int
        Evenly spaced rays of `ray_cast` (world-frame angles 2 pi k / n_rays).
    circles : bool
        If True, ``obstacle_circles`` lists every circle hit by at least one ray (evenly
        spaced or targeted) (body-frame centre, radius); otherwise it is empty (0, 3).
    targeted : bool
        Default True: add the targeted rays of `ray_cast` (`targeted_points` with the sensed
        robots within d_n as partners, reach `los_reach`), so that the exact nearest
        obstacle point (28) and, for every candidate link, the exact obstacle point of D_ij
        closest to the line of L_ij on each side ((29), (45)-(46)) are in O_i (or the point
        occluding them, which is then at least as critical). False: evenly spaced rays only.

    Returns
    -------
    LocalObservation
        ``robots`` = x_ji for j in S_i (ascending world index), ``obstacle_points`` = the ray
        hits O_i (evenly spaced rays in ray order, then targeted rays), both [m; body frame of
        robot i].
    """
    return observe_indexed(positions, yaws, i, obstacles, params, n_rays, circles,
                           targeted)[0]
