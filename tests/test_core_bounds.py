"""Magnitude (36)-(50) and Appendix D (104)-(108): hand cases and brute force."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from core_helpers import SIM
from lf_nav.core import bounds as bd
from lf_nav.core.geometry import phi_norm

PROP = settings(max_examples=300, deadline=None,
                suppress_health_check=[HealthCheck.filter_too_much])
SEED = st.integers(0, 2**32 - 1)
INF = math.inf


def test_con1_con2_col_hand_cases() -> None:
    v = np.array([1.0, 0.0])
    xs = np.array([[-0.8, 0.0], [0.5, 0.5], [0.0, -0.9]])      # behind, front, abeam (<= 0)
    assert bd.u_bar_con1(xs, v, 1.0) == pytest.approx(0.5 * (1.0 - 0.9))
    assert bd.u_bar_con2(xs, 3 * v) == pytest.approx(0.5)
    assert bd.u_bar_col(xs, v, 0.3) == pytest.approx(0.5 * (math.sqrt(0.5) - 0.3))
    assert bd.u_bar_con1(np.zeros((0, 2)), v, 1.0) == INF
    assert bd.u_bar_con2(xs[:1], v) == INF
    assert bd.u_bar_col(xs[:1], v, 0.3) == INF


def test_con2_keeps_a_front_neighbour_within_reach() -> None:
    """||u||^2 <= u^T x_ji (37): moving by u_bar_con2 never increases ||x_ji|| for j ahead."""
    x_j = np.array([0.02, 0.999])
    v = np.array([1.0, 0.0])
    b = bd.u_bar_con2(x_j[None], v)
    assert b == pytest.approx(0.02)
    assert np.linalg.norm(x_j - b * v) <= np.linalg.norm(x_j) + 1e-15
    assert np.linalg.norm(x_j - 2.5 * b * v) > np.linalg.norm(x_j)


def _first_contact_brute(points, v, d_o, t_max=2.0, k=20001):
    e = v / np.linalg.norm(v)
    t = np.linspace(0, t_max, k)
    ok = (np.linalg.norm(points[None] - t[:, None, None] * e, axis=-1) >= d_o).all(axis=1)
    bad = np.flatnonzero(~ok)
    return INF if bad.size == 0 else t[max(bad[0] - 1, 0)]


@PROP
@given(seed=SEED)
def test_obs_points_exact_is_the_first_contact(seed: int) -> None:
    rng = np.random.default_rng(seed)
    d_o = SIM.d_o
    pts = rng.uniform(-1, 1, (5, 2))
    assume(np.min(np.linalg.norm(pts, axis=1)) >= d_o)
    v = rng.normal(size=2)
    exact = bd.u_bar_obs_points(pts, v, d_o)
    brute = _first_contact_brute(pts, v, d_o)
    if brute == INF:
        assert exact == INF or exact >= 2.0 - 2.5e-4
    else:
        assert brute <= exact <= brute + 2.5e-4, (exact, brute)
    if np.isfinite(exact):     # feasible along the whole segment
        e = v / np.linalg.norm(v)
        s = np.linspace(0, exact, 1000)
        d = np.linalg.norm(pts[None] - s[:, None, None] * e, axis=-1).min()
        assert d >= d_o - 1e-12


@PROP
@given(seed=SEED, h=st.sampled_from([0.001, 0.0025, 0.01]))
def test_obs_points_discretized_is_conservative_and_on_the_grid(seed: int, h: float) -> None:
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-0.5, 0.5, (8, 2))
    assume(np.min(np.linalg.norm(pts, axis=1)) >= SIM.d_o)
    v = rng.normal(size=2)
    exact = bd.u_bar_obs_points(pts, v, SIM.d_o)
    assume(np.isfinite(exact))
    disc = bd.u_bar_obs_points(pts, v, SIM.d_o, resolution=h)
    assert exact - h < disc <= exact
    assert abs(disc / h - round(disc / h)) < 1e-9


@PROP
@given(seed=SEED)
def test_obs_circles_108_matches_dense_boundary_points(seed: int) -> None:
    rng = np.random.default_rng(seed)
    d_o = SIM.d_o
    c = np.column_stack([rng.uniform(-1.5, 1.5, (3, 2)), rng.uniform(0.05, 0.6, 3)])
    assume(np.all(np.abs(np.linalg.norm(c[:, :2], axis=1) - c[:, 2]) >= d_o))
    assume(np.all(np.linalg.norm(c[:, :2], axis=1) > c[:, 2]))     # robot outside discs
    v = rng.normal(size=2)
    a = np.linspace(0, 2 * np.pi, 20000, endpoint=False)
    pts = np.vstack([cc[:2] + cc[2] * np.column_stack([np.cos(a), np.sin(a)]) for cc in c])
    exact = bd.u_bar_obs_circles(c, v, d_o)
    sampled = bd.u_bar_obs_points(pts, v, d_o)
    if exact == INF:
        assert sampled == INF
    else:
        assert exact <= sampled + 1e-12 and sampled - exact < 1e-4, (exact, sampled)


@PROP
@given(seed=SEED)
def test_los_bound_48_keeps_d_l_and_is_tight(seed: int) -> None:
    rng = np.random.default_rng(seed)
    d_l = SIM.d_l
    x_j = rng.uniform(0.3, 1.0) * np.array([1.0, 0.0])
    pts = np.column_stack([rng.uniform(0.0, x_j[0], 6), rng.uniform(-0.3, 0.3, 6)])
    assume(np.all(np.abs(pts[:, 1]) > d_l))
    v = rng.normal(size=2)
    b = bd.u_bar_los(x_j[None], pts, v, d_l)
    e = v / np.linalg.norm(v)
    front = pts[np.sign(pts[:, 1]) == np.sign(e[1])]
    if front.shape[0] == 0 or e[1] == 0:
        assert b == INF
        return
    moved = lambda s: phi_norm(front - s * e, x_j[None]).min()      # noqa: E731
    assert moved(b) >= d_l - 1e-12
    assert moved(b * 1.01 + 1e-9) < d_l


def test_los_moving_along_the_link_gives_inf() -> None:
    x_j = np.array([[0.8, 0.0]])
    pts = np.array([[0.4, 0.06], [0.4, -0.06]])
    assert bd.u_bar_los(x_j, pts, np.array([1.0, 0.0]), SIM.d_l) == INF
    assert bd.u_bar_los(x_j, pts, np.array([0.0, 1.0]), SIM.d_l) == pytest.approx(0.01)


def test_input_from_bound_50() -> None:
    assert_allclose(bd.input_from_bound(np.array([3.0, 4.0]), 0.5), [0.3, 0.4])
    assert_allclose(bd.input_from_bound(np.array([0.003, 0.004]), 0.01), [0.003, 0.004])
    assert_allclose(bd.input_from_bound(np.zeros(2), 0.01), [0.0, 0.0])
    assert_allclose(bd.input_from_bound(np.array([1.0, 0.0]), 0.0), [0.0, 0.0])
