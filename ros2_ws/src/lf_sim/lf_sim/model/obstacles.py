"""Obstacle geometry of the world files: the core's `Obstacles` from circles and polygons.

Pure. Polygons become their exact edges (segments), so the occlusion rule (10) is exact for
them; the sampled boundary points are for plots and exports only (docs/WORLD_FILE.md).
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from numpy.typing import NDArray

from lf_nav.core.sensing import Obstacles

__all__ = ["make_obstacles", "polygon_segments", "sample_polygon_boundary", "path_length",
           "self_intersection", "inside_polygon"]


def make_obstacles(circles: NDArray[np.float64],
                   polygons: Sequence[NDArray[np.float64]]) -> Obstacles:
    """Build the core's ``Obstacles`` from circles (C, 3) and polygons (edges -> segments)."""
    segs = [polygon_segments(p) for p in polygons]
    segments = np.concatenate(segs) if segs else np.zeros((0, 2, 2))
    return Obstacles(circles=np.asarray(circles, dtype=np.float64).reshape(-1, 3),
                     segments=np.asarray(segments, dtype=np.float64).reshape(-1, 2, 2))


def polygon_segments(polygon: NDArray[np.float64]) -> NDArray[np.float64]:
    """Edges (V, 2, 2) of a closed polygon (V, 2), the last vertex joined to the first."""
    p = np.asarray(polygon, dtype=np.float64)
    return np.stack([p, np.roll(p, -1, axis=0)], axis=1)


def sample_polygon_boundary(polygon: NDArray[np.float64], spacing: float) -> NDArray[np.float64]:
    """Points along a closed polygon's boundary, at most ``spacing`` [m] apart, vertices included.

    Each edge of length L is split into ceil(L / spacing) equal parts.
    """
    out = []
    for a, b in polygon_segments(polygon):
        n = max(1, int(math.ceil(np.linalg.norm(b - a) / spacing - 1e-9)))
        t = np.arange(n)[:, None] / n
        out.append(a + t * (b - a))
    return np.concatenate(out)


def path_length(path: NDArray[np.float64]) -> float:
    """Total length [m] of a polyline (K, 2)."""
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())


def _orientation(a: NDArray[np.float64], b: NDArray[np.float64],
                 c: NDArray[np.float64], tol: float) -> NDArray[np.int64]:
    """Sign of the turn a -> b -> c (+1 left, -1 right, 0 collinear within ``tol`` [m^2])."""
    cross = ((b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1])
             - (b[..., 1] - a[..., 1]) * (c[..., 0] - a[..., 0]))
    return np.where(np.abs(cross) <= tol, 0, np.sign(cross)).astype(np.int64)


def _on_segment(a: NDArray[np.float64], b: NDArray[np.float64],
                c: NDArray[np.float64], tol: float) -> NDArray[np.bool_]:
    """Whether c, collinear with a-b, lies within the box of the segment a-b."""
    return ((np.minimum(a[..., 0], b[..., 0]) - tol <= c[..., 0])
            & (c[..., 0] <= np.maximum(a[..., 0], b[..., 0]) + tol)
            & (np.minimum(a[..., 1], b[..., 1]) - tol <= c[..., 1])
            & (c[..., 1] <= np.maximum(a[..., 1], b[..., 1]) + tol))


def self_intersection(polygon: NDArray[np.float64], tol: float = 1e-12) -> tuple[int, int] | None:
    """The first pair of edges (i, j), i < j, of a closed polygon (V, 2) that meet although they
    are not neighbours (edge i joins vertex i to vertex i + 1), or None for a simple polygon.

    Neighbouring edges share a vertex and count only when they fold back onto each other
    (collinear and overlapping). Touching counts as meeting. The standard orientation test
    (Cormen et al., "Introduction to Algorithms", 33.1), over every pair of edges at once.
    """
    seg = polygon_segments(polygon)
    v = len(seg)
    i, j = np.triu_indices(v, k=1)
    p1, p2 = seg[i, 0], seg[i, 1]
    q1, q2 = seg[j, 0], seg[j, 1]
    o1, o2 = _orientation(p1, p2, q1, tol), _orientation(p1, p2, q2, tol)
    o3, o4 = _orientation(q1, q2, p1, tol), _orientation(q1, q2, p2, tol)
    meet = ((o1 * o2 < 0) & (o3 * o4 < 0)) \
        | ((o1 == 0) & _on_segment(p1, p2, q1, tol)) | ((o2 == 0) & _on_segment(p1, p2, q2, tol)) \
        | ((o3 == 0) & _on_segment(q1, q2, p1, tol)) | ((o4 == 0) & _on_segment(q1, q2, p2, tol))
    neighbours = (j == i + 1) | ((i == 0) & (j == v - 1))
    # Neighbours always meet at their shared vertex; they fold back when the far end of one
    # lies on the other (collinear, pointing back).
    shared_next = j == i + 1                          # edge i ends where edge j starts
    fold = np.where(shared_next, (o1 == 0) & (o2 == 0) & (_on_segment(p1, p2, q2, tol)
                                                         | _on_segment(q1, q2, p1, tol)),
                    (o1 == 0) & (o2 == 0) & (_on_segment(p1, p2, q1, tol)
                                             | _on_segment(q1, q2, p2, tol)))
    bad = np.flatnonzero(np.where(neighbours, fold & (v > 3), meet))
    return None if not len(bad) else (int(i[bad[0]]), int(j[bad[0]]))


def inside_polygon(points: NDArray[np.float64], polygon: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Whether each point (N, 2) lies strictly inside a closed polygon (V, 2) (even-odd rule)."""
    x = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    a = np.asarray(polygon, dtype=np.float64)
    b = np.roll(a, -1, axis=0)
    px, py = x[:, 0:1], x[:, 1:2]
    crosses = (a[None, :, 1] > py) != (b[None, :, 1] > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        xint = a[None, :, 0] + (py - a[None, :, 1]) * (b[None, :, 0] - a[None, :, 0]) \
            / (b[None, :, 1] - a[None, :, 1])
    return (np.count_nonzero(crosses & (px < xint), axis=1) % 2) == 1
