"""Property tests of Theorems 1 and 2 and Lemma 3 (paper Sec. IV, Appendices A-B)."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from core_helpers import (EXP, SIM, boundary_points, pairwise, random_connected_config,
                          random_obstacles, with_)
from lf_nav.core.controller import compute_input, input_bounds
from lf_nav.core.extended import (ANYLINK, CLOSE, COHESION, COMPACT, DETOUR, EXTENDED, GATHER,
                                  MARGIN, PAPER, SLIDE, TURN, WAIT)
from core_oracles import in_T
from lf_nav.core.geometry import point_segment_distance, rotation
from lf_nav.core.graph import is_connected, keep_matrix
from lf_nav.core.leader import path_to_body
from lf_nav.core.observation import LocalObservation
from lf_nav.core.params import validate
from lf_nav.core.sensing import (Obstacles, segments_obstacle_distance, observe_indexed,
                                 point_obstacle_distance, sensing_graph)

SEEDS = st.integers(0, 2**32 - 1)
SETTINGS = settings(max_examples=300, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
LAM = np.linspace(0.0, 1.0, 21)
TOL = 1e-9
#: The methods the Theorem 2 tests run: the paper, the extended default (every term), each
#: term alone (ANYLINK with the DETOUR it extends) and the previous default, without ANYLINK,
#: GATHER, WAIT and COHESION (docs/BEYOND.md: the bounds hold for any direction).
METHODS = st.sampled_from([PAPER, EXTENDED, SLIDE, CLOSE, COMPACT, COHESION, WAIT, MARGIN,
                           TURN, DETOUR, GATHER, DETOUR | ANYLINK,
                           EXTENDED & ~(ANYLINK | GATHER | WAIT | COHESION)])


# --------------------------------------------------------------------------- Theorem 1
@SETTINGS
@given(seed=SEEDS, n=st.integers(3, 10), preset=st.sampled_from(["sim", "exp"]))
def test_theorem1_sigma_graph_connected(seed: int, n: int, preset: str) -> None:
    """Assumptions 1)-4) (G_n connected, (2), (3), (20), assumption 4) => G_sigma connected."""
    p = SIM if preset == "sim" else EXP
    rng = np.random.default_rng(seed)
    x = random_connected_config(rng, n, p, rich=True)
    assume(x is not None)
    yaws = rng.uniform(-np.pi, np.pi, n)
    keep = keep_matrix(x, yaws, Obstacles(), p, n_rays=0)
    g_sigma = keep & keep.T
    g_n = sensing_graph(x, Obstacles(), p) & (pairwise(x) <= p.d_n)
    assert is_connected(g_n), "generator broke assumption 1"
    assert is_connected(g_sigma), (
        f"G_sigma disconnected (seed={seed}, preset={preset}); positions={x.tolist()}, "
        f"dropped={np.argwhere(g_n & ~g_sigma).tolist()}")


def test_theorem1_deactivation_happens_in_generated_configs() -> None:
    """The Theorem 1 generator must exercise (21) and (23), else the test above is vacuous."""
    rng = np.random.default_rng(7)
    dropped = 0
    for _ in range(100):
        x = random_connected_config(rng, 8, SIM, rich=True)
        if x is None:
            continue
        keep = keep_matrix(x, np.zeros(8), Obstacles(), SIM, n_rays=0)
        nb = (pairwise(x) <= SIM.d_n) & ~np.eye(8, dtype=bool)
        dropped += int(np.count_nonzero(nb & ~(keep & keep.T))) // 2
    assert dropped > 50, f"only {dropped} edges were deactivated over 100 configurations"


# --------------------------------------------------------------------------- Lemma 3
@settings(max_examples=400, deadline=None)
@given(seed=SEEDS, tight=st.booleans())
def test_lemma3_rotations_of_a_T_triple_are_not_in_T(seed: int, tight: bool) -> None:
    """(A, B, C) in T and (2), (20) => (C, A, B) not in T and (B, C, A) not in T.

    tight=True uses d_del = 0.999 d_c sin(pi/3), the edge of (20)."""
    p = with_(SIM, d_del=0.999 * SIM.d_c * np.sin(np.pi / 3)) if tight else SIM
    rng = np.random.default_rng(seed)
    h = rng.uniform(0.0, p.d_del)
    half = np.sqrt(p.d_c ** 2 - h ** 2)
    b_len = rng.uniform(max(p.d_c, 2 * half), p.d_n)
    c_x = rng.uniform(half, b_len - half)
    rot = rotation(rng.uniform(0, 2 * np.pi))
    a = rng.uniform(-1, 1, 2)
    b = a + rot @ np.array([b_len, 0.0])
    c = a + rot @ np.array([c_x, h * rng.choice([-1.0, 1.0])])
    pts = np.stack([a, b, c])
    assert np.min(pairwise(pts)[np.triu_indices(3, 1)]) >= p.d_c - 1e-12
    if not in_T(a, b, c, p):
        a, b = b, a                         # the other orientation is in T
    assume(in_T(a, b, c, p))
    assert not in_T(c, a, b, p), f"(C,A,B) in T for A={a}, B={b}, C={c}"
    assert not in_T(b, c, a, p), f"(B,C,A) in T for A={a}, B={b}, C={c}"


# --------------------------------------------------------------------------- Theorem 2
def _step_all(x, yaws, obstacles, p, n_rays, leader, path_world, ext=PAPER):
    n = x.shape[0]
    u = np.zeros((n, 2))
    keep = np.zeros((n, n), dtype=bool)
    sensed = np.zeros((n, n), dtype=bool)
    o_i = []
    for i in range(n):
        obs, idx = observe_indexed(x, yaws, i, obstacles, p, n_rays)
        path = path_to_body(path_world, x[i], yaws[i]) if i == leader else None
        res = compute_input(obs, p, path_body=path, ext=ext)
        rot = rotation(yaws[i])
        u[i] = rot @ res.u
        keep[i, idx[res.sigma]] = True
        sensed[i, idx] = True
        o_i.append(obs.obstacle_points @ rot.T + x[i])
        assert np.linalg.norm(res.u) <= (p.u_max_leader if i == leader else p.u_max) + 1e-15
    return u, keep, sensed, o_i


def _check_conditions(x, u, keep, sensed, o_i, clearance, p, label, tol35=TOL):
    """Check (32)-(35) on a 21 x 21 grid of (lambda_i, lambda_j); clearance(P, Q) gives the
    distance of each segment L(P_k, Q_k) to the obstacle set O used for (35)."""
    li, lj = np.meshgrid(LAM, LAM, indexing="ij")
    li, lj = li.ravel(), lj.ravel()
    n = x.shape[0]
    both = keep & keep.T
    worst35 = np.inf
    for i in range(n):
        pi = x[i] + li[:, None] * u[i]                                   # p_i samples
        if o_i[i].shape[0]:                                               # (34)
            d = np.linalg.norm(pi[:, None, :] - o_i[i][None], axis=-1).min()
            assert d >= p.d_o - TOL, f"{label}: (34) robot {i} at {d} < d_o"
        for j in range(i + 1, n):
            pj = x[j] + lj[:, None] * u[j]
            dist = np.linalg.norm(pi - pj, axis=1)
            if sensed[i, j]:                                              # (33)
                assert dist.min() >= p.d_c - TOL, f"{label}: (33) ({i},{j}) {dist.min()}"
            if both[i, j]:
                assert dist.max() <= p.d_n + TOL, f"{label}: (32) ({i},{j}) {dist.max()}"
                clear = float(clearance(pi, pj).min())                    # (35)
                worst35 = min(worst35, clear)
                assert clear >= p.d_l - tol35, f"{label}: (35) ({i},{j}) clearance {clear}"
    return worst35


def _theorem2_params(preset: str):
    p = with_(SIM, u_max=SIM.d_o - SIM.d_l, u_max_leader=SIM.d_o - SIM.d_l) \
        if preset == "sim_umax51" else EXP
    assert all(v.severity == "theorem3" for v in validate(p)), "test params break Thm 2"
    return p


def _leader_path(rng, x0):
    leader = int(rng.integers(0, x0.shape[0]))
    ang = rng.uniform(0, 2 * np.pi)
    return leader, x0[leader] + np.outer([0.0, 5.0], [np.cos(ang), np.sin(ang)])


@SETTINGS
@given(seed=SEEDS, n=st.integers(2, 7), n_circ=st.integers(0, 3), n_seg=st.integers(0, 3),
       preset=st.sampled_from(["sim_umax51", "exp"]), ext=METHODS)
def test_theorem2_exact_with_a_finite_obstacle_set(seed, n, n_circ, n_seg, preset,
                                                   ext) -> None:
    """Paper model with O a finite point set (every point within d_s is detected, (9)-(10)):
    (2), (3) at k, (20), (51) => (32)-(35) at every sampled point, to 1e-9 m; for the paper's
    direction and for the extended method's (``ext``)."""
    _theorem2_finite(seed, n, n_circ, n_seg, preset, ext, False)


def _theorem2_finite(seed, n, n_circ, n_seg, preset, ext, random_direction) -> None:
    p = _theorem2_params(preset)
    rng = np.random.default_rng(seed)
    x0 = random_connected_config(rng, n, p, rich=True)
    assume(x0 is not None)
    cloud = boundary_points(random_obstacles(rng, x0, p, n_circ, n_seg), 0.02)
    assume(cloud.shape[0] == 0 or
           np.min(np.linalg.norm(x0[:, None] - cloud[None], axis=-1)) >= p.d_o)
    yaws = rng.uniform(-np.pi, np.pi, n)
    leader, path_world = _leader_path(rng, x0)
    direction = None
    if random_direction:
        ang = rng.uniform(-np.pi, np.pi, n)
        direction = np.stack([np.cos(ang), np.sin(ang)], axis=1)

    def clearance(a, b):
        if cloud.shape[0] == 0:
            return np.full(a.shape[0], np.inf)
        return point_segment_distance(cloud, a, b).min(axis=0)

    u = np.zeros((n, 2))
    keep = np.zeros((n, n), dtype=bool)
    sensed = np.zeros((n, n), dtype=bool)
    o_i = []
    for i in range(n):
        rel = np.linalg.norm(x0 - x0[i], axis=1)
        idx = np.flatnonzero((rel <= p.d_s) & (rel > 0))                         # (7)
        idx = idx[clearance(np.repeat(x0[i][None], idx.size, 0), x0[idx]) >= p.d_l]  # (8)
        det = cloud[np.linalg.norm(cloud - x0[i], axis=1) <= p.d_s]             # (9)-(10)
        rot = rotation(yaws[i])
        obs = LocalObservation(robots=(x0[idx] - x0[i]) @ rot,
                               obstacle_points=(det - x0[i]) @ rot)
        path = path_to_body(path_world, x0[i], yaws[i]) if i == leader else None
        if direction is None:
            res = compute_input(obs, p, path_body=path, ext=ext)
            u[i] = rot @ res.u
        else:                           # any direction: the bounds (36)-(49) for it
            res = compute_input(obs, p, path_body=path)
            v = direction[i]
            kept = np.ascontiguousarray(obs.robots[res.sigma])
            pts = np.ascontiguousarray(obs.obstacle_points)
            b = input_bounds(np.ascontiguousarray(obs.robots), kept, pts, pts,
                             np.zeros((0, 3)), False, v,
                             p.u_max_leader if i == leader else p.u_max, 0.0, p.kernel)
            u[i] = rot @ (b[5] * v / np.linalg.norm(v))
            assert np.linalg.norm(u[i]) <= p.u_max + 1e-15
        keep[i, idx[res.sigma]] = True
        sensed[i, idx] = True
        o_i.append(det)
    _check_conditions(x0, u, keep, sensed, o_i, clearance, p,
                      f"seed={seed} n={n} preset={preset} ext={ext} random={random_direction}")


@SETTINGS
@given(seed=SEEDS, n=st.integers(2, 7), n_circ=st.integers(0, 3), n_seg=st.integers(0, 3),
       preset=st.sampled_from(["sim_umax51", "exp"]))
def test_theorem2_for_any_direction(seed, n, n_circ, n_seg, preset) -> None:
    """The claim the extended method rests on (docs/BEYOND.md): the bounds (36)-(49) keep
    (32)-(35) for *whatever* direction v_i each robot picks. Every robot (the leader too)
    takes a random unit direction and steps u_i = u_bar_i(v_i) v_i / ||v_i||."""
    _theorem2_finite(seed, n, n_circ, n_seg, preset, PAPER, True)


#: Evenly spaced rays per robot in the observe() test; the targeted rays come on top.
N_RAYS = 720


def tol34(p, n_rays: int, obstacles: Obstacles) -> float:
    """Bound on the (34) shortfall against the *true* boundary with point-sampled O_i.

    The first contact c of the path with the boundary is where v points, unknown when sensing,
    so it is in general not a targeted point. The evenly spaced ray nearest in angle to c
    (offset <= pi/n_rays) hits the same boundary at q, ||q - c|| <= g with
    g = R sin(pi/n) / cos(alpha + pi/n), R = d_o + u_max >= ||c - x_i|| and the incidence
    sin(alpha) <= u_max / d_o (c is the foot of a path point within u_max of x_i, and
    ||c - x_i|| >= d_o by (3)). (44) keeps the path >= d_o from q, and for a circle of radius r
    ||y - q||^2 = h^2 + (1 + h/r) ||q - c||^2 (h the path point's distance to the circle;
    factor 1 for a segment), so d_o - h <= d_o - sqrt(d_o^2 - kappa g^2),
    kappa = 1 + d_o / r_min. (docs/CONTROL_LAW.md, "Sensing".)"""
    half = np.pi / n_rays
    alpha = np.arcsin(min(p.u_max / p.d_o, 1.0))
    g = (p.d_o + p.u_max) * np.sin(half) / np.cos(alpha + half)
    kappa = 1.0 + (p.d_o / obstacles.circles[:, 2].min() if obstacles.circles.shape[0] else 0.0)
    return float(p.d_o - np.sqrt(max(p.d_o ** 2 - kappa * g * g, 0.0)))


@SETTINGS
@given(seed=SEEDS, n=st.integers(2, 7), n_circ=st.integers(0, 3), n_seg=st.integers(0, 3),
       preset=st.sampled_from(["sim_umax51", "exp"]), ext=METHODS)
def test_theorem2_with_observe_and_ray_sampled_obstacles(seed, n, n_circ, n_seg,
                                                         preset, ext) -> None:
    """observe() (evenly spaced + targeted rays) + compute_input for every robot: (32), (33)
    exact; (34) exact for the detected points; (35) exact (1e-9 m) against the *true*
    circles/segments -- the targeted rays put the point of D_ij closest to the line of L_ij
    in both O_i and O_j, which is all the proof of 4) needs; (34) against the true boundary
    within `tol34` (micrometres; the contact point depends on v)."""
    p = _theorem2_params(preset)
    rng = np.random.default_rng(seed)
    x0 = random_connected_config(rng, n, p, rich=True)
    assume(x0 is not None)
    obstacles = random_obstacles(rng, x0, p, n_circ, n_seg)
    assume(np.min(point_obstacle_distance(x0, obstacles)) >= p.d_o)
    yaws = rng.uniform(-np.pi, np.pi, n)
    leader, path_world = _leader_path(rng, x0)
    u, keep, sensed, o_i = _step_all(x0, yaws, obstacles, p, N_RAYS, leader, path_world, ext)
    tol = tol34(p, N_RAYS, obstacles)
    lam = np.linspace(0.0, 1.0, 21)[:, None]
    for i in range(n):                      # (34) against the true obstacles
        d = point_obstacle_distance(x0[i] + lam * u[i], obstacles).min()
        assert d >= p.d_o - tol - TOL, f"seed={seed}: (34) true obstacle, robot {i}: {d}"
    _check_conditions(x0, u, keep, sensed, o_i,
                      lambda a, b: segments_obstacle_distance(a, b, obstacles), p,
                      f"seed={seed} n={n} preset={preset}")


def test_tol34_values() -> None:
    """The stated (34) tolerance for the presets used (so the docs can quote it)."""
    assert tol34(_theorem2_params("sim_umax51"), N_RAYS, Obstacles()) < 3e-6
    assert tol34(EXP, N_RAYS, Obstacles()) < 4e-6
    assert tol34(SIM, 360, Obstacles(circles=[[0, 0, 0.5]])) < 7e-6
