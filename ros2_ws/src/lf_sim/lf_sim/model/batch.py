"""Headless batch simulator of the paper's discrete-time model (1).

x_i(k+1) = x_i(k) + u_i(k) for all robots at once (synchronous). At every step k, for every
robot i, from the positions x(k):

1. robot i's local view (S_i by (7)-(8), O_i by the ray cast (9)-(10) with the evenly spaced
   and the targeted rays, all in i's body frame, Remark 1), and
2. its input u_i (Sec. IV; the leader also gets its target path in its body frame),
3. rotated to the world frame, u_i = R(yaw_i) ^i u_i (Remark 1). Yaws keep their initial
   values: model (1) is holonomic, and the body frames still exercise Remark 1.

All three, the integration x(k) + u(k) and the arc lengths of x(k) on the path run in one
compiled call per step (``lf_nav.core.controller.group_inputs``), the same kernels as the
sensor node's ``observe`` and the controller node's ``compute_input``.

G_sigma(k) is built from the robots' own decisions: edge (i, j) is preserved iff j is in
N_i^sigma and i is in N_j^sigma (``ControlResult.sigma``). The run ends with ``success`` when every
robot's arc-length projection onto the path reaches the world's finish, ``stuck`` by the stuck
rule (``lf_sim.model.stuck``) or when ``max_steps`` is reached; metrics ``stop`` says which
(``success``, ``no_progress``, ``budget``). The metrics
(``lf_sim.model.metrics``) measure every step x(k) -> x(k+1) with G_sigma(k) along the whole
segment, not only at x(k).

Nothing here re-implements the control law: it only calls the core.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
from numpy.typing import NDArray

from lf_nav.core.controller import group_inputs
from lf_nav.core.leader import arc_lengths_of
from lf_sim.model.metrics import MetricsAccumulator
from lf_sim.model.stuck import STUCK, SUCCESS, RunEnd, StuckRule
from lf_sim.model.world import World


@dataclass
class RunResult:
    """Outcome of one batch run.

    Attributes
    ----------
    names : list of str
        Robot names (N,).
    leader : int
        Leader index.
    metrics : dict
        ``lf_sim.model.metrics`` keys.
    positions : (steps + 1, N, 2) float64 or None
        x(k) [m; world frame] (None unless recorded).
    sigma : (steps + 1, N, N) bool or None
        G_sigma(k) (None unless recorded).
    series : dict of (steps + 1,) float64 or None
        Per-step metrics (``keep_series``): entry k over the step x(k) -> x(k+1), the last
        over x(steps) alone (``lf_sim.model.metrics``).
    """

    names: list[str]
    leader: int
    metrics: dict[str, Any]
    positions: NDArray[np.float64] | None = None
    sigma: NDArray[np.bool_] | None = None
    series: dict[str, NDArray[np.float64]] | None = None

    @property
    def outcome(self) -> str:
        """``success`` or ``stuck``."""
        return self.metrics["outcome"]

    @property
    def steps(self) -> int:
        """Number of steps taken."""
        return self.metrics["steps"]


def step(world: World, x: NDArray[np.float64], yaws: NDArray[np.float64], *,
         deactivation: bool = True) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """One synchronous step of every robot's controller: `lf_nav.core.controller.group_inputs`.

    One compiled call senses for every robot (S_i from E_s, then the core's ``observe``, a robot
    farther than d_s from every obstacle given none) and runs each robot's control step on its
    own body-frame view; it equals ``observe_from`` + ``compute_input`` robot by robot, the
    path of the ROS nodes (``tests/test_core_group_inputs.py``).

    Parameters
    ----------
    world : World
        Parameters, obstacles, path, sensing mode.
    x : (N, 2) float64
        Positions x(k) [m; world frame].
    yaws : (N,) float64
        Body-frame orientations [rad; world frame].

    Returns
    -------
    u : (N, 2) float64
        u_i(k) [m; world frame].
    sigma : (N, N) bool
        G_sigma(k): both ends keep the edge.
    """
    u, sigma, _, _ = _advance(world, x, yaws, deactivation)
    return u, sigma


def _advance(world: World, x: NDArray[np.float64], yaws: NDArray[np.float64],
             deactivation: bool) -> tuple[NDArray[np.float64], NDArray[np.bool_],
                                          NDArray[np.float64], NDArray[np.float64]]:
    """`group_inputs` on the world: u(k), G_sigma(k), x(k + 1) and the arc lengths of x(k)."""
    u, keep, x_next, arc = group_inputs(
        x, yaws, world.obstacles, world.params, leader=world.leader, path_world=world.path,
        n_rays=world.n_rays, use_circles=world.circles_mode, deactivation=deactivation,
        ext=world.ext)
    return u, keep & keep.T, x_next, arc


def arc_lengths(x: NDArray[np.float64], path: NDArray[np.float64]) -> NDArray[np.float64]:
    """Arc-length projection [m] of each robot onto the path (``lf_nav.core.leader``)."""
    return arc_lengths_of(x, path)


def simulate(world: World, *, deactivation: bool = True, record: bool = True,
             keep_series: bool = False, stuck_rule: StuckRule | None = None,
             max_steps: int | None = None,
             on_step: Callable[[int, NDArray[np.float64]], None] | None = None) -> RunResult:
    """Run model (1) from the world's initial state until success, stuck or ``max_steps``.

    Parameters
    ----------
    world : World
        The validated world.
    deactivation : bool
        Link deactivation (24) on; False keeps every E_n edge (Fig. 7 comparison).
    record : bool
        Keep positions and G_sigma of every step (memory: (steps + 1) N (2 + N) values).
    keep_series : bool
        Keep the per-step metrics (Figs. 12-14 time series).
    stuck_rule : StuckRule, optional
        Default ``StuckRule.for_params(world.params)``.
    max_steps : int, optional
        Overrides ``world.max_steps``.
    on_step : callable, optional
        Called as ``on_step(k, x)`` after each step's bookkeeping (e.g. a progress bar).

    A world with ``finish.regroup`` goes on after success until the group has regrouped
    (``regroup_steps``, `lf_sim.model.metrics`), at most ``rule.window`` more steps; the
    metric ``steps`` stays the step of success.
    """
    rule = stuck_rule or StuckRule.for_params(world.params)
    budget = world.max_steps if max_steps is None else int(max_steps)
    end = RunEnd(world.finish_arc_length, rule)
    acc = MetricsAccumulator(world.obstacles, world.params, keep_series=keep_series)
    x = world.positions.copy()
    yaws = world.yaws
    xs, sigmas = [], []
    outcome = STUCK
    k = 0
    k_end = None
    while True:
        # one compiled call: u(k), G_sigma(k), x(k + 1) and the arc lengths of x(k)
        _, sigma, x_next, s = _advance(world, x, yaws, deactivation)
        acc.update(x, sigma)
        if record:
            xs.append(x)
            sigmas.append(sigma)
        if on_step is not None:
            on_step(k, x)
        verdict = end.update(k, s) if k_end is None else None
        if verdict is not None:            # SUCCESS, or the stuck rule's NO_PROGRESS
            outcome = SUCCESS if verdict == SUCCESS else STUCK
            stop = verdict
            k_end = k
        if k_end is not None and not (world.regroup and outcome == SUCCESS
                                      and not acc.regroup.done and k - k_end < rule.window):
            break                          # a regroup world goes on until regrouped
        if k >= budget:
            stop = "budget"
            break
        x = x_next
        k += 1
    if k_end is None:
        k_end = k
    metrics = acc.result(outcome, k_end)   # measures the last sample too: series complete
    metrics["stop"] = stop
    series = ({key: np.array(v, dtype=np.float64) for key, v in acc.series.items()}
              if keep_series else None)
    return RunResult(
        names=world.names, leader=world.leader, metrics=metrics,
        positions=np.array(xs) if record else None,
        sigma=np.array(sigmas, dtype=bool) if record else None, series=series)
