"""Sensing model (7)-(12): exact distances, ray casting, E_s, E_n, observe()."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from core_helpers import SIM, boundary_points, with_
from lf_nav.core.geometry import rotation
from lf_nav.core.sensing import (SLAB_INSET, Obstacles, los_reach, neighbor_graph, observe,
                                 observe_indexed, point_obstacle_distance, ray_cast,
                                 segment_obstacle_distance, sensing_graph, targeted_points)

COORD = st.floats(-2.0, 2.0)


def dense_boundary(obstacles: Obstacles, k: int = 1000) -> np.ndarray:
    pts = []
    a = np.linspace(0, 2 * np.pi, k, endpoint=False)
    for cx, cy, r in obstacles.circles:
        pts.append(np.column_stack([cx + r * np.cos(a), cy + r * np.sin(a)]))
    for p, q in obstacles.segments:
        pts.append(p + np.linspace(0, 1, k)[:, None] * (q - p))
    return np.vstack(pts)


def test_obstacles_validate_shapes() -> None:
    assert Obstacles().empty
    with pytest.raises(ValueError, match="circles"):
        Obstacles(circles=[[0, 0]])
    with pytest.raises(ValueError, match="radii"):
        Obstacles(circles=[[0, 0, -1]])
    with pytest.raises(ValueError, match="segments"):
        Obstacles(segments=[[0, 0, 1, 1]])
    with pytest.raises(ValueError, match="finite"):
        Obstacles(circles=[[0, np.nan, 1]])


def test_point_distance_hand_cases() -> None:
    ob = Obstacles(circles=[[0, 0, 1]], segments=[[[3, -1], [3, 1]]])
    d = point_obstacle_distance(np.array([[0.0, 0.0], [0.5, 0], [2.0, 0], [3.0, 2.0]]), ob)
    assert_allclose(d, [1.0, 0.5, 1.0, 1.0])
    assert np.isinf(point_obstacle_distance(np.zeros((1, 2)), Obstacles())[0])


@settings(max_examples=120, deadline=None)
@given(cx=COORD, cy=COORD, r=st.floats(0.05, 1.0), sx=COORD, sy=COORD, tx=COORD, ty=COORD,
       px=COORD, py=COORD, qx=COORD, qy=COORD)
def test_exact_distances_match_dense_sampling(cx, cy, r, sx, sy, tx, ty, px, py, qx,
                                              qy) -> None:
    ob = Obstacles(circles=[[cx, cy, r]], segments=[[[sx, sy], [tx, ty]]])
    pts = dense_boundary(ob)
    p, q = np.array([px, py]), np.array([qx, qy])
    brute_pt = np.linalg.norm(pts - p, axis=1).min()
    assert_allclose(point_obstacle_distance(p[None], ob)[0], brute_pt, atol=1e-2)
    seg = p + np.linspace(0, 1, 400)[:, None] * (q - p)
    brute_seg = np.sqrt(((seg[:, None, :] - pts[None, :, :]) ** 2).sum(-1)).min()
    exact = segment_obstacle_distance(p, q, ob)
    spacing = np.linalg.norm(q - p) / 399 + 2 * np.pi * r / 1000 + np.hypot(tx - sx,
                                                                         ty - sy) / 1000
    assert exact <= brute_seg + 1e-9, (exact, brute_seg)
    assert exact >= brute_seg - spacing, (exact, brute_seg, spacing)


def test_ray_cast_hand_cases() -> None:
    ob = Obstacles(circles=[[1.0, 0.0, 0.25]], segments=[[[-1.0, -5.0], [-1.0, 5.0]]])
    hits = ray_cast(np.zeros(2), ob, 2.0, 4)             # rays at 0, pi/2, pi, 3pi/2
    assert_allclose(hits, [[0.75, 0.0], [-1.0, 0.0]], atol=1e-12)
    assert ray_cast(np.zeros(2), ob, 0.7, 4).shape == (0, 2)      # both beyond d_s
    inside = ray_cast(np.array([1.0, 0.0]), ob, 2.0, 4)           # from the centre
    assert_allclose(np.linalg.norm(inside - [1.0, 0.0], axis=1), 0.25)
    assert ray_cast(np.zeros(2), Obstacles(), 2.0, 8).shape == (0, 2)


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_ray_hits_are_first_boundary_points_within_range(seed: int) -> None:
    rng = np.random.default_rng(seed)
    circles = np.column_stack([rng.uniform(-2, 2, (3, 2)), rng.uniform(0.1, 0.6, 3)])
    segs = rng.uniform(-2, 2, (3, 2, 2))
    ob = Obstacles(circles=circles, segments=segs)
    o = rng.uniform(-1, 1, 2)
    hits = ray_cast(o, ob, SIM.d_s, 90)
    assert hits.shape[1] == 2 and hits.shape[0] <= 90
    d = np.linalg.norm(hits - o, axis=1)
    assert np.all(d <= SIM.d_s + 1e-12)
    assert_allclose(point_obstacle_distance(hits, ob), 0.0, atol=1e-9)
    lam = np.linspace(0, 1, 200)[1:-1]
    mids = (o + lam[None, :, None] * (hits - o)[:, None, :]).reshape(-1, 2)
    assert np.all(point_obstacle_distance(mids, ob) > 0), "a ray passed through a boundary"


def test_sensing_graph_distance_wall_and_clearance() -> None:
    p = SIM
    x = np.array([[0.0, 0.0], [1.5, 0.0], [0.0, 2.5], [0.0, -1.0]])
    ob = Obstacles(segments=[[[0.7, 0.06], [0.7, 1.0]]])        # 0.06 > d_l above L_01
    es = sensing_graph(x, ob, p)
    assert es[0, 1] and es[1, 0] and not es[0, 2] and es[0, 3] and es[1, 3]
    ob2 = Obstacles(segments=[[[0.7, 0.04], [0.7, 1.0]]])       # 0.04 < d_l
    assert not sensing_graph(x, ob2, p)[0, 1]
    en = neighbor_graph(x, es, p)
    assert en[0, 3] and not en[0, 1] and not np.any(np.diag(en))


@settings(max_examples=100, deadline=None)
@given(yaw=st.floats(-np.pi, np.pi), seed=st.integers(0, 2**32 - 1))
def test_observe_is_body_frame_of_robot_i(yaw: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    x = rng.uniform(-1, 1, (4, 2))
    yaws = np.full(4, yaw)
    ob = Obstacles(circles=[[2.5, 0.0, 0.5]])
    p = with_(SIM, d_s=5.0)
    obs = observe(x, yaws, 1, ob, p, 36, circles=True)
    rot = rotation(yaw)
    expect = (np.delete(x, 1, axis=0) - x[1]) @ rot
    assert_allclose(obs.robots, expect, atol=1e-12)
    world_pts = obs.obstacle_points @ rot.T + x[1]
    partners = np.delete(x, 1, axis=0)
    partners = partners[np.linalg.norm(partners - x[1], axis=1) <= p.d_n]
    assert_allclose(world_pts, ray_cast(x[1], ob, p.d_s, 36, targeted=True, partners=partners,
                                        reach=los_reach(p)), atol=1e-9)
    plain = observe(x, yaws, 1, ob, p, 36, targeted=False).obstacle_points @ rot.T + x[1]
    assert_allclose(plain, ray_cast(x[1], ob, p.d_s, 36), atol=1e-9)
    assert_allclose(world_pts[:plain.shape[0]], plain, atol=1e-12)   # rays first, then targets
    assert obs.obstacle_circles.shape == (1, 3)
    assert_allclose(obs.obstacle_circles[0, :2] @ rot.T + x[1], [2.5, 0.0], atol=1e-12)
    assert observe(x, yaws, 1, ob, p, 36).obstacle_circles.shape == (0, 3)


def _dense_reference(o, circles, d_s, n_rays):
    """Brute-force first hits of every ray on every circle (reference for ray_cast)."""
    ang = np.arange(n_rays) * 2 * np.pi / n_rays
    d = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    oc = o - circles[:, :2]
    b = d @ oc.T
    cc = (oc ** 2).sum(1) - circles[:, 2] ** 2
    disc = b * b - cc
    sq = np.sqrt(np.maximum(disc, 0))
    t1, t2 = -b - sq, -b + sq
    t = np.where(disc >= 0, np.where(t1 >= 0, t1, np.where(t2 >= 0, t2, np.inf)), np.inf)
    t = t.min(axis=1)
    hit = t <= d_s
    return o + t[hit, None] * d[hit]


@settings(max_examples=300, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n_rays=st.sampled_from([7, 90, 360, 720]))
def test_windowed_ray_cast_equals_the_dense_reference(seed: int, n_rays: int) -> None:
    rng = np.random.default_rng(seed)
    circles = np.column_stack([rng.uniform(-2.5, 2.5, (12, 2)), rng.uniform(0.01, 0.8, 12)])
    o = rng.uniform(-1, 1, 2)
    got = ray_cast(o, Obstacles(circles=circles), SIM.d_s, n_rays)
    ref = _dense_reference(o, circles, SIM.d_s, n_rays)
    assert got.shape == ref.shape, (got.shape, ref.shape)
    assert_allclose(got, ref, atol=1e-12)


# --------------------------------------------------------------------------- targeted rays
def _random_scene(rng, n_circ=4, n_seg=4):
    circles = np.column_stack([rng.uniform(-1.5, 1.5, (n_circ, 2)), rng.uniform(0.02, 0.6, n_circ)])
    segs = rng.uniform(-1.5, 1.5, (n_seg, 2, 2))
    return Obstacles(circles=circles, segments=segs)


def _first_hit_checks(o, hits, ob):
    """Every hit is on a boundary, within d_s, and no boundary is crossed before it."""
    assert np.all(np.linalg.norm(hits - o, axis=1) <= SIM.d_s + 1e-12)
    assert_allclose(point_obstacle_distance(hits, ob), 0.0, atol=1e-9)
    lam = np.linspace(0, 1, 400)[1:-1]
    mids = (o + lam[None, :, None] * (hits - o)[:, None, :]).reshape(-1, 2)
    assert np.all(point_obstacle_distance(mids, ob) > 0), "a targeted ray passed a boundary"


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_targeted_hits_are_first_boundary_points(seed: int) -> None:
    """Targeted rays are ordinary rays: their hits satisfy (9)-(10) like the others."""
    rng = np.random.default_rng(seed)
    ob = _random_scene(rng)
    o = rng.uniform(-1, 1, 2)
    partners = o + rng.uniform(-1, 1, (3, 2))
    tp, tid = targeted_points(o, ob, SIM.d_s, partners, los_reach(SIM))
    assert_allclose(point_obstacle_distance(tp, ob), 0.0, atol=1e-9)  # targets on a boundary
    on_circle = tid >= 0
    c = ob.circles[tid[on_circle]]
    assert_allclose(np.linalg.norm(tp[on_circle] - c[:, :2], axis=1), c[:, 2], atol=1e-9)
    hits = ray_cast(o, ob, SIM.d_s, 0, targeted=True, partners=partners, reach=los_reach(SIM))
    if hits.shape[0]:
        _first_hit_checks(o, hits, ob)
    both = ray_cast(o, ob, SIM.d_s, 90, targeted=True, partners=partners, reach=los_reach(SIM))
    assert_allclose(both, np.vstack([ray_cast(o, ob, SIM.d_s, 90), hits]), atol=1e-15)


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_targeted_rays_detect_the_exact_nearest_point(seed: int) -> None:
    """(28): the nearest obstacle point is always visible, so with targeted rays the nearest
    detected point is at exactly the distance to the obstacles (few rays on purpose)."""
    rng = np.random.default_rng(seed)
    ob = _random_scene(rng)
    o = rng.uniform(-1, 1, 2)
    true = point_obstacle_distance(o[None], ob)[0]
    hits = ray_cast(o, ob, SIM.d_s, 8, targeted=True)
    if true <= SIM.d_s:
        assert abs(np.linalg.norm(hits - o, axis=1).min() - true) <= 1e-12
    plain = ray_cast(o, ob, SIM.d_s, 8)
    if plain.shape[0]:
        assert np.linalg.norm(plain - o, axis=1).min() >= true - 1e-12


def _side_minima(o, xj, pts):
    """Per side of the line through o, xj: min perp distance of pts in the open slab D."""
    ln = np.linalg.norm(xj - o)
    u = (xj - o) / ln
    rel = pts - o
    proj = rel @ u
    perp = rel @ np.array([-u[1], u[0]])
    in_d = (proj > 0) & (proj < ln)
    pos = perp[in_d & (perp > 0)]
    neg = -perp[in_d & (perp < 0)]
    return (pos.min() if pos.size else np.inf), (neg.min() if neg.size else np.inf)


@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), view=st.sampled_from(["i", "j"]))
def test_targeted_rays_give_the_exact_los_minimum(seed: int, view: str) -> None:
    """(45)-(46) and the proof of Theorem 2, 4): for a link (i, j) in S_i, on each side of
    the line, the detected point of D_ij closest to the line is at most as far as every
    obstacle point of D_ij within reach of L_ij -- from i's and from j's view."""
    rng = np.random.default_rng(seed)
    p = SIM
    xi = rng.uniform(-0.3, 0.3, 2)
    ang = rng.uniform(0, 2 * np.pi)
    xj = xi + rng.uniform(p.d_c, p.d_n) * np.array([np.cos(ang), np.sin(ang)])
    nrm = np.array([-np.sin(ang), np.cos(ang)])
    circles, segs = [], []
    for _ in range(rng.integers(1, 5)):                       # near the link, both sides
        s = rng.uniform(-0.3, 1.3)
        r = rng.uniform(0.01, 0.6)
        off = rng.choice([-1, 1]) * (p.d_l + r + rng.uniform(1e-4, 0.1))
        c = xi + s * (xj - xi) + off * nrm
        circles.append([c[0], c[1], r])
    for _ in range(rng.integers(0, 4)):
        s = rng.uniform(-0.3, 1.3)
        c = xi + s * (xj - xi) + rng.choice([-1, 1]) * rng.uniform(p.d_l, 0.15) * nrm
        t = rng.uniform(0, 2 * np.pi)
        h = rng.uniform(0.02, 0.4) * np.array([np.cos(t), np.sin(t)])
        segs.append([c - h, c + h])
    ob = Obstacles(circles=np.array(circles).reshape(-1, 3),
                   segments=np.array(segs).reshape(-1, 2, 2))
    x = np.stack([xi, xj])
    assume_ok = (point_obstacle_distance(x, ob).min() >= p.d_o
                 and segment_obstacle_distance(xi, xj, ob) >= p.d_l)
    if not assume_ok:
        return
    k = 0 if view == "i" else 1
    obs, idx = observe_indexed(x, np.zeros(2), k, ob, p, 36)
    assert idx.tolist() == [1 - k]
    det = obs.obstacle_points + x[k]
    truth = boundary_points(ob, 2e-4, min_circle_points=64)
    near_line = np.abs((truth - xi) @ nrm) < p.d_o            # A_ij of (84) (inside D_ij)
    got = _side_minima(xi, xj, det)
    ref = _side_minima(xi, xj, truth[near_line])
    for g, r in zip(got, ref):
        assert g <= r + 1e-12, (got, ref)
    plain = observe_indexed(x, np.zeros(2), k, ob, p, 36, targeted=False)[0]
    assert plain.obstacle_points.shape[0] <= obs.obstacle_points.shape[0]


def test_targeted_los_hand_cases() -> None:
    """Link (0,0)-(1,0): circle point under the centre, slab-edge point, segment clip end,
    and an occluded target replaced by the occluder (closer to the line, still in D_ij)."""
    o, xj = np.zeros(2), np.array([[1.0, 0.0]])
    ob = Obstacles(circles=[[0.5, 0.3, 0.2], [1.3, -0.5, 0.45]],
                   segments=[[[-0.5, -0.3], [0.5, -0.2]]])
    tp, _ = targeted_points(o, ob, 2.0, xj, 0.5)
    want = [[0.5, 0.1],                                        # centre - r n, in the slab
            [1.0 - SLAB_INSET, -0.5 + np.sqrt(0.45 ** 2 - (0.3 + SLAB_INSET) ** 2)],  # slab edge
            [0.5, -0.2]]                                       # segment: clip end nearest
    for w in want:
        assert np.min(np.linalg.norm(tp - w, axis=1)) < 1e-12, (w, tp)
    # occluder: a small circle between x_i and the target (0.5, 0.1)
    ob2 = Obstacles(circles=[[0.5, 0.3, 0.2], [0.25, 0.05, 0.02]])
    hits = ray_cast(o, ob2, 2.0, 0, targeted=True, partners=xj, reach=0.5)
    d = np.array([0.5, 0.1]) / np.linalg.norm([0.5, 0.1])
    on_ray = hits[np.abs(hits @ np.array([-d[1], d[0]])) < 1e-12]
    assert on_ray.shape[0] >= 1
    first = on_ray[np.argmin(np.linalg.norm(on_ray, axis=1))]
    assert np.linalg.norm(first - [0.5, 0.1]) > 0.1            # the occluder's hit
    assert 0 < first[0] < 1 and 0 < first[1] < 0.1             # in D_ij, closer to the line
    assert abs(np.linalg.norm(first - [0.25, 0.05]) - 0.02) < 1e-12
