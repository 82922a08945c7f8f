"""Theorem 1 under occlusion: robot i must not drop (i, j) through a (j, m) it cannot judge.

Rule (19) needs (j, m) in E_n, which robot i evaluates from its own view O_i. An obstacle hidden
from i can block L_jm; lf accepts (j, m) only if no detected point lies within d_l of the
triangle co{x_i, x_j, x_m} (docs/CONTROL_LAW.md, "Theorem 1 under occlusion"), and the sensor
aims a ray at every obstacle within d_l of a candidate L_jm (`sensing.targeted_points` (c)), so
the rule holds with ray-sampled O_i too. Each case drawn below is a genuine counter-example to
the segment-only test of (19) (i sees nothing within d_l of L_jm although L_jm is blocked), so
the property fails on that rule (checked against it: see the issue note).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from core_helpers import SIM, pairwise
from lf_nav.core.controller import group_inputs
from core_oracles import in_T
from lf_nav.core.geometry import point_segment_distance, rotation
from lf_nav.core.graph import is_connected, keep_matrix
from lf_nav.core.params import Params
from lf_nav.core.sensing import (Obstacles, segments_obstacle_distance, observe_indexed,
                                 point_obstacle_distance, sensing_graph, targeted_points)

MODES = [("points", 360, False), ("targeted rays only", 0, False), ("circles", 360, True)]


def _g_n(x: np.ndarray, ob: Obstacles, p: Params) -> np.ndarray:
    return sensing_graph(x, ob, p) & (pairwise(x) <= p.d_n)


def _circle_hidden(c_hid: np.ndarray, c_occ: np.ndarray) -> bool:
    """True if the disc c_occ (x, y, r) hides the whole disc c_hid from the origin."""
    d_h, d_o = np.hypot(*c_hid[:2]), np.hypot(*c_occ[:2])
    if not d_o + c_occ[2] < d_h - c_hid[2]:
        return False
    a_h, a_o = np.arcsin(c_hid[2] / d_h), np.arcsin(c_occ[2] / d_o)
    between = np.arccos(np.clip(c_hid[:2] @ c_occ[:2] / (d_h * d_o), -1.0, 1.0))
    return bool(between + a_h < a_o)


def _assert_theorem1_assumptions(x: np.ndarray, ob: Obstacles, p: Params) -> None:
    assert is_connected(_g_n(x, ob, p)), "assumption 1: G_n connected"
    d = pairwise(x)[np.triu_indices(len(x), 1)]
    assert d.min() >= p.d_c, f"assumption 2: (2) robots {d.min():.4f} m apart < d_c"
    assert point_obstacle_distance(x, ob).min() >= p.d_o, "assumption 2: (3)"


# --------------------------------------------------------------------------- the example
EXAMPLE_X = np.array([[0.0, 0.0], [0.9, 0.0], [0.5, 0.24]])          # i, j, m
EXAMPLE_OB = Obstacles(circles=np.array([[0.4293, 0.0874, 0.01],     # O1 hides O2 from i
                                         [0.7154, 0.1457, 0.005]]))  # O2 blocks L_jm


def test_example_is_a_valid_theorem1_case() -> None:
    """The example meets every assumption, O2 blocks (j, m) and is hidden from i."""
    _assert_theorem1_assumptions(EXAMPLE_X, EXAMPLE_OB, SIM)
    assert in_T(*EXAMPLE_X, SIM)
    d_o2 = point_segment_distance(EXAMPLE_OB.circles[1, :2], EXAMPLE_X[1], EXAMPLE_X[2])
    assert d_o2 - EXAMPLE_OB.circles[1, 2] < SIM.d_l            # (j, m) not in E_s
    assert not _g_n(EXAMPLE_X, EXAMPLE_OB, SIM)[1, 2]
    assert _circle_hidden(EXAMPLE_OB.circles[1], EXAMPLE_OB.circles[0])


def _keep(x: np.ndarray, yaws: np.ndarray, ob: Obstacles, p: Params, n_rays: int,
          circles: bool) -> np.ndarray:
    """Every robot's own N_i^sigma: points mode through `keep_matrix`, circles mode (Appendix
    D) through the batch path `group_inputs` (robot 0 leads a dummy path: sigma is the same)."""
    if not circles:
        return keep_matrix(x, yaws, ob, p, n_rays)
    return group_inputs(x, yaws, ob, p, leader=0, path_world=np.array([[0.0, 0.0], [1.0, 0.0]]),
                        n_rays=n_rays, use_circles=True)[1]


@pytest.mark.parametrize("mode,n_rays,circles", MODES, ids=[m[0] for m in MODES])
def test_example_keeps_g_sigma_connected(mode: str, n_rays: int, circles: bool) -> None:
    """Regression (issue 10, 1.): i used to drop (i, j) through the blocked (j, m)."""
    keep = _keep(EXAMPLE_X, np.zeros(3), EXAMPLE_OB, SIM, n_rays, circles)
    assert keep[0, 1] and keep[1, 0], f"{mode}: robot i or j dropped (i, j): {keep.tolist()}"
    assert is_connected(keep & keep.T)


def test_polygon_edge_blocker_hidden_by_a_circle() -> None:
    """The same triangle with a short wall (polygon edge) blocking L_jm behind O1."""
    wall = np.array([[[0.70, 0.150], [0.73, 0.141]]])
    ob = Obstacles(circles=EXAMPLE_OB.circles[:1], segments=wall)
    _assert_theorem1_assumptions(EXAMPLE_X, ob, SIM)
    assert not _g_n(EXAMPLE_X, ob, SIM)[1, 2]                       # the wall blocks (j, m)
    tp, tid = targeted_points(np.zeros(2), ob, SIM.d_s, EXAMPLE_X[1:], 0.0,
                              pair_len=SIM.d_n, pair_reach=SIM.d_l)
    on_wall = [q for q, c in zip(tp, tid) if c == -1
               and point_segment_distance(q, wall[0, 0], wall[0, 1]) < 1e-12
               and point_segment_distance(q, EXAMPLE_X[1], EXAMPLE_X[2]) < SIM.d_l]
    assert on_wall, "no targeted ray at the wall's point nearest to L_jm"
    for n_rays in (360, 0):
        keep = keep_matrix(EXAMPLE_X, np.zeros(3), ob, SIM, n_rays)
        assert keep[0, 1] and is_connected(keep & keep.T), (n_rays, keep.tolist())


def test_example_blocker_is_targeted() -> None:
    """Targeted rays (c) aim at O2 for the pair (j, m); the ray returns O1, its occluder."""
    tp, tid = targeted_points(np.zeros(2), EXAMPLE_OB, SIM.d_s, EXAMPLE_X[1:], 0.0,
                              pair_len=SIM.d_n, pair_reach=SIM.d_l)
    assert 1 in tid.tolist()
    o2 = tp[tid.tolist().index(1)]
    assert abs(np.hypot(*(o2 - EXAMPLE_OB.circles[1, :2])) - 0.005) < 1e-12
    assert point_segment_distance(o2, EXAMPLE_X[1], EXAMPLE_X[2]) < SIM.d_l
    obs, _ = observe_indexed(EXAMPLE_X, np.zeros(3), 0, EXAMPLE_OB, SIM, n_rays=0)
    on_o1 = np.abs(np.hypot(*(obs.obstacle_points - EXAMPLE_OB.circles[0, :2]).T) - 0.01)
    assert np.any(on_o1 < 1e-9), "the ray at O2 must return its occluder O1"


# --------------------------------------------------------------------------- property test
@st.composite
def occluded_triangles(draw: st.DrawFn) -> tuple[Params, np.ndarray, Obstacles, np.ndarray]:
    """A T-triple (i, j, m), a small circle blocking L_jm and a circle hiding it from i.

    Drawn in i's frame (i at the origin, j on the x axis), then rotated and shifted; an extra
    robot is added at random. Every case is filtered to Theorem 1's assumptions and to being a
    counter-example to the segment-only (19): i detects no point within d_l of L_jm.
    Sec. V preset only: with Sec. VI's d_o = 0.3 m and d_l = 0.2 m this construction almost
    never passes the filters (2 of 1,492 draws had G_n connected, none (3)).
    """
    p = SIM
    u = lambda lo, hi: draw(st.floats(lo, hi, allow_nan=False))          # noqa: E731
    r_j = u(0.6 * p.d_n, p.d_n)
    a = u(0.3, 0.8) * r_j
    h = u(0.2, 0.98) * p.d_del
    xi, xj, xm = np.zeros(2), np.array([r_j, 0.0]), np.array([a, h])
    # blocker: nearest point g < d_l from L_jm, on the side away from i
    f = u(0.25, 0.75)
    s = xj + f * (xm - xj)
    n_out = np.array([xm[1] - xj[1], xj[0] - xm[0]])
    n_out /= np.linalg.norm(n_out)
    if n_out @ s < 0.0:
        n_out = -n_out
    r2 = u(0.002, 0.03)
    g = u(0.05, 0.95) * p.d_l
    c2 = s + (g + r2) * n_out
    # occluder: on the ray from i to the blocker, subtending a larger angle
    t = u(0.3, 0.75)
    c1 = t * c2
    r1 = t * r2 * u(1.1, 2.5)
    circles = np.array([[*c1, r1], [*c2, r2]])
    x = np.array([xi, xj, xm])
    if draw(st.booleans()):
        ang, rad = u(-np.pi, np.pi), u(p.d_c, p.d_n)
        x = np.vstack([x, x[draw(st.integers(0, 2))] + rad * np.array([np.cos(ang),
                                                                      np.sin(ang)])])
    rot = rotation(u(-np.pi, np.pi))
    shift = np.array([u(-5.0, 5.0), u(-5.0, 5.0)])
    xw = x @ rot.T + shift
    circles_w = np.column_stack([circles[:, :2] @ rot.T + shift, circles[:, 2]])
    yaws = np.array([u(-np.pi, np.pi) for _ in range(len(x))])
    return p, xw, Obstacles(circles=circles_w), yaws


SETTINGS = settings(max_examples=300, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


@SETTINGS
@given(case=occluded_triangles(), mode=st.sampled_from(MODES))
def test_theorem1_holds_under_occlusion(case, mode) -> None:
    """Assumptions 1)-4) with an occluded blocker of (j, m) => G_sigma connected."""
    p, x, ob, yaws = case
    _, n_rays, circles = mode
    # Theorem 1's assumptions
    assume(is_connected(_g_n(x, ob, p)))
    assume(pairwise(x)[np.triu_indices(len(x), 1)].min() >= p.d_c)
    assume(point_obstacle_distance(x, ob).min() >= p.d_o)
    # a real counter-example to the segment-only rule: (i, j, m) in T with (i, j), (i, m) in
    # E_n, (j, m) blocked, and no point i detects within d_l of L_jm
    g_n = _g_n(x, ob, p)
    assume(g_n[0, 1] and g_n[0, 2] and not g_n[1, 2])
    assume(in_T(x[0], x[1], x[2], p))
    assert segments_obstacle_distance(x[1:2], x[2:3], ob)[0] < p.d_l
    assert _circle_hidden(ob.circles[1] - [*x[0], 0.0], ob.circles[0] - [*x[0], 0.0])
    obs, _ = observe_indexed(x, yaws, 0, ob, p, n_rays)
    body = (x - x[0]) @ rotation(yaws[0])
    seen = [point_segment_distance(q, body[1], body[2]) for q in obs.obstacle_points]
    assume(min(seen, default=np.inf) >= p.d_l)
    keep = _keep(x, yaws, ob, p, n_rays, circles)
    assert is_connected(keep & keep.T), (
        f"G_sigma disconnected: x={x.tolist()}, circles={ob.circles.tolist()}, "
        f"yaws={yaws.tolist()}, n_rays={n_rays}, keep={keep.astype(int).tolist()}")

