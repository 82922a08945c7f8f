"""compute_input: contract, input validation, the deactivation switch, bounds (49)-(50)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from core_helpers import SIM, with_
from lf_nav.core.controller import BOUND_KEYS, ControlResult, compute_input
from lf_nav.core.observation import LocalObservation

TRIPLE = LocalObservation(robots=np.array([[0.9, 0.0], [0.45, 0.1]]))


def test_result_contract() -> None:
    res = compute_input(TRIPLE, SIM)
    assert isinstance(res, ControlResult)
    assert res.u.shape == (2,) and res.v.shape == (2,)
    assert res.neighbors.dtype == bool and res.sigma.dtype == bool
    assert set(res.bounds) == set(BOUND_KEYS)
    assert all(isinstance(b, float) for b in res.bounds.values())
    assert res.sigma.tolist() == [False, True] and res.neighbors.tolist() == [True, True]


def test_deactivation_switch_keeps_every_E_n_edge() -> None:
    res = compute_input(TRIPLE, SIM, deactivation=False)
    assert res.sigma.tolist() == [True, True]


def test_empty_observation_does_not_move_a_follower() -> None:
    res = compute_input(LocalObservation(), SIM)
    assert_allclose(res.u, 0.0) and assert_allclose(res.v, 0.0)
    assert math.isinf(res.bounds["u_bar_con1"]) and res.bounds["u_bar"] == SIM.u_max


@pytest.mark.parametrize("field,obs,path", [
    ("obs.robots", LocalObservation(robots=np.array([[np.nan, 0.0]])), None),
    ("obs.robots", LocalObservation(robots=np.array([[0.5, 0.0, 1.0]])), None),
    ("obs.robots", LocalObservation(robots=np.array([0.5, 0.0])), None),
    ("obs.robots", LocalObservation(robots=np.array([[0.0, 0.0]])), None),
    ("obs.obstacle_points", LocalObservation(obstacle_points=np.array([[np.inf, 0.0]])), None),
    ("path_body", LocalObservation(), np.array([[0.0, np.nan], [1.0, 0.0]])),
    ("path_body", LocalObservation(), np.zeros((0, 2))),
])
def test_malformed_input_raises_naming_the_field(field, obs, path) -> None:
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        compute_input(obs, SIM, path_body=path)


def test_circles_mode_validates_and_uses_appendix_d() -> None:
    bad = LocalObservation(obstacle_circles=np.array([[1.0, 0.0, np.nan]]))
    with pytest.raises(ValueError, match="obstacle_circles contains NaN"):
        compute_input(bad, SIM, use_circles=True)
    flat = LocalObservation(obstacle_circles=np.array([[1.0, 0.0, 0.0]]))
    with pytest.raises(ValueError, match=r"obstacle_circles radii must be > 0"):
        compute_input(flat, SIM, use_circles=True)
    path = np.array([[0.0, 0.0], [5.0, 0.0]])
    circ = LocalObservation(obstacle_circles=np.array([[0.6, 0.0, 0.495]]))
    res = compute_input(circ, SIM, path_body=path, use_circles=True)
    assert res.bounds["u_bar_obs"] == pytest.approx(0.6 - 0.595)
    assert_allclose(res.u, [0.005, 0.0], atol=1e-12)
    # a detected point on that circle is not counted twice; a point elsewhere is
    both = LocalObservation(obstacle_points=np.array([[0.105, 0.0], [0.2, 0.095]]),
                            obstacle_circles=np.array([[0.6, 0.0, 0.495]]))
    r2 = compute_input(both, SIM, path_body=path, use_circles=True)
    assert r2.bounds["u_bar_obs"] == pytest.approx(0.005)


@settings(max_examples=300, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), leader=st.booleans(), deact=st.booleans())
def test_u_is_along_v_and_within_every_bound(seed: int, leader: bool, deact: bool) -> None:
    rng = np.random.default_rng(seed)
    p = with_(SIM, u_max=0.05, u_max_leader=0.03)
    robots = rng.uniform(-1.5, 1.5, (int(rng.integers(0, 8)), 2))
    robots = robots[np.linalg.norm(robots, axis=1) >= p.d_c]
    pts = rng.uniform(-1.5, 1.5, (int(rng.integers(0, 40)), 2))
    pts = pts[np.linalg.norm(pts, axis=1) >= p.d_o]
    path = rng.uniform(-2, 2, (3, 2)) if leader else None
    res = compute_input(LocalObservation(robots=robots, obstacle_points=pts), p,
                        path_body=path, deactivation=deact)
    nu = np.linalg.norm(res.u)
    assert nu <= res.bounds["u_bar"] + 1e-15
    assert res.bounds["u_bar"] == min(res.bounds[k] for k in BOUND_KEYS[:-1] +
                                      ("u_bar",)) <= (p.u_max_leader if leader else p.u_max)
    nv = np.linalg.norm(res.v)
    if nu > 0:
        assert_allclose(res.u / nu, res.v / nv, atol=1e-12)
        assert nu == pytest.approx(min(nv, res.bounds["u_bar"]))
    assert (res.sigma <= res.neighbors).all()
