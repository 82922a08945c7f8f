"""Extremes of the paper's distances along a synchronous step of model (1).

Sakai, Fukushima, Matsuno, Sec. IV-C: the bounds on ||u_i(k)|| are derived so that (32)-(35)
hold at every point of P_i(k) = L(x_i(k), x_i(k+1)), not only at x(k). A step here moves every
robot at once along its segment, p_i(lambda) = x_i + lambda u_i, lambda in [0, 1] (model (1)
read as a straight motion at a common pace; a recorded trajectory is a chain of such steps
between consecutive ground-truth samples). Over one step, with x_ij = x_i - x_j and
u_ij = u_i - u_j:

* robot-robot, (2) and (33): ||x_ij + lambda u_ij||^2 is a quadratic in lambda, smallest on
  [0, 1] at lambda* = clip(-x_ij . u_ij / ||u_ij||^2, 0, 1). Exact.
* robot-obstacle, (3) and (34): min over the step of the distance of p_i to the boundaries is
  the distance of the segment L(x_i, x_i + u_i) to them: segment-to-circle-boundary and
  segment-to-segment distance (the core's scalar forms ``segment_circle_dist``,
  ``segment_segment_dist``). Exact.
* link length, (32): ||x_ij + lambda u_ij|| is convex in lambda, so its largest value on
  [0, 1] is at lambda = 0 or 1: the two ends suffice. Exact.
* link line of sight, (35): the clearance of L(p_i(lambda), p_j(lambda)) to the obstacles has
  no closed form in lambda. It is evaluated at ``n_samples`` evenly spaced lambda, both ends
  included (exactly, at each lambda). Each lambda is within h / 2 of a sample, h =
  1 / (n_samples - 1), where both link ends, and so every point of the link, are within
  h / 2 max(||u_i||, ||u_j||) of the sampled link; the clearance is 1-Lipschitz in that
  displacement, so the true minimum is at most max(||u_i||, ||u_j||) / (2 (n_samples - 1))
  below the sampled one. Only obstacles that can come closer than the best value so far are
  sampled: every link of the step lies in the bounding box of its four end points, and within
  max(||u_i||, ||u_j||) of the link at lambda = 0, so an obstacle farther than the current
  minimum from that box, or from that link by more than the motion, cannot lower it.

The paper writes (32), (33) and (35) for every pair (p_i, p_j) in P_i x P_j, a larger set than
the synchronous pairs (p_i(lambda), p_j(lambda)) the robots actually occupy; a violation found
here is therefore one of the paper's conditions too.

The kernels are compiled with the core's decorators (`lf_nav.core._jit`) and call the core's
scalar distances, so the geometry exists once; the cache they share is keyed by the core's
sources, so an edit of those distances can never leave a stale compiled copy here.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from lf_nav.core._jit import kernel
from lf_nav.core.geometry import point_segment_dist, segment_circle_dist, segment_segment_dist
from lf_nav.core.sensing import segment_clearance

__all__ = ["step_extremes", "sampling_bound"]


@kernel
def _pair_min(ax: float, ay: float, bx: float, by: float) -> float:
    """min over lambda in [0, 1] of ||a + lambda b|| [m]: the quadratic's clipped vertex."""
    bb = bx * bx + by * by
    lam = 0.0
    if bb > 0.0:
        lam = min(max(-(ax * bx + ay * by) / bb, 0.0), 1.0)
    dx, dy = ax + lam * bx, ay + lam * by
    return math.sqrt(dx * dx + dy * dy)


@kernel
def _segment_clearance(px: float, py: float, qx: float, qy: float, circles: np.ndarray,
                       segs: np.ndarray, best: float) -> float:
    """min(best, distance of L(p, q) to every obstacle boundary) [m], (3) and (8)."""
    return min(best, segment_clearance(px, py, qx, qy, circles, segs))


@kernel
def _box_gap(lo_x: float, lo_y: float, hi_x: float, hi_y: float, a_lo_x: float, a_lo_y: float,
             a_hi_x: float, a_hi_y: float) -> float:
    """Distance between two axis-aligned boxes [m] (0 when they overlap)."""
    dx = max(a_lo_x - hi_x, lo_x - a_hi_x, 0.0)
    dy = max(a_lo_y - hi_y, lo_y - a_hi_y, 0.0)
    return math.sqrt(dx * dx + dy * dy)


@kernel
def _link_clearance(p0x: float, p0y: float, q0x: float, q0y: float, p1x: float, p1y: float,
                    q1x: float, q1y: float, circles: np.ndarray, segs: np.ndarray,
                    n_samples: int) -> float:
    """Sampled min over lambda of the clearance of L(p0 + lambda (p1 - p0), q0 + lambda
    (q1 - q0)) [m], (35); the ends exactly against every obstacle, the inner samples against
    the obstacles that can lower the minimum (see the module docstring)."""
    best = _segment_clearance(p0x, p0y, q0x, q0y, circles, segs, math.inf)
    dpx, dpy, dqx, dqy = p1x - p0x, p1y - p0y, q1x - q0x, q1y - q0y
    if dpx == 0.0 and dpy == 0.0 and dqx == 0.0 and dqy == 0.0:
        return best
    best = _segment_clearance(p1x, p1y, q1x, q1y, circles, segs, best)
    if n_samples <= 2:
        return best
    lo_x, hi_x = min(p0x, q0x, p1x, q1x), max(p0x, q0x, p1x, q1x)
    lo_y, hi_y = min(p0y, q0y, p1y, q1y), max(p0y, q0y, p1y, q1y)
    # every sampled link is within `move` of L(p0, q0) (its ends moved at most that much), so
    # an obstacle at distance d0 from L(p0, q0) is at least d0 - move from it: skipped when
    # that cannot lower the minimum (1e-9 m of margin for round-off)
    move = max(math.sqrt(dpx * dpx + dpy * dpy), math.sqrt(dqx * dqx + dqy * dqy)) + 1e-9
    h = 1.0 / (n_samples - 1)
    for c in range(circles.shape[0]):
        cx, cy, r = circles[c, 0], circles[c, 1], circles[c, 2]
        if _box_gap(lo_x, lo_y, hi_x, hi_y, cx, cy, cx, cy) - r >= best:
            continue
        if segment_circle_dist(p0x, p0y, q0x, q0y, cx, cy, r) - move >= best:
            continue
        for m in range(1, n_samples - 1):
            lam = m * h
            best = min(best, segment_circle_dist(p0x + lam * dpx, p0y + lam * dpy,
                                                 q0x + lam * dqx, q0y + lam * dqy, cx, cy, r))
    for s in range(segs.shape[0]):
        ax, ay, bx, by = segs[s, 0, 0], segs[s, 0, 1], segs[s, 1, 0], segs[s, 1, 1]
        if _box_gap(lo_x, lo_y, hi_x, hi_y, min(ax, bx), min(ay, by), max(ax, bx),
                    max(ay, by)) >= best:
            continue
        if segment_segment_dist(p0x, p0y, q0x, q0y, ax, ay, bx, by) - move >= best:
            continue
        for m in range(1, n_samples - 1):
            lam = m * h
            best = min(best, segment_segment_dist(p0x + lam * dpx, p0y + lam * dpy,
                                                  q0x + lam * dqx, q0y + lam * dqy,
                                                  ax, ay, bx, by))
    return best


@kernel
def _step_extremes(xs: np.ndarray, sigma: np.ndarray, circles: np.ndarray, segs: np.ndarray,
                   n_samples: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                            np.ndarray, np.ndarray]:
    """The compiled body of `step_extremes` (same arguments and results)."""
    v, n = xs.shape[0], xs.shape[1]
    links_n = 0
    for i in range(n):
        for j in range(i + 1, n):
            if sigma[i, j] and sigma[j, i]:
                links_n += 1
    links = np.empty((links_n, 2), dtype=np.int64)
    k = 0
    for i in range(n):
        for j in range(i + 1, n):
            if sigma[i, j] and sigma[j, i]:
                links[k, 0], links[k, 1] = i, j
                k += 1
    pair = np.full(n * (n - 1) // 2, math.inf)
    obst = np.full(n, math.inf)
    length = np.zeros(links_n)
    clear = np.full(links_n, math.inf)
    motion = np.zeros(links_n)
    has_obstacles = circles.shape[0] + segs.shape[0] > 0
    for s in range(max(v - 1, 1)):
        a, b = xs[s], xs[min(s + 1, v - 1)]                 # x(k) and x(k) + u(k)
        k = 0
        for i in range(n):                                   # (2), (33)
            for j in range(i + 1, n):
                ax, ay = a[i, 0] - a[j, 0], a[i, 1] - a[j, 1]
                bx, by = b[i, 0] - b[j, 0] - ax, b[i, 1] - b[j, 1] - ay
                pair[k] = min(pair[k], _pair_min(ax, ay, bx, by))
                k += 1
        if has_obstacles:                                    # (3), (34)
            for i in range(n):
                obst[i] = _segment_clearance(a[i, 0], a[i, 1], b[i, 0], b[i, 1], circles, segs,
                                             obst[i])
        for li in range(links_n):
            i, j = links[li, 0], links[li, 1]
            l0 = math.sqrt((a[i, 0] - a[j, 0]) ** 2 + (a[i, 1] - a[j, 1]) ** 2)   # (32):
            l1 = math.sqrt((b[i, 0] - b[j, 0]) ** 2 + (b[i, 1] - b[j, 1]) ** 2)   # convex
            length[li] = max(length[li], l0, l1)
            ui = math.sqrt((b[i, 0] - a[i, 0]) ** 2 + (b[i, 1] - a[i, 1]) ** 2)
            uj = math.sqrt((b[j, 0] - a[j, 0]) ** 2 + (b[j, 1] - a[j, 1]) ** 2)
            motion[li] = max(motion[li], ui, uj)
            if has_obstacles:                                # (35), sampled
                clear[li] = min(clear[li], _link_clearance(
                    a[i, 0], a[i, 1], a[j, 0], a[j, 1], b[i, 0], b[i, 1], b[j, 0], b[j, 1],
                    circles, segs, n_samples))
    return pair, obst, links, length, clear, motion


def step_extremes(xs: NDArray[np.float64], sigma: NDArray[np.bool_], circles: NDArray[np.float64],
                  segments: NDArray[np.float64], n_samples: int
                  ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64],
                             NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Extremes of the distances over a chain of synchronous straight steps.

    Parameters
    ----------
    xs : (V, N, 2) float64
        Positions [m; world frame] at the chain's vertices: the step from ``xs[0]`` to
        ``xs[-1]`` through ``xs[1:-1]``, every robot straight and at a common pace between two
        vertices. V = 1 is a single configuration (no motion).
    sigma : (N, N) bool
        G_sigma during the step; a link needs both ``sigma[i, j]`` and ``sigma[j, i]``.
    circles : (C, 3) float64
        Circle obstacles [x, y, r] [m].
    segments : (S, 2, 2) float64
        Segment obstacles (polygon edges) [m].
    n_samples : int
        Samples of lambda per straight step for the line of sight (35), both ends included.

    Returns
    -------
    robot_distance : (N (N - 1) / 2,) float64
        min over the step of ||p_i - p_j|| [m], pairs i < j in ``numpy.triu_indices(N, 1)``
        order.
    obstacle_distance : (N,) float64
        min over the step of the distance of p_i to the obstacle boundaries [m] (inf: none).
    links : (L, 2) int64
        The preserved pairs i < j.
    link_length : (L,) float64
        max over the step of ||p_i - p_j|| [m] (at a vertex: convex on each straight step).
    link_clearance : (L,) float64
        Sampled min over the step of the clearance of L(p_i, p_j) [m] (inf: no obstacles).
    link_motion : (L,) float64
        max over the straight steps of max(||u_i||, ||u_j||) [m], for `sampling_bound`.
    """
    xs = np.ascontiguousarray(xs, dtype=np.float64)
    if xs.ndim != 3 or xs.shape[2] != 2 or xs.shape[0] < 1:
        raise ValueError(f"xs must be (V >= 1, N, 2), got {xs.shape}")
    sig = np.ascontiguousarray(sigma, dtype=np.bool_)
    if sig.shape != (xs.shape[1], xs.shape[1]):
        raise ValueError(f"sigma must be (N, N) = {(xs.shape[1],) * 2}, got {sig.shape}")
    c = np.ascontiguousarray(circles, dtype=np.float64).reshape(-1, 3)
    s = np.ascontiguousarray(segments, dtype=np.float64).reshape(-1, 2, 2)
    return _step_extremes(xs, sig, c, s, int(n_samples))


def sampling_bound(link_motion: NDArray[np.float64] | float, n_samples: int
                   ) -> NDArray[np.float64] | float:
    """Most the true LOS clearance of a step can lie below its sampled minimum [m].

    max(||u_i||, ||u_j||) / (2 (n_samples - 1)) per straight step (module docstring), for
    ``n_samples`` >= 2; 0 when nothing moves.
    """
    return link_motion / (2.0 * (n_samples - 1))
