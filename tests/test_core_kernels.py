"""The compiled kernels of `lf_nav.core` against brute force written here.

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

from lf_nav.core import geometry as G
from lf_nav.core import sensing as S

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
    t, which = S.ray_hits(float(o[0]), float(o[1]), circles, segs, d_s, S.ray_table(n_rays))
    ang = np.arange(n_rays) * 2 * np.pi / n_rays
    d = np.column_stack([np.cos(ang), np.sin(ang)])
    assert_allclose(S.ray_table(n_rays), d, atol=1e-15)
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
    hits, which = S.targeted_hits(float(o[0]), float(o[1]), circles, segs, 10.0, tg,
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
            d_ps = G.point_segment_distances(p[i:i + 1], a[k:k + 1], b[k:k + 1])[0, 0]
            assert -1e-12 <= np.linalg.norm(sa - p[i], axis=1).min() - d_ps < tol
            d_ss = G.segments_segments_distances(p[i:i + 1], q[i:i + 1], a[k:k + 1],
                                                 b[k:k + 1])[0, 0]
            brute = np.linalg.norm(sp[::20, None] - sa[None, ::20], axis=-1).min()
            assert -1e-12 <= brute - d_ss < 3e-2, (seed, i, k, d_ss, brute)
        for c in circles:
            d_sc = G.segments_circles_distances(p[i:i + 1], q[i:i + 1], c[None])[0, 0]
            brute = np.abs(np.linalg.norm(sp - c[:2], axis=1) - c[2]).min()
            assert -1e-12 <= brute - d_sc < tol, (seed, i, d_sc, brute)


@PROP
@given(SEEDS)
def test_los_geometry_oracle_matches_the_definitions(seed: int) -> None:
    """(16), (17): the oracle's x_o in D_ij and ||phi(x_oi, x_ji)|| (tests/core_oracles.py,
    used by the follower tests) against the projection formulas."""
    rng = np.random.default_rng(seed)
    xs, pts = rng.uniform(-1, 1, (3, 2)), rng.uniform(-1, 1, (5, 2))
    from core_oracles import los_geometry
    in_d, g, dist = los_geometry(xs, pts)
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
        got = G.point_triangle_dist(p[0], p[1], a[0], a[1], b[0], b[1])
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
    x, y = S.circle_point_near_segment(p[0], p[1], q[0], q[1], c[0], c[1], r)
    assert abs(math.hypot(x - c[0], y - c[1]) - r) <= 1e-12          # on the circle
    d = G.point_segment_dist(x, y, p[0], p[1], q[0], q[1])
    assert abs(d - G.segment_circle_dist(p[0], p[1], q[0], q[1], c[0], c[1], r)) <= 1e-9
    x, y = S.segment_point_near_segment(p[0], p[1], q[0], q[1], a[0], a[1], b[0], b[1])
    assert G.point_segment_dist(x, y, a[0], a[1], b[0], b[1]) <= 1e-12   # on L(a, b)
    d = G.point_segment_dist(x, y, p[0], p[1], q[0], q[1])
    ref = np.linalg.norm(_dense_segment(p, q)[:, None, :] - _dense_segment(a, b, 801)[None],
                         axis=2).min()
    assert abs(d - G.segment_segment_dist(p[0], p[1], q[0], q[1], a[0], a[1], b[0], b[1])
               ) <= 1e-9 and d <= ref + 1e-9


# ---------------------------------------------------------------------------------------------
# the control-law kernels against numpy / brute-force statements of the paper

from core_helpers import EXP, SIM  # noqa: E402
from core_oracles import (_col_terms, dbarrier_numpy, triple_geometry)  # noqa: E402
from lf_nav.core import bounds as B  # noqa: E402
from lf_nav.core import controller as CT  # noqa: E402
from lf_nav.core import deactivation as D  # noqa: E402
from lf_nav.core import leader as L  # noqa: E402

PARAMS = st.sampled_from([SIM, EXP])


def _view(seed: int, p, n_max: int = 7, n_pts: int = 30) -> tuple[np.ndarray, np.ndarray]:
    """Random robots (within 1.3 d_n, >= d_c / 2 from the origin) and points [m; body]."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(0, n_max + 1))
    ang = rng.uniform(-np.pi, np.pi, n)
    rad = rng.uniform(0.5 * p.d_c, 1.3 * p.d_n, n)
    robots = np.ascontiguousarray(np.column_stack([rad * np.cos(ang), rad * np.sin(ang)]))
    pts = np.ascontiguousarray(rng.uniform(-1.2 * p.d_n, 1.2 * p.d_n, (int(rng.integers(0, n_pts)),
                                                                       2)))
    return robots, pts


@PROP
@given(SEEDS, PARAMS)
def test_deactivated_matches_the_sets_of_the_paper(seed: int, p) -> None:
    """(18)-(24) with Remark 2: sigma_ij = 0 iff some m gives (i, j, m) or (j, i, m) in T or
    T-bar (numpy `triple_geometry`), with ||x_jm|| <= d_n and co{x_i, x_j, x_m} at least d_l
    from every point (brute force: barycentric inside test and dense edge samples)."""
    robots, pts = _view(seed, p)
    nb = (robots ** 2).sum(axis=1) <= p.d_n ** 2
    xn = np.ascontiguousarray(robots[nb])
    if xn.shape[0] < 2:
        return
    got = D.deactivated(xn, pts, p.kernel)
    for a in range(xn.shape[0]):
        expect = False
        for b in range(xn.shape[0]):
            t1, t2, tb1, tb2, d_jm = triple_geometry(xn[a], xn[b], p)
            if not (t1 or t2 or tb1 or tb2) or d_jm > p.d_n + 1e-12:
                continue
            m = np.column_stack([xn[a], xn[b]])
            if abs(np.linalg.det(m)) < 1e-9:
                continue                                 # collinear: never in T or T-bar
            lam = np.linalg.solve(m, pts.T) if pts.size else np.zeros((2, 0))
            inside = (lam.min(axis=0) >= 0.0) & (lam.sum(axis=0) <= 1.0)
            edges = np.vstack([_dense_segment(np.zeros(2), xn[a], 801),
                               _dense_segment(xn[a], xn[b], 801),
                               _dense_segment(xn[b], np.zeros(2), 801)])
            d = np.where(inside, 0.0, np.linalg.norm(pts[:, None] - edges[None], axis=2).min(
                axis=1) if pts.size else np.zeros(0))
            if np.any(np.abs(d - p.d_l) < 5e-3):
                return                                   # sampling cannot decide: skip
            expect |= bool(np.all(d >= p.d_l))
        assert got[a] == expect, (seed, a, got[a], expect)


def _dphi_numpy(z, p):
    return _col_terms(z, p)[1]


@PROP
@given(st.floats(0.0, 2.5), PARAMS)
def test_potential_slopes_match_the_numpy_formulas(z: float, p) -> None:
    """(27) and the Phi_obs / Phi_los barriers: compiled slopes vs the numpy statements."""
    from lf_nav.core import potentials as pt
    assert_allclose(pt.dphi_col(z, p), _dphi_numpy(z, p), rtol=1e-12, atol=1e-12)
    assert_allclose(pt.dphi_obs(z, p), dbarrier_numpy(z, p.d_o, p.d_or, p.delta), rtol=1e-12,
                    atol=1e-12)
    assert_allclose(pt.dphi_los(z, p), dbarrier_numpy(z, p.d_l, p.d_lr, p.delta), rtol=1e-12,
                    atol=1e-12)


@PROP
@given(SEEDS, PARAMS)
def test_bounds_match_their_definitions(seed: int, p) -> None:
    """(36), (40), (43), (45)-(48) against numpy statements of the sets; (44) against the
    first contact found by sampling the step."""
    robots, pts = _view(seed, p)
    rng = np.random.default_rng(seed + 7)
    v = rng.uniform(-1.0, 1.0, 2) * p.u_max
    if np.hypot(*v) == 0.0:
        return
    proj = robots @ v
    r = np.hypot(robots[:, 0], robots[:, 1])
    back = r[proj <= 0.0]
    assert_allclose(B.u_bar_con1(robots, v, p.d_n), max(0.5 * (p.d_n - back.max()), 0.0)
                    if back.size else math.inf, rtol=1e-12)
    front = proj[proj > 0.0]
    assert_allclose(B.u_bar_con2(robots, v), front.min() / np.hypot(*v) if front.size
                    else math.inf, rtol=1e-12)
    near = r[proj > 0.0]
    assert_allclose(B.u_bar_col(robots, v, p.d_c), max(0.5 * (near.min() - p.d_c), 0.0)
                    if near.size else math.inf, rtol=1e-12)
    # (44): the first s ||v|| at which a point comes within d_o, by sampling s
    e = v / np.hypot(*v)
    got = B.u_bar_obs_points(pts, v, p.d_o, 0.0)
    if pts.shape[0]:
        s = np.linspace(0.0, 3.0, 30001)
        dist = np.linalg.norm(pts[None, :, :] - s[:, None, None] * e, axis=2).min(axis=1)
        bad = np.flatnonzero(dist < p.d_o)
        if pts.size and np.linalg.norm(pts, axis=1).min() < p.d_o:
            return                                       # already inside: clamped, see bounds
        expect = s[bad[0]] if bad.size else math.inf
        assert (math.isinf(got) and math.isinf(expect)) or abs(got - expect) <= 2e-4, (got,
                                                                                      expect)
    # (45)-(48): per neighbour, the points of D_ij on the side v moves towards
    expect = math.inf
    for xj in robots:
        t = pts @ xj / (xj @ xj)
        g = xj[0] * pts[:, 1] - xj[1] * pts[:, 0]                # x_oi^T H x_ji
        s_side = xj[0] * v[1] - xj[1] * v[0]
        o_f = (t > 0.0) & (t < 1.0) & (g * s_side > 0.0)          # (45)
        if o_f.any():
            d_bar = np.abs(g[o_f]).min() / np.hypot(*xj)          # (46)
            sin_t = abs(s_side) / (np.hypot(*xj) * np.hypot(*v))
            expect = min(expect, max(d_bar - p.d_l, 0.0) / sin_t)  # (48)
    assert_allclose(B.u_bar_los(robots, pts, v, p.d_l), expect, rtol=1e-9)


def _leader_numpy(path: np.ndarray, p, tol: float) -> np.ndarray:
    """The leader's carrot by numpy: dense projection of the origin, clamped carrot."""
    seg = np.diff(path, axis=0)
    length = np.hypot(seg[:, 0], seg[:, 1])
    s0 = np.concatenate([[0.0], np.cumsum(length)])
    t = np.clip(-(path[:-1] * seg).sum(axis=1) / np.where(length > 0, length ** 2, 1.0), 0, 1)
    foot = path[:-1] + t[:, None] * seg
    d = np.hypot(foot[:, 0], foot[:, 1])
    s = s0[:-1] + t * length
    best = np.flatnonzero(d <= d.min() + 1e-12)
    s_star = s[best].max()
    if s_star >= s0[-1] - 1e-12:
        return np.zeros(2)

    def carrot(a):
        ahead = s0[s0 > a + 1e-12]
        return min(a + p.leader_lookahead, ahead[0] if ahead.size else s0[-1])

    def point(a):
        return np.array([np.interp(a, s0, path[:, 0]), np.interp(a, s0, path[:, 1])])

    s_c = carrot(s_star)
    c = point(s_c)
    if np.hypot(*c) <= tol and s_c < s0[-1] - 1e-12:
        c = point(carrot(s_c))
    dist = np.hypot(*c)
    return np.zeros(2) if dist <= 1e-12 else min(p.u_max_leader, dist) / dist * c


@PROP
@given(SEEDS, PARAMS)
def test_leader_direction_matches_numpy(seed: int, p) -> None:
    """Sec. IV-B: projection, carrot clamped at the next vertex, step towards it (numpy)."""
    rng = np.random.default_rng(seed)
    path = np.ascontiguousarray(np.cumsum(rng.uniform(-0.6, 0.6, (int(rng.integers(2, 7)), 2)),
                                          axis=0) - rng.uniform(-0.3, 0.3, 2))
    if rng.integers(0, 3) == 0:                          # start on a vertex
        path -= path[int(rng.integers(0, path.shape[0]))]
    got = L.leader_direction_kernel(path, p.kernel, 1e-9)
    assert_allclose(got, _leader_numpy(path, p, 1e-9), atol=1e-12, err_msg=f"seed {seed}")


def _segment_distance_numpy(p: np.ndarray, q: np.ndarray, a: np.ndarray, b: np.ndarray
                            ) -> float:
    """Distance of L(p, q) and L(a, b): 0 if a 2x2 solve finds a crossing, else the smallest
    end-to-segment distance by clamped projection."""
    m = np.column_stack([q - p, a - b])
    if abs(np.linalg.det(m)) > 1e-12:
        s, u = np.linalg.solve(m, a - p)
        if 0.0 <= s <= 1.0 and 0.0 <= u <= 1.0:
            return 0.0

    def point_seg(o, c, d):
        e = d - c
        t = np.clip((o - c) @ e / (e @ e), 0.0, 1.0) if e @ e > 0 else 0.0
        return float(np.linalg.norm(o - (c + t * e)))
    return min(point_seg(p, a, b), point_seg(q, a, b), point_seg(a, p, q), point_seg(b, p, q))


@PROP
@given(SEEDS)
def test_sensing_edges_match_sampled_line_of_sight(seed: int) -> None:
    """(7)-(8): E_s by distance and the clearance of L_ij sampled densely."""
    o, circles, segs = random_scene(seed)
    rng = np.random.default_rng(seed)
    x = np.ascontiguousarray(rng.uniform(-1.5, 1.5, (5, 2)))
    d_s, d_l = 1.5, 0.05
    e_s = S.sensing_edges(x, circles, segs, d_s, d_l)
    assert (e_s == e_s.T).all() and not e_s.diagonal().any()
    assert (S.sensed_indices(x, 2, circles, segs, d_s, d_l) == np.flatnonzero(e_s[2])).all()
    for i in range(5):
        for j in range(i + 1, 5):
            line = _dense_segment(x[i], x[j], 3001)
            clear = math.inf
            for c in circles:
                clear = min(clear, np.abs(np.linalg.norm(line - c[:2], axis=1) - c[2]).min())
            for a, b in segs:
                clear = min(clear, _segment_distance_numpy(x[i], x[j], a, b))
            if abs(clear - d_l) < 3e-3:
                continue                                 # sampling cannot decide
            expect = math.dist(x[i], x[j]) <= d_s and clear >= d_l
            assert e_s[i, j] == expect, (seed, i, j, clear)


@PROP
@given(SEEDS, PARAMS)
def test_control_step_composes_the_kernels(seed: int, p) -> None:
    """One robot's step: N_i by (11)-(12), sigma by (24), v by (25)-(31), u by (49)-(50)."""
    robots, pts = _view(seed, p)
    st_, u, v, nb, sigma, b = CT.control_step(robots, pts, np.zeros((0, 3)), False, True,
                                              np.zeros(0), p.u_max, 0, p.kernel)
    r = np.hypot(robots[:, 0], robots[:, 1])
    if (r == 0).any():
        assert st_ == 1
        return
    assert st_ == 0
    assert (nb == (r ** 2 <= (p.d_n + 1e-12) ** 2)).all()
    expect_sigma = nb.copy()
    if nb.sum() >= 2:
        expect_sigma[np.flatnonzero(nb)[D.deactivated(np.ascontiguousarray(robots[nb]), pts,
                                                       p.kernel)]] = False
    assert (sigma == expect_sigma).all()
    from lf_nav.core import potentials as pt
    r_k = np.sqrt(robots[:, 0] * robots[:, 0] + robots[:, 1] * robots[:, 1])   # as the kernel
    assert np.array_equal(v, pt.follower_direction(robots, r_k, sigma, pts, p))
    kept = np.ascontiguousarray(robots[sigma])
    u_bar = min(B.u_bar_con1(kept, v, p.d_n), B.u_bar_con2(kept, v), B.u_bar_col(robots, v, p.d_c),
                B.u_bar_obs_points(pts, v, p.d_o, p.u_obs_resolution),
                B.u_bar_los(kept, pts, v, p.d_l), p.u_max)
    assert b[5] == u_bar
    nv = np.hypot(*v)
    assert_allclose(u, v if nv <= u_bar else u_bar * v / nv, atol=1e-18)
    assert np.hypot(*u) <= p.u_max * (1 + 1e-12)


@PROP
@given(SEEDS, PARAMS)
def test_follower_direction_matches_the_numpy_potentials(seed: int, p) -> None:
    """(25)-(31): v_i = -grad Psi_i at x_i = 0, with o_obs (28) and (j*, o_los) (29)-(30)
    chosen by numpy (first minimum in o-major order) and the gradients written in numpy
    (tests/core_oracles.py)."""
    from core_oracles import (grad_psi_coh, grad_psi_col, grad_psi_los_numpy,
                              grad_psi_obs_numpy)
    from lf_nav.core import potentials as pt
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 6))
    ang, rad = rng.uniform(0, 2 * np.pi, n), rng.uniform(p.d_c + 0.01, 0.9 * p.d_s, n)
    robots = np.ascontiguousarray(np.column_stack([rad * np.cos(ang), rad * np.sin(ang)]))
    m = int(rng.integers(0, 30))
    ang, rad = rng.uniform(0, 2 * np.pi, m), rng.uniform(p.d_o + 0.01, 1.0, m)
    pts = np.ascontiguousarray(np.column_stack([rad * np.cos(ang), rad * np.sin(ang)]))
    r = np.hypot(robots[:, 0], robots[:, 1])
    sig = r <= p.d_n
    xs = robots[sig]
    zero = np.zeros(2)
    expect = -p.c1 * grad_psi_col(zero, xs, p)
    if m:
        o_obs = pts[np.argmin(np.hypot(pts[:, 0], pts[:, 1]))]
        expect -= p.c2 * grad_psi_obs_numpy(zero, o_obs, p)
        best, tgt = p.d_lr, None
        for o in range(m):                                   # (29)-(30), o-major
            for j in range(xs.shape[0]):
                t = pts[o] @ xs[j] / (xs[j] @ xs[j])
                d = abs(xs[j][0] * pts[o][1] - xs[j][1] * pts[o][0]) / np.hypot(*xs[j])
                if 0.0 < t < 1.0 and d < best:
                    best, tgt = d, (j, o)
        if tgt is not None:
            expect -= p.c3 * grad_psi_los_numpy(zero, xs[tgt[0]], pts[tgt[1]], p)
    else:
        expect -= p.c4 * grad_psi_coh(zero, robots, p, False)
    v = pt.follower_direction_kernel(robots, r, sig, pts, p.kernel)
    assert_allclose(v, expect, rtol=1e-9, atol=1e-12, err_msg=f"seed {seed}")
