"""Compiled inner loops of the core (numba ``@njit(cache=True)``, float64, no ROS).

The equation modules (`sensing`, `deactivation`, `potentials`, `bounds`) keep the public
functions, their signatures, units and docstrings; the loops that ran as many small numpy calls
per robot-step run here instead, one compiled call each. Each kernel is the numpy code it
replaced written as scalar loops, operation for operation in the same order (so the results
agree to round-off: BLAS matmuls may fuse multiply-adds differently), with the paper's equation
numbers beside the code. ``tests/test_core_kernels.py`` checks them against brute-force
computations written in the test.

Frames: the sensing kernels work in the world frame [m], the controller kernels in robot i's
body frame (x_i = 0) [m]. ``error_model="numpy"``: a division by zero gives inf/nan as in the
numpy code (the callers check finiteness), not an exception.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: The slab D_ij (16) is open; LOS targets are taken in the closed slab shrunk by this much
#: [m] at both ends, so they lie strictly inside D_ij (re-exported by `sensing`).
SLAB_INSET = 1e-9

_INF = math.inf


# ---------------------------------------------------------------------------------------------
# planar distances (2), (3), (4): the scalar forms of `geometry.point_segment_distance` & co.

@njit(cache=True, inline="always", error_model="numpy")
def point_segment_dist(px: float, py: float, ax: float, ay: float, bx: float, by: float
                       ) -> float:
    """Distance of the point p to the segment L(a, b) [m] (as `point_segment_distance`)."""
    abx, aby = bx - ax, by - ay
    apx, apy = px - ax, py - ay
    den = abx * abx + aby * aby
    t = 0.0
    if den > 0.0:
        t = min(max((apx * abx + apy * aby) / den, 0.0), 1.0)
    dx, dy = apx - t * abx, apy - t * aby
    return math.sqrt(dx * dx + dy * dy)


@njit(cache=True, inline="always", error_model="numpy")
def segment_segment_dist(px: float, py: float, qx: float, qy: float, ax: float, ay: float,
                         bx: float, by: float) -> float:
    """Exact distance of L(p, q) and L(a, b) [m] (as `segments_segments_distance`)."""
    d = min(point_segment_dist(px, py, ax, ay, bx, by), point_segment_dist(qx, qy, ax, ay, bx, by))
    d = min(d, min(point_segment_dist(ax, ay, px, py, qx, qy),
                   point_segment_dist(bx, by, px, py, qx, qy)))
    pqx, pqy = qx - px, qy - py
    o1 = pqx * (ay - py) - pqy * (ax - px)
    o2 = pqx * (by - py) - pqy * (bx - px)
    bax, bay = bx - ax, by - ay
    o3 = bax * (py - ay) - bay * (px - ax)
    o4 = bax * (qy - ay) - bay * (qx - ax)
    if o1 * o2 < 0.0 and o3 * o4 < 0.0:
        return 0.0
    return d


@njit(cache=True, inline="always", error_model="numpy")
def segment_circle_dist(px: float, py: float, qx: float, qy: float, cx: float, cy: float,
                        r: float) -> float:
    """Exact distance of L(p, q) and the boundary of the circle (c, r) [m]: outside the disc
    dist(c, L) - r, inside it r - (largest distance of c to an end), else 0."""
    dmin = point_segment_dist(cx, cy, px, py, qx, qy)
    if dmin >= r:
        return dmin - r
    dmax = max(math.sqrt((cx - px) ** 2 + (cy - py) ** 2),
               math.sqrt((cx - qx) ** 2 + (cy - qy) ** 2))
    if dmax <= r:
        return r - dmax
    return 0.0


@njit(cache=True, inline="always", error_model="numpy")
def point_triangle_dist(px: float, py: float, ax: float, ay: float, bx: float, by: float
                        ) -> float:
    """Distance of the point p to the closed triangle co{0, a, b} [m] (0 inside it).

    A degenerate triangle (0, a, b collinear) gives 0 for every point of its line: on the
    safe side for `deactivated`, which never calls it so (it needs cross(a, b) != 0)."""
    c1 = ax * py - ay * px                      # cross(a - 0, p - 0)
    c2 = (bx - ax) * (py - ay) - (by - ay) * (px - ax)
    c3 = -bx * (py - by) + by * (px - bx)       # cross(0 - b, p - b)
    if (c1 >= 0.0 and c2 >= 0.0 and c3 >= 0.0) or (c1 <= 0.0 and c2 <= 0.0 and c3 <= 0.0):
        return 0.0
    d = min(point_segment_dist(px, py, 0.0, 0.0, ax, ay),
            point_segment_dist(px, py, 0.0, 0.0, bx, by))
    return min(d, point_segment_dist(px, py, ax, ay, bx, by))


@njit(cache=True, error_model="numpy")
def point_segment_distances(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances (n, m) of points (n, 2) to the segments L(a_k, b_k), a, b (m, 2)."""
    out = np.empty((points.shape[0], a.shape[0]))
    for i in range(points.shape[0]):
        for k in range(a.shape[0]):
            out[i, k] = point_segment_dist(points[i, 0], points[i, 1], a[k, 0], a[k, 1],
                                           b[k, 0], b[k, 1])
    return out


@njit(cache=True, error_model="numpy")
def segments_segments_distances(p: np.ndarray, q: np.ndarray, a: np.ndarray, b: np.ndarray
                                ) -> np.ndarray:
    """Exact distances (K, S) of the segments L(p_k, q_k) and L(a_l, b_l)."""
    out = np.empty((p.shape[0], a.shape[0]))
    for k in range(p.shape[0]):
        for s in range(a.shape[0]):
            out[k, s] = segment_segment_dist(p[k, 0], p[k, 1], q[k, 0], q[k, 1], a[s, 0],
                                             a[s, 1], b[s, 0], b[s, 1])
    return out


@njit(cache=True, error_model="numpy")
def segments_circles_distances(p: np.ndarray, q: np.ndarray, circles: np.ndarray
                               ) -> np.ndarray:
    """Exact distances (K, C) of the segments L(p_k, q_k) and the circle boundaries."""
    out = np.empty((p.shape[0], circles.shape[0]))
    for k in range(p.shape[0]):
        for c in range(circles.shape[0]):
            out[k, c] = segment_circle_dist(p[k, 0], p[k, 1], q[k, 0], q[k, 1], circles[c, 0],
                                            circles[c, 1], circles[c, 2])
    return out


@njit(cache=True, error_model="numpy")
def points_clearance(points: np.ndarray, circles: np.ndarray, segs: np.ndarray) -> np.ndarray:
    """Distance (n,) of each point to the nearest obstacle boundary, (3) (inf: none)."""
    out = np.full(points.shape[0], _INF)
    for i in range(points.shape[0]):
        px, py = points[i, 0], points[i, 1]
        d = _INF
        for c in range(circles.shape[0]):
            d = min(d, abs(math.sqrt((px - circles[c, 0]) ** 2 + (py - circles[c, 1]) ** 2)
                           - circles[c, 2]))
        for s in range(segs.shape[0]):
            d = min(d, point_segment_dist(px, py, segs[s, 0, 0], segs[s, 0, 1], segs[s, 1, 0],
                                          segs[s, 1, 1]))
        out[i] = d
    return out


@njit(cache=True, inline="always", error_model="numpy")
def segment_clearance(px: float, py: float, qx: float, qy: float, circles: np.ndarray,
                      segs: np.ndarray) -> float:
    """Distance of the segment L(p, q) to the nearest obstacle boundary [m], (8) (inf: none)."""
    d = _INF
    for c in range(circles.shape[0]):
        d = min(d, segment_circle_dist(px, py, qx, qy, circles[c, 0], circles[c, 1],
                                       circles[c, 2]))
    for s in range(segs.shape[0]):
        d = min(d, segment_segment_dist(px, py, qx, qy, segs[s, 0, 0], segs[s, 0, 1],
                                        segs[s, 1, 0], segs[s, 1, 1]))
    return d


@njit(cache=True, error_model="numpy")
def segments_clearance(p: np.ndarray, q: np.ndarray, circles: np.ndarray, segs: np.ndarray
                       ) -> np.ndarray:
    """Distance (K,) of each segment L(p_k, q_k) to the nearest obstacle boundary, (8)."""
    out = np.full(p.shape[0], _INF)
    for k in range(p.shape[0]):
        out[k] = segment_clearance(p[k, 0], p[k, 1], q[k, 0], q[k, 1], circles, segs)
    return out


# ---------------------------------------------------------------------------------------------
# sensing: the ray cast of (9)-(10)

@njit(cache=True, inline="always", error_model="numpy")
def _circle_root(b: float, cc: float) -> float:
    """First boundary hit t >= 0 of a unit ray with b = d.(o - c), cc = ||o - c||^2 - r^2."""
    disc = b * b - cc
    if disc < 0.0:
        return _INF
    sq = math.sqrt(disc)
    t1 = -b - sq
    if t1 >= 0.0:
        return t1
    t2 = -b + sq
    if t2 >= 0.0:
        return t2
    return _INF


@njit(cache=True, inline="always", error_model="numpy")
def _ray_segment_root(ox: float, oy: float, dx: float, dy: float, ax: float, ay: float,
                      ex: float, ey: float) -> float:
    """Ray o + t d meets the segment a + s e, s in [0, 1], at t >= 0 (inf if not)."""
    den = dx * ey - dy * ex                                     # cross(d, e)
    if den == 0.0:
        return _INF
    wx, wy = ax - ox, ay - oy
    ts = (wx * ey - wy * ex) / den                              # cross(w, e) / cross(d, e)
    ss = (wx * dy - wy * dx) / den                              # cross(w, d) / cross(d, e)
    if ts >= 0.0 and ss >= 0.0 and ss <= 1.0:
        return ts
    return _INF


@njit(cache=True, inline="always", error_model="numpy")
def _ray_dir(d: np.ndarray, have: np.ndarray, k: int, step: float) -> None:
    """Fill row k of d with the unit direction at world angle k step (once)."""
    if not have[k]:
        ang = k * step
        d[k, 0] = math.cos(ang)
        d[k, 1] = math.sin(ang)
        have[k] = True


@njit(cache=True, error_model="numpy")
def ray_hits(ox: float, oy: float, circles: np.ndarray, segs: np.ndarray, d_s: float,
             n_rays: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """First hit of each of the n_rays rays at world angles 2 pi k / n_rays, (9)-(10).

    Returns t (R,) (inf = no boundary within d_s), the circle index hit (R,) (-1 = segment or
    none) and the unit directions (R, 2), valid (computed) for every ray with a finite t.
    Circles whose boundary is within d_s: from outside, only the rays within asin(r / dist)
    of the centre direction (plus one ray of margin); from inside, every ray. Then the
    segments within d_s. A later primitive replaces the hit only if strictly nearer.
    """
    step = 2.0 * np.pi / n_rays
    d = np.empty((n_rays, 2))
    have = np.zeros(n_rays, dtype=np.bool_)           # cos/sin only for rays that can hit
    t = np.full(n_rays, _INF)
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
                for j in range(count):
                    k = (k_lo + j) % n_rays
                    _ray_dir(d, have, k, step)
                    tk = _circle_root(d[k, 0] * ocx + d[k, 1] * ocy, cc)
                    if tk < t[k]:
                        t[k] = tk
                        which[k] = c
            elif pass_inside:
                for k in range(n_rays):
                    _ray_dir(d, have, k, step)
                    tk = _circle_root(d[k, 0] * ocx + d[k, 1] * ocy, cc)
                    if tk < t[k]:
                        t[k] = tk
                        which[k] = c
    for s in range(segs.shape[0]):
        ax, ay, bx, by = segs[s, 0, 0], segs[s, 0, 1], segs[s, 1, 0], segs[s, 1, 1]
        if not point_segment_dist(ox, oy, ax, ay, bx, by) <= d_s:
            continue
        ex, ey = bx - ax, by - ay
        for k in range(n_rays):
            _ray_dir(d, have, k, step)
            ts = _ray_segment_root(ox, oy, d[k, 0], d[k, 1], ax, ay, ex, ey)
            if ts < t[k]:
                t[k] = ts
                which[k] = -1
    for k in range(n_rays):
        if not t[k] <= d_s:                                                 # (9)
            t[k] = _INF
    return t, which, d


@njit(cache=True, error_model="numpy")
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
        t, which = _INF, -1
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


@njit(cache=True, error_model="numpy")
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
    ln_max = -_INF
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
    for side in (1.0, -1.0):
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
                best, kb = _INF, -1
                for k in range(6):
                    if cv[k] and side * cp[k] > 0.0 and side * cp[k] < best:
                        best, kb = side * cp[k], k
                if kb >= 0:
                    pts[n, 0] = (ox + cq[kb] * ux[j]) + cp[kb] * nx
                    pts[n, 1] = (oy + cq[kb] * uy[j]) + cp[kb] * ny
                    ids[n] = c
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


@njit(cache=True, inline="always", error_model="numpy")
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


@njit(cache=True, inline="always", error_model="numpy")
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


@njit(cache=True, error_model="numpy")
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
            for c in range(n_c):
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


@njit(cache=True, error_model="numpy")
def targeted_points(ox: float, oy: float, circles: np.ndarray, segs: np.ndarray, d_s: float,
                    partners: np.ndarray, reach: float, pair_len: float, pair_reach: float
                    ) -> tuple[np.ndarray, np.ndarray]:
    """`_critical_points` (a), (b), then `blocker_points` (c) of the partner pairs; see
    `sensing.targeted_points`. Returns points (K, 2) and circle ids (K,) (-1 = segment)."""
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


@njit(cache=True, error_model="numpy")
def sense(ox: float, oy: float, circles: np.ndarray, segs: np.ndarray, d_s: float,
          n_rays: int, targeted: bool, partners: np.ndarray, reach: float, pair_len: float,
          pair_reach: float) -> tuple[np.ndarray, np.ndarray]:
    """Detected points O_i (P, 2) [m; world frame] and their circle ids (P,) (-1 = segment),
    (9)-(10): the evenly spaced rays in ray order (`ray_hits`), then, with ``targeted``, one
    ray at each of the `targeted_points` (`targeted_hits`)."""
    if n_rays > 0:
        t, which, d = ray_hits(ox, oy, circles, segs, d_s, n_rays)
    else:
        t, which, d = np.zeros(0), np.zeros(0, dtype=np.int64), np.zeros((0, 2))
    if targeted and circles.shape[0] + segs.shape[0] > 0:
        tp, tid = targeted_points(ox, oy, circles, segs, d_s, partners, reach, pair_len,
                                   pair_reach)
        hp, hw = targeted_hits(ox, oy, circles, segs, d_s, tp, tid)
    else:
        hp, hw = np.zeros((0, 2)), np.zeros(0, dtype=np.int64)
    n_hit = 0
    for k in range(t.shape[0]):
        n_hit += t[k] < _INF
    pts = np.empty((n_hit + hp.shape[0], 2))
    ids = np.empty(n_hit + hp.shape[0], dtype=np.int64)
    n = 0
    for k in range(t.shape[0]):
        if t[k] < _INF:
            pts[n, 0], pts[n, 1] = ox + t[k] * d[k, 0], oy + t[k] * d[k, 1]
            ids[n] = which[k]
            n += 1
    for k in range(hp.shape[0]):
        pts[n, 0], pts[n, 1] = hp[k, 0], hp[k, 1]
        ids[n] = hw[k]
        n += 1
    return pts, ids


@njit(cache=True, error_model="numpy")
def observe(x: np.ndarray, i: int, sensed: np.ndarray, yaw: float, circles: np.ndarray,
            segs: np.ndarray, d_s: float, d_n: float, d_l: float, n_rays: int,
            with_circles: bool, targeted: bool, reach: float
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Robot i's local view (Remark 1) given S_i = ``sensed``: x_ji (n, 2), O_i (P, 2) and the
    circles hit by any ray (c, 3) (with ``with_circles``), all [m; body frame of robot i];
    see `sensing.observe_from`. Body = R(-yaw) (world - x_i). The targeted rays include
    `blocker_points` for the pairs of partners within d_n of each other, reach d_l."""
    c, s = math.cos(yaw), math.sin(yaw)
    xi, yi = x[i, 0], x[i, 1]
    n = sensed.shape[0]
    robots = np.empty((n, 2))
    # a hair beyond d_n, so round-off in the body-frame norm cannot drop a neighbour
    lim = d_n * (1.0 + 1e-9)
    near = np.zeros(n, dtype=np.bool_)
    for k in range(n):
        rx, ry = x[sensed[k], 0] - xi, x[sensed[k], 1] - yi
        robots[k, 0], robots[k, 1] = rx * c + ry * s, rx * -s + ry * c
        near[k] = rx * rx + ry * ry <= lim * lim
    partners = np.empty((0, 2))
    if targeted and n:
        partners = x[sensed[near]]
    pts_w, which = sense(xi, yi, circles, segs, d_s, n_rays, targeted, partners, reach,
                         lim, d_l)
    pts = np.empty(pts_w.shape)
    for k in range(pts_w.shape[0]):
        rx, ry = pts_w[k, 0] - xi, pts_w[k, 1] - yi
        pts[k, 0], pts[k, 1] = rx * c + ry * s, rx * -s + ry * c
    hit = np.zeros(circles.shape[0], dtype=np.bool_)
    if with_circles:
        for k in range(which.shape[0]):
            if which[k] >= 0:
                hit[which[k]] = True
    circ = np.empty((hit.sum(), 3))
    m = 0
    for k in range(circles.shape[0]):                     # ascending circle index
        if hit[k]:
            rx, ry = circles[k, 0] - xi, circles[k, 1] - yi
            circ[m, 0], circ[m, 1], circ[m, 2] = rx * c + ry * s, rx * -s + ry * c, circles[k, 2]
            m += 1
    return robots, pts, circ


# ---------------------------------------------------------------------------------------------
# link deactivation (16)-(24), Remark 2; robot i's body frame

@njit(cache=True, error_model="numpy")
def deactivated(xn: np.ndarray, points: np.ndarray, d_n: float, d_c: float, d_l: float,
                d_del: float, eps_n: float, eps_c: float, roundoff: float) -> np.ndarray:
    """For the neighbours xn (k, 2) of N_i, True where sigma_ij = 0 by (21), (23), (24).

    Row a is j, column b is m. (18): ||phi(x_mi, x_ji)|| <= d_del, x_m in D_ij (16), strictly
    off the line (either orientation, (i, j, m) or (j, i, m)); Remark 2's (22) for both triples;
    (19): ||x_jm|| <= d_n (+ roundoff) and, for (j, m) in E_n as judged by i, the triangle
    co{x_i, x_j, x_m} at least d_l from every detected point (sound under occlusion: an
    obstacle point within d_l of L_jm that i cannot see is hidden behind a detected one within
    d_l of the triangle; docs/CONTROL_LAW.md, "Theorem 1 under occlusion").
    """
    k = xn.shape[0]
    r2 = np.empty(k)
    for a in range(k):
        r2[a] = xn[a, 0] * xn[a, 0] + xn[a, 1] * xn[a, 1]
    lo_n2, hi_c2 = (d_n - eps_n) ** 2, (d_c + eps_c) ** 2
    d_n2, d_c2 = (d_n + roundoff) ** 2, d_c * d_c
    dd2 = d_del * d_del
    drop = np.zeros(k, dtype=np.bool_)
    for a in range(k):
        rj2 = r2[a]
        long_a = rj2 >= lo_n2                           # ||x_ij|| in [d_n - eps_n, d_n]
        for b in range(k):
            dot = xn[a, 0] * xn[b, 0] + xn[a, 1] * xn[b, 1]          # x_ji . x_mi
            cr = xn[a, 0] * xn[b, 1] - xn[a, 1] * xn[b, 0]            # sin alpha_m sign
            d2 = (rj2 + r2[b]) - 2.0 * dot                            # ||x_jm||^2
            cand = cr * cr <= dd2 * rj2 and dot > 0.0 and dot < rj2 and cr != 0.0   # (18)
            if not cand and long_a:                                   # (22), both triples
                cand = ((cr > 0.0 and d2 >= lo_n2 and r2[b] > d_c2 and r2[b] < hi_c2)
                        or (cr < 0.0 and r2[b] >= lo_n2 and d2 > d_c2 and d2 < hi_c2))
            if not cand or not d2 <= d_n2:                            # (19): ||x_jm|| <= d_n
                continue
            clear = True              # (19), occlusion-sound: co{x_i, x_j, x_m} clear by d_l
            for o in range(points.shape[0]):
                if point_triangle_dist(points[o, 0], points[o, 1], xn[a, 0], xn[a, 1],
                                       xn[b, 0], xn[b, 1]) < d_l:
                    clear = False
                    break
            if clear:
                drop[a] = True
    return drop


# ---------------------------------------------------------------------------------------------
# potentials (25)-(31); robot i's body frame (x_i = 0)

@njit(cache=True, inline="always", error_model="numpy")
def los_pair(ox: float, oy: float, jx: float, jy: float) -> tuple[bool, float, float]:
    """For a detected point x_oi and a neighbour x_ji: x_o in D_ij (16), g = x_oi^T H x_ji
    (signed) and ||phi(x_oi, x_ji)|| = |g| / ||x_ji|| (17), its distance from the line."""
    proj = ox * jx + oy * jy
    r2 = jx * jx + jy * jy
    g = ox * -jy + oy * jx
    return proj > 0.0 and proj < r2, g, abs(g) / math.sqrt(r2)


@njit(cache=True, error_model="numpy")
def los_matrices(x_js: np.ndarray, points: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`los_pair` for every (point, neighbour): in_D, g, dist, each (p, k)."""
    p, k = points.shape[0], x_js.shape[0]
    in_d = np.empty((p, k), dtype=np.bool_)
    g = np.empty((p, k))
    dist = np.empty((p, k))
    for o in range(p):
        for j in range(k):
            in_d[o, j], g[o, j], dist[o, j] = los_pair(points[o, 0], points[o, 1], x_js[j, 0],
                                                       x_js[j, 1])
    return in_d, g, dist


@njit(cache=True, error_model="numpy")
def masked_argmin(in_d: np.ndarray, dist: np.ndarray) -> tuple[int, int, float]:
    """(o index, j, dist) of the smallest dist (p, k) where in_d, first in row-major order;
    (-1, -1, inf) if in_d is nowhere true. The choice of (29)-(30)."""
    best, ob, jb = _INF, -1, -1
    for o in range(dist.shape[0]):
        for j in range(dist.shape[1]):
            if in_d[o, j] and dist[o, j] < best:
                best, ob, jb = dist[o, j], o, j
    return ob, jb, best


@njit(cache=True, inline="always", error_model="numpy")
def dphi_col(z: float, d_c: float, d_n: float, d_r: float, kappa1: float, kappa2: float
             ) -> float:
    """dPhi_col/dz of (27) for z in [d_c, d_n] [1/m]."""
    a = (d_n - d_c) ** 2
    b = (d_r - d_c) ** 2 / kappa1
    e = (d_n - d_r) ** 2 / kappa2
    zr, zc, nz = z - d_r, z - d_c, d_n - z
    zr2 = zr * zr
    d1 = a * zc + b * nz
    d2 = a * nz + e * zc
    return (((2.0 * zr * nz - zr2) * d1 - zr2 * nz * (a - b)) / (d1 * d1)
            + ((zr2 + 2.0 * zc * zr) * d2 - zc * zr2 * (e - a)) / (d2 * d2))


@njit(cache=True, inline="always", error_model="numpy")
def dbarrier(z: float, d0: float, dr: float, delta: float) -> float:
    """dPhi/dz of the Phi_obs / Phi_los barrier, z clamped below at d0 [1/m]."""
    if z >= dr:
        return 0.0
    w = (max(z, d0) - d0) / (dr - d0) + delta
    return -(1.0 / w - 1.0 / (1.0 + delta)) / (w * w * (dr - d0))


@njit(cache=True, inline="always", error_model="numpy")
def grad_psi_obs(xx: float, xy: float, ox: float, oy: float, d_o: float, d_or: float,
                 delta: float) -> tuple[float, float]:
    """grad_{x_i} Psi_obs (28) with o_obs fixed [1/m]."""
    dx, dy = xx - ox, xy - oy
    z = math.hypot(dx, dy)
    k = dbarrier(z, d_o, d_or, delta) / z
    return k * dx, k * dy


@njit(cache=True, inline="always", error_model="numpy")
def grad_psi_los(xx: float, xy: float, jx: float, jy: float, ox: float, oy: float,
                 d_l: float, d_lr: float, delta: float) -> tuple[float, float]:
    """grad_{x_i} Psi_los (29) with x_j* and o fixed [1/m]; see `potentials.grad_psi_los`."""
    px, py = xx - ox, xy - oy
    qx, qy = xx - jx, xy - jy
    g = qx * py - qy * px                                   # p^T H q
    nq = math.hypot(qx, qy)
    wx, wy = qx - px, qy - py                               # o - x_j
    sg = (g > 0.0) - (g < 0.0)
    k = dbarrier(abs(g) / nq, d_l, d_lr, delta)
    c1, c2 = k * sg / nq, k * abs(g) / nq ** 3.0
    return -c1 * wy - c2 * qx, c1 * wx - c2 * qy


@njit(cache=True, error_model="numpy")
def follower_direction(robots: np.ndarray, r: np.ndarray, sigma: np.ndarray,
                       points: np.ndarray, c1: float, c2: float, c3: float, c4: float,
                       d_c: float, d_n: float, d_r: float, kappa1: float, kappa2: float,
                       d_o: float, d_or: float, d_l: float, d_lr: float, delta: float
                       ) -> np.ndarray:
    """v_i = -grad Psi_i (25)-(26) at x_i = 0; see `potentials.follower_direction`."""
    gx, gy = 0.0, 0.0
    n_sig = 0
    sx, sy = 0.0, 0.0
    for j in range(robots.shape[0]):                                   # (27) over N_i^sigma
        if sigma[j]:
            n_sig += 1
            w = dphi_col(min(max(r[j], d_c), d_n), d_c, d_n, d_r, kappa1, kappa2) / r[j]
            sx += w * robots[j, 0]
            sy += w * robots[j, 1]
    if n_sig:
        gx, gy = gx - c1 * sx, gy - c1 * sy
    if points.shape[0]:
        kb, d2b = 0, _INF
        for o in range(points.shape[0]):                               # (28): nearest point
            d2 = points[o, 0] * points[o, 0] + points[o, 1] * points[o, 1]
            if d2 < d2b:
                kb, d2b = o, d2
        if d2b < d_or * d_or:
            ox, oy = grad_psi_obs(0.0, 0.0, points[kb, 0], points[kb, 1], d_o, d_or, delta)
            gx, gy = gx + c2 * ox, gy + c2 * oy
        if n_sig:
            xs = np.empty((n_sig, 2))
            m = 0
            for j in range(robots.shape[0]):
                if sigma[j]:
                    xs[m, 0], xs[m, 1] = robots[j, 0], robots[j, 1]
                    m += 1
            in_d, _, dist = los_matrices(xs, points)
            ot, jt, best = masked_argmin(in_d, dist)                   # (29), (30)
            if jt >= 0 and best < d_lr:
                lx, ly = grad_psi_los(0.0, 0.0, xs[jt, 0], xs[jt, 1], points[ot, 0],
                                      points[ot, 1], d_l, d_lr, delta)
                gx, gy = gx + c3 * lx, gy + c3 * ly
    elif robots.shape[0]:                                              # (31), O_i empty
        fx, fy = 0.0, 0.0
        far = False
        for j in range(robots.shape[0]):
            if r[j] > d_n:
                far = True
                w = (r[j] - d_n) / r[j]
                fx += w * robots[j, 0]
                fy += w * robots[j, 1]
        if far:
            gx, gy = gx - c4 * fx, gy - c4 * fy
    out = np.empty(2)
    out[0], out[1] = -gx, -gy
    return out


# ---------------------------------------------------------------------------------------------
# bounds (36)-(48); robot i's body frame

@njit(cache=True, error_model="numpy")
def con_col_bounds(robots: np.ndarray, sigma: np.ndarray, v: np.ndarray, d_n: float,
                   d_c: float) -> tuple[float, float, float]:
    """(u_bar_con1 (36), u_bar_con2 (40), u_bar_col (43)) [m]; N_ib (38) and N_if (39) over
    the rows with ``sigma``, S_if (42) over all rows; inf for an empty set."""
    nv = math.hypot(v[0], v[1])
    r2_back, proj_front, r2_front = -_INF, _INF, _INF
    for j in range(robots.shape[0]):
        proj = robots[j, 0] * v[0] + robots[j, 1] * v[1]             # v^T x_ji
        r2 = robots[j, 0] * robots[j, 0] + robots[j, 1] * robots[j, 1]
        if proj > 0.0:
            r2_front = min(r2_front, r2)                              # (42)
            if sigma[j]:
                proj_front = min(proj_front, proj)                    # (39)
        elif sigma[j]:
            r2_back = max(r2_back, r2)                                # (38)
    con1 = max(0.5 * (d_n - math.sqrt(r2_back)), 0.0) if r2_back > -_INF else _INF
    con2 = proj_front / nv if proj_front < _INF else _INF
    col = max(0.5 * (math.sqrt(r2_front) - d_c), 0.0) if r2_front < _INF else _INF
    return con1, con2, col


@njit(cache=True, error_model="numpy")
def obs_points_bound(points: np.ndarray, v: np.ndarray, d_o: float, resolution: float
                     ) -> float:
    """u_bar_obs of (44) for detected points (first contact; Appendix D with r = 0) [m]."""
    nv = math.hypot(v[0], v[1])
    if points.shape[0] == 0 or nv == 0.0:
        return _INF
    ex, ey = v[0] / nv, v[1] / nv
    t = _INF
    for o in range(points.shape[0]):
        b = points[o, 0] * ex + points[o, 1] * ey
        l2 = (points[o, 0] * points[o, 0] + points[o, 1] * points[o, 1]) - b * b
        if b > 0.0 and l2 < d_o * d_o:
            t = min(t, b - math.sqrt(d_o * d_o - l2))
    if t == _INF:
        return _INF
    t = max(t, 0.0)
    if resolution > 0.0:
        t = math.floor(t / resolution) * resolution
    return t


@njit(cache=True, error_model="numpy")
def los_bound(x_js: np.ndarray, points: np.ndarray, v: np.ndarray, d_l: float) -> float:
    """u_bar_los of (45)-(48) over the neighbours x_js (k, 2) and detected points (p, 2) [m]."""
    nv2 = v[0] * v[0] + v[1] * v[1]
    if x_js.shape[0] == 0 or points.shape[0] == 0 or nv2 == 0.0:
        return _INF
    out = _INF
    for j in range(x_js.shape[0]):
        s = x_js[j, 0] * v[1] - x_js[j, 1] * v[0]          # v^T H x_ji = cross(x_ji, v)
        dmin = _INF
        for o in range(points.shape[0]):
            in_d, g, dist = los_pair(points[o, 0], points[o, 1], x_js[j, 0], x_js[j, 1])
            if in_d and g * s > 0.0:                        # (45)
                dmin = min(dmin, dist)                      # (46)
        if dmin < _INF:
            sin_t = abs(s) / (math.sqrt(x_js[j, 0] ** 2 + x_js[j, 1] ** 2) * math.sqrt(nv2))
            out = min(out, max(dmin - d_l, 0.0) / sin_t)    # (48), (47)
    return out


@njit(cache=True, error_model="numpy")
def obs_circles_bound(circles: np.ndarray, v: np.ndarray, d_o: float) -> float:
    """u_bar_obs of (104)-(108) for circles (c, 3) rows [x, y, r] [m]."""
    nv2 = v[0] * v[0] + v[1] * v[1]
    if circles.shape[0] == 0 or nv2 == 0.0:
        return _INF
    nv = math.sqrt(nv2)
    ex, ey = v[0] / nv, v[1] / nv
    out = _INF
    for c in range(circles.shape[0]):
        xx, xy, rc = circles[c, 0], circles[c, 1], circles[c, 2]
        lv = xx * ex + xy * ey                                        # (x_C - x_i)^T v / ||v||
        lc = abs(ex * xy - ey * xx)                                   # (106)
        if lv > 0.0 and lc - rc < d_o:                                # (107)
            out = min(out, lv - math.sqrt((d_o + rc) ** 2 - lc ** 2))  # (108)
    return max(out, 0.0) if out < _INF else _INF


@njit(cache=True, inline="always", error_model="numpy")
def input_from_bound(vx: float, vy: float, u_bar: float) -> tuple[float, float]:
    """u of (50): u_bar v / ||v|| if ||v|| > u_bar, else v [m] (0 for v = 0)."""
    nv = math.sqrt(vx * vx + vy * vy)
    if nv == 0.0:
        return 0.0, 0.0
    if nv > u_bar:
        k = u_bar / nv
        return k * vx, k * vy
    return vx, vy


@njit(cache=True, error_model="numpy")
def control_step(robots: np.ndarray, points: np.ndarray, circles: np.ndarray,
                 use_circles: bool, deactivation: bool, v_leader: np.ndarray, limit: float,
                 on_circle_tol: float, roundoff: float, d_n: float, d_c: float, d_o: float,
                 d_l: float, d_del: float, eps_n: float, eps_c: float, c1: float, c2: float,
                 c3: float, c4: float, d_r: float, kappa1: float, kappa2: float, d_or: float,
                 d_lr: float, delta: float, resolution: float):
    """One robot's step (Sec. IV) from its body-frame view; see `controller.compute_input`.

    ``v_leader`` (2,) is the leader's direction, or empty (0,) for a follower. Returns
    (status, u (2,), v (2,), neighbors (n,), sigma (n,), bounds (6,)); status 0 = ok,
    1 = a robot at the origin, 2 = v not finite, 3 = u not finite (the caller raises).
    """
    n = robots.shape[0]
    r2 = np.empty(n)
    r = np.empty(n)
    neighbors = np.empty(n, dtype=np.bool_)
    u = np.zeros(2)
    v = np.zeros(2)
    bounds = np.full(6, _INF)
    for j in range(n):
        r2[j] = robots[j, 0] * robots[j, 0] + robots[j, 1] * robots[j, 1]
        if r2[j] == 0.0:
            return 1, u, v, neighbors, neighbors.copy(), bounds
        r[j] = math.sqrt(r2[j])
        neighbors[j] = r2[j] <= (d_n + roundoff) ** 2                # (11), (12)
    sigma = neighbors.copy()
    n_nb = 0
    for j in range(n):
        n_nb += neighbors[j]
    if deactivation and n_nb >= 2:                                    # (24)
        idx = np.flatnonzero(neighbors)
        drop = deactivated(robots[idx], points, d_n, d_c, d_l, d_del, eps_n, eps_c, roundoff)
        for a in range(idx.size):
            if drop[a]:
                sigma[idx[a]] = False
    if v_leader.shape[0] == 2:
        v[0], v[1] = v_leader[0], v_leader[1]
    else:                                                             # (25)-(31)
        v = follower_direction(robots, r, sigma, points, c1, c2, c3, c4, d_c, d_n, d_r,
                               kappa1, kappa2, d_o, d_or, d_l, d_lr, delta)
    if not (math.isfinite(v[0]) and math.isfinite(v[1])):
        return 2, u, v, neighbors, sigma, bounds
    con1, con2, col = con_col_bounds(robots, sigma, v, d_n, d_c)     # (36), (40), (43)
    if use_circles:                                                   # (104)-(108), (44)
        b_obs = obs_circles_bound(circles, v, d_o)
        keep = np.ones(points.shape[0], dtype=np.bool_)
        for o in range(points.shape[0]):
            for c in range(circles.shape[0]):
                gap = abs(math.sqrt((points[o, 0] - circles[c, 0]) ** 2
                                    + (points[o, 1] - circles[c, 1]) ** 2) - circles[c, 2])
                if gap <= on_circle_tol:
                    keep[o] = False
                    break
        b_obs = min(b_obs, obs_points_bound(points[keep], v, d_o, resolution))
    else:                                                             # (44)
        b_obs = obs_points_bound(points, v, d_o, resolution)
    b_los = los_bound(robots[sigma], points, v, d_l)                  # (45)-(48)
    u_bar = min(con1, con2, col, b_obs, b_los, limit)                 # (49)
    u[0], u[1] = input_from_bound(v[0], v[1], u_bar)                  # (50)
    bounds[0], bounds[1], bounds[2], bounds[3], bounds[4], bounds[5] = (con1, con2, col,
                                                                        b_obs, b_los, u_bar)
    if not (math.isfinite(u[0]) and math.isfinite(u[1])):
        return 3, u, v, neighbors, sigma, bounds
    return 0, u, v, neighbors, sigma, bounds


# ---------------------------------------------------------------------------------------------
# leader path (Sec. IV-B): projection on a polyline

@njit(cache=True, error_model="numpy")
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
        dmin = _INF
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


# ---------------------------------------------------------------------------------------------
# one synchronous step of every robot (the batch simulator): sensing (7)-(12), then Sec. IV

@njit(cache=True, error_model="numpy")
def batch_inputs(x: np.ndarray, yaws: np.ndarray, circles: np.ndarray, segs: np.ndarray,
                 leader: int, v_leader: np.ndarray, n_rays: int, use_circles: bool,
                 deactivation: bool, los_roundoff: float, reach: float, on_circle_tol: float,
                 roundoff: float, d_s: float, d_n: float, d_c: float, d_o: float, d_l: float,
                 d_del: float, eps_n: float, eps_c: float, c1: float, c2: float, c3: float,
                 c4: float, d_r: float, kappa1: float, kappa2: float, d_or: float,
                 d_lr: float, delta: float, resolution: float, u_max: float,
                 u_max_leader: float):
    """Every robot's u_i (N, 2) [m; world frame] and keep matrix (N, N) for one step.

    The per-robot path of the ROS stack, fused: E_s (7)-(8) as `sensing.sensing_graph`, each
    robot's `observe` (no obstacles for a robot farther than d_s from all of them: every ray,
    d_s long, would miss), then `control_step` with the
    leader's body-frame direction ``v_leader`` (2,). Returns (status (N,), u, keep); status as
    `control_step` (0 = ok)."""
    n = x.shape[0]
    e_s = np.zeros((n, n), dtype=np.bool_)
    for i in range(n):
        for j in range(i + 1, n):
            dx, dy = x[j, 0] - x[i, 0], x[j, 1] - x[i, 1]
            if math.sqrt(dx * dx + dy * dy) <= d_s:                                  # (7)
                if segment_clearance(x[i, 0], x[i, 1], x[j, 0], x[j, 1], circles,
                                     segs) >= d_l - los_roundoff:                    # (8)
                    e_s[i, j] = True
                    e_s[j, i] = True
    near = points_clearance(x, circles, segs) <= d_s
    none_c = np.zeros((0, 3))
    none_s = np.zeros((0, 2, 2))
    status = np.zeros(n, dtype=np.int64)
    u = np.zeros((n, 2))
    keep = np.zeros((n, n), dtype=np.bool_)
    empty = np.zeros(0)
    for i in range(n):
        idx = np.flatnonzero(e_s[i])
        if near[i]:
            robots, pts, circ = observe(x, i, idx, yaws[i], circles, segs, d_s, d_n, d_l,
                                        n_rays, use_circles, True, reach)
        else:
            robots, pts, circ = observe(x, i, idx, yaws[i], none_c, none_s, d_s, d_n, d_l,
                                        n_rays, use_circles, True, reach)
        if not use_circles:
            circ = none_c
        is_leader = i == leader
        st, ub, _, _, sigma, _ = control_step(
            robots, pts, circ, use_circles, deactivation, v_leader if is_leader else empty,
            u_max_leader if is_leader else u_max, on_circle_tol, roundoff, d_n, d_c, d_o, d_l,
            d_del, eps_n, eps_c, c1, c2, c3, c4, d_r, kappa1, kappa2, d_or, d_lr, delta,
            resolution)
        status[i] = st
        c, s = math.cos(yaws[i]), math.sin(yaws[i])                  # u_i = R(yaw_i) ^i u_i
        u[i, 0] = c * ub[0] - s * ub[1]
        u[i, 1] = s * ub[0] + c * ub[1]
        for a in range(idx.shape[0]):
            if sigma[a]:
                keep[i, idx[a]] = True
    return status, u, keep
