"""Link deactivation (16)-(24) with Remark 2, from robot i's view."""

from __future__ import annotations

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from core_helpers import EXP, SIM, pairwise, random_connected_config
from core_oracles import in_T, in_T_bar
from lf_nav.core.deactivation import preserved_neighbors
from lf_nav.core.geometry import rotation
from lf_nav.core.graph import asymmetry_count, is_connected, keep_matrix
from lf_nav.core.sensing import Obstacles

NONE = np.zeros((0, 2))


def sigma(robots, points=NONE, p=SIM):
    return preserved_neighbors(np.asarray(robots, float), np.asarray(points, float), p)


def test_T_drops_the_long_edge_with_m_on_either_side() -> None:
    for side in (1.0, -1.0):
        s = sigma([[0.9, 0.0], [0.45, 0.1 * side]])
        assert s.tolist() == [False, True], side


def test_T_needs_m_strictly_off_the_line_inside_D_and_within_d_del() -> None:
    assert sigma([[0.9, 0.0], [0.45, 0.0]]).tolist() == [True, True]        # sin alpha = 0
    assert sigma([[0.9, 0.0], [-0.31, 0.1]]).tolist() == [True, True]       # not in D_ij
    # m beyond x_j is not in D_ij (j kept), but j lies in D_im near L_im (m dropped)
    assert sigma([[0.6, 0.0], [0.7, 0.1]]).tolist() == [True, False]
    assert sigma([[0.9, 0.0], [0.45, 0.251]]).tolist() == [True, True]      # > d_del
    assert sigma([[0.9, 0.0], [0.45, 0.249]]).tolist() == [False, True]


def test_19_uses_i_detected_points_and_d_n() -> None:
    xs = [[0.9, 0.0], [0.45, 0.2]]
    blocking = [[0.675, 0.1]]                  # on L_jm: (j, m) not in E_n for i
    assert sigma(xs, blocking).tolist() == [True, True]
    elsewhere = [[0.0, -0.5]]
    assert sigma(xs, elsewhere).tolist() == [False, True]
    # (m, i) in E_n needs m in N_i: a far m does not deactivate
    assert sigma([[0.9, 0.0], [1.05, 0.1]]).tolist() == [True, False]


def isosceles(base: float, leg: float):
    """Apex J=(0,h), base P=(-b/2,0), Q=(b/2,0) (P, Q, J counter-clockwise)."""
    h = np.sqrt(leg ** 2 - base ** 2 / 4)
    return np.array([[-base / 2, 0.0], [base / 2, 0.0], [0.0, h]])


def test_T_bar_drops_exactly_one_long_edge_and_keeps_the_apex() -> None:
    """The orientation condition of (22): only one of the two legs is dropped."""
    p = SIM
    x = isosceles(p.d_c + 0.5 * p.eps_c, p.d_n - 0.5 * p.eps_n)
    keep = keep_matrix(x, np.zeros(3), Obstacles(), p, n_rays=0)
    g = keep & keep.T
    legs = [g[0, 2], g[1, 2]]
    assert sorted(legs) == [False, True], f"legs kept: {legs}"
    assert g[0, 1] and is_connected(g) and asymmetry_count(keep) == 0
    P, Q, J = x
    assert in_T_bar(P, J, Q, p) != in_T_bar(Q, J, P, p)


def test_T_bar_needs_the_tolerance_bands() -> None:
    p = SIM
    for base, leg in [(p.d_c + 1.5 * p.eps_c, p.d_n - 0.5 * p.eps_n),
                      (p.d_c + 0.5 * p.eps_c, p.d_n - 1.5 * p.eps_n)]:
        x = isosceles(base, leg)
        keep = keep_matrix(x, np.zeros(3), Obstacles(), p, n_rays=0)
        assert keep[~np.eye(3, dtype=bool)].all(), (base, leg)


def test_in_T_orientation() -> None:
    a, b, c = np.zeros(2), np.array([0.9, 0.0]), np.array([0.45, 0.1])
    assert in_T(a, b, c, SIM) and not in_T(b, a, c, SIM)


@settings(max_examples=300, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(3, 9), exp=st.booleans())
def test_symmetry_sigma_ij_equals_sigma_ji_when_both_sense_the_same_triples(seed, n,
                                                                           exp) -> None:
    """No obstacles and all robots within d_s of each other: both ends decide alike."""
    p = EXP if exp else SIM
    rng = np.random.default_rng(seed)
    x = random_connected_config(rng, n, p, rich=True)
    assume(x is not None and pairwise(x).max() <= p.d_s)
    yaws = rng.uniform(-np.pi, np.pi, n)
    keep = keep_matrix(x, yaws, Obstacles(), p, n_rays=0)
    assert asymmetry_count(keep) == 0, f"seed={seed}: asymmetric keep {keep.astype(int)}"


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), yaw=st.floats(-np.pi, np.pi))
def test_decision_is_invariant_to_the_body_frame_rotation(seed: int, yaw: float) -> None:
    rng = np.random.default_rng(seed)
    x = random_connected_config(rng, 6, SIM, rich=True)
    assume(x is not None)
    rel = x[1:] - x[0]
    pts = rng.uniform(-1, 1, (20, 2))
    rot = rotation(yaw)
    assert (sigma(rel, pts) == sigma(rel @ rot, pts @ rot)).all()


def test_link_ending_a_step_exactly_at_d_n_stays_a_neighbour():
    """(36) is exact, so a kept link can end a step at d_n plus a few ulps; it must stay in N_i.

    Measured in a batch run: d_n + 2.2e-16 m dropped the link from N_i and split G_n for good.
    """
    from lf_nav.core.controller import compute_input
    from lf_nav.core.observation import LocalObservation
    from lf_nav.core.params import PRESETS
    from lf_nav.core.sensing import neighbor_graph
    p = PRESETS["simulation"]
    r = p.d_n + 2.2e-16
    res = compute_input(LocalObservation(robots=np.array([[r, 0.0]])), p)
    assert res.neighbors.tolist() == [True] and res.sigma.tolist() == [True]
    positions = np.array([[0.0, 0.0], [r, 0.0]])
    E_s = np.ones((2, 2), dtype=bool) & ~np.eye(2, dtype=bool)
    assert neighbor_graph(positions, E_s, p)[0, 1]
    # ...while a link that is really longer than d_n is not a neighbour.
    res = compute_input(LocalObservation(robots=np.array([[p.d_n + 1e-9, 0.0]])), p)
    assert res.neighbors.tolist() == [False]
