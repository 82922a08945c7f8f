"""Leader: target path projection, lookahead, body frame, magnitude bounds (Sec. IV-C)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from core_helpers import SIM, with_
from lf_nav.core.controller import compute_input
from lf_nav.core.leader import (arc_length_of, arc_lengths_of, leader_direction, path_to_body,
                                point_at_arc_length, project_on_path)
from lf_nav.core.observation import LocalObservation

L_PATH = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])


def test_straight_path_direction_and_speed() -> None:
    v = leader_direction(np.array([[-1.0, 0.5], [5.0, 0.5]]), SIM)
    assert_allclose(np.linalg.norm(v), SIM.u_max_leader)
    target = np.array([SIM.leader_lookahead, 0.5])
    assert_allclose(v / np.linalg.norm(v), target / np.linalg.norm(target))


def test_carrot_stops_at_the_vertex_then_turns_and_clamps_at_the_end() -> None:
    p = with_(SIM, leader_lookahead=0.5)
    v = leader_direction(L_PATH - [0.8, 0.0], p)          # leader at (0.8, 0) on the path
    assert_allclose(v, [p.u_max_leader, 0.0], atol=1e-15)  # the carrot is the vertex (1, 0)
    v = leader_direction(L_PATH - [0.997, 0.0], p)        # 3 mm before the vertex: a 3 mm step
    assert_allclose(v, [0.003, 0.0], atol=1e-15)
    v = leader_direction(L_PATH - [1.0, 0.0], p)          # at the vertex: turn
    assert_allclose(v, [0.0, p.u_max_leader], atol=1e-15)
    v = leader_direction(L_PATH - [1.0 - 1e-10, 0.0], p)  # within VERTEX_TOL: reached, turn
    assert_allclose(v / np.linalg.norm(v), [0.0, 1.0], atol=1e-9)
    v = leader_direction(L_PATH - [1.0, 0.8], p)          # 0.2 before the end
    assert_allclose(v / np.linalg.norm(v), [0.0, 1.0], atol=1e-12)
    v = leader_direction(L_PATH - [1.0, 0.998], p)        # 2 mm before the end: a 2 mm step
    assert_allclose(v, [0.0, 0.002], atol=1e-12)
    assert_allclose(leader_direction(L_PATH - [1.0, 1.0], p), 0.0)     # at the end
    assert_allclose(leader_direction(L_PATH - [1.0, 1.3], p), 0.0)     # beyond the end
    assert_allclose(leader_direction(np.array([[0.3, 0.2]]), p), 0.0)  # one-point path


def test_off_path_leader_aims_at_the_clamped_carrot() -> None:
    v = leader_direction(L_PATH - [0.9, -0.1], SIM)       # 0.1 m off, before the corner
    target = np.array([0.1, 0.1])                         # vertex (1, 0) seen from (0.9, -0.1)
    assert_allclose(v, SIM.u_max_leader * target / np.linalg.norm(target), atol=1e-15)


def test_projection_ties_go_to_the_larger_arc_length() -> None:
    path = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])   # U shape
    s, d = project_on_path(np.array([0.5, 0.5]), path)
    assert d == pytest.approx(0.5) and s == pytest.approx(2.5)
    assert arc_length_of(np.array([0.5, -0.2]), path) == pytest.approx(0.5)
    assert_allclose(point_at_arc_length(path, 2.5), [0.5, 1.0])
    assert_allclose(point_at_arc_length(path, 99.0), [0.0, 1.0])


@settings(max_examples=200, deadline=None)
@given(x=st.floats(-2, 2), y=st.floats(-2, 2), yaw=st.floats(-np.pi, np.pi))
def test_path_to_body_round_trip_and_invariance(x: float, y: float, yaw: float) -> None:
    pos = np.array([x, y])
    body = path_to_body(L_PATH, pos, yaw)
    c, s = np.cos(yaw), np.sin(yaw)
    assert_allclose(body @ np.array([[c, s], [-s, c]]) + pos, L_PATH, atol=1e-12)
    assert arc_length_of(np.zeros(2), body) == pytest.approx(arc_length_of(pos, L_PATH),
                                                             abs=1e-9)


def test_leader_uses_the_same_magnitude_bounds() -> None:
    path = np.array([[0.0, 0.0], [5.0, 0.0]])
    free = compute_input(LocalObservation(), SIM, path_body=path)
    assert_allclose(free.u, [SIM.u_max_leader, 0.0])
    assert free.bounds["u_bar"] == pytest.approx(SIM.u_max_leader)
    behind = LocalObservation(robots=np.array([[-0.995, 0.0]]))
    res = compute_input(behind, SIM, path_body=path)
    assert res.bounds["u_bar_con1"] == pytest.approx(0.0025)
    assert_allclose(res.u, [0.0025, 0.0])
    wall = LocalObservation(obstacle_points=np.array([[0.104, 0.0]]))
    assert_allclose(compute_input(wall, SIM, path_body=path).u, [0.004, 0.0], atol=1e-12)


@settings(max_examples=300, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), k=st.integers(2, 40))
def test_small_path_fast_branch_equals_the_numpy_rule(seed: int, k: int) -> None:
    """Short paths use a plain-Python loop; it must equal projection + clamped carrot."""
    rng = np.random.default_rng(seed)
    path = np.cumsum(rng.uniform(-0.5, 0.5, (k, 2)), axis=0) - rng.uniform(-0.5, 0.5, 2)
    if rng.integers(0, 4) == 0:
        path[1] = path[0]                                   # a zero-length segment
    v = leader_direction(path, SIM)
    s, _ = project_on_path(np.zeros(2), path)
    total = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    if s >= total - 1e-12:
        assert_allclose(v, 0.0)
        return
    vertices = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))]
    ahead = vertices[vertices > s + 1e-12]
    s_c = min(s + SIM.leader_lookahead, ahead[0])
    t = point_at_arc_length(path, s_c)
    if np.linalg.norm(t) <= 1e-9:                           # vertex reached: the next carrot
        s_c = min(s_c + SIM.leader_lookahead, vertices[vertices > s_c + 1e-12][0])
        t = point_at_arc_length(path, s_c)
    step = min(SIM.u_max_leader, float(np.linalg.norm(t)))
    assert_allclose(v, step * t / np.linalg.norm(t), atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), k=st.integers(1, 12))
def test_arc_lengths_of_is_arc_length_of_per_point_and_brute_force(seed: int, k: int) -> None:
    """The vectorized projection equals the one-point one, and a dense sampling of the path."""
    rng = np.random.default_rng(seed)
    path = np.cumsum(rng.uniform(-0.5, 0.5, (k, 2)), axis=0)
    pts = rng.uniform(-1.5, 1.5, (7, 2))
    arcs = arc_lengths_of(pts, path)
    assert arcs.tolist() == [arc_length_of(p, path) for p in pts]
    if k < 2:
        return
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    s = np.linspace(0.0, seg.sum(), 20001)
    dense = np.column_stack([np.interp(s, np.r_[0.0, np.cumsum(seg)], path[:, c])
                             for c in (0, 1)])
    for p, a in zip(pts, arcs):                             # the point at arc a is closest
        d_min = np.linalg.norm(dense - p, axis=1).min()
        assert abs(np.linalg.norm(point_at_arc_length(path, a) - p) - d_min) < 1e-3, (seed, p)


def test_vertex_tolerance_is_the_actuation_resolution() -> None:
    """3.7e-5 m before the vertex (where the ROS demo's leader once stalled): model (1) takes
    the 3.7e-5 m step; with a 1 mm tolerance the vertex counts as reached and the leader turns."""
    pos = L_PATH - [1.0 - 3.7e-5, 0.0]
    assert_allclose(leader_direction(pos, SIM), [3.7e-5, 0.0], atol=1e-15)
    v = leader_direction(pos, SIM, vertex_tolerance=1e-3)
    assert v[1] > 0.99 * SIM.u_max_leader and abs(v[0]) < 1e-3 * SIM.u_max_leader
