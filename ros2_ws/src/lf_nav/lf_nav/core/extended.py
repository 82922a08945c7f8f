"""The extended method: another direction v_i, the paper's bounds (docs/BEYOND.md).

``method: extended`` changes *where* a robot heads, and only ever lowers *how far* it may go:
the terms below change the direction of (25)-(31) (followers) or of the leader, and
`controller.control_step` applies the paper's bounds (36)-(50) to the direction it takes.
Why Theorems 1-3 still hold: docs/CONTROL_LAW.md, "The extended method".

Terms (bit flags of ``ext``; ``EXTENDED``, the default of ``method: extended``, is all ten:
SLIDE, CLOSE, COMPACT, MARGIN, TURN, DETOUR and ANYLINK for the corners, GATHER, COHESION and
WAIT for regrouping; any subset is an ablation):

- ``SLIDE``: the inward component removed for every obstacle point closer than d_o + m and
  every robot closer than d_c + m (m = `margin`, 2 u_max), kept only if the projection keeps
  ``SLIDE_KEEP`` of the length. The paper's v often points slightly into a wall the robot
  touches, and (44) then gives u = 0: the robot stops although it could slide along it.
- ``CLOSE``: close up on the preserved neighbour whose line of sight is the most occluded
  (the j* of (29)-(30)): a unit pull towards j*, weighted by (d_lr - dist) / (d_lr - d_l),
  only when v already heads for j*. Moving towards j along L_ij keeps the new L_ij inside the
  old one; a shorter link turns round a corner with less sweep (the paper's conclusion).
- ``COMPACT``: (27) with the rest length d_r' = d_c + ``COMPACT_FRACTION`` (d_r - d_c) for
  the preserved neighbours ahead (v^T x_ji > 0): the chain closes up before a corner.
- ``GATHER``: COMPACT's rest length d_r' for *every* preserved neighbour, behind as well as
  ahead (alone or with COMPACT). With d_r' ahead and the paper's d_r behind, a file in motion
  settles near d_r (0.7 m in Sec. V): the pull back towards the robot behind balances the pull
  on. With one rest length for both the file settles near d_r' and stays short through the
  passage and after it, which the regroup study needs (docs/BEYOND.md "Regrouping").
- ``TURN`` (leader): when its bound (49) along the path direction is below ``FALLBACK`` of
  its limit, the leader also evaluates that direction turned by ``TURN_ANGLES`` and takes the
  one with the largest bound (ties: the first, the smallest turn). At a 90 deg vertex the
  robot right behind is almost perpendicular to the new leg, and (40) for a neighbour a hair
  ahead gives ~0: the paper's leader then waits for it to drop back, which may never come.
- ``DETOUR`` (followers): when the bound (49) along the chosen direction is below ``FALLBACK``
  of u_max, the follower also evaluates that direction turned by ``DETOUR_ANGLES`` and takes
  the one with the largest progress u_bar(d) cos(angle) along it (ties: the first, the
  smallest turn). A follower pulled onto an inner corner by its two neighbours is pushed off
  it by (28) in a direction that its neighbour at d_n forbids ((36) gives 0), while a
  direction turned by 45-75 deg, still a descent direction of its potential, is free. If every
  turn is still blocked (u_bar below 1 % of u_max), it heads for a preserved neighbour within
  u_max of d_n, the taut link it can release, if that direction's bound is larger.
- ``ANYLINK`` (followers; acts only with DETOUR): DETOUR's last resort takes
  every preserved neighbour as a candidate direction, not only those within u_max of d_n.
  Moving along x_ji cannot bring the line of sight of link (i, j) closer to any obstacle: the
  new segment lies on the old one. Made for the corner stall of docs/BEYOND.md ("What limits
  it at the narrowest widths"): a follower before the vertex whose link to the leader just
  past it has its line of sight at d_l from the inner corner, the leader at 0.9 m, not taut.
- ``MARGIN``: the one change of a bound, and only downwards: (44) over the *detected points*
  with d_o (1 + ``MARGIN_FRACTION``). The points sample the boundary (rays), and a robot
  sliding along a wall at exactly d_o dips below it by the sampling residual (micrometres).
- ``COHESION``: Psi_coh (31) switched on by local free space (no detected point closer than
  d_n) instead of by O_i being empty (no point within d_s).
- ``WAIT`` (leader): in local free space (no detected point within d_n) u_max^l scaled by
  (d_n - r_b) / (d_n - d_r), clipped to [``WAIT_FLOOR``, 1], r_b its farthest preserved
  neighbour behind it (v^T x_ji <= 0).

``FALLBACK`` (in `controller.control_step`): a follower takes the extended direction unless
its bound is below ``FALLBACK`` times the paper direction's, then the paper's step.
Everything uses robot i's own body-frame view only (Remark 1): no data is transmitted.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import kernel
from .potentials import dphi_col_z

__all__ = ["SLIDE", "CLOSE", "COHESION", "WAIT", "COMPACT", "MARGIN", "PAPER", "EXTENDED",
           "TERMS", "METHODS", "MARGIN_FRACTION", "TURN", "TURN_ANGLES", "DETOUR",
           "DETOUR_ANGLES", "ANYLINK", "GATHER", "DEFAULT_TERMS",
           "FALLBACK", "method_flags", "extended_direction", "leader_limit", "margin"]

PAPER = 0
SLIDE = 1
CLOSE = 2
COHESION = 4
WAIT = 8
COMPACT = 16
MARGIN = 32
TURN = 64
DETOUR = 128
ANYLINK = 256
GATHER = 512
EXTENDED = (SLIDE | CLOSE | COMPACT | MARGIN | TURN | DETOUR | ANYLINK | GATHER | COHESION
            | WAIT)
#: Sub-switch names (world-file ``extended_terms`` list, ``--extended-terms``) -> flag.
TERMS = {"slide": SLIDE, "close": CLOSE, "cohesion": COHESION, "wait": WAIT,
         "compact": COMPACT, "margin": MARGIN, "turn": TURN, "detour": DETOUR,
         "anylink": ANYLINK, "gather": GATHER}
#: The terms of ``EXTENDED`` by name (the default of ``method: extended``).
DEFAULT_TERMS = tuple(name for name, flag in TERMS.items() if EXTENDED & flag)
#: TURN's candidate rotations of the leader's direction [rad], tried in this order.
TURN_ANGLES = (math.radians(15.0), -math.radians(15.0), math.radians(30.0),
               -math.radians(30.0))
#: DETOUR's candidate rotations of a follower's direction [rad], tried in this order (all
#: below 90 deg: every candidate is a descent direction of the potential the direction came
#: from).
DETOUR_ANGLES = tuple(math.radians(s * a) for a in (15.0, 30.0, 45.0, 60.0, 75.0)
                      for s in (1.0, -1.0))
#: MARGIN's sampling margin of (44) for detected points, a fraction of d_o (100 um at d_o =
#: 0.1 m: above the ray-sampling shortfall bound of docs/CONTROL_LAW.md "Sensing", 51 um for
#: the smallest circles of Sec. V at 360 rays).
MARGIN_FRACTION = 1e-3
#: COMPACT's rest length d_r' = d_c + COMPACT_FRACTION (d_r - d_c).
COMPACT_FRACTION = 0.2
#: The public switch ``method``.
METHODS = ("paper", "extended")
#: WAIT's minimum speed, a fraction of u_max^l.
WAIT_FLOOR = 0.25
#: CLOSE's weight of the pull towards j*, against the unit paper direction.
CLOSE_GAIN = 1.0
#: The extended direction is used unless its bound (49) is below FALLBACK times the paper
#: direction's: then the robot takes the paper's step (never stuck where the paper moves).
FALLBACK = 0.5
#: SLIDE's projection passes over the active constraints.
SLIDE_PASSES = 3
#: SLIDE keeps the projected direction only if it keeps this fraction of the length.
SLIDE_KEEP = 0.2


def method_flags(method: str, terms: tuple[str, ...] | list[str] | None = None) -> int:
    """The ``ext`` flags of a method: 0 for ``paper``; for ``extended`` every term, or only
    ``terms`` (names of `TERMS`, for ablations). ValueError naming the choices."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if method == "paper":
        if terms:
            raise ValueError("extended terms given with method 'paper' (use method: extended)")
        return PAPER
    if terms is None:
        return EXTENDED
    flags = 0
    for t in terms:
        if t not in TERMS:
            raise ValueError(f"unknown extended term {t!r} (choices: {', '.join(TERMS)})")
        flags |= TERMS[t]
    return flags


@kernel
def margin(u_max: float) -> float:
    """SLIDE's activity margin m [m]: two follower steps, 2 u_max."""
    return 2.0 * u_max


@kernel
def _remove_inward(wx: float, wy: float, nx: float, ny: float) -> tuple[float, float]:
    """w minus its component along the unit n when w^T n > 0 (moving into the constraint)."""
    d = wx * nx + wy * ny
    if d > 0.0:
        return wx - d * nx, wy - d * ny
    return wx, wy


@kernel
def _free_within(points: np.ndarray, radius: float) -> bool:
    """Local free space: no detected point closer than ``radius`` [m] (COHESION, WAIT)."""
    for o in range(points.shape[0]):
        if points[o, 0] * points[o, 0] + points[o, 1] * points[o, 1] < radius * radius:
            return False
    return True


@kernel
def _los_critical(robots: np.ndarray, r: np.ndarray, sigma: np.ndarray, points: np.ndarray,
                  reach: float) -> tuple[int, int, float]:
    """(j, o, dist): the preserved neighbour j and the point o of D_ij (16) closest to the line
    of L_ij, dist = ||phi(x_oi, x_ji)|| (17), if below ``reach``; else (-1, -1, reach)."""
    best, ob, jb = reach, -1, -1
    for j in range(robots.shape[0]):
        if not sigma[j]:
            continue
        jx, jy, rj = robots[j, 0], robots[j, 1], r[j]
        r2 = rj * rj
        for o in range(points.shape[0]):
            ox, oy = points[o, 0], points[o, 1]
            proj = ox * jx + oy * jy
            if proj > 0.0 and proj < r2:                                      # (16)
                dist = abs(ox * -jy + oy * jx) / rj                           # (17)
                if dist < best:
                    best, ob, jb = dist, o, j
    return jb, ob, best


@kernel
def extended_direction(robots: np.ndarray, r: np.ndarray, sigma: np.ndarray,
                       points: np.ndarray, v: np.ndarray, ext: int, prm: np.ndarray
                       ) -> np.ndarray:
    """The extended follower direction from the paper's v (25) [body frame of robot i].

    robots (n, 2) x_ji of S_i, r (n,) their norms, sigma (n,) N_i^sigma, points (p, 2) O_i,
    v (2,) the paper's direction; ``ext`` the flags. Returns w (2,); a zero w means "stay".
    """
    p = prm[0]
    wx, wy = v[0], v[1]
    if ext & (COMPACT | GATHER):        # (27) with the rest length d_r' < d_r
        d_r2 = p.d_c + COMPACT_FRACTION * (p.d_r - p.d_c)
        every = (ext & GATHER) != 0     # GATHER: every preserved neighbour, not only ahead
        for j in range(robots.shape[0]):
            if sigma[j] and (every or robots[j, 0] * v[0] + robots[j, 1] * v[1] > 0.0):
                dw = (dphi_col_z(r[j], p.d_c, p.d_n, d_r2, p.kappa1, p.kappa2)
                      - dphi_col_z(r[j], p.d_c, p.d_n, p.d_r, p.kappa1, p.kappa2)) / r[j]
                wx += p.c1 * dw * robots[j, 0]
                wy += p.c1 * dw * robots[j, 1]
    nv = math.hypot(wx, wy)
    if nv > 0.0:                        # the terms below mix unit directions
        wx, wy = wx / nv, wy / nv
    n_pts = points.shape[0]
    if ext & COHESION and n_pts:
        if _free_within(points, p.d_n):  # (31) with "O_i empty" read as "none within d_n"
            fx, fy = 0.0, 0.0
            for j in range(robots.shape[0]):
                if r[j] > p.d_n:
                    w = (r[j] - p.d_n) / r[j]
                    fx += w * robots[j, 0]
                    fy += w * robots[j, 1]
            # the paper's weighting: c4 grad Psi_coh against the other gradients, in units of
            # the paper's |v| (nv)
            if nv > 0.0:
                wx += p.c4 * fx / nv
                wy += p.c4 * fy / nv
            else:
                wx += p.c4 * fx
                wy += p.c4 * fy
    if ext & CLOSE and n_pts:
        j, o, dist = _los_critical(robots, r, sigma, points, p.d_lr)
        if j >= 0:
            ux, uy = robots[j, 0] / r[j], robots[j, 1] / r[j]
            ahead = wx * ux + wy * uy           # only a robot already heading for j* closes
            if ahead > 0.0:
                s = min(max((p.d_lr - dist) / (p.d_lr - p.d_l), 0.0), 1.0)
                wx += CLOSE_GAIN * s * ux
                wy += CLOSE_GAIN * s * uy
    if ext & SLIDE:
        m = margin(p.u_max)
        lim_o = (p.d_o + m) ** 2
        sx, sy = wx, wy
        for _ in range(SLIDE_PASSES):
            for o in range(n_pts):
                d2 = points[o, 0] * points[o, 0] + points[o, 1] * points[o, 1]
                if d2 < lim_o and d2 > 0.0:                                   # (3)
                    d = math.sqrt(d2)
                    sx, sy = _remove_inward(sx, sy, points[o, 0] / d, points[o, 1] / d)
            for j in range(robots.shape[0]):
                if r[j] < p.d_c + m:                                          # (2)
                    sx, sy = _remove_inward(sx, sy, robots[j, 0] / r[j], robots[j, 1] / r[j])
        if math.hypot(sx, sy) > SLIDE_KEEP * math.hypot(wx, wy):
            wx, wy = sx, sy             # else boxed in: keep the unprojected direction
    out = np.empty(2)
    if not (math.isfinite(wx) and math.isfinite(wy)) or math.hypot(wx, wy) < 1e-9:
        out[0], out[1] = 0.0, 0.0
    else:
        out[0], out[1] = wx, wy
    return out


@kernel
def leader_limit(robots: np.ndarray, sigma: np.ndarray, points: np.ndarray, v: np.ndarray,
                 limit: float, ext: int, prm: np.ndarray) -> float:
    """WAIT: the leader's u_max^l scaled down when its farthest preserved neighbour behind it
    is beyond d_r, in local free space only (no detected point within d_n: in a passage the
    leader keeps the paper's speed); ``limit`` itself otherwise."""
    if not ext & WAIT:
        return limit
    p = prm[0]
    if not _free_within(points, p.d_n):
        return limit
    r_b = 0.0
    for j in range(robots.shape[0]):
        if sigma[j] and robots[j, 0] * v[0] + robots[j, 1] * v[1] <= 0.0:   # (38)
            r_b = max(r_b, math.hypot(robots[j, 0], robots[j, 1]))
    f = (p.d_n - r_b) / (p.d_n - p.d_r)
    return limit * min(max(f, WAIT_FLOOR), 1.0)
