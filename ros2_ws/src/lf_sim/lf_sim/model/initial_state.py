"""The paper's assumptions on the initial state, checked when a world is loaded.

Pure: (2) and (3) hold at k = 0 and G_n (11) is connected (the premise of Theorems 1 and 2),
with the core's distances and graphs (`lf_nav.core.sensing`, `lf_nav.core.graph`).
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np
from numpy.typing import NDArray

from lf_nav.core.graph import is_connected
from lf_nav.core.sensing import (Obstacles, neighbor_graph, point_obstacle_distance,
                                 sensing_graph)

__all__ = ["initial_state_problems"]


def initial_state_problems(names: Sequence[str], x: NDArray[np.float64], obstacles: Obstacles,
                           params: Any) -> list[str]:
    """Every broken assumption at k = 0: (2), (3), and G_n connected; empty when none.

    Parameters
    ----------
    names : sequence of str
        Robot names, index order.
    x : (N, 2) float64
        Initial positions [m; world frame].
    """
    problems = []
    n = len(x)
    for i in range(n):
        for j in range(i + 1, n):
            d = float(np.linalg.norm(x[i] - x[j]))
            if d < params.d_c:
                problems.append(f"{names[i]} and {names[j]} start {d:.4g} m apart, closer "
                                f"than d_c = {params.d_c} m (2)")
    if len(obstacles.circles) or len(obstacles.segments):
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
