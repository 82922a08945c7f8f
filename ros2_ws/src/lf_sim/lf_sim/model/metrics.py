"""Per-run metrics of a trajectory: the quantities the paper reports in Sec. V and VI.

One code path for the batch simulator (fed step by step) and the bag analysis (fed whole
arrays): both go through :func:`step_metrics`.

Per step k (positions x(k), preserved graph G_sigma(k)):

* ``fiedler``: lambda_2 of the Laplacian (54) of G_sigma (``lf_nav.core.graph.fiedler_value``);
* ``min_robot_distance``: min over pairs of ||x_i - x_j|| (condition (2));
* ``min_obstacle_distance``: min over robots of the distance to the obstacle boundaries
  (condition (3); ``lf_nav.core.sensing.point_obstacle_distance``);
* ``min_los_clearance``: min over the preserved links (i, j) of the clearance of the segment
  L(x_i, x_j) to the obstacles (condition (8); :func:`links_clearance`, the vectorized
  ``segment_obstacle_distance``);
* violation counts: pairs closer than d_c (2); robots closer than d_o to an obstacle (3); preserved
  links longer than d_n (32); preserved links with clearance < d_l (35).

"Preserved links" at step k are E_sigma(k) and E_sigma(k-1), measured at x(k): Theorem 2 promises
that every link the robots decided to keep at k-1 is still in E_n at k (length <= d_n, line of
sight >= d_l), which is what keeps G_n connected. E_sigma(k) alone at x(k) is inside E_n(k) by
construction (the robots only keep links they sense), so a lost link shows up only through
E_sigma(k-1).

A run's metrics are the minima over its steps and the sums of the counts. Comparisons allow
``TOL`` = 1e-9 m of floating-point round-off. Quantities that do not exist (no obstacles, no
preserved link, a single robot) are ``None``. Only the sampled positions x(k) are checked; the
paper's guarantees also cover the segments between them.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np
from numpy.typing import NDArray

from lf_nav.core.geometry import segments_circles_distance, segments_segments_distance
from lf_nav.core.graph import fiedler_value, sigma_graph
from lf_nav.core.sensing import Obstacles, point_obstacle_distance

TOL = 1e-9
METRIC_KEYS = ("outcome", "steps", "min_fiedler", "min_robot_distance", "min_obstacle_distance",
               "min_los_clearance", "violations")
VIOLATION_KEYS = ("d_c", "d_o", "d_n", "los")
SERIES_KEYS = ("fiedler", "min_robot_distance", "min_obstacle_distance", "min_los_clearance")


def _has_obstacles(obstacles: Obstacles) -> bool:
    return len(obstacles.circles) + len(obstacles.segments) > 0


def preserved_links(sigma: NDArray[np.bool_]) -> NDArray[np.int64]:
    """Pairs (L, 2) i < j of the preserved graph G_sigma (an (N, N) bool adjacency)."""
    s = np.asarray(sigma, dtype=bool)
    s = s & s.T
    i, j = np.nonzero(np.triu(s, k=1))
    return np.column_stack([i, j]).astype(np.int64)


def links_clearance(p: NDArray[np.float64], q: NDArray[np.float64],
                    obstacles: Obstacles) -> NDArray[np.float64]:
    """Clearance [m] of each segment L(p_k, q_k), (K, 2) each, to the obstacles: (K,).

    The vectorized form of ``lf_nav.core.sensing.segment_obstacle_distance`` (the same core
    geometry functions, all links in one call).
    """
    d = np.full(len(p), np.inf)
    if len(obstacles.circles):
        d = np.minimum(d, segments_circles_distance(p, q, obstacles.circles).min(axis=1))
    if len(obstacles.segments):
        s = obstacles.segments
        d = np.minimum(d, segments_segments_distance(p, q, s[:, 0], s[:, 1]).min(axis=1))
    return d


def step_metrics(x: NDArray[np.float64], sigma: NDArray[np.bool_], obstacles: Obstacles,
                 params: Any, prev_sigma: NDArray[np.bool_] | None = None) -> dict[str, Any]:
    """Metrics of one step.

    Parameters
    ----------
    x : (N, 2) float64
        Positions [m; world frame].
    sigma : (N, N) bool
        G_sigma at this step (symmetric).
    prev_sigma : (N, N) bool, optional
        G_sigma of the previous step; its links are checked at ``x`` too.
    obstacles : Obstacles
        World obstacles [m; world frame].
    params : lf_nav.core.params.Params
        For d_c, d_o, d_n, d_l.

    Returns
    -------
    dict
        ``fiedler``, ``min_robot_distance``, ``min_obstacle_distance``, ``min_los_clearance``
        (float or None) and ``violations`` (dict of int counts over ``VIOLATION_KEYS``).
    """
    x = np.asarray(x, dtype=np.float64)
    n = len(x)
    out: dict[str, Any] = {k: None for k in SERIES_KEYS}
    viol = dict.fromkeys(VIOLATION_KEYS, 0)
    if n >= 2:
        out["fiedler"] = float(fiedler_value(np.asarray(sigma, dtype=float)))
        d = np.linalg.norm(x[:, None, :] - x[None, :, :], axis=-1)[~np.tri(n, dtype=bool)]
        out["min_robot_distance"] = float(d.min())
        viol["d_c"] = int(np.count_nonzero(d < params.d_c - TOL))
    kept = np.asarray(sigma, dtype=bool)
    if prev_sigma is not None:
        kept = kept | np.asarray(prev_sigma, dtype=bool)
    links = preserved_links(kept)
    if len(links):
        lengths = np.linalg.norm(x[links[:, 0]] - x[links[:, 1]], axis=1)
        viol["d_n"] = int(np.count_nonzero(lengths > params.d_n + TOL))
    if _has_obstacles(obstacles):
        od = point_obstacle_distance(x, obstacles)
        out["min_obstacle_distance"] = float(od.min())
        viol["d_o"] = int(np.count_nonzero(od < params.d_o - TOL))
        if len(links):
            clear = links_clearance(x[links[:, 0]], x[links[:, 1]], obstacles)
            out["min_los_clearance"] = float(clear.min())
            viol["los"] = int(np.count_nonzero(clear < params.d_l - TOL))
    out["violations"] = viol
    return out


def _min(a: float | None, b: float | None) -> float | None:
    if a is None:
        return b
    if b is None:
        return a
    return min(a, b)


class MetricsAccumulator:
    """Folds :func:`step_metrics` over a run; optionally keeps the per-step series."""

    def __init__(self, obstacles: Obstacles, params: Any, *, keep_series: bool = False) -> None:
        self.obstacles = obstacles
        self.params = params
        self.keep_series = keep_series
        self.series: dict[str, list[float]] = {k: [] for k in SERIES_KEYS}
        self.minima: dict[str, float | None] = dict.fromkeys(SERIES_KEYS)
        self.violations = dict.fromkeys(VIOLATION_KEYS, 0)
        self.n_steps = 0
        self._prev_sigma: NDArray[np.bool_] | None = None

    def update(self, x: NDArray[np.float64], sigma: NDArray[np.bool_]) -> dict[str, Any]:
        """Add one step; returns its :func:`step_metrics`."""
        m = step_metrics(x, sigma, self.obstacles, self.params, self._prev_sigma)
        self._prev_sigma = np.asarray(sigma, dtype=bool)
        for k in SERIES_KEYS:
            self.minima[k] = _min(self.minima[k], m[k])
            if self.keep_series:
                self.series[k].append(math.nan if m[k] is None else m[k])
        for k in VIOLATION_KEYS:
            self.violations[k] += m["violations"][k]
        self.n_steps += 1
        return m

    def result(self, outcome: str, steps: int) -> dict[str, Any]:
        """The run's metrics dict (keys ``METRIC_KEYS``)."""
        return {
            "outcome": outcome,
            "steps": int(steps),
            "min_fiedler": self.minima["fiedler"],
            "min_robot_distance": self.minima["min_robot_distance"],
            "min_obstacle_distance": self.minima["min_obstacle_distance"],
            "min_los_clearance": self.minima["min_los_clearance"],
            "violations": dict(self.violations),
        }


def compute_sigma(positions: NDArray[np.float64], yaws: NDArray[np.float64],
                  obstacles: Obstacles, params: Any, n_rays: int,
                  deactivation: bool = True) -> NDArray[np.bool_]:
    """G_sigma (T, N, N) at every step from the robots' own decisions (core ``sigma_graph``)."""
    return np.array([sigma_graph(x, yaws, obstacles, params, n_rays, deactivation=deactivation)
                     for x in np.asarray(positions)], dtype=bool)


def time_series(positions: NDArray[np.float64], sigma: NDArray[np.bool_],
                obstacles: Obstacles, params: Any) -> dict[str, NDArray[np.float64]]:
    """Per-step series (T,) of ``SERIES_KEYS`` (NaN where undefined), for Figs. 12-14 plots."""
    acc = MetricsAccumulator(obstacles, params, keep_series=True)
    for x, s in zip(np.asarray(positions), np.asarray(sigma)):
        acc.update(x, s)
    return {k: np.array(v, dtype=np.float64) for k, v in acc.series.items()}


def compute_metrics(positions: NDArray[np.float64], names: Sequence[str], leader: int,
                    obstacles: Obstacles, params: Any,
                    sigma: NDArray[np.bool_] | None = None, *, outcome: str | None = None,
                    path: NDArray[np.float64] | None = None, finish: float | None = None,
                    yaws: NDArray[np.float64] | None = None, n_rays: int = 360,
                    deactivation: bool = True, stuck_rule: Any = None) -> dict[str, Any]:
    """Metrics of a whole trajectory.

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
    for xk, sk in zip(x, sigma):
        acc.update(xk, sk)
    return acc.result(outcome, x.shape[0] - 1)
