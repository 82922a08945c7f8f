"""Sensing model (7)-(12): exact distances, ray casting, E_s, E_n, observe()."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from core_helpers import SIM, with_
from lf_nav.core.geometry import rotation
from lf_nav.core.sensing import (Obstacles, neighbor_graph, observe, point_obstacle_distance,
                                 ray_cast, segment_obstacle_distance, sensing_graph)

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
    assert_allclose(world_pts, ray_cast(x[1], ob, p.d_s, 36), atol=1e-9)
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
