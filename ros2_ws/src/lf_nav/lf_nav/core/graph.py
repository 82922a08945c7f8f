"""Graph metrics: Laplacian and Fiedler value (54), connectivity, and G_sigma (14)-(15).

    L = Delta - A,  Delta_i = sum_j A_ij                                          (54)

The Fiedler value is the second smallest eigenvalue of L (numpy.linalg.eigvalsh). For N = 1
there is no second eigenvalue: `fiedler_value` returns 0.0 by convention and `is_connected`
returns True; use `is_connected` to test connectivity.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from .deactivation import preserved_neighbors
from .geometry import within_d_n
from .params import Params
from .sensing import Obstacles, observe_indexed

__all__ = ["laplacian", "fiedler_value", "is_connected", "keep_matrix", "sigma_graph",
           "asymmetry_count"]


def laplacian(A: NDArray[np.bool_] | NDArray[np.float64]) -> NDArray[np.float64]:
    """Return L = Delta - A (54) of a symmetric adjacency matrix A (N,N)."""
    a = np.asarray(A, dtype=np.float64).copy()
    np.fill_diagonal(a, 0.0)
    return np.diag(a.sum(axis=1)) - a


def fiedler_value(A: NDArray[np.bool_] | NDArray[np.float64]) -> float:
    """Return the second smallest eigenvalue of L (54); 0.0 for N = 1 (convention)."""
    n = np.asarray(A).shape[0]
    if n < 2:
        return 0.0
    return float(np.linalg.eigvalsh(laplacian(A))[1])


def is_connected(A: NDArray[np.bool_] | NDArray[np.float64]) -> bool:
    """Return True if the undirected graph of A (N,N) is connected (True for N <= 1)."""
    a = np.asarray(A) != 0
    if a.shape[0] <= 1:
        return True
    # Imported here: scipy.sparse costs ~18 MiB and ~0.4 s per process, and the controllers
    # never test connectivity (the simulator, mocap-free analysis and batch runs do).
    from scipy.sparse.csgraph import connected_components
    n_comp, _ = connected_components(a | a.T, directed=False)
    return bool(n_comp == 1)


def keep_matrix(positions: NDArray[np.float64], yaws: NDArray[np.float64],
                obstacles: Obstacles, params: Params, n_rays: int,
                deactivation: bool = True) -> NDArray[np.bool_]:
    """Return K (N,N) with K[i, j] = j in N_i^sigma as robot i decides from `observe`.

    Calls `sensing.observe` and `deactivation.preserved_neighbors` (the very functions the
    controller uses) once per robot.
    """
    x = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    n = x.shape[0]
    keep = np.zeros((n, n), dtype=bool)
    for i in range(n):
        obs, idx = observe_indexed(x, yaws, i, obstacles, params, n_rays)
        nb = within_d_n(np.sum(obs.robots ** 2, axis=1), params.d_n)
        s = preserved_neighbors(obs.robots, obs.obstacle_points, params, nb) if deactivation \
            else nb
        keep[i, idx[s]] = True
    return keep


def sigma_graph(positions: NDArray[np.float64], yaws: NDArray[np.float64],
                obstacles: Obstacles, params: Params, n_rays: int,
                deactivation: bool = True) -> NDArray[np.bool_]:
    """Return the adjacency of G_sigma (14)-(15): an edge is kept iff both ends keep it.

    Parameters
    ----------
    positions : (N,2) [m; world frame]; yaws : (N,) [rad]; obstacles : world frame;
    params : Params; n_rays : rays per robot for O_i; deactivation : False gives G_n.
    """
    keep = keep_matrix(positions, yaws, obstacles, params, n_rays, deactivation)
    return keep & keep.T


def asymmetry_count(keep: NDArray[np.bool_]) -> int:
    """Return the number of pairs {i, j} where exactly one robot keeps the edge."""
    k = np.asarray(keep, dtype=bool)
    return int(np.count_nonzero(np.triu(k != k.T, 1)))
