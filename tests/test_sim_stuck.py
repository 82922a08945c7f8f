"""The stuck rule (lf_sim.model.stuck) on hand-made arc-length histories."""

import numpy as np
import pytest

from lf_nav.core.params import PRESETS
from lf_sim.model.stuck import StuckRule, first_stuck_step, outcome_of

RULE = StuckRule(window=3, eps=0.1)


def col(values):
    return np.asarray(values, dtype=float)[:, None]


def test_steady_progress_is_never_stuck():
    assert first_stuck_step(col(np.arange(50) * 0.05), RULE) is None


def test_standing_still_is_stuck_after_window():
    assert first_stuck_step(col([1.0] * 10), RULE) == 3


def test_progress_must_exceed_eps_strictly():
    # 0 -> 0.1 is not more than eps: stuck at k = 3 (last progress k = 0)
    assert first_stuck_step(col([0, 0.05, 0.1, 0.1, 0.1]), RULE) == 3
    # 0 -> 0.15 at k = 2 is progress: stuck 3 steps later
    assert first_stuck_step(col([0, 0.05, 0.15, 0.15, 0.15, 0.15, 0.15]), RULE) == 5


def test_oscillation_counts_once():
    """Back and forth by 0.2 > eps: only the first swing reaches a new best arc length."""
    s = col([0, 0.2, 0, 0.2, 0, 0.2, 0, 0.2])
    assert first_stuck_step(s, RULE) == 4


def test_any_robot_progressing_keeps_run_alive():
    s = np.column_stack([np.zeros(20), np.arange(20) * 0.11])
    assert first_stuck_step(s, RULE) is None
    s[10:, 1] = s[10, 1]  # the mover stops at k = 10
    assert first_stuck_step(s, RULE) == 13


def test_going_backwards_is_not_progress():
    assert first_stuck_step(col([1.0, 0.5, 0.0, -0.5, -1.0]), RULE) == 3


def test_outcomes():
    finish = 1.0
    s = np.column_stack([np.linspace(0, 2, 21), np.linspace(-1, 1, 21)])
    assert outcome_of(s, finish, RULE) == ("success", 20)  # last robot reaches 1.0 at k = 20
    assert outcome_of(s[:15], finish, RULE) == ("stuck", 14)  # budget ran out
    s2 = s.copy()
    s2[5:, :] = s2[5]
    assert outcome_of(s2, finish, RULE) == ("stuck", 8)


@pytest.mark.parametrize("preset,window,eps", [("simulation", 2000, 0.05),
                                               ("experiment", 2000, 0.2)])
def test_defaults_scale_with_u_max(preset, window, eps):
    r = StuckRule.for_params(PRESETS[preset])
    assert r.window == window and r.eps == pytest.approx(eps)
    # K u_max^l >> eps: the leader could cover 267 eps in one window
    assert r.window * PRESETS[preset].u_max_leader / r.eps > 100
