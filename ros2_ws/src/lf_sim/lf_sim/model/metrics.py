"""Per-run metrics of a trajectory: the quantities the paper reports in Sec. V and VI.

One definition of a violation for the batch simulator (fed step by step), the bag analysis (fed
whole arrays) and the simulator node's counters (fed every physics tick): :func:`check_step`
measures a step, :func:`violated` compares it with the bounds, ``TOL`` is the only allowance.

The unit is the step k, the motion from x(k) to x(k+1) with G_sigma(k) (the links the robots
decided at k to keep through it): every robot moves along P_i(k) = L(x_i(k), x_i(k+1)), all at
once, p_i(lambda) = x_i(k) + lambda u_i(k), lambda in [0, 1] (a recorded trajectory: a chain of
such straight steps between consecutive ground-truth samples). The paper's (32)-(35) promise the
constraints on the whole of it; ``lf_sim.model.along_step`` computes, over the step:

* ``min_robot_distance``: min over pairs and lambda of ||p_i - p_j|| (conditions (2), (33);
  exact: the minimum of a quadratic in lambda);
* ``min_obstacle_distance``: min over robots of the distance of the segment P_i(k) to the
  obstacle boundaries (conditions (3), (34); exact: segment-to-circle and segment-to-segment
  distance);
* ``min_los_clearance``: min over the preserved links (i, j) of E_sigma(k) and over lambda of the
  clearance of L(p_i, p_j) to the obstacles (conditions (8), (35)), sampled at ``LOS_SAMPLES``
  evenly spaced lambda per straight step, ends included: the true minimum is at most
  max(||u_i||, ||u_j||) / (2 (LOS_SAMPLES - 1)) lower (1.6e-4 m at u_max = 0.01 m; see
  ``along_step``);
* the link length (32): max over lambda of ||p_i - p_j|| for (i, j) in E_sigma(k), at an end of
  the step since it is convex in lambda (exact);
* ``fiedler``: lambda_2 of the Laplacian (54) of G_sigma(k) (``lf_nav.core.graph``).

Violations of a step (:func:`violated`), each counted once per step and per pair, robot or
link: pairs closer than d_c somewhere on the step (2); robots closer than d_o to an obstacle
somewhere on it, or inside one when the caller knows the filled obstacles (3); preserved links
longer than d_n (32) or with clearance below d_l (35) somewhere on it. "Closer than b" is
``d < b - TOL`` and "longer than b" is ``d > b + TOL``: ``TOL`` = 1e-9 m of floating-point
round-off, nothing else.

A step's end x(k+1) is also the start of step k+1, so a violation there counts in both. The last
configuration x(K) of a run is checked as a step of length 0 with G_sigma(K): a run of K steps
has K + 1 checked steps, one per sample x(k), and its per-step series have K + 1 entries (entry
k: step k). Theorem 2's promise that E_sigma(k - 1) stays inside E_n(k) is the end lambda = 1 of
step k - 1.

**Regrouping** (docs/BEYOND.md, "Regrouping"): the group is *clear* at the first sample x(k)
at which no robot is within d_s of an obstacle (every O_i is empty: the paper's own condition
for its cohesion term (31)); it is *cohesive* when every robot is within
``cohesion_radius(params, N)`` = d_n sqrt(N) / 2 of the group's centroid (a disc that holds N
robots at the rest spacing d_r of (27) with room to spare: 1.58 m for Sec. V's N = 10, d_n = 1).
``regroup_steps`` is the number of steps from the first clear sample to the first cohesive
sample at or after it (0 if the group is already cohesive then), None if either never happens in
the run. ``clear_step`` is that first clear sample (None if never).

A run's metrics are the minima over its steps and the sums of the counts; ``along_step`` (True)
marks metrics measured this way (earlier versions checked the samples x(k) only). Quantities that
do not exist (no obstacles, no preserved link, a single robot) are ``None``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
from numpy.typing import NDArray

from lf_nav.core.graph import fiedler_value, sigma_graph
from lf_nav.core.sensing import Obstacles, point_obstacle_distance
from lf_sim.model.along_step import step_extremes

TOL = 1e-9
"""Allowance [m] of every comparison with a bound: d_c, d_o, d_l from below, d_n from above."""
LOS_SAMPLES = 33
"""Samples of lambda per straight step for the line of sight (35), both ends included."""
METRIC_KEYS = ("outcome", "steps", "min_fiedler", "min_robot_distance", "min_obstacle_distance",
               "min_los_clearance", "violations", "along_step", "clear_step", "regroup_steps")
VIOLATION_KEYS = ("d_c", "d_o", "d_n", "los")
SERIES_KEYS = ("fiedler", "min_robot_distance", "min_obstacle_distance", "min_los_clearance")


def cohesion_radius(params: Any, n: int) -> float:
    """The cohesion reference [m]: d_n sqrt(n) / 2 (see the module docstring)."""
    return float(params.d_n) * math.sqrt(n) / 2.0


def spread(x: NDArray[np.float64]) -> float:
    """Largest distance of a robot from the group's centroid [m]; x (N, 2)."""
    x = np.asarray(x, dtype=np.float64)
    return float(np.max(np.linalg.norm(x - x.mean(axis=0), axis=1)))


class RegroupClock:
    """Streaming ``clear_step`` and ``regroup_steps`` over the samples x(k) (module docstring)."""

    def __init__(self, obstacles: Obstacles, params: Any) -> None:
        self.obstacles, self.params = obstacles, params
        self.clear_step: int | None = None
        self.regroup_steps: int | None = None
        self._k = 0

    @property
    def done(self) -> bool:
        """The group has regrouped (the clock has stopped)."""
        return self.regroup_steps is not None

    def update(self, x: NDArray[np.float64]) -> None:
        """Add the next sample x(k) (N, 2) [m; world frame]."""
        k, self._k = self._k, self._k + 1
        if self.done:
            return
        if self.clear_step is None:
            if float(np.min(point_obstacle_distance(x, self.obstacles))) < self.params.d_s:
                return
            self.clear_step = k
        if spread(x) <= cohesion_radius(self.params, np.asarray(x).shape[0]):
            self.regroup_steps = k - self.clear_step

def preserved_links(sigma: NDArray[np.bool_]) -> NDArray[np.int64]:
    """Pairs (L, 2) i < j of the preserved graph G_sigma (an (N, N) bool adjacency)."""
    s = np.asarray(sigma, dtype=bool)
    s = s & s.T
    i, j = np.nonzero(np.triu(s, k=1))
    return np.column_stack([i, j]).astype(np.int64)


def pair_indices(n: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """The pairs (i, j), i < j, in the order of :attr:`StepCheck.robot_distance`."""
    i, j = np.triu_indices(n, k=1)
    return i.astype(np.int64), j.astype(np.int64)


@dataclass(frozen=True)
class StepCheck:
    """Extremes over one step (module docstring) [m; any one world frame].

    Attributes
    ----------
    robot_distance : (N (N - 1) / 2,) float64
        min over the step of ||p_i - p_j||, pairs in :func:`pair_indices` order.
    obstacle_distance : (N,) float64
        min over the step of each robot's distance to the obstacle boundaries (inf: none).
    inside : (N,) bool
        The caller's "inside an obstacle somewhere on the step" (all False when not given).
    links : (L, 2) int64
        The preserved links i < j of the step's G_sigma.
    link_length : (L,) float64
        max over the step of ||p_i - p_j|| of each link.
    link_clearance : (L,) float64
        Sampled min over the step of each link's clearance to the obstacles (inf: none).
    link_motion : (L,) float64
        max(||u_i||, ||u_j||) of each link over its straight steps (for the sampling bound).
    """

    robot_distance: NDArray[np.float64]
    obstacle_distance: NDArray[np.float64]
    inside: NDArray[np.bool_]
    links: NDArray[np.int64]
    link_length: NDArray[np.float64]
    link_clearance: NDArray[np.float64]
    link_motion: NDArray[np.float64]


def check_step(x: NDArray[np.float64], sigma: NDArray[np.bool_] | None, obstacles: Obstacles,
               x_next: NDArray[np.float64] | None = None, *,
               between: NDArray[np.float64] | None = None,
               inside: NDArray[np.bool_] | None = None,
               los_samples: int = LOS_SAMPLES) -> StepCheck:
    """Measure the step from ``x`` to ``x_next`` (a configuration alone when None).

    Parameters
    ----------
    x, x_next : (N, 2) float64
        Positions at the start and the end of the step [m; world frame].
    sigma : (N, N) bool or None
        G_sigma during the step (None: no link to check).
    obstacles : Obstacles
        World obstacles [m; world frame].
    between : (M, N, 2) float64, optional
        Positions strictly inside the step (recorded samples): the step is the chain of
        straight synchronous steps x, between[0], ..., between[-1], x_next.
    inside : (N,) bool, optional
        Robots inside a filled obstacle somewhere on the step (e.g. at either end); a robot
        cannot get inside without crossing a boundary, which the distance catches, so only a
        caller that knows the filled obstacles (the simulator node) passes it.
    los_samples : int
        Samples of lambda per straight step for (35) (>= 2).
    """
    x = np.asarray(x, dtype=np.float64)
    parts = [x[None]]
    if between is not None and len(between):
        parts.append(np.asarray(between, dtype=np.float64).reshape(-1, *x.shape))
    if x_next is not None:
        parts.append(np.asarray(x_next, dtype=np.float64)[None])
    xs = parts[0] if len(parts) == 1 else np.concatenate(parts)
    n = x.shape[0]
    if sigma is None:
        sigma = np.zeros((n, n), dtype=bool)
    pair, obst, links, length, clear, motion = step_extremes(
        xs, sigma, obstacles.circles, obstacles.segments, los_samples)
    ins = np.zeros(n, dtype=bool) if inside is None else np.asarray(inside, dtype=bool)
    return StepCheck(pair, obst, ins, links, length, clear, motion)


def below(d: NDArray[np.float64] | float, bound: float) -> NDArray[np.bool_]:
    """``d < bound - TOL``: a distance that breaks a lower bound (d_c, d_o, d_l, contacts)."""
    return np.asarray(d) < bound - TOL


def above(d: NDArray[np.float64] | float, bound: float) -> NDArray[np.bool_]:
    """``d > bound + TOL``: a distance that breaks an upper bound (d_n)."""
    return np.asarray(d) > bound + TOL


def violated(check: StepCheck, params: Any) -> dict[str, NDArray[np.bool_]]:
    """The violations of a step, per kind of ``VIOLATION_KEYS`` (module docstring).

    Returns masks over the pairs (``d_c``, :func:`pair_indices` order), the robots (``d_o``)
    and the links (``d_n``, ``los``, ``check.links`` order).
    """
    return {"d_c": below(check.robot_distance, params.d_c),
            "d_o": below(check.obstacle_distance, params.d_o) | check.inside,
            "d_n": above(check.link_length, params.d_n),
            "los": below(check.link_clearance, params.d_l)}


def count_violations(check: StepCheck, params: Any) -> dict[str, int]:
    """Number of pairs, robots and links of each kind of ``VIOLATION_KEYS`` that a step breaks."""
    return {k: int(np.count_nonzero(m)) for k, m in violated(check, params).items()}


@functools.lru_cache(maxsize=1024)
def _fiedler_of(n: int, adjacency: bytes) -> float:
    a = np.frombuffer(adjacency, dtype=bool).reshape(n, n)
    return float(fiedler_value(a.astype(np.float64)))


def _fiedler(sigma: NDArray[np.bool_]) -> float:
    """`lf_nav.core.graph.fiedler_value` of G_sigma, memoized on the adjacency (a run keeps
    the same G_sigma for many steps; the value depends on the adjacency only)."""
    s = np.ascontiguousarray(sigma, dtype=bool)
    return _fiedler_of(s.shape[0], s.tobytes())


def _min_or_none(a: NDArray[np.float64]) -> float | None:
    if a.size == 0:
        return None
    v = float(a.min())
    return v if math.isfinite(v) else None


def step_metrics(x: NDArray[np.float64], sigma: NDArray[np.bool_], obstacles: Obstacles,
                 params: Any, x_next: NDArray[np.float64] | None = None, *,
                 between: NDArray[np.float64] | None = None,
                 inside: NDArray[np.bool_] | None = None) -> dict[str, Any]:
    """Metrics of one step, from ``x`` (x(k)) to ``x_next`` (x(k+1); None: x(k) alone).

    Parameters
    ----------
    x, x_next : (N, 2) float64
        Positions [m; world frame].
    sigma : (N, N) bool
        G_sigma(k) (symmetric): the links kept through the step.
    obstacles : Obstacles
        World obstacles [m; world frame].
    params : lf_nav.core.params.Params
        For d_c, d_o, d_n, d_l.
    between, inside
        As in :func:`check_step`.

    Returns
    -------
    dict
        ``fiedler`` (of G_sigma(k)), ``min_robot_distance``, ``min_obstacle_distance``,
        ``min_los_clearance`` (float or None) and ``violations`` (dict of int counts over
        ``VIOLATION_KEYS``).
    """
    check = check_step(x, sigma, obstacles, x_next, between=between, inside=inside)
    n = check.obstacle_distance.shape[0]
    out: dict[str, Any] = {
        "fiedler": _fiedler(np.asarray(sigma, dtype=bool)) if n >= 2 else None,
        "min_robot_distance": _min_or_none(check.robot_distance),
        "min_obstacle_distance": _min_or_none(check.obstacle_distance),
        "min_los_clearance": _min_or_none(check.link_clearance),
    }
    out["violations"] = count_violations(check, params)
    return out


def _min(a: float | None, b: float | None) -> float | None:
    if a is None:
        return b
    if b is None:
        return a
    return min(a, b)


class MetricsAccumulator:
    """Folds :func:`step_metrics` over a run; optionally keeps the per-step series.

    Fed the samples x(k) with G_sigma(k) in order (:meth:`update`); step k is measured when
    x(k+1) arrives, the last sample as a step of length 0 by :meth:`close` (which
    :meth:`result` calls). ``series`` is complete after :meth:`close`.
    """

    def __init__(self, obstacles: Obstacles, params: Any, *, keep_series: bool = False) -> None:
        self.obstacles = obstacles
        self.params = params
        self.keep_series = keep_series
        self.series: dict[str, list[float]] = {k: [] for k in SERIES_KEYS}
        self.minima: dict[str, float | None] = dict.fromkeys(SERIES_KEYS)
        self.violations = dict.fromkeys(VIOLATION_KEYS, 0)
        self.n_steps = 0
        self.regroup = RegroupClock(obstacles, params)
        self._pending: tuple[NDArray[np.float64], NDArray[np.bool_]] | None = None
        self._closed = False

    def _fold(self, m: dict[str, Any]) -> None:
        for k in SERIES_KEYS:
            self.minima[k] = _min(self.minima[k], m[k])
            if self.keep_series:
                self.series[k].append(math.nan if m[k] is None else m[k])
        for k in VIOLATION_KEYS:
            self.violations[k] += m["violations"][k]
        self.n_steps += 1

    def update(self, x: NDArray[np.float64], sigma: NDArray[np.bool_], *,
               between: NDArray[np.float64] | None = None) -> dict[str, Any] | None:
        """Add the sample x(k) [m; world frame] with G_sigma(k) (N, N).

        ``between`` (M, N, 2): recorded positions strictly between x(k-1) and x(k) (the step
        k - 1 is then the chain through them). Returns the :func:`step_metrics` of step k - 1,
        None at k = 0.
        """
        if self._closed:
            raise RuntimeError("MetricsAccumulator.update after close()")
        x = np.array(x, dtype=np.float64)
        self.regroup.update(x)
        m = None
        if self._pending is not None:
            x0, s0 = self._pending
            m = step_metrics(x0, s0, self.obstacles, self.params, x, between=between)
            self._fold(m)
        self._pending = (x, np.array(sigma, dtype=bool))
        return m

    def close(self) -> dict[str, Any] | None:
        """Measure the last sample as a step of length 0 (once); returns its metrics."""
        if self._closed or self._pending is None:
            self._closed = True
            return None
        self._closed = True
        x, s = self._pending
        m = step_metrics(x, s, self.obstacles, self.params)
        self._fold(m)
        return m

    def result(self, outcome: str, steps: int) -> dict[str, Any]:
        """The run's metrics dict (keys ``METRIC_KEYS``), after :meth:`close`."""
        self.close()
        return {
            "outcome": outcome,
            "steps": int(steps),
            "min_fiedler": self.minima["fiedler"],
            "min_robot_distance": self.minima["min_robot_distance"],
            "min_obstacle_distance": self.minima["min_obstacle_distance"],
            "min_los_clearance": self.minima["min_los_clearance"],
            "violations": dict(self.violations),
            "along_step": True,
            "clear_step": self.regroup.clear_step,
            "regroup_steps": self.regroup.regroup_steps,
        }


def compute_sigma(positions: NDArray[np.float64], yaws: NDArray[np.float64],
                  obstacles: Obstacles, params: Any, n_rays: int,
                  deactivation: bool = True) -> NDArray[np.bool_]:
    """G_sigma (T, N, N) at every step from the robots' own decisions (core ``sigma_graph``)."""
    return np.array([sigma_graph(x, yaws, obstacles, params, n_rays, deactivation=deactivation)
                     for x in np.asarray(positions)], dtype=bool)


def _fold_run(acc: MetricsAccumulator, positions: NDArray[np.float64],
              sigma: NDArray[np.bool_], between: Sequence[NDArray[np.float64]] | None) -> None:
    x, s = np.asarray(positions), np.asarray(sigma)
    if between is not None and len(between) != max(len(x) - 1, 0):
        raise ValueError(f"between must have one entry per step ({max(len(x) - 1, 0)}), "
                         f"got {len(between)}")
    for k in range(len(x)):
        acc.update(x[k], s[k], between=None if k == 0 or between is None else between[k - 1])
    acc.close()


def time_series(positions: NDArray[np.float64], sigma: NDArray[np.bool_],
                obstacles: Obstacles, params: Any,
                between: Sequence[NDArray[np.float64]] | None = None
                ) -> dict[str, NDArray[np.float64]]:
    """Per-step series (T,) of ``SERIES_KEYS`` (NaN where undefined), for Figs. 12-14 plots.

    Entry k is step k, from x(k) to x(k+1) (the last: x(T-1) alone); ``between`` as in
    :func:`compute_metrics`.
    """
    acc = MetricsAccumulator(obstacles, params, keep_series=True)
    _fold_run(acc, positions, sigma, between)
    return {k: np.array(v, dtype=np.float64) for k, v in acc.series.items()}


def compute_metrics(positions: NDArray[np.float64], names: Sequence[str], leader: int,
                    obstacles: Obstacles, params: Any,
                    sigma: NDArray[np.bool_] | None = None, *, outcome: str | None = None,
                    path: NDArray[np.float64] | None = None, finish: float | None = None,
                    yaws: NDArray[np.float64] | None = None, n_rays: int = 360,
                    deactivation: bool = True, stuck_rule: Any = None,
                    between: Sequence[NDArray[np.float64]] | None = None) -> dict[str, Any]:
    """Metrics of a whole trajectory, measured along every step.

    Parameters
    ----------
    positions : (T, N, 2) float64
        Positions at steps 0..T-1 [m; world frame].
    names : sequence of str
        Robot names (N,), index order.
    leader : int
        Index of the leader.
    obstacles : Obstacles
        World obstacles.
    params : Params
        The run's parameters.
    sigma : (T, N, N) bool, optional
        G_sigma at each step; computed with the core's ``sigma_graph`` (from ``yaws``, default
        0, ``n_rays``, ``deactivation``) when None.
    outcome : str, optional
        ``"success"`` or ``"stuck"``; when None it is derived from ``path`` and ``finish`` with
        the stuck rule (``lf_sim.model.stuck.outcome_of``) on the recorded steps.
    between : sequence of (M_k, N, 2) float64, optional
        One entry per step k = 0..T-2: recorded positions [m; world frame] strictly between
        x(k) and x(k+1), in time order (M_k may be 0). Step k is then the chain of straight
        synchronous steps through them; without it every step is straight.

    Returns
    -------
    dict
        Keys ``METRIC_KEYS``; ``steps`` is T - 1.
    """
    x = np.asarray(positions, dtype=np.float64)
    if x.ndim != 3 or x.shape[2] != 2 or x.shape[1] != len(names):
        raise ValueError(f"positions must be (T, N={len(names)}, 2), got {x.shape}")
    if not 0 <= leader < len(names):
        raise ValueError(f"leader index {leader} out of range for {len(names)} robots")
    if sigma is None:
        y = np.zeros(x.shape[1]) if yaws is None else np.asarray(yaws, dtype=np.float64)
        sigma = compute_sigma(x, y, obstacles, params, n_rays, deactivation)
    sigma = np.asarray(sigma, dtype=bool)
    if sigma.shape != (x.shape[0], x.shape[1], x.shape[1]):
        raise ValueError(f"sigma must be (T, N, N) = {(x.shape[0], x.shape[1], x.shape[1])}, "
                         f"got {sigma.shape}")
    if outcome is None:
        if path is None or finish is None:
            raise ValueError("outcome, or path and finish, must be given")
        from lf_sim.model.stuck import StuckRule, outcome_of
        from lf_nav.core.leader import arc_lengths_of
        rule = stuck_rule or StuckRule.for_params(params)
        arcs = np.array([arc_lengths_of(xk, path) for xk in x])
        outcome, _ = outcome_of(arcs, finish, rule)
    acc = MetricsAccumulator(obstacles, params)
    _fold_run(acc, x, sigma, between)
    return acc.result(outcome, x.shape[0] - 1)
