"""The extended method's terms (lf_nav.core.extended, docs/BEYOND.md), one at a time.

Each test builds a body-frame view where the term must act and checks what it changes; the
Theorem 2 property tests in test_core_theorems.py run every term with random views.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core_helpers import SIM
from lf_nav.core import extended as X
from lf_nav.core.controller import compute_input, input_bounds
from lf_nav.core.observation import LocalObservation
from lf_nav.core.potentials import follower_direction


def _direction(robots, points, ext, sigma=None, p=SIM, v=None):
    """(unit paper direction, extended direction); ``v`` replaces the paper's direction."""
    robots = np.asarray(robots, dtype=np.float64).reshape(-1, 2)
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    r = np.hypot(robots[:, 0], robots[:, 1])
    sig = np.ones(len(robots), dtype=bool) if sigma is None else np.asarray(sigma, bool)
    if v is None:
        v = follower_direction(robots, r, sig, points, p)
    v = np.asarray(v, dtype=np.float64)
    w = X.extended_direction(robots, r, sig, points, v, ext, p.kernel)
    return v / np.linalg.norm(v), w


def test_method_flags_and_errors() -> None:
    assert X.method_flags("paper") == X.PAPER == 0
    assert X.method_flags("extended") == X.EXTENDED == (X.SLIDE | X.CLOSE | X.COMPACT | X.MARGIN
                                                         | X.TURN | X.DETOUR | X.ANYLINK
                                                         | X.GATHER | X.COHESION | X.WAIT)
    assert X.DEFAULT_TERMS == tuple(X.TERMS)                         # every term
    assert X.method_flags("extended", ["wait", "cohesion"]) == X.WAIT | X.COHESION
    with pytest.raises(ValueError, match="method must be one of paper, extended"):
        X.method_flags("fancy")
    with pytest.raises(ValueError, match="unknown extended term 'warp'"):
        X.method_flags("extended", ["slide", "warp"])
    with pytest.raises(ValueError, match="method: extended"):
        X.method_flags("paper", ["slide"])


def test_paper_flags_leave_compute_input_unchanged() -> None:
    """ext = 0 is the paper bit for bit (the default of compute_input)."""
    obs = LocalObservation(robots=np.array([[0.3, 0.85], [0.45, 0.3]]),
                           obstacle_points=np.array([[0.2, -0.15], [0.5, 0.6]]))
    a, b = compute_input(obs, SIM), compute_input(obs, SIM, ext=X.PAPER)
    assert np.array_equal(a.u, b.u) and np.array_equal(a.v, b.v) and a.bounds == b.bounds


@pytest.mark.parametrize("gap, active", [(0.005, True), (0.015, True), (0.03, False)])
def test_slide_removes_the_component_into_a_touched_wall(gap: float, active: bool) -> None:
    """A wall d_o + gap below the robot and a direction 45 deg into it: within the margin
    (2 u_max) SLIDE keeps the along-wall part and drops the part into the wall; beyond it,
    or heading away from the wall, it changes nothing."""
    wall = np.array([[x, -(SIM.d_o + gap)] for x in np.linspace(-0.3, 0.3, 61)])
    robot = [[-0.9, 0.2]]
    into = np.array([1.0, -1.0]) / math.sqrt(2.0)
    _, w = _direction(robot, wall, X.SLIDE, v=into)
    if active:
        assert w[1] >= -1e-12 and w[0] > 0.5, w
    else:
        np.testing.assert_allclose(w, into, atol=1e-12)
    _, w = _direction(robot, wall, X.SLIDE, v=-into)
    np.testing.assert_allclose(w, -into, atol=1e-12)


def test_close_pulls_towards_the_occluded_neighbour_only_when_heading_there() -> None:
    """An obstacle point 6 cm from the line to j (inside the Phi_los band d_lr): a robot
    already heading for j turns further towards it; one heading away is left alone; with
    the point outside the band nothing changes."""
    j = np.array([0.8, 0.0])
    o = np.array([[0.4, 0.06]])
    toward = np.array([0.6, 0.8])                  # v^T x_j > 0
    _, w = _direction([j], o, X.CLOSE, v=toward)
    assert (w / np.linalg.norm(w)) @ (j / 0.8) > toward @ (j / 0.8) + 1e-3
    away = np.array([-0.6, 0.8])
    _, w = _direction([j], o, X.CLOSE, v=away)
    np.testing.assert_allclose(w, away, atol=1e-12)
    _, w = _direction([j], o + [0.0, 0.1], X.CLOSE, v=toward)   # 16 cm > d_lr: no pull
    np.testing.assert_allclose(w, toward, atol=1e-12)


def test_compact_pulls_towards_neighbours_ahead_inside_the_rest_length() -> None:
    """A neighbour ahead at 0.5 m (between d_r' and d_r): the paper's Phi_col pushes it away,
    COMPACT's shorter rest length pulls it in."""
    robots = np.array([[0.95, 0.0], [0.35, 0.35]])
    v, w = _direction(robots, np.zeros((0, 2)), X.COMPACT)
    u = robots[1] / np.linalg.norm(robots[1])
    assert v @ robots[1] > 0, "the second robot must be ahead for this test"
    assert (w / np.linalg.norm(w)) @ u > v @ u + 1e-6


@pytest.mark.parametrize("ext", [X.GATHER, X.GATHER | X.COMPACT])
def test_gather_pulls_towards_neighbours_behind_inside_the_rest_length(ext: int) -> None:
    """A preserved neighbour ahead at 0.95 m and one behind at 0.5 m (between d_r' and d_r):
    the paper's Phi_col pushes away from the one behind (COMPACT leaves that push as it is);
    GATHER, the shorter rest length for every preserved neighbour, pulls it in. With the one
    behind not preserved, GATHER acts on the one ahead exactly as COMPACT does."""
    robots = np.array([[0.95, 0.0], [-0.35, -0.35]])
    back = robots[1] / np.linalg.norm(robots[1])
    v, w_compact = _direction(robots, np.zeros((0, 2)), X.COMPACT)
    assert v @ robots[1] < 0, "the second robot must be behind for this test"
    _, w = _direction(robots, np.zeros((0, 2)), ext)
    assert (w / np.linalg.norm(w)) @ back > v @ back + 1e-3
    assert (w / np.linalg.norm(w)) @ back > (w_compact / np.linalg.norm(w_compact)) @ back + 1e-3
    _, w_kept = _direction(robots, np.zeros((0, 2)), ext, sigma=[True, False])
    v_kept, _ = _direction(robots, np.zeros((0, 2)), X.PAPER, sigma=[True, False])
    ahead = robots[0] / 0.95
    # only the one ahead is preserved: GATHER acts on it as COMPACT does (a stronger pull in)
    _, w_c = _direction(robots, np.zeros((0, 2)), X.COMPACT, sigma=[True, False])
    np.testing.assert_allclose(w_kept / np.linalg.norm(w_kept), w_c / np.linalg.norm(w_c),
                               atol=1e-12)
    assert (w_kept / np.linalg.norm(w_kept)) @ ahead >= v_kept @ ahead - 1e-12


def test_cohesion_on_local_free_space() -> None:
    """A robot 1.5 m away (sensed, beyond d_n) and an obstacle point 1.2 m away (O_i not
    empty: the paper has no cohesion term): COHESION pulls towards the far robot; with the
    point within d_n it does not."""
    robots = np.array([[0.5, 0.0], [0.0, 1.5]])
    sigma = [True, False]
    pts_far = np.array([[-1.2, 0.0]])
    v, w = _direction(robots, pts_far, X.COHESION, sigma)
    u = robots[1] / 1.5
    assert (w / np.linalg.norm(w)) @ u > v @ u + 1e-3
    v2, w2 = _direction(robots, np.array([[-0.6, 0.0]]), X.COHESION, sigma)
    np.testing.assert_allclose(w2 / np.linalg.norm(w2), v2, atol=1e-12)


@pytest.mark.parametrize("r_back, factor", [(0.5, 1.0), (0.8, 2.0 / 3.0), (0.9, 1.0 / 3.0),
                                            (0.99, X.WAIT_FLOOR)])
def test_wait_scales_the_leader_limit_in_free_space(r_back: float, factor: float) -> None:
    """(d_n - r_b) / (d_n - d_r) clipped to [WAIT_FLOOR, 1]; no scaling near obstacles."""
    robots = np.array([[-r_back, 0.0]])
    v = np.array([1.0, 0.0])
    none = np.zeros((0, 2))
    lim = X.leader_limit(robots, np.array([True]), none, v, 0.006, X.WAIT, SIM.kernel)
    assert lim == pytest.approx(0.006 * factor)
    near = np.array([[0.5, 0.5]])
    assert X.leader_limit(robots, np.array([True]), near, v, 0.006, X.WAIT,
                          SIM.kernel) == 0.006
    assert X.leader_limit(robots, np.array([True]), none, v, 0.006, X.SLIDE,
                          SIM.kernel) == 0.006


def test_margin_keeps_the_step_off_d_o_by_the_margin() -> None:
    """MARGIN: the step towards a point stops MARGIN_FRACTION d_o short of d_o."""
    obs = LocalObservation(robots=np.array([[0.9, 0.0]]),
                           obstacle_points=np.array([[SIM.d_o + 0.004, 0.5]]))
    a = compute_input(obs, SIM, ext=X.SLIDE)       # no margin
    b = compute_input(obs, SIM, ext=X.SLIDE | X.MARGIN)
    o = obs.obstacle_points[0]
    da, db = np.linalg.norm(o - a.u), np.linalg.norm(o - b.u)
    assert db >= SIM.d_o * (1 + X.MARGIN_FRACTION) - 1e-12
    assert db >= da - 1e-12
    assert math.isfinite(b.bounds["u_bar"])


def test_fallback_takes_the_paper_step_where_the_extended_one_is_blocked() -> None:
    """control_step keeps the extended direction only if its bound (49) is at least
    FALLBACK times the paper's; the chosen step is never shorter than FALLBACK x the paper's."""
    rng = np.random.default_rng(3)
    for _ in range(200):
        robots = rng.uniform(-1.0, 1.0, (3, 2))
        robots = robots[np.hypot(robots[:, 0], robots[:, 1]) > SIM.d_c + 0.01]
        pts = rng.uniform(-0.6, 0.6, (5, 2))
        pts = pts[np.hypot(pts[:, 0], pts[:, 1]) > SIM.d_o + 0.01]
        if robots.shape[0] == 0:
            continue
        obs = LocalObservation(robots=robots, obstacle_points=pts)
        a = compute_input(obs, SIM)
        b = compute_input(obs, SIM, ext=X.EXTENDED & ~X.MARGIN)
        assert b.bounds["u_bar"] >= X.FALLBACK * a.bounds["u_bar"] - 1e-15


@settings(max_examples=300, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), ext=st.sampled_from(
    [X.PAPER, X.EXTENDED, X.SLIDE, X.CLOSE, X.COMPACT, X.COHESION, X.WAIT, X.MARGIN, X.TURN,
     X.DETOUR, X.GATHER, X.DETOUR | X.ANYLINK,
     X.EXTENDED & ~(X.ANYLINK | X.GATHER | X.WAIT | X.COHESION)]),
       leader=st.booleans())
def test_the_applied_step_is_bounded_for_the_applied_direction(seed, ext, leader) -> None:
    """The invariant Theorem 2's argument needs (docs/CONTROL_LAW.md, "The extended method"):
    whatever direction the step takes, u_i = u_bar(v) v / ||v|| (or v) with u_bar(v) the bounds
    (36)-(49) *of that direction* v, recomputed here independently by `input_bounds`."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 6))
    robots = rng.uniform(-1.0, 1.0, (n, 2))
    robots = robots[np.hypot(robots[:, 0], robots[:, 1]) > SIM.d_c]
    pts = rng.uniform(-0.8, 0.8, (int(rng.integers(0, 12)), 2))
    pts = pts[np.hypot(pts[:, 0], pts[:, 1]) > SIM.d_o]
    obs = LocalObservation(robots=robots, obstacle_points=pts)
    path = np.array([[0.0, 0.0], [rng.uniform(-2, 2), rng.uniform(-2, 2)]]) if leader else None
    res = compute_input(obs, SIM, path_body=path, ext=ext)
    limit = SIM.u_max_leader if leader else SIM.u_max
    if leader and ext & X.WAIT:
        limit = X.leader_limit(np.ascontiguousarray(robots), res.sigma, np.ascontiguousarray(pts),
                               res.v, limit, ext, SIM.kernel)
    margin = X.MARGIN_FRACTION * SIM.d_o if ext & X.MARGIN else 0.0
    pts = np.ascontiguousarray(pts)
    b = input_bounds(np.ascontiguousarray(robots), np.ascontiguousarray(robots[res.sigma]),
                     pts, pts, np.zeros((0, 3)), False, res.v, limit, margin, SIM.kernel)
    assert res.bounds["u_bar"] == pytest.approx(b[5], abs=1e-15)
    nu, nv = np.linalg.norm(res.u), np.linalg.norm(res.v)
    assert nu <= b[5] + 1e-15
    if nu > 0:
        assert abs(res.u[0] * res.v[1] - res.u[1] * res.v[0]) <= 1e-12 * nv and res.u @ res.v > 0


def test_turn_frees_a_leader_blocked_by_a_neighbour_beside_it() -> None:
    """The leader at a 90 deg vertex, its follower right behind on the old leg and a hair ahead
    along the new one: (40) gives ~0 along the path (the paper's leader stalls); TURN takes a
    direction at most 30 deg off the path with a positive bound."""
    obs = LocalObservation(robots=np.array([[-0.76, 1e-9]]))
    path = np.array([[0.0, 0.0], [0.0, 2.0]])                   # the new leg, straight up
    a = compute_input(obs, SIM, path_body=path)
    b = compute_input(obs, SIM, path_body=path, ext=X.TURN)
    assert a.bounds["u_bar"] < 1e-8
    assert b.bounds["u_bar"] > 0.5 * SIM.u_max_leader
    ang = math.degrees(math.atan2(abs(b.v[0]), b.v[1]))
    assert 14.9 < ang < 30.1 and b.v[1] > 0
    free = compute_input(LocalObservation(robots=np.array([[0.0, -0.5]])), SIM, path_body=path,
                         ext=X.TURN)                           # not blocked: no turn
    np.testing.assert_allclose(free.v / np.linalg.norm(free.v), [0.0, 1.0], atol=1e-12)


def test_detour_frees_a_follower_pinned_to_an_inner_corner() -> None:
    """The view of Fig. 9, M = 2, 2 eta = 0.40 m, seed 0 at the second corner: the follower
    is pulled onto the inner corner by the leader (at d_n, ahead on the new leg) and by the
    robot behind; (28) pushes it off the corner in a direction that makes the leader a
    neighbour behind at d_n, so (36) gives ~0 and the paper (and extended without DETOUR)
    stays. DETOUR turns the direction by at most 75 deg and gets the full step."""
    lead = np.array([0.983, 0.183])
    lead *= (SIM.d_n - 1e-4) / np.linalg.norm(lead)
    corner = np.array([0.85, -0.52])
    corner *= (SIM.d_o + 0.0027) / np.linalg.norm(corner)
    obs = LocalObservation(robots=np.array([lead, [-0.069, -0.737]]),
                           obstacle_points=np.array([corner]))
    a = compute_input(obs, SIM)
    b = compute_input(obs, SIM, ext=X.EXTENDED & ~X.DETOUR)
    c = compute_input(obs, SIM, ext=X.EXTENDED)
    assert a.bounds["u_bar"] < 1e-4 and b.bounds["u_bar"] < 1e-4
    assert c.bounds["u_bar"] == pytest.approx(SIM.u_max)
    cos = (b.v @ c.v) / (np.linalg.norm(b.v) * np.linalg.norm(c.v))
    assert cos >= math.cos(math.radians(75.0)) - 1e-12       # a turn of at most 75 deg
    assert c.u @ lead > 0.0                                   # it closes up on the leader
    free = compute_input(LocalObservation(robots=np.array([[0.8, 0.0]])), SIM, ext=X.DETOUR)
    plain = compute_input(LocalObservation(robots=np.array([[0.8, 0.0]])), SIM)
    np.testing.assert_array_equal(free.u, plain.u)            # not blocked: no detour


def test_anylink_heads_for_a_neighbour_whose_line_of_sight_binds() -> None:
    """The corner stall of docs/BEYOND.md at 2 eta = 0.25 m (Fig. 8, phi1 = 90 deg, l0 = 10 m,
    seed 0; robot_9's own view at the last sample, its wall points thinned): the leader, just
    past the vertex, is 0.909 m away (not taut: below d_n - u_max) and their line of sight is
    at d_l from the inner corner. The paper and the extended method without ANYLINK stay
    (u_bar = 0); with ANYLINK (in the default) the follower moves the full u_max straight
    towards the leader, and that direction's own bounds, recomputed here, allow it."""
    wall = np.array([[-0.08566, -0.05526], [-0.07997, -0.06209], [-0.07444, -0.06899],
                     [-0.06713, -0.07675], [-0.05943, -0.08128], [-0.05343, -0.08494],
                     [-0.04749, -0.08867], [-0.04004, -0.09353]])
    pts = np.vstack([wall, [[0.67871, -0.38412]]])                  # the inner corner
    robots = np.array([[-0.61519, 0.5843], [0.76098, -0.49766]])    # behind; the leader
    assert np.linalg.norm(robots[1]) < SIM.d_n - SIM.u_max          # not a taut link
    obs = LocalObservation(robots=robots, obstacle_points=pts)
    paper = compute_input(obs, SIM)
    ext = compute_input(obs, SIM, ext=X.EXTENDED & ~X.ANYLINK)
    res = compute_input(obs, SIM, ext=X.EXTENDED)
    assert paper.bounds["u_bar"] == 0.0 and ext.bounds["u_bar"] == 0.0
    assert res.bounds["u_bar"] == pytest.approx(SIM.u_max)
    lead = robots[1] / np.linalg.norm(robots[1])
    np.testing.assert_allclose(res.v / np.linalg.norm(res.v), lead, atol=1e-12)
    b = input_bounds(robots, robots, pts, pts, np.zeros((0, 3)), False, lead, SIM.u_max,
                     X.MARGIN_FRACTION * SIM.d_o, SIM.kernel)
    assert b[5] >= np.linalg.norm(res.u) - 1e-15
    alone = compute_input(obs, SIM, ext=X.ANYLINK)                  # needs DETOUR
    np.testing.assert_array_equal(alone.u, paper.u)


def test_detour_heads_for_a_taut_link_when_every_turn_is_blocked() -> None:
    """A follower whose preserved neighbour is at d_n and whose own direction and all its
    DETOUR_ANGLES turns are blocked (each bound below 1 % of u_max, recomputed here) moves
    towards that neighbour: the link it keeps taut is the one it can release."""
    robots = np.array([[0.4255, -0.9048]])
    pts = np.array([[0.03503, -0.09955], [0.07079, -0.08285]])
    obs = LocalObservation(robots=robots, obstacle_points=pts)
    base = compute_input(obs, SIM, ext=X.EXTENDED & ~X.DETOUR)
    res = compute_input(obs, SIM, ext=X.EXTENDED)
    margin = X.MARGIN_FRACTION * SIM.d_o
    for a in (0.0,) + X.DETOUR_ANGLES:
        c, s = math.cos(a), math.sin(a)
        d = np.array([c * base.v[0] - s * base.v[1], s * base.v[0] + c * base.v[1]])
        b = input_bounds(robots, robots, pts, pts, np.zeros((0, 3)), False, d, SIM.u_max,
                         margin, SIM.kernel)
        assert b[5] < 0.01 * SIM.u_max
    assert res.bounds["u_bar"] > 0.5 * SIM.u_max
    np.testing.assert_allclose(res.v / np.linalg.norm(res.v), robots[0] / np.linalg.norm(
        robots[0]), atol=1e-12)
