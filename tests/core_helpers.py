"""Shared helpers of the lf_nav.core tests: random admissible configurations and checkers."""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray

from lf_nav.core.params import PRESETS, Params
from lf_nav.core.sensing import Obstacles, segments_obstacle_distance, point_obstacle_distance

SIM: Params = PRESETS["simulation"]
EXP: Params = PRESETS["experiment"]

F = NDArray[np.float64]


def pairwise(x: F) -> F:
    """Return the (N,N) distance matrix."""
    return np.linalg.norm(x[:, None, :] - x[None, :, :], axis=-1)


def _link_distance(rng: np.random.Generator, p: Params) -> float:
    """Draw a link length in [d_c, d_n], often in Remark 2's bands near d_n or d_c."""
    kind = rng.integers(0, 4)
    if kind == 0:
        return float(rng.uniform(p.d_n - p.eps_n, p.d_n))
    if kind == 1:
        return float(rng.uniform(p.d_c, p.d_c + p.eps_c))
    if kind == 2:
        return float(rng.uniform(p.d_c, 1.2 * p.d_c))
    return float(rng.uniform(p.d_c, p.d_n))


def random_obstacles(rng: np.random.Generator, anchors: F, p: Params, n_circles: int,
                     n_segments: int, gap: float = 0.15) -> Obstacles:
    """Return circles/segments placed close to (but >= d_o + small from) random anchors."""
    circles, segments = [], []
    for _ in range(n_circles):
        a = anchors[rng.integers(0, anchors.shape[0])]
        r = float(rng.uniform(0.03, 0.5))
        ang = rng.uniform(0, 2 * np.pi)
        c = a + (r + p.d_o + rng.uniform(1e-3, gap)) * np.array([np.cos(ang), np.sin(ang)])
        circles.append([c[0], c[1], r])
    for _ in range(n_segments):
        a = anchors[rng.integers(0, anchors.shape[0])]
        ang = rng.uniform(0, 2 * np.pi)
        mid = a + (p.d_o + rng.uniform(1e-3, gap)) * np.array([np.cos(ang), np.sin(ang)])
        t = np.array([-np.sin(ang), np.cos(ang)]) * rng.uniform(0.05, 0.6)
        segments.append([mid - t, mid + t])
    return Obstacles(circles=np.array(circles).reshape(-1, 3),
                     segments=np.array(segments).reshape(-1, 2, 2))


def _rich_candidate(rng: np.random.Generator, x: F, p: Params) -> F | None:
    """Propose a robot that forms a T (18) or T-bar (Remark 2) triple with two others."""
    d = pairwise(x)
    if rng.integers(0, 2) == 0:      # apex of an isosceles triangle over a short base
        a, b = np.nonzero((d > p.d_c) & (d < p.d_c + p.eps_c))
    else:                            # near the middle of a link
        a, b = np.nonzero((d > 0) & (d <= p.d_n))
    if a.size == 0:
        return None
    k = rng.integers(0, a.size)
    xa, xb = x[a[k]], x[b[k]]
    base = xb - xa
    blen = float(np.linalg.norm(base))
    nrm = np.array([-base[1], base[0]]) / blen * rng.choice([-1.0, 1.0])
    mid = 0.5 * (xa + xb)
    if d[a[k], b[k]] < p.d_c + p.eps_c and rng.integers(0, 2) == 0:
        leg = rng.uniform(p.d_n - p.eps_n, p.d_n)
        h2 = leg * leg - 0.25 * blen * blen
        return mid + np.sqrt(max(h2, 0.0)) * nrm
    return mid + rng.uniform(0.0, 1.05 * p.d_del) * nrm + rng.uniform(-0.1, 0.1) * base


def random_connected_config(rng: np.random.Generator, n: int, p: Params,
                            obstacles: Obstacles | None = None, tries: int = 200,
                            rich: bool = False) -> F | None:
    """Return n positions with pairwise distance >= d_c, obstacle distance >= d_o and a
    connected G_n (each new robot is linked to an earlier one by an E_n edge), or None.

    rich=True proposes, half of the time, robots that form T / T-bar triples (deactivation
    actually happens)."""
    obstacles = Obstacles() if obstacles is None else obstacles
    x = np.zeros((1, 2)) + rng.uniform(-0.2, 0.2, size=(1, 2))
    if point_obstacle_distance(x, obstacles)[0] < p.d_o:
        return None
    for _ in range(1, n):
        for _ in range(tries):
            cand = _rich_candidate(rng, x, p) if rich and rng.integers(0, 2) == 0 else None
            if cand is None:
                parent = x[rng.integers(0, x.shape[0])]
                ang = rng.uniform(0, 2 * np.pi)
                cand = parent + _link_distance(rng, p) * np.array([np.cos(ang), np.sin(ang)])
            dist = np.linalg.norm(x - cand, axis=1)
            if np.min(dist) < p.d_c:
                continue
            if point_obstacle_distance(cand[None], obstacles)[0] < p.d_o:
                continue
            linked = np.flatnonzero(dist <= p.d_n)
            if linked.size == 0:
                continue
            clear = segments_obstacle_distance(np.repeat(cand[None], linked.size, axis=0),
                                               x[linked], obstacles)
            if not np.any(clear >= p.d_l):
                continue
            x = np.vstack([x, cand])
            break
        else:
            return None
    return x


def with_(p: Params, **kw: float) -> Params:
    """Return a copy of p with fields replaced."""
    return dataclasses.replace(p, **kw)


def central_gradient(f, x: F, h: float = 1e-6) -> F:
    """Return the central finite-difference gradient of scalar f at x."""
    g = np.zeros_like(x)
    for k in range(x.size):
        e = np.zeros_like(x)
        e[k] = h
        g[k] = (f(x + e) - f(x - e)) / (2 * h)
    return g


def boundary_points(obstacles: Obstacles, spacing: float, min_circle_points: int = 8) -> F:
    """Sample the obstacle boundaries every ``spacing`` [m] (at least ``min_circle_points`` per
    circle, both ends of every segment): a finite obstacle set O for exact references."""
    pts = []
    for cx, cy, r in obstacles.circles:
        k = max(min_circle_points, int(np.ceil(2 * np.pi * r / spacing)))
        a = np.arange(k) * 2 * np.pi / k
        pts.append(np.column_stack([cx + r * np.cos(a), cy + r * np.sin(a)]))
    for a, b in obstacles.segments:
        k = max(2, int(np.ceil(np.linalg.norm(b - a) / spacing)) + 1)
        pts.append(a + np.linspace(0, 1, k)[:, None] * (b - a))
    return np.vstack(pts) if pts else np.zeros((0, 2))
