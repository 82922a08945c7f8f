"""Sensing model of the paper, (7)-(12), in the world frame.

- Robot i senses robot j (x_ji (6), j in S_i) iff ||x_i - x_j|| <= d_s (7) and every point of
  the segment L_ij (5) keeps a clearance >= d_l from every obstacle point (8) (less
  `LOS_ROUNDOFF` = 1e-12 m of floating-point allowance). This is E_s.
- E_n (11) keeps the E_s edges with ||x_i - x_j|| <= d_n; N_i (12) are i's E_n neighbours.
- Robot i detects an obstacle point x_o iff ||x_o - x_i|| <= d_s (9) and no obstacle point is
  closer on the ray from x_i through x_o (10); `ray_cast` samples this set O_i with rays:
  evenly spaced ones, plus (``targeted=True``) rays aimed at `targeted_points`, the points the
  control law's critical points (28), (29), (46) can be (see docs/CONTROL_LAW.md, "Sensing").

Obstacles are circles and segments (polygon edges are passed as segments) in the world frame;
the obstacle set O of (3) is their boundary, so distances are to the boundary (a point inside
a circle is at distance r - ||p - c|| from it).

The loops run compiled: the distances, the ray cast (`_kernels.sense`: `ray_hits`,
`targeted_points`, `targeted_hits`) and the body-frame view (`_kernels.observe`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from . import _kernels
from .geometry import ROUNDOFF, within_d_n
from .observation import LocalObservation
from .params import Params

__all__ = [
    "Obstacles", "point_obstacle_distance", "segment_obstacle_distance",
    "segments_obstacle_distance", "sensing_graph",
    "neighbor_graph", "ray_cast", "targeted_points", "los_reach", "observe", "observe_from",
    "observe_indexed", "sensed_row", "SLAB_INSET", "LOS_ROUNDOFF",
]


def _as_array(value: object, shape_tail: tuple[int, ...], name: str) -> NDArray[np.float64]:
    arr = np.ascontiguousarray(value, dtype=np.float64)   # C layout for the kernels
    if arr.size == 0:
        arr = arr.reshape((0,) + shape_tail)
    if arr.ndim != 1 + len(shape_tail) or arr.shape[1:] != shape_tail:
        raise ValueError(f"{name} must have shape (n, {', '.join(map(str, shape_tail))}), "
                         f"got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite")
    return arr


@dataclass(frozen=True)
class Obstacles:
    """Static obstacles [m; world frame].

    Attributes
    ----------
    circles : NDArray[np.float64], shape (C, 3)
        Rows [x, y, r], r > 0.
    segments : NDArray[np.float64], shape (S, 2, 2)
        Rows [[x0, y0], [x1, y1]]; polygon edges are passed as segments.
    """

    circles: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 3)))
    segments: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2, 2)))

    def __post_init__(self) -> None:
        """Convert to float64 arrays and check shapes, finiteness and radii."""
        circles = _as_array(self.circles, (3,), "Obstacles.circles")
        if np.any(circles[:, 2] <= 0.0):
            raise ValueError("Obstacles.circles radii must be > 0")
        object.__setattr__(self, "circles", circles)
        object.__setattr__(self, "segments", _as_array(self.segments, (2, 2),
                                                       "Obstacles.segments"))

    @property
    def empty(self) -> bool:
        """Return True when there is no obstacle."""
        return self.circles.shape[0] == 0 and self.segments.shape[0] == 0


def point_obstacle_distance(points: NDArray[np.float64],
                            obstacles: Obstacles) -> NDArray[np.float64]:
    """Return the exact distance of each point (n,2) to the obstacle boundaries: (n,) [m].

    ``inf`` when there is no obstacle.
    """
    points = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 2)
    return _kernels.points_clearance(points, obstacles.circles, obstacles.segments)


def segments_obstacle_distance(p: NDArray[np.float64], q: NDArray[np.float64],
                               obstacles: Obstacles) -> NDArray[np.float64]:
    """Return the exact distance of each segment L(p_k, q_k), p, q (K, 2), to the obstacles:
    (K,) [m] (``inf`` when there is no obstacle)."""
    return _kernels.segments_clearance(np.ascontiguousarray(p, dtype=np.float64).reshape(-1, 2),
                                       np.ascontiguousarray(q, dtype=np.float64).reshape(-1, 2),
                                       obstacles.circles, obstacles.segments)


def segment_obstacle_distance(p: NDArray[np.float64], q: NDArray[np.float64],
                              obstacles: Obstacles) -> float:
    """Return the exact distance between the segment L(p, q) (4) and the obstacles [m].

    ``inf`` when there is no obstacle.
    """
    p = np.asarray(p, dtype=np.float64).reshape(1, 2)
    q = np.asarray(q, dtype=np.float64).reshape(1, 2)
    return float(segments_obstacle_distance(p, q, obstacles)[0])


#: Round-off allowance [m] of the line-of-sight test (8). The bound (48) is exact, so a kept
#: link can end a step at clearance d_l to the last bit (measured: d_l - 7e-17 m); without this
#: allowance such a link would drop out of E_s and G_n could split for one step.
LOS_ROUNDOFF = ROUNDOFF


def sensing_graph(positions: NDArray[np.float64], obstacles: Obstacles,
                  params: Params) -> NDArray[np.bool_]:
    """Return E_s as an (N,N) symmetric boolean matrix, (7) and (8).

    Parameters
    ----------
    positions : NDArray[np.float64], shape (N, 2)
        x_i [m; world frame].
    obstacles : Obstacles
        World-frame obstacles.
    params : Params
        Uses d_s and d_l.
    """
    x = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    n = x.shape[0]
    iu, ju = np.nonzero(~np.tri(n, dtype=bool))          # the pairs i < j, row-major
    near = np.linalg.norm(x[ju] - x[iu], axis=1) <= params.d_s            # (7)
    iu, ju = iu[near], ju[near]
    clear = (segments_obstacle_distance(x[iu], x[ju], obstacles)
             >= params.d_l - LOS_ROUNDOFF)                                 # (8)
    es = np.zeros((n, n), dtype=bool)
    es[iu[clear], ju[clear]] = True
    return es | es.T


def neighbor_graph(positions: NDArray[np.float64], E_s: NDArray[np.bool_],
                   params: Params) -> NDArray[np.bool_]:
    """Return E_n (11): the E_s edges of length <= d_n, as an (N,N) boolean matrix."""
    x = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    dist = np.linalg.norm(x[:, None, :] - x[None, :, :], axis=-1)
    return np.asarray(E_s, dtype=bool) & within_d_n(dist * dist, params.d_n)


#: The slab D_ij (16) is open; LOS targets are taken in the closed slab shrunk by this much
#: [m] at both ends, so they lie strictly inside D_ij (see `targeted_points`).
SLAB_INSET = _kernels.SLAB_INSET


def targeted_points(origin: NDArray[np.float64], obstacles: Obstacles, d_s: float,
                    partners: NDArray[np.float64] | None = None, reach: float = 0.0,
                    pair_len: float = 0.0, pair_reach: float = 0.0
                    ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Return the boundary points the control law's critical points can be [m; world frame].

    (a) For every circle and segment within d_s of ``origin``: its point nearest to the origin
        (o_i^obs of (28) is the nearest of these), and the end points of each segment within
        d_s (polygon corners).
    (b) For every partner x_j (rows of ``partners``; pass the sensed robots within d_n, i.e.
        the candidates of N_i) and every circle/segment within ``reach`` of the segment L_ij:
        the point of the primitive in the slab D_ij (16) closest to the line through x_i and
        x_j, on each side of the line (o_ij^los of (29) and o_bar of (46) are the closest of
        these). Circle: the point centre -/+ r n (n the unit normal of the line) if it is in
        the slab, else the circle's intersections with the slab's two boundary lines. Segment:
        perp distance is linear along it, so the minimum over the segment clipped to the slab
        is at a clip end. The slab is the closed slab inset by `SLAB_INSET` at both ends, so
        every target lies strictly inside the open D_ij.
    (c) For every pair of partners (x_j, x_m) with ||x_jm|| <= ``pair_len`` and every
        circle/segment closer than ``pair_reach`` to L_jm: its boundary point nearest to L_jm
        (a crossing point if L_jm enters it). The ray at it returns that point or the one
        occluding it, a detected point within ``pair_reach`` of co{x_i, x_j, x_m}: what the
        occlusion-sound test of (19) in `deactivation` needs to see every blocked (j, m)
        (pass pair_len = d_n, pair_reach = d_l). ``pair_len = 0`` (default): none.

    Returns the points (K,2) and, for each, the index of its circle (-1 for a segment).
    Every point lies on an obstacle boundary; whether it is *detected* is decided by casting
    a ray at it (`ray_cast`, `targeted=True`).
    """
    o = np.asarray(origin, dtype=np.float64).reshape(2)
    xj = (np.zeros((0, 2)) if partners is None or obstacles.empty
          else np.ascontiguousarray(partners, dtype=np.float64).reshape(-1, 2))
    return _kernels.targeted_points(float(o[0]), float(o[1]), obstacles.circles,
                                    obstacles.segments, float(d_s), xj, float(reach),
                                    float(pair_len), float(pair_reach))


def _sense(origin: NDArray[np.float64], obstacles: Obstacles, d_s: float, n_rays: int,
           targeted: bool, partners: NDArray[np.float64] | None, reach: float,
           pair_len: float, pair_reach: float
           ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Detected points (world frame) and their circle ids (-1 = segment): the evenly spaced
    rays in ray order, then the targeted rays (`_kernels.sense`)."""
    xj = (np.zeros((0, 2)) if partners is None
          else np.ascontiguousarray(partners, dtype=np.float64).reshape(-1, 2))
    return _kernels.sense(float(origin[0]), float(origin[1]), obstacles.circles,
                          obstacles.segments, float(d_s), int(n_rays), bool(targeted), xj,
                          float(reach), float(pair_len), float(pair_reach))


def ray_cast(origin: NDArray[np.float64], obstacles: Obstacles, d_s: float,
             n_rays: int, *, targeted: bool = False,
             partners: NDArray[np.float64] | None = None,
             reach: float = 0.0, pair_len: float = 0.0,
             pair_reach: float = 0.0) -> NDArray[np.float64]:
    """Return the detected obstacle points O_i, (9) and (10), sampled by rays [m; world frame].

    Parameters
    ----------
    origin : NDArray[np.float64], shape (2,)
        x_i [m; world frame].
    obstacles : Obstacles
        World-frame obstacles.
    d_s : float
        Sensing range [m].
    n_rays : int
        Number of evenly spaced rays, at world-frame angles 2 pi k / n_rays, k = 0 ..
        n_rays-1 (starting at angle 0, deterministic); 0 casts none.
    targeted : bool
        Also cast one ray at each point of `targeted_points(origin, obstacles, d_s, partners,
        reach, pair_len, pair_reach)` (the obstacle points the control law's critical points
        can be). Each such ray returns its first hit, like any other ray: the target itself,
        or the boundary point that occludes it. Off here by default (plain evenly spaced
        rays); `observe` turns it on.
    partners, reach, pair_len, pair_reach
        See `targeted_points` (only used with ``targeted``).

    Returns
    -------
    NDArray[np.float64], shape (P, 2)
        The first boundary point hit by each ray within d_s: the evenly spaced rays in ray
        order, then the targeted rays in target order; rays that hit nothing give no point.
    """
    origin = np.asarray(origin, dtype=np.float64).reshape(2)
    return _sense(origin, obstacles, d_s, int(n_rays), targeted, partners, reach, pair_len,
                  pair_reach)[0]


def sensed_row(positions: NDArray[np.float64], i: int, obstacles: Obstacles,
               params: Params) -> NDArray[np.int64]:
    """Return the indices j of S_i (row i of E_s), ascending."""
    x = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    rel = x - x[i]
    cand = np.nonzero(np.linalg.norm(rel, axis=1) <= params.d_s)[0]        # (7)
    cand = cand[cand != i]
    clear = segments_obstacle_distance(np.repeat(x[i][None], cand.size, axis=0), x[cand],
                                       obstacles) >= params.d_l - LOS_ROUNDOFF    # (8)
    return cand[clear]


def los_reach(params: Params) -> float:
    """Distance from L_ij [m] within which obstacles get LOS-targeted rays: max(d_o, d_lr).

    Points farther than d_o from L_ij are not needed by the proof of Theorem 2, 4) (and
    never bind (48) since u_max <= d_o - d_l); up to d_lr they still shape Psi_los (29)."""
    return max(params.d_o, params.d_lr)


def observe_from(positions: NDArray[np.float64], yaws: NDArray[np.float64], i: int,
                 sensed: NDArray[np.int64], obstacles: Obstacles, params: Params,
                 n_rays: int, circles: bool = False, targeted: bool = True
                 ) -> LocalObservation:
    """Return robot i's observation given S_i = ``sensed`` (world indices, ascending).

    The one place that builds a `LocalObservation` from the world: `observe_indexed` (with
    `sensed_row`) and the batch simulator (with rows of `sensing_graph`) both call it. The
    targeted rays aim at `targeted_points` with partners = the sensed robots within d_n
    (the candidates of N_i; only N_i links can be preserved), reach = `los_reach`, and
    pair_len = d_n, pair_reach = d_l (the blockers of every candidate (j, m) of (19)).
    """
    x = np.ascontiguousarray(positions, dtype=np.float64).reshape(-1, 2)
    yaw = float(np.asarray(yaws, dtype=np.float64).reshape(-1)[i])
    idx = np.ascontiguousarray(sensed, dtype=np.int64).reshape(-1)
    robots, pts, circ = _kernels.observe(x, int(i), idx, yaw, obstacles.circles,
                                         obstacles.segments, params.d_s, params.d_n,
                                         params.d_l, int(n_rays), bool(circles),
                                         bool(targeted), los_reach(params))
    return LocalObservation(robots=robots, obstacle_points=pts, obstacle_circles=circ)


def observe_indexed(positions: NDArray[np.float64], yaws: NDArray[np.float64], i: int,
                    obstacles: Obstacles, params: Params, n_rays: int,
                    circles: bool = False, targeted: bool = True
                    ) -> tuple[LocalObservation, NDArray[np.int64]]:
    """Return `observe(...)` and the world indices of its ``robots`` rows (for analysis only)."""
    x = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    idx = sensed_row(x, i, obstacles, params)
    return observe_from(x, yaws, i, idx, obstacles, params, n_rays, circles, targeted), idx


def observe(positions: NDArray[np.float64], yaws: NDArray[np.float64], i: int,
            obstacles: Obstacles, params: Params, n_rays: int,
            circles: bool = False, targeted: bool = True) -> LocalObservation:
    """Return robot i's local observation in its body frame (Remark 1).

    Parameters
    ----------
    positions : NDArray[np.float64], shape (N, 2)
        x_j [m; world frame].
    yaws : NDArray[np.float64], shape (N,)
        Headings [rad; world frame]; body = R(-yaw_i) (world - x_i).
    i : int
        The observing robot.
    obstacles : Obstacles
        World-frame obstacles.
    params : Params
        Uses d_s, d_l, d_n, d_o, d_lr.
    n_rays : int
        Evenly spaced rays of `ray_cast` (world-frame angles 2 pi k / n_rays).
    circles : bool
        If True, ``obstacle_circles`` lists every circle hit by at least one ray (evenly
        spaced or targeted) (body-frame centre, radius); otherwise it is empty (0, 3).
    targeted : bool
        Default True: add the targeted rays of `ray_cast` (`targeted_points` with the sensed
        robots within d_n as partners, reach `los_reach`, pair_len d_n, pair_reach d_l), so
        that the exact nearest obstacle point (28) and, for every candidate link, the exact
        obstacle point of D_ij closest to the line of L_ij on each side ((29), (45)-(46)) are
        in O_i (or the point occluding them, which is then at least as critical), and every
        obstacle within d_l of a candidate L_jm of (19) has its point or its occluder in O_i.
        False: evenly spaced rays only.

    Returns
    -------
    LocalObservation
        ``robots`` = x_ji for j in S_i (ascending world index), ``obstacle_points`` = the ray
        hits O_i (evenly spaced rays in ray order, then targeted rays), both [m; body frame of
        robot i].
    """
    return observe_indexed(positions, yaws, i, obstacles, params, n_rays, circles,
                           targeted)[0]
