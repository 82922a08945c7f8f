"""Robot i's local observation (Remark 1 of the paper).

Everything robot i knows at step k, in its own body frame (origin at x_i, x axis forward):
the relative positions x_ji (6) of the robots j in S_i (those satisfying (7) and (8)) and the
detected obstacle points O_i ((9) and (10)). No identities and no world coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

__all__ = ["LocalObservation"]


def _empty(cols: int) -> NDArray[np.float64]:
    return np.zeros((0, cols), dtype=np.float64)


@dataclass(frozen=True)
class LocalObservation:
    """Robot i's local view [m; body frame of robot i].

    Attributes
    ----------
    robots : NDArray[np.float64], shape (n, 2)
        x_ji for every sensed robot j in S_i [m; body frame of robot i].
    obstacle_points : NDArray[np.float64], shape (p, 2)
        Detected obstacle points O_i [m; body frame of robot i].
    obstacle_circles : NDArray[np.float64], shape (c, 3)
        Optional circle approximation of the detected obstacles (Appendix D), rows
        [x, y, r] [m; body frame of robot i]; may be empty.
    """

    robots: NDArray[np.float64] = field(default_factory=lambda: _empty(2))
    obstacle_points: NDArray[np.float64] = field(default_factory=lambda: _empty(2))
    obstacle_circles: NDArray[np.float64] = field(default_factory=lambda: _empty(3))
