"""Theorem 1 with Remark 2's tolerances: the fan of T-bar triangles (a known, documented gap).

With the exact (22) a loop of T-bar triples round one apex closes only if 2 pi is a multiple of
the apex angle, which assumption 4 excludes. Remark 2's bands widen the apex angle to an
interval, so a fan of k triangles closes for k in [fan_size, ...]: k robots on a regular k-gon
of radius d_n round a (k+1)-th lose every spoke. `params.fan_size` gives the smallest such k
and world files with more robots than that get a `theorem1.fan` warning.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from core_helpers import EXP, SIM, pairwise
from lf_nav.core.graph import is_connected, keep_matrix
from lf_nav.core.params import fan_size
from lf_nav.core.sensing import Obstacles, sensing_graph


def _fan(k: int, radius: float) -> np.ndarray:
    ang = 2 * math.pi * np.arange(k) / k
    return np.vstack([np.zeros((1, 2)), radius * np.column_stack([np.cos(ang), np.sin(ang)])])


@pytest.mark.parametrize("p,k,radius", [(SIM, 20, 1.0), (SIM, 19, 1.0), (EXP, 12, 0.8)],
                         ids=["sim-20gon", "sim-19gon", "exp-12gon"])
def test_fan_meets_theorem1_assumptions(p, k: int, radius: float) -> None:
    x = _fan(k, radius)
    g_n = sensing_graph(x, Obstacles(), p) & (pairwise(x) <= p.d_n)
    assert is_connected(g_n)
    assert pairwise(x)[np.triu_indices(k + 1, 1)].min() >= p.d_c
    assert k >= fan_size(p)


@pytest.mark.xfail(strict=True, reason="known gap: Remark 2's bands let a T-bar fan close "
                   "(docs/CONTROL_LAW.md, Open problems 1)")
@pytest.mark.parametrize("p,k,radius", [(SIM, 20, 1.0), (EXP, 12, 0.8)],
                         ids=["sim-20gon", "exp-12gon"])
def test_fan_keeps_g_sigma_connected(p, k: int, radius: float) -> None:
    x = _fan(k, radius)
    keep = keep_matrix(x, np.zeros(k + 1), Obstacles(), p, n_rays=0)
    assert is_connected(keep & keep.T)


@pytest.mark.parametrize("p", [SIM, EXP], ids=["sim", "exp"])
def test_no_smaller_fan_closes(p) -> None:
    """A regular fan of fewer than fan_size triangles has chords above d_c + eps_c (or legs
    inside d_n - eps_n): no T-bar triple, G_sigma stays connected."""
    k = fan_size(p) - 1
    for radius in np.linspace(p.d_n - p.eps_n, p.d_n, 9):
        x = _fan(k, radius)
        keep = keep_matrix(x, np.zeros(k + 1), Obstacles(), p, n_rays=0)
        assert is_connected(keep & keep.T), (k, radius)


def test_fan_size_of_the_presets() -> None:
    assert fan_size(SIM) == 18 and fan_size(EXP) == 11


def test_world_with_more_robots_than_fan_size_is_warned() -> None:
    from lf_sim.model.world import world_from_mapping

    def world(k: int):
        x = _fan(k, 0.8)
        return world_from_mapping({
            "name": "fan", "params": "experiment",
            "robots": [{"name": f"r{i}", "x": float(a), "y": float(b), "yaw": 0.0}
                       for i, (a, b) in enumerate(x)],
            "leader": "r0", "path": [[0.0, 0.0], [1.0, 0.0]], "finish": {"arc_length": 1.0},
            "max_steps": 10})
    assert any(w.startswith("theorem1.fan") for w in world(12).warnings)   # 13 robots > 11
    assert not any(w.startswith("theorem1.fan") for w in world(10).warnings)  # 11 robots
