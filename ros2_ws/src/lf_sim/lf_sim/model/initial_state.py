"""The paper's assumptions on the initial state, checked when a world is loaded.

Pure: (2) and (3) hold at k = 0 and G_n (11) is connected (the premise of Theorems 1 and 2),
with the core's distances and graphs (`lf_nav.core.sensing`, `lf_nav.core.graph`).
"""

from __future__ import annotations

from typing import Any, Iterator, Sequence

import numpy as np
from numpy.typing import NDArray

from lf_nav.core.graph import is_connected
from lf_nav.core.sensing import (Obstacles, neighbor_graph, point_obstacle_distance,
                                 sensing_graph)
from lf_sim.model.obstacles import inside_polygon, polygon_segments

__all__ = ["initial_state_problems"]


def initial_state_problems(names: Sequence[str], x: NDArray[np.float64], obstacles: Obstacles,
                           params: Any, *,
                           polygons: Sequence[NDArray[np.float64]] | None = None) -> list[str]:
    """Every broken assumption at k = 0: (2), (3), and G_n connected; empty when none.

    Parameters
    ----------
    names : sequence of str
        Robot names, index order.
    x : (N, 2) float64
        Initial positions [m; world frame].
    obstacles : Obstacles
        The core's obstacles (circles, and the polygons' edges as segments).
    polygons : sequence of (V, 2) float64, optional
        The polygons behind ``obstacles.segments``: then each problem of (3) names the robot
        and the obstacle (``obstacles.circles[i]``, ``obstacles.polygons[j]``), and a robot
        inside a polygon, however far from its edges, is refused too.
    """
    problems = []
    n = len(x)
    for i in range(n):
        for j in range(i + 1, n):
            d = float(np.linalg.norm(x[i] - x[j]))
            if d < params.d_c:
                problems.append(f"{names[i]} and {names[j]} start {d:.4g} m apart, closer "
                                f"than d_c = {params.d_c} m (2)")
    if polygons is not None:
        problems.extend(_obstacle_problems(names, x, obstacles.circles, polygons, params))
    elif len(obstacles.circles) or len(obstacles.segments):
        dist = point_obstacle_distance(x, obstacles)
        for i in np.flatnonzero(dist < params.d_o):
            problems.append(f"{names[i]} starts {dist[i]:.4g} m from an obstacle, closer than "
                            f"d_o = {params.d_o} m (3)")
    if n > 1:
        e_n = neighbor_graph(x, sensing_graph(x, obstacles, params), params)
        if not is_connected(e_n):
            problems.append("the initial G_n (11) is not connected: every robot needs a chain "
                            f"of neighbours within d_n = {params.d_n} m with line-of-sight "
                            f"clearance d_l = {params.d_l} m")
    return problems


def _obstacle_problems(names: Sequence[str], x: NDArray[np.float64],
                       circles: NDArray[np.float64], polygons: Sequence[NDArray[np.float64]],
                       params: Any) -> Iterator[str]:
    """(3) per robot and obstacle: inside it, or closer than d_o to its boundary."""
    for key, inside, dist in _each_obstacle(x, circles, polygons):
        for i in range(len(x)):
            if inside[i]:
                yield (f"{names[i]} starts inside {key} (3: every robot at least "
                       f"d_o = {params.d_o} m from every obstacle)")
            elif dist[i] < params.d_o:
                yield (f"{names[i]} starts {dist[i]:.4g} m from {key}, closer than "
                       f"d_o = {params.d_o} m (3)")


def _each_obstacle(x: NDArray[np.float64], circles: NDArray[np.float64],
                   polygons: Sequence[NDArray[np.float64]]
                   ) -> Iterator[tuple[str, NDArray[np.bool_], NDArray[np.float64]]]:
    """(key, inside (N,), distance to the boundary (N,) [m]) of every obstacle."""
    for c, (cx, cy, r) in enumerate(np.asarray(circles, dtype=np.float64).reshape(-1, 3)):
        centre = np.linalg.norm(x - np.array([cx, cy]), axis=1)
        yield f"obstacles.circles[{c}]", centre < r, np.abs(centre - r)
    for p, poly in enumerate(polygons):
        edges = Obstacles(segments=polygon_segments(poly))
        yield (f"obstacles.polygons[{p}]", inside_polygon(x, poly),
               point_obstacle_distance(x, edges))
