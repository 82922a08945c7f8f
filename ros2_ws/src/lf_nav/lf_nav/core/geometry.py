"""Planar geometry of the control law: phi (17) and the exact distances of (2)-(4), (8).

    phi(p, q) = (p^T H q / ||H q||^2) H q,   H = [[0, -1], [1, 0]]        (17)

the projection of p on the line orthogonal to q, so ||phi(x_mi, x_ji)|| = |x_mi^T H x_ji| /
||x_ji|| is the distance of x_m from the line through x_i and x_j (p^T H q = cross(q, p)).
Frame-agnostic (any one Cartesian frame, [m]). The scalar kernels (``point_segment_dist`` &
co.) are the ones every other kernel calls; the array functions loop them.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ._jit import INF, inline, kernel

__all__ = [
    "H", "ROUNDOFF", "as_points", "within_d_n", "cross2", "phi", "phi_norm", "rotation",
    "point_segment_dist",
    "segment_segment_dist", "segment_circle_dist", "point_triangle_dist",
    "point_segment_distance", "segment_points_distance", "segments_segments_distance",
    "segments_circles_distance", "segment_segment_distance",
    "segment_circle_boundary_distance",
]

#: The rotation by +pi/2 of (17).
H: NDArray[np.float64] = np.array([[0.0, -1.0], [1.0, 0.0]])

#: Floating-point allowance [m] at the boundaries of the sets of the paper that the control law
#: drives the state onto exactly: the bounds (36) and (48) are exact, so a kept link can end a
#: step at ||x_ij|| = d_n or at clearance d_l to the last bit (measured: d_n + 2.2e-16 m,
#: d_l - 7e-17 m). Without it such a link drops out of N_i / E_s and G_n can split for good.
ROUNDOFF = 1e-12


def within_d_n(r2: NDArray[np.float64], d_n: float) -> NDArray[np.bool_]:
    """Return ||x_ji|| <= d_n, (11) and (12), from squared distances r2 [m^2] (ROUNDOFF applied).

    The kernels write the same test as ``r2 <= (d_n + ROUNDOFF) ** 2``."""
    return np.asarray(r2) <= (d_n + ROUNDOFF) ** 2


def cross2(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Return a_x b_y - a_y b_x (= b^T H a, the z component of a x b) along the last axis."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def phi(p: NDArray[np.float64], q: NDArray[np.float64]) -> NDArray[np.float64]:
    """Return phi(p, q) of (17), broadcasting over leading axes (q must be non-zero) [m]."""
    hq = np.stack([-q[..., 1], q[..., 0]], axis=-1)
    coef = cross2(q, p) / np.sum(q * q, axis=-1)
    return coef[..., None] * hq


def phi_norm(p: NDArray[np.float64], q: NDArray[np.float64]) -> NDArray[np.float64]:
    """Return ||phi(p, q)|| = |cross(q, p)| / ||q||, (17), broadcasting [m]."""
    return np.abs(cross2(q, p)) / np.sqrt(np.sum(q * q, axis=-1))


def rotation(yaw: float) -> NDArray[np.float64]:
    """Return the rotation matrix R(yaw) (body -> world for a robot with heading `yaw` [rad])."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s], [s, c]])


# ---------------------------------------------------------------------------------------------
# scalar kernels: (2) robot-robot, (3) robot-obstacle, (4) segment-obstacle distances

@inline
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

@kernel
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

@kernel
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

@inline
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

# ---------------------------------------------------------------------------------------------
# array forms

@kernel
def point_segment_distances(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances (n, m) of points (n, 2) to the segments L(a_k, b_k), a, b (m, 2)."""
    out = np.empty((points.shape[0], a.shape[0]))
    for i in range(points.shape[0]):
        for k in range(a.shape[0]):
            out[i, k] = point_segment_dist(points[i, 0], points[i, 1], a[k, 0], a[k, 1],
                                           b[k, 0], b[k, 1])
    return out

@kernel
def segments_segments_distances(p: np.ndarray, q: np.ndarray, a: np.ndarray, b: np.ndarray
                                ) -> np.ndarray:
    """Exact distances (K, S) of the segments L(p_k, q_k) and L(a_l, b_l)."""
    out = np.empty((p.shape[0], a.shape[0]))
    for k in range(p.shape[0]):
        for s in range(a.shape[0]):
            out[k, s] = segment_segment_dist(p[k, 0], p[k, 1], q[k, 0], q[k, 1], a[s, 0],
                                             a[s, 1], b[s, 0], b[s, 1])
    return out

@kernel
def segments_circles_distances(p: np.ndarray, q: np.ndarray, circles: np.ndarray
                               ) -> np.ndarray:
    """Exact distances (K, C) of the segments L(p_k, q_k) and the circle boundaries."""
    out = np.empty((p.shape[0], circles.shape[0]))
    for k in range(p.shape[0]):
        for c in range(circles.shape[0]):
            out[k, c] = segment_circle_dist(p[k, 0], p[k, 1], q[k, 0], q[k, 1], circles[c, 0],
                                            circles[c, 1], circles[c, 2])
    return out


def as_points(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """Points as a C-contiguous float64 (n, 2) array, the layout every kernel takes (no copy
    when ``a`` already is one)."""
    return np.ascontiguousarray(a, dtype=np.float64).reshape(-1, 2)


def point_segment_distance(points: NDArray[np.float64], a: NDArray[np.float64],
                           b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Return the distances of points (n,2) to segments L(a_k, b_k), a, b (m,2): shape (n, m)."""
    return point_segment_distances(as_points(points), as_points(a), as_points(b))


def segment_points_distance(p: NDArray[np.float64], q: NDArray[np.float64],
                            points: NDArray[np.float64]) -> NDArray[np.float64]:
    """Return the distance of each point (n,2) to the segment L(p, q) (4): shape (n,)."""
    return point_segment_distance(points, p[None, :], q[None, :])[:, 0]


def segments_segments_distance(p: NDArray[np.float64], q: NDArray[np.float64],
                               a: NDArray[np.float64], b: NDArray[np.float64]
                               ) -> NDArray[np.float64]:
    """Return the exact distances between segments L(p_k, q_k) (K) and L(a_l, b_l) (S): (K, S).

    0 where two segments cross; otherwise the smallest endpoint-to-segment distance.
    """
    return segments_segments_distances(as_points(p), as_points(q), as_points(a), as_points(b))


def segments_circles_distance(p: NDArray[np.float64], q: NDArray[np.float64],
                              circles: NDArray[np.float64]) -> NDArray[np.float64]:
    """Return the exact distances between segments L(p_k, q_k) (K) and circle boundaries.

    circles (C,3) rows [x, y, r]; result (K, C). The obstacle set of (3) is the boundary:
    outside the disc the distance is (distance from the centre to the segment) - r; a segment
    inside the disc has distance r - (largest distance from the centre, attained at an
    endpoint); a segment meeting the boundary has distance 0.
    """
    c = np.ascontiguousarray(circles, dtype=np.float64).reshape(-1, 3)
    return segments_circles_distances(as_points(p), as_points(q), c)


def segment_segment_distance(p: NDArray[np.float64], q: NDArray[np.float64],
                             a: NDArray[np.float64], b: NDArray[np.float64]
                             ) -> NDArray[np.float64]:
    """Return the exact distances between L(p, q) and each L(a_k, b_k), a, b (S,2): (S,)."""
    return segments_segments_distance(p[None], q[None], a, b)[0]


def segment_circle_boundary_distance(p: NDArray[np.float64], q: NDArray[np.float64],
                                     circles: NDArray[np.float64]) -> NDArray[np.float64]:
    """Return the exact distances between L(p, q) and each circle boundary (C,3): (C,)."""
    return segments_circles_distance(p[None], q[None], circles)[0]
