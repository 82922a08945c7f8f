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

__all__ = ["make_obstacles", "polygon_segments", "sample_polygon_boundary", "path_length"]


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
