"""Planar geometry used by the control law: phi (17) and exact distances.

The paper (Sec. III-IV) defines, for p, q in R^2,

    phi(p, q) = (p^T H q / ||H q||^2) H q,   H = [[0, -1], [1, 0]]        (17)

the projection of p on the line orthogonal to q, so ||phi(x_mi, x_ji)|| = |x_mi^T H x_ji| /
||x_ji|| is the distance of x_m from the line through x_i and x_j. Note
p^T H q = q_x p_y - q_y p_x = cross(q, p).

All functions are frame-agnostic (any one Cartesian frame, [m]) and vectorized; the distance
loops are compiled (`_kernels`, scalar forms `point_segment_dist` & co.).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from . import _kernels

__all__ = [
    "H", "cross2", "phi", "phi_norm", "rotation", "point_segment_distance",
    "segment_segment_distance", "segment_circle_boundary_distance", "segment_points_distance",
    "segments_segments_distance", "segments_circles_distance",
]

#: The rotation by +pi/2 of (17).
H: NDArray[np.float64] = np.array([[0.0, -1.0], [1.0, 0.0]])


#: Floating-point allowance [m] at the boundaries of the sets of the paper that the control law
#: drives the state onto exactly: the bounds (36) and (48) are exact, so a kept link can end a
#: step at ||x_ij|| = d_n or at clearance d_l to the last bit (measured: d_n + 2.2e-16 m,
#: d_l - 7e-17 m). Without it such a link drops out of N_i / E_s and G_n can split for good.
ROUNDOFF = 1e-12


def within_d_n(r2: NDArray[np.float64], d_n: float) -> NDArray[np.bool_]:
    """Return ||x_ji|| <= d_n, (11) and (12), from squared distances r2 [m^2] (ROUNDOFF applied)."""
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


def _pts(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """Points as a C-contiguous float64 (n, 2) array (the kernels' layout)."""
    return np.ascontiguousarray(a, dtype=np.float64).reshape(-1, 2)


def point_segment_distance(points: NDArray[np.float64], a: NDArray[np.float64],
                           b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Return the distances of points (n,2) to segments L(a_k, b_k), a, b (m,2): shape (n, m)."""
    return _kernels.point_segment_distances(_pts(points), _pts(a), _pts(b))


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
    return _kernels.segments_segments_distances(_pts(p), _pts(q), _pts(a), _pts(b))


def segments_circles_distance(p: NDArray[np.float64], q: NDArray[np.float64],
                              circles: NDArray[np.float64]) -> NDArray[np.float64]:
    """Return the exact distances between segments L(p_k, q_k) (K) and circle boundaries.

    circles (C,3) rows [x, y, r]; result (K, C). The obstacle set of (3) is the boundary:
    outside the disc the distance is (distance from the centre to the segment) - r; a segment
    inside the disc has distance r - (largest distance from the centre, attained at an
    endpoint); a segment meeting the boundary has distance 0.
    """
    c = np.ascontiguousarray(circles, dtype=np.float64).reshape(-1, 3)
    return _kernels.segments_circles_distances(_pts(p), _pts(q), c)


def segment_segment_distance(p: NDArray[np.float64], q: NDArray[np.float64],
                             a: NDArray[np.float64], b: NDArray[np.float64]
                             ) -> NDArray[np.float64]:
    """Return the exact distances between L(p, q) and each L(a_k, b_k), a, b (S,2): (S,)."""
    return segments_segments_distance(p[None], q[None], a, b)[0]


def segment_circle_boundary_distance(p: NDArray[np.float64], q: NDArray[np.float64],
                                     circles: NDArray[np.float64]) -> NDArray[np.float64]:
    """Return the exact distances between L(p, q) and each circle boundary (C,3): (C,)."""
    return segments_circles_distance(p[None], q[None], circles)[0]
