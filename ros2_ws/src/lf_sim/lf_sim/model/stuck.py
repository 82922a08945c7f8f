"""When is a run over: success, or stuck (the paper's "deadlock", Sec. V).

The paper counts the cases "in which all robots passed through the obstacle area without
getting stuck" (Figs. 7-9) but does not define stuck. Our rule:

* **success** at the first step where every robot's arc-length projection onto the leader's
  path is >= the world's ``finish.arc_length``;
* **stuck** when, over the last ``window`` steps, no robot has advanced its *best* arc length
  (the running maximum of its projection) by more than ``eps``; or when ``max_steps`` is
  reached without success.

Why the running maximum: a robot that oscillates in a deadlock (balanced potentials, bounds
(36)-(49) near zero) moves back and forth; counting displacement would call that progress. The
running maximum only grows when the robot reaches a point further along the path than ever
before, so an oscillation of any amplitude counts at most once.

Defaults: ``window = 2000`` steps and ``eps = 5 u_max`` (Sec. V: u_max = 0.01 m gives
eps = 0.05 m). Moving at the leader's limit u_max^l = 2/3 u_max for the whole window covers
2000 * 2/3 u_max = 267 eps, whatever u_max is; a robot making any steady headway faster than
1/267 of the leader's top speed is never called stuck. The numbers in steps are the same for
every preset because the model (1) has no time: a geometry scaled with u_max takes the same
number of steps. A group
stopped by the preserved links (the chain is stretched to d_n and the tail cannot move) makes no
new best arc length, and is stopped after ``window`` steps instead of running to ``max_steps``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

SUCCESS = "success"
STUCK = "stuck"
#: Why a run is stuck when the rule (not the step budget) ends it.
NO_PROGRESS = "no_progress"


@dataclass(frozen=True)
class StuckRule:
    """Parameters of the stuck rule.

    Attributes
    ----------
    window : int
        K, steps without progress before a run is stuck [steps].
    eps : float
        Progress threshold on a robot's best arc length [m].
    """

    window: int = 2000
    eps: float = 0.05

    @classmethod
    def for_params(cls, params: Any) -> "StuckRule":
        """Defaults for ``params``: window = 2000 steps, eps = 5 u_max."""
        return cls(window=2000, eps=5.0 * params.u_max)


@dataclass
class StuckDetector:
    """Streaming form of the rule: feed one arc-length vector per step.

    ``update(k, s)`` with s (N,) the robots' arc-length projections [m] at step k returns True
    when the run is stuck at step k.
    """

    rule: StuckRule
    _ref: NDArray[np.float64] | None = field(default=None, init=False)
    _last_progress: int = field(default=0, init=False)

    def update(self, k: int, arc_lengths: NDArray[np.float64]) -> bool:
        """Record step k; True when no robot progressed by > eps during the last window."""
        s = np.asarray(arc_lengths, dtype=np.float64)
        if self._ref is None:
            self._ref = s.copy()
            self._last_progress = k
            return False
        advanced = s > self._ref + self.rule.eps
        if advanced.any():
            self._ref = np.where(advanced, s, self._ref)
            self._last_progress = k
        return k - self._last_progress >= self.rule.window


def first_stuck_step(arc_lengths: NDArray[np.float64], rule: StuckRule) -> int | None:
    """The step at which the rule declares a trajectory stuck, or None.

    Parameters
    ----------
    arc_lengths : (T, N) float64
        Arc-length projections of each robot at steps 0..T-1 [m].
    """
    det = StuckDetector(rule)
    for k, s in enumerate(np.asarray(arc_lengths)):
        if det.update(k, s):
            return k
    return None


def is_success(arc_lengths: NDArray[np.float64], finish: float) -> bool:
    """Every robot projects at arc length >= ``finish`` [m]."""
    return bool(np.all(np.asarray(arc_lengths) >= finish))


@dataclass
class RunEnd:
    """The one decision of when a run ends (success or stuck), streaming: the batch simulator,
    the simulator node and the bag analysis (`outcome_of`) all decide with it.

    ``update(k, s)`` with s (N,) the robots' arc-length projections [m] at step k returns
    `SUCCESS` when every robot is past ``finish`` [m], `NO_PROGRESS` when the stuck rule fires,
    None otherwise. The step budget is the caller's (its unit differs: steps, ticks).
    """

    finish: float
    rule: StuckRule
    _detector: StuckDetector = field(init=False)

    def __post_init__(self) -> None:
        self._detector = StuckDetector(self.rule)

    def update(self, k: int, arc_lengths: NDArray[np.float64]) -> str | None:
        """Record step k; the verdict, or None while the run goes on."""
        if is_success(arc_lengths, self.finish):
            return SUCCESS
        if self._detector.update(k, arc_lengths):
            return NO_PROGRESS
        return None


def outcome_of(arc_lengths: NDArray[np.float64], finish: float,
               rule: StuckRule) -> tuple[str, int]:
    """Outcome and number of steps of a recorded trajectory under the rule.

    Walks the steps in order: the first success ends it (``"success"``), the first stuck
    declaration ends it (``"stuck"``); a trajectory that ends with neither is ``"stuck"`` (its
    budget ran out) at its last step.
    """
    s_all = np.asarray(arc_lengths, dtype=np.float64)
    end = RunEnd(finish, rule)
    for k, s in enumerate(s_all):
        verdict = end.update(k, s)
        if verdict is not None:
            return (SUCCESS if verdict == SUCCESS else STUCK), k
    return STUCK, len(s_all) - 1
