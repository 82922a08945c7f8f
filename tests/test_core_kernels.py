"""The compiled kernels of `lf_nav.core._kernels` against brute force written here.

Each brute force uses a different route to the same quantity (dense sampling plus bisection,
a 2x2 linear solve, sampling a segment), so a kernel that drifts from the math of (2)-(4),
(9)-(10) and (16)-(17) fails here even if it still agrees with the module that calls it.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from lf_nav.core import _kernels as K

COORD = st.floats(-2.0, 2.0)
SEEDS = st.integers(0, 2**31 - 1)
PROP = settings(max_examples=60, deadline=None)


def random_scene(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """An origin outside every disc, 0-4 circles and 0-4 segments within a 3 m box [m]."""
    rng = np.random.default_rng(seed)
    n_c, n_s = int(rng.integers(0, 5)), int(rng.integers(0, 5))
    circles = np.column_stack([rng.uniform(-1.5, 1.5, (n_c, 2)), rng.uniform(0.05, 0.6, n_c)])
    segs = rng.uniform(-1.5, 1.5, (n_s, 2, 2))
    while True:
        o = rng.uniform(-1.0, 1.0, 2)
        if all(math.dist(o, c[:2]) > c[2] + 1e-3 for c in circles):
            return o, np.ascontiguousarray(circles), np.ascontiguousarray(segs)


def brute_ray_circle(o: np.ndarray, d: np.ndarray, c: np.ndarray, t_max: float) -> float:
    """First t in [0, t_max] with ||o + t d - c|| = r: dense sign scan, then bisection."""
    f = lambda t: np.hypot(o[0] + t * d[0] - c[0], o[1] + t * d[1] - c[1]) - c[2]  # noqa: E731
    ts = np.linspace(0.0, t_max, 4001)
    fs = f(ts)
    cross = np.flatnonzero(np.sign(fs[:-1]) != np.sign(fs[1:]))
    if cross.size == 0:
        return math.inf
    lo, hi = ts[cross[0]], ts[cross[0] + 1]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if np.sign(f(mid)) == np.sign(f(lo)) else (lo, mid)
    return 0.5 * (lo + hi)


def brute_ray_segment(o: np.ndarray, d: np.ndarray, seg: np.ndarray) -> float:
    """t >= 0 with o + t d = a + s (b - a), s in [0, 1], by a 2x2 solve (inf if parallel)."""
    a, b = seg
    m = np.column_stack([d, a - b])
    if abs(np.linalg.det(m)) < 1e-12:
        return math.inf
    t, s = np.linalg.solve(m, a - o)
    return t if t >= 0.0 and 0.0 <= s <= 1.0 else math.inf


def min_grazing_margin(o: np.ndarray, d: np.ndarray, circles: np.ndarray) -> float:
    """Smallest |distance of a centre from the ray's line - r|: near 0 the hit is ill-posed."""
    if circles.shape[0] == 0:
        return math.inf
    rel = circles[:, :2] - o
    perp = np.abs(rel[:, 0] * d[1] - rel[:, 1] * d[0])
    return float(np.min(np.abs(perp - circles[:, 2])))


@PROP
@given(SEEDS)
def test_ray_hits_match_brute_force(seed: int) -> None:
    """(9)-(10): every evenly spaced ray's first hit is the nearest brute-force hit."""
    o, circles, segs = random_scene(seed)
    d_s, n_rays = 2.5, 72
    t, which, d_hit = K.ray_hits(float(o[0]), float(o[1]), circles, segs, d_s, n_rays)
    ang = np.arange(n_rays) * 2 * np.pi / n_rays
    d = np.column_stack([np.cos(ang), np.sin(ang)])
    hit = np.isfinite(t)
    assert_allclose(d_hit[hit], d[hit], atol=1e-15)       # rows of rays that hit something
    for k in range(n_rays):
        if min_grazing_margin(o, d[k], circles) < 1e-4:
            continue                                   # grazing: sampling cannot decide
        tc = [brute_ray_circle(o, d[k], c, d_s + 0.01) for c in circles]
        ts = [brute_ray_segment(o, d[k], s) for s in segs]
        best = min(tc + ts + [math.inf])
        expect = best if best <= d_s else math.inf
        if math.isinf(expect):
            assert math.isinf(t[k]), (seed, k, t[k])
            continue
        assert abs(t[k] - expect) < 1e-9, (seed, k, t[k], expect)
        if min(tc + [math.inf]) < min(ts + [math.inf]) - 1e-9:
            assert which[k] == int(np.argmin(tc)), (seed, k, which[k], tc)
        elif min(ts + [math.inf]) < min(tc + [math.inf]) - 1e-9:
            assert which[k] == -1, (seed, k, which[k])


@PROP
@given(SEEDS)
def test_targeted_hits_stop_at_the_first_boundary(seed: int) -> None:
    """A ray aimed at a boundary point returns it, or the nearer boundary point occluding it."""
    o, circles, segs = random_scene(seed)
    rng = np.random.default_rng(seed + 1)
    targets, ids = [], []
    for c, (cx, cy, r) in enumerate(circles):
        a = rng.uniform(0, 2 * np.pi)
        targets.append([cx + r * math.cos(a), cy + r * math.sin(a)])
        ids.append(c)
    for a, b in segs:
        targets.append(a + rng.uniform() * (b - a))
        ids.append(-1)
    if not targets:
        return
    tg = np.ascontiguousarray(targets, dtype=np.float64)
    hits, which = K.targeted_hits(float(o[0]), float(o[1]), circles, segs, 10.0, tg,
                                  np.array(ids, dtype=np.int64))
    assert hits.shape == tg.shape
    for p, h in zip(tg, hits):
        dist = math.dist(o, p)
        d = (p - o) / dist
        if min_grazing_margin(o, d, circles) < 1e-4:
            continue
        first = min([brute_ray_circle(o, d, c, dist + 0.01) for c in circles]
                    + [brute_ray_segment(o, d, s) for s in segs] + [dist])
        assert_allclose(h, o + min(first, dist) * d, atol=1e-9, err_msg=f"seed {seed}")


@PROP
@given(SEEDS)
def test_distances_match_sampling(seed: int) -> None:
    """(2)-(4): point-segment, segment-segment and segment-circle-boundary distances."""
    rng = np.random.default_rng(seed)
    p, q = rng.uniform(-1, 1, (3, 2)), rng.uniform(-1, 1, (3, 2))
    a, b = rng.uniform(-1, 1, (4, 2)), rng.uniform(-1, 1, (4, 2))
    circles = np.column_stack([rng.uniform(-1, 1, (4, 2)), rng.uniform(0.05, 0.8, 4)])
    s = np.linspace(0.0, 1.0, 2001)[:, None]
    tol = 3.0 / 2000                                       # sample spacing, segments <= 2.9 m
    for i in range(p.shape[0]):
        sp = p[i] + s * (q[i] - p[i])                      # samples of L(p_i, q_i)
        for k in range(a.shape[0]):
            sa = a[k] + s * (b[k] - a[k])
            d_ps = K.point_segment_distances(p[i:i + 1], a[k:k + 1], b[k:k + 1])[0, 0]
            assert -1e-12 <= np.linalg.norm(sa - p[i], axis=1).min() - d_ps < tol
            d_ss = K.segments_segments_distances(p[i:i + 1], q[i:i + 1], a[k:k + 1],
                                                 b[k:k + 1])[0, 0]
            brute = np.linalg.norm(sp[::20, None] - sa[None, ::20], axis=-1).min()
            assert -1e-12 <= brute - d_ss < 3e-2, (seed, i, k, d_ss, brute)
        for c in circles:
            d_sc = K.segments_circles_distances(p[i:i + 1], q[i:i + 1], c[None])[0, 0]
            brute = np.abs(np.linalg.norm(sp - c[:2], axis=1) - c[2]).min()
            assert -1e-12 <= brute - d_sc < tol, (seed, i, d_sc, brute)


@PROP
@given(SEEDS)
def test_los_geometry_matches_the_definitions(seed: int) -> None:
    """(16), (17): x_o in D_ij and ||phi(x_oi, x_ji)|| from the projection formulas."""
    rng = np.random.default_rng(seed)
    xs, pts = rng.uniform(-1, 1, (3, 2)), rng.uniform(-1, 1, (5, 2))
    in_d, g, dist = K.los_matrices(xs, pts)
    for o in range(5):
        for j in range(3):
            t = pts[o] @ xs[j] / (xs[j] @ xs[j])           # x_o = x_i + t x_ji + perp
            perp = pts[o] - t * xs[j]
            assert in_d[o, j] == (0.0 < t < 1.0) or abs(t) < 1e-12 or abs(t - 1) < 1e-12
            assert_allclose(dist[o, j], np.linalg.norm(perp), atol=1e-12)
            assert_allclose(g[o, j], xs[j][0] * pts[o][1] - xs[j][1] * pts[o][0], atol=1e-15)


def _dense_segment(p: np.ndarray, q: np.ndarray, n: int = 4001) -> np.ndarray:
    return p + np.linspace(0.0, 1.0, n)[:, None] * (q - p)


@PROP
@given(seed=SEEDS)
def test_point_triangle_dist_matches_barycentric_and_edges(seed: int) -> None:
    """Inside by barycentric coordinates (a 2x2 solve), else the nearest of dense edge samples."""
    rng = np.random.default_rng(seed)
    a, b = rng.uniform(-1.0, 1.0, (2, 2))
    if abs(a[0] * b[1] - a[1] * b[0]) < 1e-3:
        return                                      # degenerate: documented, never called so
    for p in rng.uniform(-1.5, 1.5, (20, 2)):
        lam = np.linalg.solve(np.column_stack([a, b]), p)
        inside = lam.min() >= 0.0 and lam.sum() <= 1.0
        edges = np.vstack([_dense_segment(np.zeros(2), a), _dense_segment(a, b),
                           _dense_segment(b, np.zeros(2))])
        ref = 0.0 if inside else np.linalg.norm(edges - p, axis=1).min()
        got = K.point_triangle_dist(p[0], p[1], a[0], a[1], b[0], b[1])
        assert abs(got - ref) <= 1e-3, (seed, p.tolist(), got, ref)


@PROP
@given(seed=SEEDS)
def test_nearest_obstacle_point_to_a_segment(seed: int) -> None:
    """circle_point_near_segment / segment_point_near_segment return a point of the obstacle
    whose distance to L(p, q) is the exact segment-obstacle distance."""
    rng = np.random.default_rng(seed)
    p, q, a, b = rng.uniform(-1.0, 1.0, (4, 2))
    if rng.integers(0, 4) == 0:
        q = p.copy()                                # a zero-length segment
    c, r = rng.uniform(-1.0, 1.0, 2), float(rng.uniform(0.05, 0.8))
    x, y = K.circle_point_near_segment(p[0], p[1], q[0], q[1], c[0], c[1], r)
    assert abs(math.hypot(x - c[0], y - c[1]) - r) <= 1e-12          # on the circle
    d = K.point_segment_dist(x, y, p[0], p[1], q[0], q[1])
    assert abs(d - K.segment_circle_dist(p[0], p[1], q[0], q[1], c[0], c[1], r)) <= 1e-9
    x, y = K.segment_point_near_segment(p[0], p[1], q[0], q[1], a[0], a[1], b[0], b[1])
    assert K.point_segment_dist(x, y, a[0], a[1], b[0], b[1]) <= 1e-12   # on L(a, b)
    d = K.point_segment_dist(x, y, p[0], p[1], q[0], q[1])
    ref = np.linalg.norm(_dense_segment(p, q)[:, None, :] - _dense_segment(a, b, 801)[None],
                         axis=2).min()
    assert abs(d - K.segment_segment_dist(p[0], p[1], q[0], q[1], a[0], a[1], b[0], b[1])
               ) <= 1e-9 and d <= ref + 1e-9
