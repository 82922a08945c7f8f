"""Checks along every step (lf_sim.model.metrics, lf_sim.model.along_step).

Two kinds of tests. Hand-made cases that break a constraint only between the end points of a
step: an endpoint-only check (``endpoint_counts``, what the metrics did before) finds nothing
in them, the step check must count them. Property tests that compare the closed forms with
dense sampling, and the sampled line of sight with a brute force that samples by another route.
"""

from __future__ import annotations

import math

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from lf_nav.core.geometry import segments_circles_distance, segments_segments_distance
from lf_nav.core.params import PRESETS
from lf_nav.core.sensing import Obstacles
from lf_sim.model.along_step import sampling_bound, step_extremes
from lf_sim.model.metrics import (
    LOS_SAMPLES, TOL, MetricsAccumulator, check_step, compute_metrics, count_violations,
    pair_indices, step_metrics, violated,
)

P = PRESETS["simulation"]  # d_c 0.3, d_o 0.1, d_n 1.0, d_l 0.05, u_max 0.01
NONE = Obstacles()
SEEDS = st.integers(0, 2**31 - 1)
PROP = settings(max_examples=80, deadline=None)
DENSE = 2048  # dense lambda grid: 2049 points, nesting the LOS_SAMPLES grid (32 | 2048)
PAIR = np.ones((2, 2), dtype=bool)
NO_LINKS = np.zeros((2, 2), dtype=bool)


def endpoint_counts(x0, x1, sigma, obstacles) -> dict[str, int]:
    """The broken reference: the constraints at both ends of the step only."""
    a = step_metrics(x0, sigma, obstacles, P)["violations"]
    b = step_metrics(x1, sigma, obstacles, P)["violations"]
    return {k: a[k] + b[k] for k in a}


# ------------------------------------------------------------------ hand-made steps

def test_robots_passing_within_d_c_mid_step_are_counted():
    """Both ends 0.5 m apart (> d_c); halfway the two robots are 0.1 m apart."""
    x0 = np.array([[0.0, 0.05], [0.5, -0.05]])
    x1 = np.array([[0.5, 0.05], [0.0, -0.05]])
    assert endpoint_counts(x0, x1, NO_LINKS, NONE)["d_c"] == 0
    c = check_step(x0, None, NONE, x1)
    assert_allclose(c.robot_distance, [0.1], atol=1e-15)
    assert count_violations(c, P)["d_c"] == 1
    # the same crossing as a run: counted once, in step 0
    m = compute_metrics(np.array([x0, x1]), ["a", "b"], 0, NONE, P,
                        np.array([NO_LINKS, NO_LINKS]), outcome="stuck")
    assert m["violations"]["d_c"] == 1 and m["min_robot_distance"] == pytest.approx(0.1)


def test_parallel_robots_keep_their_distance():
    """Equal steps: the distance is constant, the quadratic degenerates (u_ij = 0)."""
    x0 = np.array([[0.0, 0.0], [0.0, 0.31]])
    c = check_step(x0, None, NONE, x0 + [0.3, -0.2])
    assert_allclose(c.robot_distance, [0.31], atol=1e-15)
    assert count_violations(c, P)["d_c"] == 0


def test_step_through_a_circles_edge_region_is_counted():
    """Both ends 0.25 m from the circle (> d_o); the chord passes 0.05 m from it."""
    circle = Obstacles(circles=np.array([[0.0, 0.25, 0.2]]))
    x0, x1 = np.array([[-0.3, 0.0]]), np.array([[0.3, 0.0]])
    assert endpoint_counts(x0, x1, np.zeros((1, 1), bool), circle)["d_o"] == 0
    c = check_step(x0, None, circle, x1)
    assert_allclose(c.obstacle_distance, [0.05], atol=1e-15)
    assert count_violations(c, P)["d_o"] == 1
    # through the circle: the step meets its boundary, distance 0
    c = check_step(np.array([[-0.5, 0.25]]), None, circle, np.array([[0.5, 0.25]]))
    assert c.obstacle_distance[0] == 0.0


def test_step_through_a_wall_is_counted():
    """A thin polygon edge between the ends, both 0.15 m from it."""
    wall = Obstacles(segments=np.array([[[0.0, -1.0], [0.0, 1.0]]]))
    x0, x1 = np.array([[-0.15, 0.0]]), np.array([[0.15, 0.0]])
    assert endpoint_counts(x0, x1, np.zeros((1, 1), bool), wall)["d_o"] == 0
    c = check_step(x0, None, wall, x1)
    assert c.obstacle_distance[0] == 0.0 and count_violations(c, P)["d_o"] == 1


def test_link_blocked_only_mid_step_is_counted():
    """Two robots side by side sweep their link across a small circle."""
    dot = Obstacles(circles=np.array([[0.0, 0.0, 0.01]]))
    x0 = np.array([[-0.2, -0.4], [-0.2, 0.4]])   # link at x = -0.2: clearance 0.19
    x1 = np.array([[0.2, -0.4], [0.2, 0.4]])     # link at x = +0.2: clearance 0.19
    assert endpoint_counts(x0, x1, PAIR, dot)["los"] == 0
    c = check_step(x0, PAIR, dot, x1)
    assert c.links.tolist() == [[0, 1]]
    assert c.link_clearance[0] == 0.0  # lambda = 1/2 is a sample: the link crosses the dot
    assert count_violations(c, P)["los"] == 1
    # samples 0.025 m apart, the dot midway between two of them: the link crosses it
    # between samples, and the sampled value is within the stated bound of the true 0
    x0, x1 = np.array([[-0.4, -0.4], [-0.4, 0.4]]), np.array([[0.4, -0.4], [0.4, 0.4]])
    c = check_step(x0, PAIR, Obstacles(circles=np.array([[0.0125, 0.0, 0.01]])), x1)
    assert c.link_clearance[0] == pytest.approx(0.0025, abs=1e-15)
    assert sampling_bound(c.link_motion[0], LOS_SAMPLES) == pytest.approx(0.8 / 64)


def test_link_length_is_largest_at_an_end():
    """||x_ij + lambda u_ij|| is convex: the ends suffice, also when the middle is shorter."""
    x0 = np.array([[0.0, 0.0], [1.0, 0.5]])
    x1 = np.array([[0.0, 0.0], [1.0, -0.5]])    # the middle is 1.0 long, the ends 1.118
    c = check_step(x0, PAIR, NONE, x1)
    assert_allclose(c.link_length, [math.hypot(1.0, 0.5)], atol=1e-15)
    assert count_violations(c, P)["d_n"] == 1
    assert endpoint_counts(x0, x1, PAIR, NONE)["d_n"] == 2  # both ends are long too


def test_recorded_substeps_are_followed():
    """A recorded trajectory is a chain of straight steps: the chord from x(k) to x(k+1) is
    clear of the circle, the sample between them is not."""
    circle = Obstacles(circles=np.array([[0.0, 0.5, 0.2]]))
    x0, x1 = np.array([[-0.5, 0.0]]), np.array([[0.5, 0.0]])
    mid = np.array([[[0.0, 0.22]]])              # 0.08 m from the circle
    assert count_violations(check_step(x0, None, circle, x1), P)["d_o"] == 0
    c = check_step(x0, None, circle, x1, between=mid)
    assert_allclose(c.obstacle_distance, [0.08], atol=1e-12)
    assert count_violations(c, P)["d_o"] == 1
    m = compute_metrics(np.array([x0, x1]), ["a"], 0, circle, P,
                        np.zeros((2, 1, 1), bool), outcome="stuck", between=[mid])
    assert m["violations"]["d_o"] == 1


def test_inside_counts_as_d_o():
    """Deep inside a large disc the boundary is far; the caller's inside flag counts."""
    big = Obstacles(circles=np.array([[0.0, 0.0, 5.0]]))
    x = np.array([[0.0, 0.0]])
    assert count_violations(check_step(x, None, big), P)["d_o"] == 0
    c = check_step(x, None, big, inside=np.array([True]))
    assert violated(c, P)["d_o"].tolist() == [True]


def test_tolerance_is_stated_once():
    """Exactly at a bound, or within TOL of it, is no violation; beyond TOL it is."""
    for d, n in ((P.d_c, 0), (P.d_c - 0.5 * TOL, 0), (P.d_c - 2 * TOL, 1)):
        c = check_step(np.array([[0.0, 0.0], [d, 0.0]]), None, NONE)
        assert count_violations(c, P)["d_c"] == n, d
    for d, n in ((P.d_n, 0), (P.d_n + 0.5 * TOL, 0), (P.d_n + 2 * TOL, 1)):
        c = check_step(np.array([[0.0, 0.0], [d, 0.0]]), PAIR, NONE)
        assert count_violations(c, P)["d_n"] == n, d


def test_accumulator_measures_each_step_once_and_the_last_sample():
    acc = MetricsAccumulator(NONE, P, keep_series=True)
    xs = [np.array([[0.0, 0.05], [0.5, -0.05]]), np.array([[0.5, 0.05], [0.0, -0.05]]),
          np.array([[0.5, 0.5], [0.0, -0.5]])]
    assert acc.update(xs[0], NO_LINKS) is None
    m = acc.update(xs[1], NO_LINKS)          # step 0: the crossing
    assert m["violations"]["d_c"] == 1
    assert acc.update(xs[2], NO_LINKS)["violations"]["d_c"] == 0
    res = acc.result("stuck", 2)
    assert res["violations"]["d_c"] == 1 and res["along_step"] is True
    assert_allclose(acc.series["min_robot_distance"],
                    [0.1, math.hypot(0.5, 0.1), math.hypot(0.5, 1.0)])
    with pytest.raises(RuntimeError):
        acc.update(xs[0], NO_LINKS)


def test_pair_order():
    i, j = pair_indices(4)
    assert list(zip(i.tolist(), j.tolist())) == [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]
    x = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 2.0], [3.0, 0.0]])
    assert_allclose(check_step(x, None, NONE).robot_distance,
                    np.linalg.norm(x[i] - x[j], axis=1))


# ------------------------------------------------------------------ property tests

def lam_grid(n: int = DENSE) -> np.ndarray:
    """lambda = m / n, m = 0..n (exact binary fractions for n a power of two)."""
    return np.arange(n + 1) / n


def point_circle_boundary(z: np.ndarray, c: np.ndarray) -> np.ndarray:
    return np.abs(np.hypot(z[..., 0] - c[0], z[..., 1] - c[1]) - c[2])


def point_segment(z: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    t = np.clip(((z - a) @ ab) / max(ab @ ab, 1e-300), 0.0, 1.0)
    return np.linalg.norm(z - (a + t[..., None] * ab), axis=-1)


def random_step(rng: np.random.Generator, n: int, reach: float = 0.6):
    x0 = rng.uniform(-1.0, 1.0, (n, 2))
    u = rng.uniform(-reach, reach, (n, 2)) * (rng.uniform(size=(n, 1)) < 0.9)
    return x0, x0 + u


def random_obstacles(rng: np.random.Generator) -> Obstacles:
    n_c, n_s = int(rng.integers(0, 5)), int(rng.integers(0, 4))
    circles = np.column_stack([rng.uniform(-1.5, 1.5, (n_c, 2)), rng.uniform(0.02, 0.5, n_c)])
    return Obstacles(circles=circles, segments=rng.uniform(-1.5, 1.5, (n_s, 2, 2)))


def dense_separation(x0: np.ndarray, x1: np.ndarray) -> np.ndarray:
    """||p_0(lambda) - p_1(lambda)|| on the dense lambda grid, robots 0 and 1 moving together."""
    lam = lam_grid()[:, None]
    return np.linalg.norm((x0[0] - x0[1]) + lam * ((x1[0] - x1[1]) - (x0[0] - x0[1])), axis=1)


@PROP
@given(SEEDS)
def test_robot_distance_is_the_minimum_of_the_quadratic(seed):
    rng = np.random.default_rng(seed)
    x0, x1 = random_step(rng, 2)
    got = check_step(x0, None, NONE, x1).robot_distance[0]
    dense = dense_separation(x0, x1)
    slack = np.linalg.norm((x1[0] - x1[1]) - (x0[0] - x0[1])) / (2 * DENSE)
    assert dense.min() - slack - 1e-12 <= got <= dense.min() + 1e-12, (seed, got, dense.min())


@PROP
@given(SEEDS)
def test_robot_obstacle_distance_is_the_segment_distance(seed):
    rng = np.random.default_rng(seed)
    x0, x1 = random_step(rng, 1)
    obs = random_obstacles(rng)
    got = check_step(x0, None, obs, x1).obstacle_distance[0]
    z = x0[0] + lam_grid()[:, None] * (x1[0] - x0[0])
    d = np.full(len(z), np.inf)
    for c in obs.circles:
        d = np.minimum(d, point_circle_boundary(z, c))
    for a, b in obs.segments:
        d = np.minimum(d, point_segment(z, a, b))
    slack = np.linalg.norm(x1[0] - x0[0]) / (2 * DENSE)
    if np.isinf(d.min()):
        assert got == math.inf
    else:
        assert d.min() - slack - 1e-12 <= got <= d.min() + 1e-12, (seed, got, d.min())


@PROP
@given(SEEDS)
def test_link_length_is_the_dense_maximum(seed):
    rng = np.random.default_rng(seed)
    x0, x1 = random_step(rng, 2)
    got = check_step(x0, PAIR, NONE, x1).link_length[0]
    dense = dense_separation(x0, x1)
    assert got == pytest.approx(dense.max(), abs=1e-12)


def clearance_at(p: np.ndarray, q: np.ndarray, obs: Obstacles) -> np.ndarray:
    """Exact clearance of the links L(p_m, q_m) (the core's segment distances), (M,)."""
    d = np.full(len(p), np.inf)
    if len(obs.circles):
        d = np.minimum(d, segments_circles_distance(p, q, obs.circles).min(axis=1))
    if len(obs.segments):
        s = obs.segments
        d = np.minimum(d, segments_segments_distance(p, q, s[:, 0], s[:, 1]).min(axis=1))
    return d


@PROP
@given(SEEDS)
def test_sampled_los_against_brute_force(seed):
    """The kernel's LOS value is the minimum over its LOS_SAMPLES lambdas (no obstacle wrongly
    culled), lies within the stated bound of a 2049-lambda minimum, and its per-lambda
    distances agree with sampling each link densely (another route to the same distance)."""
    rng = np.random.default_rng(seed)
    x0, x1 = random_step(rng, 2)
    obs = random_obstacles(rng)
    if obs.empty:
        return
    c = check_step(x0, PAIR, obs, x1)
    got, motion = c.link_clearance[0], c.link_motion[0]
    assert motion == pytest.approx(max(np.linalg.norm(x1 - x0, axis=1)), abs=1e-15)

    def links(lam):
        lam = lam[:, None]
        return x0[0] + lam * (x1[0] - x0[0]), x0[1] + lam * (x1[1] - x0[1])

    grid = lam_grid(LOS_SAMPLES - 1)
    own = clearance_at(*links(grid), obs)
    own[0] = clearance_at(x0[None, 0], x0[None, 1], obs)[0]     # the kernel's exact ends
    own[-1] = clearance_at(x1[None, 0], x1[None, 1], obs)[0]
    assert got == pytest.approx(own.min(), abs=1e-15), (seed, got, own.min())
    dense = clearance_at(*links(lam_grid()), obs).min()
    assert dense - 1e-12 <= got <= dense + sampling_bound(motion, LOS_SAMPLES) + 1e-12, seed
    # along each sampled link, 4097 points: exact-in-mu distances are their minimum
    mu = lam_grid(4096)[:, None, None]
    p, q = links(grid)
    z = p[None] + mu * (q - p)[None]                       # (mu, lambda, 2)
    d = np.full(z.shape[:2], np.inf)
    for circ in obs.circles:
        d = np.minimum(d, point_circle_boundary(z, circ))
    for a, b in obs.segments:
        d = np.minimum(d, point_segment(z.reshape(-1, 2), a, b).reshape(z.shape[:2]))
    pts = d.min(axis=0)
    half_spacing = np.linalg.norm(q - p, axis=1) / (2 * 4096)   # the distance is 1-Lipschitz
    assert np.all(own <= pts + 1e-12), (seed, own, pts)
    assert np.all(pts <= own + half_spacing + 1e-12), (seed, own, pts)


@PROP
@given(SEEDS)
def test_chain_of_steps_is_the_worst_of_its_parts(seed):
    rng = np.random.default_rng(seed)
    x0, x1 = random_step(rng, 3)
    mid = x0 + rng.uniform(0.2, 0.8) * (x1 - x0) + rng.normal(0.0, 0.1, x0.shape)
    obs = random_obstacles(rng)
    sigma = ~np.eye(3, dtype=bool)
    whole = check_step(x0, sigma, obs, x1, between=mid[None])
    a, b = check_step(x0, sigma, obs, mid), check_step(mid, sigma, obs, x1)
    assert_allclose(whole.robot_distance, np.minimum(a.robot_distance, b.robot_distance))
    assert_allclose(whole.obstacle_distance, np.minimum(a.obstacle_distance,
                                                        b.obstacle_distance))
    assert_allclose(whole.link_length, np.maximum(a.link_length, b.link_length))
    assert_allclose(whole.link_clearance, np.minimum(a.link_clearance, b.link_clearance))


def test_kernel_input_checks():
    with pytest.raises(ValueError, match="xs must be"):
        step_extremes(np.zeros((0, 2, 2)), NO_LINKS, np.zeros((0, 3)), np.zeros((0, 2, 2)), 33)
    with pytest.raises(ValueError, match="sigma must be"):
        step_extremes(np.zeros((1, 2, 2)), np.zeros((3, 3), bool), np.zeros((0, 3)),
                      np.zeros((0, 2, 2)), 33)


def test_bag_resample_keeps_every_ground_truth_sample_between_grid_points():
    """The analysis's grid step is the chain through every robot's stamps inside it: robot a
    bends towards the circle between two grid points, which the chord would miss."""
    from lf_sim.bag.analysis import Track, resample
    t_a = np.array([10.0, 10.05, 10.1, 10.2])
    xy_a = np.array([[-0.5, 0.0], [0.0, 0.22], [0.5, 0.0], [0.6, 0.0]])
    t_b = np.array([10.0, 10.03, 10.1, 10.2])          # another clock: 10.03 is a vertex too
    xy_b = np.array([[5.0, 5.0], [5.0, 5.3], [5.0, 5.0], [5.0, 5.0]])
    tracks = {"a": Track("a", t_a, xy_a, np.zeros(4)), "b": Track("b", t_b, xy_b, np.zeros(4))}
    traj = resample(tracks, ["a", "b"], period=0.1)
    assert_allclose(traj.t, [10.0, 10.1, 10.2])
    assert [len(b) for b in traj.between] == [2, 0]
    assert_allclose(traj.between[0][:, 0], [[-0.2, 0.132], [0.0, 0.22]], atol=1e-12)
    assert_allclose(traj.between[0][:, 1], [[5.0, 5.3], [5.0, 5.3 - 0.3 * 2 / 7]], atol=1e-12)
    circle = Obstacles(circles=np.array([[0.0, 0.5, 0.2]]))
    none = np.zeros((3, 2, 2), dtype=bool)
    straight = compute_metrics(traj.positions, traj.names, 0, circle, P, none, outcome="stuck")
    chained = compute_metrics(traj.positions, traj.names, 0, circle, P, none, outcome="stuck",
                              between=traj.between)
    assert straight["violations"]["d_o"] == 0
    assert chained["violations"]["d_o"] == 1
    assert chained["min_obstacle_distance"] == pytest.approx(0.08)
    stamps = resample(tracks, ["a", "b"], period=0.1, grid="stamps")  # a's stamps: b's between
    assert [len(b) for b in stamps.between] == [1, 0, 0]


def test_compiled_cache_is_keyed_by_the_core_sources(tmp_path):
    """numba stamps a cached kernel with its own file only; along_step's kernels compile in the
    core's distances, so the cache directory must change with any edit of the core."""
    import shutil

    import numba

    from lf_nav.core import _jit
    core = Path(_jit.__file__).resolve().parent
    assert Path(numba.config.CACHE_DIR).name == _jit.CACHE_PREFIX + _jit.SOURCE_HASH
    copy = tmp_path / "core"
    shutil.copytree(core, copy, ignore=shutil.ignore_patterns("__pycache__"))
    assert _jit.source_hash(copy) == _jit.SOURCE_HASH
    geometry = copy / "geometry.py"
    geometry.write_text(geometry.read_text().replace("return math.sqrt(dx * dx + dy * dy)",
                                                     "return math.sqrt(dx * dx + dy * dy) + 0.0",
                                                     1))
    assert _jit.source_hash(copy) != _jit.SOURCE_HASH
