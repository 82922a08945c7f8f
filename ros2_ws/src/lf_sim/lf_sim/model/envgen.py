"""The obstacle environments of the paper's simulations (Sec. V, Fig. 6).

The leader's target path starts at the origin along +x. Its first segment is ell_s (outside the
obstacle area) + ell_0 (inside) long; then come M corners, the i-th turning by the relative angle
phi_i (phi_i != 0) into a segment of inside length ell_i; the last segment is extended by ell_f
outside the obstacle area (M = 0: the single segment is ell_s + ell_0 + ell_f long).

The obstacle area is the part of the path between arc lengths ``s_in = ell_s`` and
``s_out = ell_s + ell_0 + ... + ell_M``. Obstacles (Sec. V):

* circles of radius r_o (0.5 m) whose centres lie on the two offset polylines at distance
  eta + r_o from the obstacle-area part of the path, one on each side, spaced rho (0.2 m) along
  each offset segment from its start; on the outside of a corner the offset line is the arc of
  radius eta + r_o about the corner, also sampled every rho of arc length. A candidate circle
  that would come closer than eta to any segment of the path is skipped (this trims the inside
  of corners), so eta is the minimum distance between the obstacles and the path;
* at each inside corner, small circles of radii 0.1 m and 0.01 m on the corner's bisector, each as
  close to the corner as allowed: its boundary at distance eta from both segments, i.e. its centre
  at (eta + r) / sin(alpha / 2) from the corner, alpha = pi - |phi_i| the inside angle.

`generate_group` draws the random initial groups of ``robots: {generate: {count, seed}}``
(docs/WORLD_FILE.md), the groups of these environments.

The finish line is ``s_out + finish_margin`` (default r_o + 0.5 = 1 m: every robot has cleared the
last circle by 0.5 m of arc length). The path keeps its ell_f extension; nothing is placed there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from lf_nav.core import params as core_params
from lf_nav.core.sensing import Obstacles, point_obstacle_distance, segment_obstacle_distance

R_O = 0.5
RHO = 0.2
CORNER_RADII = (0.1, 0.01)
_TOL = 1e-9


@dataclass(frozen=True)
class Fig6Spec:
    """One Fig. 6 environment. Lengths [m], angles [rad].

    Attributes
    ----------
    eta : float
        Minimum obstacle-path distance; the passage is 2 eta wide.
    phis : tuple of float
        Relative corner angles phi_1..phi_M (M = len(phis)), positive = left turn.
    ells : tuple of float
        Inside lengths ell_1..ell_M of the segments after each corner.
    ell_s, ell_0, ell_f : float
        Outside part of the first segment, its inside part, outside part of the last segment.
    """

    eta: float
    phis: tuple[float, ...] = ()
    ells: tuple[float, ...] = ()
    ell_s: float = 1.0
    ell_0: float = 1.0
    ell_f: float = 500.0
    r_o: float = R_O
    rho: float = RHO
    corner_radii: tuple[float, ...] = CORNER_RADII
    finish_margin: float | None = None
    free_path: float = 0.0

    def __post_init__(self) -> None:
        if len(self.phis) != len(self.ells):
            raise ValueError(f"phis and ells must have the same length M, got {len(self.phis)} "
                             f"and {len(self.ells)}")
        for name in ("eta", "ell_0", "r_o", "rho"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        for name in ("ell_s", "ell_f", "free_path"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        for i, (phi, ell) in enumerate(zip(self.phis, self.ells), start=1):
            if not 0 < abs(phi) < math.pi:
                raise ValueError(f"phi_{i} must satisfy 0 < |phi| < pi, got {phi}")
            if not ell > 0:
                raise ValueError(f"ell_{i} must be > 0, got {ell}")

    @property
    def M(self) -> int:  # noqa: N802 - the paper's symbol
        """Number of corners."""
        return len(self.phis)

    @property
    def s_in(self) -> float:
        """Arc length [m] where the obstacle area starts."""
        return self.ell_s

    @property
    def s_out(self) -> float:
        """Arc length [m] where the obstacle area ends."""
        return self.ell_s + self.ell_0 + sum(self.ells)

    @property
    def finish(self) -> float:
        """Finish arc length [m]."""
        margin = self.r_o + 0.5 if self.finish_margin is None else self.finish_margin
        return self.s_out + margin


def fig6_path(spec: Fig6Spec) -> NDArray[np.float64]:
    """Vertices (M + 2, 2) [m; world frame] of the leader's target path."""
    lengths = [spec.ell_s + spec.ell_0, *spec.ells]
    # regroup studies: the path ends free_path after the finish line and the leader stops there
    lengths[-1] += (spec.finish - spec.s_out + spec.free_path if spec.free_path > 0
                    else spec.ell_f)
    heading = 0.0
    pts = [np.zeros(2)]
    for i, length in enumerate(lengths):
        if i > 0:
            heading += spec.phis[i - 1]
        pts.append(pts[-1] + length * np.array([math.cos(heading), math.sin(heading)]))
    return np.array(pts)


def clip_path(path: NDArray[np.float64], s0: float, s1: float) -> NDArray[np.float64]:
    """The sub-polyline of ``path`` between arc lengths s0 < s1 [m]."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])

    def at(s: float) -> NDArray[np.float64]:
        i = int(np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1))
        return path[i] + (s - cum[i]) / seg[i] * (path[i + 1] - path[i])

    inner = [path[i] for i in range(1, len(path) - 1) if s0 + _TOL < cum[i] < s1 - _TOL]
    return np.array([at(s0), *inner, at(s1)])


def distance_to_polyline(points: NDArray[np.float64], path: NDArray[np.float64]) -> NDArray:
    """Euclidean distance [m] of each point (n, 2) to the polyline (K, 2)."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    a, b = path[:-1], path[1:]
    ab = b - a
    t = np.clip(((p[:, None, :] - a) * ab).sum(-1) / (ab * ab).sum(-1), 0.0, 1.0)
    q = a + t[..., None] * ab
    return np.linalg.norm(p[:, None, :] - q, axis=-1).min(axis=1)


def _left_normal(t: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.array([-t[1], t[0]])


def _samples(length: float, step: float) -> NDArray[np.float64]:
    """0, step, 2 step, ... <= length (the end included when it falls on the grid)."""
    return np.arange(int(math.floor(length / step + 1e-6)) + 1) * step


def fig6_circles(spec: Fig6Spec) -> NDArray[np.float64]:
    """Circular obstacles (C, 3) ``[x, y, r]`` [m; world frame] of the environment."""
    path = fig6_path(spec)
    area = clip_path(path, spec.s_in, spec.s_out)
    dist = spec.eta + spec.r_o
    tangents = np.diff(area, axis=0)
    tangents /= np.linalg.norm(tangents, axis=1)[:, None]
    centres = []
    for side in (+1.0, -1.0):
        for k, (a, b) in enumerate(zip(area[:-1], area[1:])):
            t = tangents[k]
            n = side * _left_normal(t)
            for s in _samples(float(np.linalg.norm(b - a)), spec.rho):
                centres.append(a + s * t + dist * n)
            if k + 1 < len(tangents):  # corner at b: arc on its outside
                t2 = tangents[k + 1]
                n2 = side * _left_normal(t2)
                turn = math.atan2(t[0] * t2[1] - t[1] * t2[0], float(t @ t2))
                if side * turn < 0:  # this side is the outside of the turn
                    a0 = math.atan2(n[1], n[0])
                    sweep = math.atan2(n[0] * n2[1] - n[1] * n2[0], float(n @ n2))
                    for s in _samples(abs(sweep) * dist, spec.rho)[1:]:
                        if s >= abs(sweep) * dist - _TOL:
                            break
                        ang = a0 + math.copysign(s / dist, sweep)
                        centres.append(b + dist * np.array([math.cos(ang), math.sin(ang)]))
    c = np.array(centres).reshape(-1, 2)
    keep = distance_to_polyline(c, path) >= dist - 1e-7
    big = np.column_stack([c[keep], np.full(int(keep.sum()), spec.r_o)])
    return np.concatenate([big, corner_circles(spec)])


def corner_circles(spec: Fig6Spec) -> NDArray[np.float64]:
    """The small circles (r = 0.1, 0.01 m) at the inside of each corner, (2M, 3)."""
    path = fig6_path(spec)
    out = []
    for i in range(1, len(path) - 1):
        t_in = path[i] - path[i - 1]
        t_out = path[i + 1] - path[i]
        t_in /= np.linalg.norm(t_in)
        t_out /= np.linalg.norm(t_out)
        bis = t_out - t_in
        bis /= np.linalg.norm(bis)
        alpha = math.pi - abs(spec.phis[i - 1])
        for r in spec.corner_radii:
            c = path[i] + (spec.eta + r) / math.sin(alpha / 2) * bis
            out.append([c[0], c[1], r])
    return np.array(out).reshape(-1, 3)


def default_max_steps(spec: Fig6Spec, params: Any, count: int) -> int:
    """Step budget: 40 x the steps for the leader's speed to cover finish + group depth.

    The group depth is the generator's half-disc radius d_n * max(1, sqrt(count / 2)) twice
    (Fig. 7 world: 44,800 steps). A group that files through a passage barely wider than 2 d_o
    moves at a small fraction of u_max^l but keeps making progress, so the stuck rule does not
    stop it; the budget must leave it time (2 eta = 0.21 m needs more than 11,000 steps).
    """
    depth = 2 * params.d_n * max(1.0, math.sqrt(count / 2))
    return int(math.ceil(40 * (spec.finish + spec.free_path + depth) / params.u_max_leader))


def fig6_world(spec: Fig6Spec, *, count: int = 10, seed: int = 0, params: str = "simulation",
               name: str | None = None, max_steps: int | None = None,
               n_rays: int = 360) -> dict[str, Any]:
    """A world mapping (see ``docs/WORLD_FILE.md``) for the environment ``spec``.

    The group is drawn by ``robots: {generate: {count, seed}}``. Write it with
    ``lf_sim.model.world.dump_world`` or build it with ``world_from_mapping``.
    """
    p = core_params.PRESETS[params] if params in core_params.PRESETS else None
    if max_steps is None:
        if p is None:
            raise ValueError("max_steps is required when params is not a preset")
        max_steps = default_max_steps(spec, p, count)
    circles = fig6_circles(spec)
    return {
        "name": name or spec_name(spec),
        "params": params,
        "robots": {"generate": {"count": int(count), "seed": int(seed)}},
        "leader": f"robot_{count}",
        "path": [[float(x), float(y)] for x, y in fig6_path(spec)],
        "obstacles": {"circles": [{"x": float(x), "y": float(y), "r": float(r)}
                                  for x, y, r in circles]},
        "finish": ({"arc_length": float(spec.finish), "regroup": True} if spec.free_path > 0
                   else {"arc_length": float(spec.finish)}),
        "max_steps": int(max_steps),
        "sensing": {"n_rays": int(n_rays), "circles": False},
    }


def spec_name(spec: Fig6Spec) -> str:
    """A readable name, e.g. ``fig6_M1_w0.300_l0-10_phi90``."""
    phis = "_".join(f"{math.degrees(p):+.0f}" for p in spec.phis)
    return (f"fig6_M{spec.M}_w{2 * spec.eta:.3f}_l0-{spec.ell_0:g}"
            + (f"_phi{phis}" if phis else ""))


# ------------------------------------------------------------------ random initial groups
GENERATE_MARGIN = 0.05
"""Margin [m] added to d_c, d_o, d_l and taken off d_n when drawing a random group."""
GENERATE_MAX_ATTEMPTS = 20000
"""Draws allowed per follower before the generator gives up."""


def generate_group(count: int, seed: int, path: NDArray[np.float64], obstacles: Obstacles,
                   params: Any) -> list[tuple[str, float, float, float]]:
    """Draw a random initial group around and behind the leader's start (``robots:
    {generate: {count, seed}}`` of a world file); ``(name, x [m], y [m], yaw [rad])`` per robot,
    world frame.

    Drawn from ``numpy.random.default_rng(seed)``; with m = ``GENERATE_MARGIN``:

    1. The leader ``robot_<count>`` sits at ``path[0]``, its yaw along the first segment.
    2. Followers ``robot_1`` ... ``robot_<count-1>`` are drawn one at a time, each from the
       uniform distribution on the half-disc behind the start, centre ``path[0]``, radius
       ``R = d_n * max(1, sqrt(count / 2))``, {p : (p - path[0]) . t <= 0} with t the unit
       direction of the first path segment (polar draw: r = R sqrt(U1), angle uniform over the
       half-disc), then its yaw uniform on [-pi, pi).
    3. A draw is accepted only if it is >= d_c + m from every placed robot, >= d_o + m from every
       obstacle, and within d_n - m of at least one placed robot whose connecting segment has
       obstacle clearance >= d_l + m (so G_n stays connected); otherwise it is drawn again.

    Raises
    ------
    ValueError
        If a follower cannot be placed in ``GENERATE_MAX_ATTEMPTS`` draws.
    """
    rng = np.random.default_rng(seed)
    start = np.asarray(path[0], dtype=np.float64)
    t = path[1] - path[0]
    t = t / np.linalg.norm(t)
    heading = math.atan2(t[1], t[0])
    radius = params.d_n * max(1.0, math.sqrt(count / 2.0))
    m = GENERATE_MARGIN
    has_obstacles = len(obstacles.circles) + len(obstacles.segments) > 0
    placed = [start]
    yaws = [heading]
    for k in range(count - 1):
        for _ in range(GENERATE_MAX_ATTEMPTS):
            r = radius * math.sqrt(rng.uniform())
            ang = heading + rng.uniform(0.5 * math.pi, 1.5 * math.pi)
            p = start + r * np.array([math.cos(ang), math.sin(ang)])
            yaw = rng.uniform(-math.pi, math.pi)
            x = np.array(placed)
            d = np.linalg.norm(x - p, axis=1)
            if d.min() < params.d_c + m:
                continue
            if has_obstacles and point_obstacle_distance(p[None], obstacles)[0] < params.d_o + m:
                continue
            near = np.flatnonzero(d <= params.d_n - m)
            if not any(not has_obstacles
                       or segment_obstacle_distance(p, x[j], obstacles) >= params.d_l + m
                       for j in near):
                continue
            placed.append(p)
            yaws.append(yaw)
            break
        else:
            raise ValueError(f"could not place robot_{k + 1} in {GENERATE_MAX_ATTEMPTS} draws "
                             f"(half-disc radius {radius:.3g} m behind the start)")
    order = list(range(1, count)) + [0]  # followers robot_1.., leader last
    return [(f"robot_{i + 1}", float(placed[o][0]), float(placed[o][1]), float(yaws[o]))
            for i, o in enumerate(order)]
