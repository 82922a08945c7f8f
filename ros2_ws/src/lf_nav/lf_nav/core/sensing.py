"""Sensing model of the paper, (7)-(12): who sees whom, and the ray cast of O_i.

- Robot i senses robot j (x_ji (6), j in S_i) iff ||x_i - x_j|| <= d_s (7) and every point of
  the segment L_ij (5) keeps a clearance >= d_l from every obstacle point (8) (less
  `LOS_ROUNDOFF` of floating-point allowance): `sensed_pair`, E_s.
- E_n (11) keeps the E_s edges with ||x_i - x_j|| <= d_n; N_i (12) are i's E_n neighbours.
- Robot i detects an obstacle point x_o iff ||x_o - x_i|| <= d_s (9) and no obstacle point is
  closer on the ray from x_i through x_o (10); `ray_cast` samples this set O_i with rays:
  evenly spaced ones, plus (``targeted=True``) rays aimed at `targeted_points`, the points the
  control law's critical points (28), (29), (46) can be (docs/CONTROL_LAW.md, "Sensing").

Obstacles are circles and segments (polygon edges are passed as segments) in the world frame;
the obstacle set O of (3) is their boundary, so distances are to the boundary (a point inside
a circle is at distance r - ||p - c|| from it). The kernels work in the world frame except
`observe_kernel`, which returns robot i's body-frame view.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ._jit import INF, inline, kernel
from .geometry import (ROUNDOFF, as_points, point_segment_dist, segment_circle_dist,
                       segment_segment_dist, within_d_n)
from .observation import LocalObservation
from .params import Params

__all__ = [
    "Obstacles", "point_obstacle_distance", "segment_obstacle_distance",
    "segments_obstacle_distance", "sensing_graph", "neighbor_graph", "ray_cast",
    "targeted_points", "los_reach", "observe", "observe_from", "observe_indexed",
    "sensed_row", "ray_table", "SLAB_INSET", "LOS_ROUNDOFF",
]

#: Round-off allowance [m] of the line-of-sight test (8). The bound (48) is exact, so a kept
#: link can end a step at clearance d_l to the last bit (measured: d_l - 7e-17 m); without this
#: allowance such a link would drop out of E_s and G_n could split for one step.
LOS_ROUNDOFF = ROUNDOFF

#: The slab D_ij (16) is open; LOS targets are taken in the closed slab shrunk by this much
#: [m] at both ends, so they lie strictly inside D_ij (see `targeted_points`).
SLAB_INSET = 1e-9


def _as_array(value: object, shape_tail: tuple[int, ...], name: str) -> NDArray[np.float64]:
    arr = np.ascontiguousarray(value, dtype=np.float64)   # C layout for the kernels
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


# ---------------------------------------------------------------------------------------------
# distances to the obstacle boundaries, (3) and (8)

@kernel
def points_clearance(points: np.ndarray, circles: np.ndarray, segs: np.ndarray) -> np.ndarray:
    """Distance (n,) of each point to the nearest obstacle boundary, (3) (inf: none)."""
    out = np.full(points.shape[0], INF)
    for i in range(points.shape[0]):
        px, py = points[i, 0], points[i, 1]
        d = INF
        for c in range(circles.shape[0]):
            d = min(d, abs(math.sqrt((px - circles[c, 0]) ** 2 + (py - circles[c, 1]) ** 2)
                           - circles[c, 2]))
        for s in range(segs.shape[0]):
            d = min(d, point_segment_dist(px, py, segs[s, 0, 0], segs[s, 0, 1], segs[s, 1, 0],
                                          segs[s, 1, 1]))
        out[i] = d
    return out

@kernel
def segment_clearance(px: float, py: float, qx: float, qy: float, circles: np.ndarray,
                      segs: np.ndarray) -> float:
    """Distance of the segment L(p, q) to the nearest obstacle boundary [m], (8) (inf: none)."""
    d = INF
    for c in range(circles.shape[0]):
        d = min(d, segment_circle_dist(px, py, qx, qy, circles[c, 0], circles[c, 1],
                                       circles[c, 2]))
    for s in range(segs.shape[0]):
        d = min(d, segment_segment_dist(px, py, qx, qy, segs[s, 0, 0], segs[s, 0, 1],
                                        segs[s, 1, 0], segs[s, 1, 1]))
    return d

@kernel
def segments_clearance(p: np.ndarray, q: np.ndarray, circles: np.ndarray, segs: np.ndarray
                       ) -> np.ndarray:
    """Distance (K,) of each segment L(p_k, q_k) to the nearest obstacle boundary, (8)."""
    out = np.full(p.shape[0], INF)
    for k in range(p.shape[0]):
        out[k] = segment_clearance(p[k, 0], p[k, 1], q[k, 0], q[k, 1], circles, segs)
    return out

# ---------------------------------------------------------------------------------------------
# E_s (7)-(8)

@kernel
def sensed_pair(x: np.ndarray, i: int, j: int, circles: np.ndarray, segs: np.ndarray,
                d_s: float, d_l: float) -> bool:
    """(i, j) in E_s: ||x_i - x_j|| <= d_s (7) and L_ij clear of the obstacles by
    d_l - `LOS_ROUNDOFF` (8)."""
    dx, dy = x[j, 0] - x[i, 0], x[j, 1] - x[i, 1]
    return (math.sqrt(dx * dx + dy * dy) <= d_s                                       # (7)
            and segment_clearance(x[i, 0], x[i, 1], x[j, 0], x[j, 1], circles,
                                  segs) >= d_l - LOS_ROUNDOFF)                        # (8)


@kernel
def sensing_edges(x: np.ndarray, circles: np.ndarray, segs: np.ndarray, d_s: float, d_l: float
                  ) -> np.ndarray:
    """E_s (N, N) bool, symmetric, by `sensed_pair` for every pair i < j."""
    n = x.shape[0]
    e_s = np.zeros((n, n), dtype=np.bool_)
    for i in range(n):
        for j in range(i + 1, n):
            if sensed_pair(x, i, j, circles, segs, d_s, d_l):
                e_s[i, j] = True
                e_s[j, i] = True
    return e_s


@kernel
def sensed_indices(x: np.ndarray, i: int, circles: np.ndarray, segs: np.ndarray, d_s: float,
                   d_l: float) -> np.ndarray:
    """S_i: the indices j != i (ascending) with `sensed_pair` (row i of E_s)."""
    out = np.empty(x.shape[0], dtype=np.int64)
    n = 0
    for j in range(x.shape[0]):
        if j != i and sensed_pair(x, min(i, j), max(i, j), circles, segs, d_s, d_l):
            out[n] = j
            n += 1
    return out[:n]


# ---------------------------------------------------------------------------------------------
# the ray cast (9)-(10)

@inline
def _circle_root(b: float, cc: float) -> float:
    """First boundary hit t >= 0 of a unit ray with b = d.(o - c), cc = ||o - c||^2 - r^2."""
    disc = b * b - cc
    if disc < 0.0:
        return INF
    sq = math.sqrt(disc)
    t1 = -b - sq
    if t1 >= 0.0:
        return t1
    t2 = -b + sq
    if t2 >= 0.0:
        return t2
    return INF

@inline
def _ray_segment_root(ox: float, oy: float, dx: float, dy: float, ax: float, ay: float,
                      ex: float, ey: float) -> float:
    """Ray o + t d meets the segment a + s e, s in [0, 1], at t >= 0 (inf if not)."""
    den = dx * ey - dy * ex                                     # cross(d, e)
    if den == 0.0:
        return INF
    wx, wy = ax - ox, ay - oy
    ts = (wx * ey - wy * ex) / den                              # cross(w, e) / cross(d, e)
    ss = (wx * dy - wy * dx) / den                              # cross(w, d) / cross(d, e)
    if ts >= 0.0 and ss >= 0.0 and ss <= 1.0:
        return ts
    return INF

@kernel
def ray_directions(n_rays: int) -> np.ndarray:
    """Unit directions (R, 2) of the evenly spaced rays, world angles 2 pi k / n_rays."""
    step = 2.0 * np.pi / n_rays
    d = np.empty((n_rays, 2))
    for k in range(n_rays):
        ang = k * step
        d[k, 0] = math.cos(ang)
        d[k, 1] = math.sin(ang)
    return d


@kernel
def ray_hits(ox: float, oy: float, circles: np.ndarray, segs: np.ndarray, d_s: float,
             dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First hit of each evenly spaced ray (rows of ``dirs``, `ray_directions`), (9)-(10).

    Returns t (R,) (inf = no boundary within d_s) and the circle index hit (R,) (-1 = segment
    or none). Circles whose boundary is within d_s: from outside, only the rays within
    asin(r / dist) of the centre direction (plus one ray of margin); from inside, every ray.
    Then the segments within d_s. A later primitive replaces the hit only if strictly nearer.
    """
    n_rays = dirs.shape[0]
    step = 2.0 * np.pi / n_rays
    t = np.full(n_rays, INF)
    which = np.full(n_rays, -1, dtype=np.int64)
    n_c = circles.shape[0]
    for pass_inside in range(2):                    # outside circles first, then inside ones
        for c in range(n_c):
            ocx, ocy = ox - circles[c, 0], oy - circles[c, 1]
            dist = math.sqrt(ocx * ocx + ocy * ocy)
            r = circles[c, 2]
            if not abs(dist - r) <= d_s:                                    # boundary in range
                continue
            cc = (ocx * ocx + ocy * ocy) - r * r
            if dist > r:
                if pass_inside:
                    continue
                half = math.asin(min(r / dist, 1.0))
                theta = math.atan2(-ocy, -ocx)
                k_lo = int(math.floor((theta - half) / step)) - 1
                k_hi = int(math.ceil((theta + half) / step)) + 1
                count = min(k_hi - k_lo + 1, n_rays)
                near = dist - r - 1e-9           # no hit of this circle is nearer than this
                for j in range(count):
                    k = (k_lo + j) % n_rays
                    if t[k] <= near:             # an earlier hit is nearer: it stays
                        continue
                    tk = _circle_root(dirs[k, 0] * ocx + dirs[k, 1] * ocy, cc)
                    if tk < t[k]:
                        t[k] = tk
                        which[k] = c
            elif pass_inside:
                for k in range(n_rays):
                    tk = _circle_root(dirs[k, 0] * ocx + dirs[k, 1] * ocy, cc)
                    if tk < t[k]:
                        t[k] = tk
                        which[k] = c
    for s in range(segs.shape[0]):
        ax, ay, bx, by = segs[s, 0, 0], segs[s, 0, 1], segs[s, 1, 0], segs[s, 1, 1]
        if not point_segment_dist(ox, oy, ax, ay, bx, by) <= d_s:
            continue
        ex, ey = bx - ax, by - ay
        for k in range(n_rays):
            ts = _ray_segment_root(ox, oy, dirs[k, 0], dirs[k, 1], ax, ay, ex, ey)
            if ts < t[k]:
                t[k] = ts
                which[k] = -1
    for k in range(n_rays):
        if not t[k] <= d_s:                                                 # (9)
            t[k] = INF
    return t, which


@kernel
def targeted_hits(ox: float, oy: float, circles: np.ndarray, segs: np.ndarray, d_s: float,
                  targets: np.ndarray, target_ids: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Cast one ray at each target: its first boundary hit within d_s, (9)-(10).

    The hit is the target itself unless a boundary is met strictly before it (a target is
    on a boundary, so this also keeps a target a grazing ray would miss by round-off).
    Returns hits (P, 2) and circle ids (P,) (-1 = segment).
    """
    n_t = targets.shape[0]
    n_c, n_s = circles.shape[0], segs.shape[0]
    near_c = np.empty(n_c, dtype=np.bool_)
    for c in range(n_c):
        ocx, ocy = ox - circles[c, 0], oy - circles[c, 1]
        near_c[c] = abs(math.sqrt(ocx * ocx + ocy * ocy) - circles[c, 2]) <= d_s
    near_s = np.empty(n_s, dtype=np.bool_)
    for s in range(n_s):
        near_s[s] = point_segment_dist(ox, oy, segs[s, 0, 0], segs[s, 0, 1], segs[s, 1, 0],
                                       segs[s, 1, 1]) <= d_s
    hits = np.empty((n_t, 2))
    ids = np.empty(n_t, dtype=np.int64)
    n = 0
    for p in range(n_t):
        vx, vy = targets[p, 0] - ox, targets[p, 1] - oy
        dist = math.sqrt(vx * vx + vy * vy)
        if not dist > 0.0:
            continue
        dx, dy = vx / dist, vy / dist
        t, which = INF, -1
        for c in range(n_c):
            if near_c[c]:
                ocx, ocy = ox - circles[c, 0], oy - circles[c, 1]
                r = circles[c, 2]
                tc = _circle_root(dx * ocx + dy * ocy, (ocx * ocx + ocy * ocy) - r * r)
                if tc < t:
                    t, which = tc, c
        for s in range(n_s):
            if near_s[s]:
                ax, ay = segs[s, 0, 0], segs[s, 0, 1]
                ts = _ray_segment_root(ox, oy, dx, dy, ax, ay, segs[s, 1, 0] - ax,
                                       segs[s, 1, 1] - ay)
                if ts < t:
                    t, which = ts, -1
        if dist <= t:
            t, which = dist, target_ids[p]
        if t <= d_s:                                                        # (9)
            hits[n, 0] = ox + t * dx
            hits[n, 1] = oy + t * dy
            ids[n] = which
            n += 1
    return hits[:n], ids[:n]

@kernel
def _critical_points(ox: float, oy: float, circles: np.ndarray, segs: np.ndarray, d_s: float,
                     partners: np.ndarray, reach: float) -> tuple[np.ndarray, np.ndarray]:
    """The boundary points the critical points (28), (29), (46) can be; see
    `sensing.targeted_points` (a), (b) for the rules. ``partners`` (m, 2), m = 0 for none.

    Order: (a) circle nearest points, segment feet, segment first ends, segment second ends;
    (b) per side (+ then -) the circle points of every close (partner, circle) pair, then the
    clipped segment ends (all first clip ends, then all second ones). Returns points (K, 2)
    and circle ids (K,) (-1 = segment).
    """
    n_c, n_s, n_p = circles.shape[0], segs.shape[0], partners.shape[0]
    cap = n_c + 3 * n_s + 2 * n_p * (n_c + n_s)
    pts = np.empty((cap, 2))
    ids = np.empty(cap, dtype=np.int64)
    n = 0
    # (a) nearest point of each circle within d_s
    cdist = np.empty(n_c)
    for c in range(n_c):
        ocx, ocy = ox - circles[c, 0], oy - circles[c, 1]
        dist = math.sqrt(ocx * ocx + ocy * ocy)
        cdist[c] = dist
        if abs(dist - circles[c, 2]) <= d_s and dist > 0.0:
            f = circles[c, 2] / dist
            pts[n, 0] = circles[c, 0] + f * ocx
            pts[n, 1] = circles[c, 1] + f * ocy
            ids[n] = c
            n += 1
    # (a) each segment's foot, then its end points, within d_s
    for part in range(3):
        for s in range(n_s):
            ax, ay, bx, by = segs[s, 0, 0], segs[s, 0, 1], segs[s, 1, 0], segs[s, 1, 1]
            if part == 0:
                ex, ey = bx - ax, by - ay
                den = ex * ex + ey * ey
                tt = ((ox - ax) * ex + (oy - ay) * ey) / (den if den > 0.0 else 1.0)
                tt = min(max(tt, 0.0), 1.0)
                px, py = ax + tt * ex, ay + tt * ey
            elif part == 1:
                px, py = ax, ay
            else:
                px, py = bx, by
            if math.sqrt((px - ox) ** 2 + (py - oy) ** 2) <= d_s:
                pts[n, 0], pts[n, 1] = px, py
                ids[n] = -1
                n += 1
    if n_p == 0 or n_c + n_s == 0:
        return pts[:n], ids[:n]
    # (b) partners x_j: unit u = x_ji / ||x_ji||, normal H u
    ux, uy, ln = np.empty(n_p), np.empty(n_p), np.empty(n_p)
    xjx, xjy = np.empty(n_p), np.empty(n_p)
    m = 0
    ln_max = -INF
    for j in range(n_p):
        rx, ry = partners[j, 0] - ox, partners[j, 1] - oy
        lj = math.sqrt(rx * rx + ry * ry)
        if lj > 2.0 * SLAB_INSET:
            ux[m], uy[m], ln[m] = rx / lj, ry / lj, lj
            xjx[m], xjy[m] = partners[j, 0], partners[j, 1]
            ln_max = max(ln_max, lj)
            m += 1
    if m == 0:
        return pts[:n], ids[:n]
    lo = SLAB_INSET
    # circles: per (partner, circle) pair with the boundary within reach of L_ij, per side,
    # the circle point in the inset slab closest to the line
    cq = np.empty(6)
    cp = np.empty(6)
    cv = np.empty(6, dtype=np.bool_)
    # one pass for both sides: the + side's points go to pts, the - side's to neg, appended
    # after them (the order is + side for every (partner, circle), then - side)
    neg = np.empty((m * n_c, 2))
    neg_id = np.empty(m * n_c, dtype=np.int64)
    n_neg = 0
    for j in range(m):
        nx, ny = -uy[j], ux[j]
        hi = ln[j] - SLAB_INSET
        for c in range(n_c):
            r = circles[c, 2]
            if not abs(cdist[c] - r) <= ln_max + reach:
                continue
            relx, rely = circles[c, 0] - ox, circles[c, 1] - oy
            q = relx * ux[j] + rely * uy[j]                     # proj of the centre
            pp = relx * nx + rely * ny                          # perp of the centre
            if abs(pp) - r > reach or -q - r > reach or (q - ln[j]) - r > reach:
                continue                                        # dseg - r > reach below
            dseg = math.hypot(q - min(max(q, 0.0), ln[j]), pp)
            dmax = max(math.hypot(q, pp), math.hypot(q - ln[j], pp))
            if dseg >= r:
                gap = dseg - r
            elif dmax <= r:
                gap = r - dmax
            else:
                gap = 0.0
            if not gap <= reach:
                continue
            in_slab = q >= lo and q <= hi
            w2lo, w2hi = r * r - (lo - q) ** 2, r * r - (hi - q) ** 2
            wlo, whi = math.sqrt(max(w2lo, 0.0)), math.sqrt(max(w2hi, 0.0))
            cq[0], cq[1], cq[2], cq[3], cq[4], cq[5] = q, q, lo, lo, hi, hi
            cp[0], cp[1] = pp - r, pp + r
            cp[2], cp[3] = pp + wlo, pp - wlo
            cp[4], cp[5] = pp + whi, pp - whi
            ok = hi >= lo
            cv[0] = cv[1] = in_slab and ok
            cv[2] = cv[3] = w2lo >= 0.0 and ok
            cv[4] = cv[5] = w2hi >= 0.0 and ok
            for side in (1.0, -1.0):
                best, kb = INF, -1
                for k in range(6):
                    if cv[k] and side * cp[k] > 0.0 and side * cp[k] < best:
                        best, kb = side * cp[k], k
                if kb >= 0:
                    px = (ox + cq[kb] * ux[j]) + cp[kb] * nx
                    py = (oy + cq[kb] * uy[j]) + cp[kb] * ny
                    if side > 0.0:
                        pts[n, 0], pts[n, 1] = px, py
                        ids[n] = c
                        n += 1
                    else:
                        neg[n_neg, 0], neg[n_neg, 1] = px, py
                        neg_id[n_neg] = c
                        n_neg += 1
    for k in range(n_neg):
        pts[n, 0], pts[n, 1] = neg[k, 0], neg[k, 1]
        ids[n] = neg_id[k]
        n += 1
    # segments within reach of L_ij: the end(s) of the segment clipped to the inset slab
    # that are closest to the line (perp is linear along a segment)
    if n_s:
        seg_ok = np.empty(n_s, dtype=np.bool_)
        for s in range(n_s):
            seg_ok[s] = point_segment_dist(ox, oy, segs[s, 0, 0], segs[s, 0, 1], segs[s, 1, 0],
                                           segs[s, 1, 1]) <= ln_max + reach
        for end in range(2):
            for j in range(m):
                nx, ny = -uy[j], ux[j]
                hi = ln[j] - SLAB_INSET
                for s in range(n_s):
                    if not seg_ok[s]:
                        continue
                    ax, ay = segs[s, 0, 0] - ox, segs[s, 0, 1] - oy
                    bx, by = segs[s, 1, 0] - ox, segs[s, 1, 1] - oy
                    qa, qb = ax * ux[j] + ay * uy[j], bx * ux[j] + by * uy[j]
                    pa, pb = ax * nx + ay * ny, bx * nx + by * ny
                    dq = qb - qa
                    if dq == 0.0:
                        t0, t1 = 0.0, 1.0
                        ok = qa >= lo and qa <= hi
                    else:
                        t_lo, t_hi = (lo - qa) / dq, (hi - qa) / dq
                        t0 = max(0.0, min(t_lo, t_hi))
                        t1 = min(1.0, max(t_lo, t_hi))
                        ok = t0 <= t1
                    if not (ok and hi >= lo):
                        continue
                    if not segment_segment_dist(ox, oy, xjx[j], xjy[j], segs[s, 0, 0],
                                                segs[s, 0, 1], segs[s, 1, 0],
                                                segs[s, 1, 1]) <= reach:
                        continue
                    p0, p1 = pa + t0 * (pb - pa), pa + t1 * (pb - pa)
                    same = p0 * p1 > 0.0
                    if end == 0:
                        take, tt = (not same) or abs(p0) <= abs(p1), t0
                    else:
                        take, tt = (not same) or abs(p1) < abs(p0), t1
                    if take:
                        pts[n, 0] = ox + (ax + tt * (bx - ax))
                        pts[n, 1] = oy + (ay + tt * (by - ay))
                        ids[n] = -1
                        n += 1
    return pts[:n], ids[:n]

@kernel
def circle_point_near_segment(px: float, py: float, qx: float, qy: float, cx: float,
                              cy: float, r: float) -> tuple[float, float]:
    """A point of the boundary of the circle (c, r) nearest to L(p, q) [m].

    Segment outside the disc: c + r (s - c) / ||s - c||, s the point of L(p, q) nearest to
    c. Segment crossing the boundary: a crossing point (distance 0). Segment inside the
    disc: the boundary point nearest to the end farther from c."""
    ex, ey = qx - px, qy - py
    den = ex * ex + ey * ey
    t = 0.0
    if den > 0.0:
        t = min(max(((cx - px) * ex + (cy - py) * ey) / den, 0.0), 1.0)
    sx, sy = px + t * ex, py + t * ey
    dmin = math.sqrt((sx - cx) ** 2 + (sy - cy) ** 2)
    if dmin >= r:
        if dmin == 0.0:
            return cx + r, cy
        return cx + r * (sx - cx) / dmin, cy + r * (sy - cy) / dmin
    dp = math.sqrt((px - cx) ** 2 + (py - cy) ** 2)
    dq = math.sqrt((qx - cx) ** 2 + (qy - cy) ** 2)
    if max(dp, dq) <= r:
        fx, fy, df = (px, py, dp) if dp >= dq else (qx, qy, dq)
        if df == 0.0:
            return cx + r, cy
        return cx + r * (fx - cx) / df, cy + r * (fy - cy) / df
    # |p + t e - c|^2 = r^2: a root in [0, 1] exists (one end inside, one outside)
    b = ex * (px - cx) + ey * (py - cy)
    cc = dp * dp - r * r
    disc = math.sqrt(max(b * b - den * cc, 0.0))
    t1 = (-b - disc) / den
    if not (t1 >= 0.0 and t1 <= 1.0):
        t1 = (-b + disc) / den
    return px + t1 * ex, py + t1 * ey

@kernel
def segment_point_near_segment(px: float, py: float, qx: float, qy: float, ax: float,
                               ay: float, bx: float, by: float) -> tuple[float, float]:
    """A point of the segment L(a, b) nearest to L(p, q) [m]: their crossing, else the
    nearest of a, b and the feet of p and q on L(a, b)."""
    pqx, pqy = qx - px, qy - py
    bax, bay = bx - ax, by - ay
    o1 = pqx * (ay - py) - pqy * (ax - px)
    o2 = pqx * (by - py) - pqy * (bx - px)
    o3 = bax * (py - ay) - bay * (px - ax)
    o4 = bax * (qy - ay) - bay * (qx - ax)
    if o1 * o2 <= 0.0 and o3 * o4 <= 0.0 and o1 != o2:
        s = o1 / (o1 - o2)                                  # along L(a, b)
        return ax + s * bax, ay + s * bay
    best = point_segment_dist(ax, ay, px, py, qx, qy)
    rx, ry = ax, ay
    d = point_segment_dist(bx, by, px, py, qx, qy)
    if d < best:
        best, rx, ry = d, bx, by
    den = bax * bax + bay * bay
    for k in range(2):
        ux, uy = (px, py) if k == 0 else (qx, qy)
        t = 0.0
        if den > 0.0:
            t = min(max(((ux - ax) * bax + (uy - ay) * bay) / den, 0.0), 1.0)
        fx, fy = ax + t * bax, ay + t * bay
        d = point_segment_dist(fx, fy, px, py, qx, qy)
        if d < best:
            best, rx, ry = d, fx, fy
    return rx, ry

@kernel
def blocker_points(circles: np.ndarray, segs: np.ndarray, partners: np.ndarray,
                   pair_len: float, reach: float) -> tuple[np.ndarray, np.ndarray]:
    """For every pair (j, m) of ``partners`` (m, 2) with ||x_jm|| <= pair_len, and every
    circle/segment closer than ``reach`` to L_jm: its boundary point nearest to L_jm [m;
    world frame], with its circle id (-1 = segment). A ray at such a point returns it or its
    occluder, a detected point within ``reach`` of co{x_i, x_j, x_m} (the occlusion-sound
    (19), see `deactivated`)."""
    n_p, n_c, n_s = partners.shape[0], circles.shape[0], segs.shape[0]
    cap = (n_p * (n_p - 1)) // 2 * (n_c + n_s)
    pts = np.empty((cap, 2))
    ids = np.empty(cap, dtype=np.int64)
    n = 0
    lim2 = pair_len * pair_len
    for a in range(n_p):
        px, py = partners[a, 0], partners[a, 1]
        for b in range(a + 1, n_p):
            qx, qy = partners[b, 0], partners[b, 1]
            if not (px - qx) ** 2 + (py - qy) ** 2 <= lim2:
                continue
            lo_x, hi_x, lo_y, hi_y = min(px, qx), max(px, qx), min(py, qy), max(py, qy)
            for c in range(n_c):
                cx, cy, rb = circles[c, 0], circles[c, 1], circles[c, 2] + reach + 1e-9
                if cx < lo_x - rb or cx > hi_x + rb or cy < lo_y - rb or cy > hi_y + rb:
                    continue                                    # farther than reach from L
                if segment_circle_dist(px, py, qx, qy, circles[c, 0], circles[c, 1],
                                       circles[c, 2]) < reach:
                    pts[n, 0], pts[n, 1] = circle_point_near_segment(
                        px, py, qx, qy, circles[c, 0], circles[c, 1], circles[c, 2])
                    ids[n] = c
                    n += 1
            for s in range(n_s):
                ax, ay, bx, by = segs[s, 0, 0], segs[s, 0, 1], segs[s, 1, 0], segs[s, 1, 1]
                if segment_segment_dist(px, py, qx, qy, ax, ay, bx, by) < reach:
                    pts[n, 0], pts[n, 1] = segment_point_near_segment(px, py, qx, qy, ax, ay,
                                                                      bx, by)
                    ids[n] = -1
                    n += 1
    return pts[:n], ids[:n]

@kernel
def targeted_points_kernel(ox: float, oy: float, circles: np.ndarray, segs: np.ndarray,
                           d_s: float, partners: np.ndarray, reach: float, pair_len: float,
                           pair_reach: float) -> tuple[np.ndarray, np.ndarray]:
    """`_critical_points` (a), (b), then `blocker_points` (c) of the partner pairs; see
    `targeted_points`. Returns points (K, 2) and circle ids (K,) (-1 = segment)."""
    tp, tid = _critical_points(ox, oy, circles, segs, d_s, partners, reach)
    if partners.shape[0] < 2 or not pair_len > 0.0:
        return tp, tid
    bp, bid = blocker_points(circles, segs, partners, pair_len, pair_reach)
    pts = np.empty((tp.shape[0] + bp.shape[0], 2))
    ids = np.empty(tp.shape[0] + bp.shape[0], dtype=np.int64)
    pts[:tp.shape[0]] = tp
    pts[tp.shape[0]:] = bp
    ids[:tp.shape[0]] = tid
    ids[tp.shape[0]:] = bid
    return pts, ids


@kernel
def sense(ox: float, oy: float, circles: np.ndarray, segs: np.ndarray, d_s: float,
          dirs: np.ndarray, targeted: bool, partners: np.ndarray, reach: float,
          pair_len: float, pair_reach: float) -> tuple[np.ndarray, np.ndarray]:
    """Detected points O_i (P, 2) [m; world frame] and their circle ids (P,) (-1 = segment),
    (9)-(10): the evenly spaced rays ``dirs`` in ray order (`ray_hits`), then, with
    ``targeted``, one ray at each of the `targeted_points_kernel` (`targeted_hits`)."""
    t, which = ray_hits(ox, oy, circles, segs, d_s, dirs)
    if targeted and circles.shape[0] + segs.shape[0] > 0:
        tp, tid = targeted_points_kernel(ox, oy, circles, segs, d_s, partners, reach,
                                         pair_len, pair_reach)
        hp, hw = targeted_hits(ox, oy, circles, segs, d_s, tp, tid)
    else:
        hp, hw = np.zeros((0, 2)), np.zeros(0, dtype=np.int64)
    n_hit = 0
    for k in range(t.shape[0]):
        n_hit += t[k] < INF
    pts = np.empty((n_hit + hp.shape[0], 2))
    ids = np.empty(n_hit + hp.shape[0], dtype=np.int64)
    n = 0
    for k in range(t.shape[0]):
        if t[k] < INF:
            pts[n, 0], pts[n, 1] = ox + t[k] * dirs[k, 0], oy + t[k] * dirs[k, 1]
            ids[n] = which[k]
            n += 1
    for k in range(hp.shape[0]):
        pts[n, 0], pts[n, 1] = hp[k, 0], hp[k, 1]
        ids[n] = hw[k]
        n += 1
    return pts, ids


@kernel
def observe_kernel(x: np.ndarray, i: int, sensed: np.ndarray, yaw: float, circles: np.ndarray,
                   segs: np.ndarray, dirs: np.ndarray, with_circles: bool, targeted: bool,
                   prm: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Robot i's local view (Remark 1) given S_i = ``sensed``: x_ji (n, 2), O_i (P, 2) and the
    circles hit by any ray (c, 3) (with ``with_circles``), all [m; body frame of robot i];
    see `observe_from`. Body = R(-yaw) (world - x_i). The targeted rays include
    `blocker_points` for the pairs of partners within d_n of each other, reach d_l."""
    p = prm[0]
    c, s = math.cos(yaw), math.sin(yaw)
    xi, yi = x[i, 0], x[i, 1]
    n = sensed.shape[0]
    robots = np.empty((n, 2))
    # a hair beyond d_n, so round-off in the body-frame norm cannot drop a neighbour
    lim = p.d_n * (1.0 + 1e-9)
    n_near = 0
    partners = np.empty((n if targeted else 0, 2))
    for k in range(n):
        rx, ry = x[sensed[k], 0] - xi, x[sensed[k], 1] - yi
        robots[k, 0], robots[k, 1] = rx * c + ry * s, rx * -s + ry * c
        if targeted and rx * rx + ry * ry <= lim * lim:
            partners[n_near, 0], partners[n_near, 1] = x[sensed[k], 0], x[sensed[k], 1]
            n_near += 1
    pts_w, which = sense(xi, yi, circles, segs, p.d_s, dirs, targeted, partners[:n_near],
                         p.los_reach, lim, p.d_l)
    pts = np.empty(pts_w.shape)
    for k in range(pts_w.shape[0]):
        rx, ry = pts_w[k, 0] - xi, pts_w[k, 1] - yi
        pts[k, 0], pts[k, 1] = rx * c + ry * s, rx * -s + ry * c
    n_circ = 0
    hit = np.zeros(circles.shape[0] if with_circles else 0, dtype=np.bool_)
    if with_circles:
        for k in range(which.shape[0]):
            if which[k] >= 0 and not hit[which[k]]:
                hit[which[k]] = True
                n_circ += 1
    circ = np.empty((n_circ, 3))
    m = 0
    for k in range(hit.shape[0]):                          # ascending circle index
        if hit[k]:
            rx, ry = circles[k, 0] - xi, circles[k, 1] - yi
            circ[m, 0], circ[m, 1], circ[m, 2] = rx * c + ry * s, rx * -s + ry * c, circles[k, 2]
            m += 1
    return robots, pts, circ


# ---------------------------------------------------------------------------------------------
# the Python entry points

def point_obstacle_distance(points: NDArray[np.float64],
                            obstacles: Obstacles) -> NDArray[np.float64]:
    """Return the exact distance of each point (n,2) to the obstacle boundaries: (n,) [m].

    ``inf`` when there is no obstacle.
    """
    points = as_points(points)
    return points_clearance(points, obstacles.circles, obstacles.segments)


def segments_obstacle_distance(p: NDArray[np.float64], q: NDArray[np.float64],
                               obstacles: Obstacles) -> NDArray[np.float64]:
    """Return the exact distance of each segment L(p_k, q_k), p, q (K, 2), to the obstacles:
    (K,) [m] (``inf`` when there is no obstacle)."""
    return segments_clearance(as_points(p), as_points(q), obstacles.circles,
                              obstacles.segments)


def segment_obstacle_distance(p: NDArray[np.float64], q: NDArray[np.float64],
                              obstacles: Obstacles) -> float:
    """Return the exact distance between the segment L(p, q) (4) and the obstacles [m].

    ``inf`` when there is no obstacle.
    """
    p = np.asarray(p, dtype=np.float64).reshape(1, 2)
    q = np.asarray(q, dtype=np.float64).reshape(1, 2)
    return float(segments_obstacle_distance(p, q, obstacles)[0])


def sensing_graph(positions: NDArray[np.float64], obstacles: Obstacles,
                  params: Params) -> NDArray[np.bool_]:
    """Return E_s as an (N,N) symmetric boolean matrix, (7) and (8) (`sensing_edges`).

    positions (N, 2) [m; world frame]; obstacles in the world frame; uses d_s and d_l.
    """
    return sensing_edges(as_points(positions), obstacles.circles, obstacles.segments,
                         float(params.d_s), float(params.d_l))


def sensed_row(positions: NDArray[np.float64], i: int, obstacles: Obstacles,
               params: Params) -> NDArray[np.int64]:
    """Return the indices j of S_i (row i of E_s), ascending (`sensed_indices`)."""
    return sensed_indices(as_points(positions), int(i), obstacles.circles, obstacles.segments,
                          float(params.d_s), float(params.d_l))


def neighbor_graph(positions: NDArray[np.float64], E_s: NDArray[np.bool_],
                   params: Params) -> NDArray[np.bool_]:
    """Return E_n (11): the E_s edges of length <= d_n, as an (N,N) boolean matrix."""
    x = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    dist = np.linalg.norm(x[:, None, :] - x[None, :, :], axis=-1)
    return np.asarray(E_s, dtype=bool) & within_d_n(dist * dist, params.d_n)


@functools.lru_cache(maxsize=16)
def ray_table(n_rays: int) -> NDArray[np.float64]:
    """The unit directions (n_rays, 2) of the evenly spaced rays (`ray_directions`), computed
    once per count (read-only; n_rays = 0 gives an empty table)."""
    d = ray_directions(int(n_rays)) if n_rays > 0 else np.zeros((0, 2))
    d.setflags(write=False)
    return d


def _partners(partners: NDArray[np.float64] | None) -> NDArray[np.float64]:
    return (np.zeros((0, 2)) if partners is None
            else as_points(partners))


def targeted_points(origin: NDArray[np.float64], obstacles: Obstacles, d_s: float,
                    partners: NDArray[np.float64] | None = None, reach: float = 0.0,
                    pair_len: float = 0.0, pair_reach: float = 0.0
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
    (c) For every pair of partners (x_j, x_m) with ||x_jm|| <= ``pair_len`` and every
        circle/segment closer than ``pair_reach`` to L_jm: its boundary point nearest to L_jm
        (a crossing point if L_jm enters it). The ray at it returns that point or the one
        occluding it, a detected point within ``pair_reach`` of co{x_i, x_j, x_m}: what the
        occlusion-sound test of (19) in `deactivation` needs to see every blocked (j, m)
        (pass pair_len = d_n, pair_reach = d_l). ``pair_len = 0`` (default): none.

    Returns the points (K,2) and, for each, the index of its circle (-1 for a segment).
    Every point lies on an obstacle boundary; whether it is *detected* is decided by casting
    a ray at it (`ray_cast`, `targeted=True`).
    """
    o = np.asarray(origin, dtype=np.float64).reshape(2)
    xj = np.zeros((0, 2)) if obstacles.empty else _partners(partners)
    return targeted_points_kernel(float(o[0]), float(o[1]), obstacles.circles,
                                  obstacles.segments, float(d_s), xj, float(reach),
                                  float(pair_len), float(pair_reach))


def ray_cast(origin: NDArray[np.float64], obstacles: Obstacles, d_s: float,
             n_rays: int, *, targeted: bool = False,
             partners: NDArray[np.float64] | None = None,
             reach: float = 0.0, pair_len: float = 0.0,
             pair_reach: float = 0.0) -> NDArray[np.float64]:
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
        reach, pair_len, pair_reach)` (the obstacle points the control law's critical points
        can be). Each such ray returns its first hit, like any other ray: the target itself,
        or the boundary point that occludes it. Off here by default (plain evenly spaced
        rays); `observe` turns it on.
    partners, reach, pair_len, pair_reach
        See `targeted_points` (only used with ``targeted``).

    Returns
    -------
    NDArray[np.float64], shape (P, 2)
        The first boundary point hit by each ray within d_s: the evenly spaced rays in ray
        order, then the targeted rays in target order; rays that hit nothing give no point.
    """
    o = np.asarray(origin, dtype=np.float64).reshape(2)
    return sense(float(o[0]), float(o[1]), obstacles.circles, obstacles.segments, float(d_s),
                 ray_table(int(n_rays)), bool(targeted), _partners(partners), float(reach),
                 float(pair_len), float(pair_reach))[0]


def los_reach(params: Params) -> float:
    """Distance from L_ij [m] within which obstacles get LOS-targeted rays (`Params.los_reach`)."""
    return params.los_reach


def observe_from(positions: NDArray[np.float64], yaws: NDArray[np.float64], i: int,
                 sensed: NDArray[np.int64], obstacles: Obstacles, params: Params,
                 n_rays: int, circles: bool = False, targeted: bool = True
                 ) -> LocalObservation:
    """Return robot i's observation given S_i = ``sensed`` (world indices, ascending).

    The one place that builds a `LocalObservation` from the world (`observe_kernel`; the
    batch simulator runs the same kernel). The targeted rays aim at `targeted_points` with
    partners = the sensed robots within d_n (the candidates of N_i; only N_i links can be
    preserved), reach = `los_reach`, and pair_len = d_n, pair_reach = d_l (the blockers of
    every candidate (j, m) of (19)).
    """
    x = as_points(positions)
    yaw = float(np.asarray(yaws, dtype=np.float64).reshape(-1)[i])
    idx = np.ascontiguousarray(sensed, dtype=np.int64).reshape(-1)
    robots, pts, circ = observe_kernel(x, int(i), idx, yaw, obstacles.circles,
                                       obstacles.segments, ray_table(int(n_rays)),
                                       bool(circles), bool(targeted), params.kernel)
    return LocalObservation(robots=robots, obstacle_points=pts, obstacle_circles=circ)


def observe_indexed(positions: NDArray[np.float64], yaws: NDArray[np.float64], i: int,
                    obstacles: Obstacles, params: Params, n_rays: int,
                    circles: bool = False, targeted: bool = True
                    ) -> tuple[LocalObservation, NDArray[np.int64]]:
    """Return `observe(...)` and the world indices of its ``robots`` rows (for analysis only)."""
    x = as_points(positions)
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
        robots within d_n as partners, reach `los_reach`, pair_len d_n, pair_reach d_l), so
        that the exact nearest obstacle point (28) and, for every candidate link, the exact
        obstacle point of D_ij closest to the line of L_ij on each side ((29), (45)-(46)) are
        in O_i (or the point occluding them, which is then at least as critical), and every
        obstacle within d_l of a candidate L_jm of (19) has its point or its occluder in O_i.
        False: evenly spaced rays only.

    Returns
    -------
    LocalObservation
        ``robots`` = x_ji for j in S_i (ascending world index), ``obstacle_points`` = the ray
        hits O_i (evenly spaced rays in ray order, then targeted rays), both [m; body frame of
        robot i].
    """
    return observe_indexed(positions, yaws, i, obstacles, params, n_rays, circles,
                           targeted)[0]
