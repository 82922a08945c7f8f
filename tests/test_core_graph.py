"""Graph metrics: Laplacian (54), Fiedler value, connectivity, G_sigma."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from core_helpers import SIM
from lf_nav.core.graph import (asymmetry_count, fiedler_value, is_connected, keep_matrix,
                               laplacian, sigma_graph)
from lf_nav.core.sensing import Obstacles


def path_graph(n: int) -> np.ndarray:
    a = np.zeros((n, n), bool)
    i = np.arange(n - 1)
    a[i, i + 1] = a[i + 1, i] = True
    return a


def test_laplacian_54() -> None:
    a = path_graph(3)
    assert_allclose(laplacian(a), [[1, -1, 0], [-1, 2, -1], [0, -1, 1]])


@pytest.mark.parametrize("n", [2, 3, 5, 10])
def test_fiedler_of_path_and_complete_graphs(n: int) -> None:
    assert fiedler_value(path_graph(n)) == pytest.approx(2 * (1 - np.cos(np.pi / n)))
    assert fiedler_value(~np.eye(n, dtype=bool)) == pytest.approx(n)


def test_disconnected_and_single_node() -> None:
    a = path_graph(4)
    a[1, 2] = a[2, 1] = False
    assert fiedler_value(a) == pytest.approx(0.0, abs=1e-12) and not is_connected(a)
    assert is_connected(path_graph(4))
    assert fiedler_value(np.zeros((1, 1))) == 0.0 and is_connected(np.zeros((1, 1)))


def test_sigma_graph_drops_the_long_edge_of_a_thin_triangle() -> None:
    x = np.array([[0.0, 0.0], [0.9, 0.0], [0.45, 0.1], [3.5, 0.0]])
    g = sigma_graph(x, np.array([0.3, -1.0, 2.0, 0.0]), Obstacles(), SIM, n_rays=0)
    assert not g[0, 1] and g[0, 2] and g[1, 2] and not g[:, 3].any()
    g_n = sigma_graph(x, np.zeros(4), Obstacles(), SIM, n_rays=0, deactivation=False)
    assert g_n[0, 1] and (g <= g_n).all()


def test_asymmetry_count() -> None:
    k = np.zeros((3, 3), bool)
    k[0, 1] = k[1, 0] = k[0, 2] = True
    assert asymmetry_count(k) == 1
    x = np.array([[0.0, 0.0], [0.9, 0.0], [0.45, 0.1]])
    assert asymmetry_count(keep_matrix(x, np.zeros(3), Obstacles(), SIM, 0)) == 0
