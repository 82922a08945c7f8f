"""Per-run metrics (lf_sim.model.metrics) on a hand-made 3-robot trajectory.

Every run is measured along its steps: step k goes from X[k] to X[k+1] with SIGMA[k], the last
sample is a step of length 0 (module docstring of ``lf_sim.model.metrics``).
"""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from lf_nav.core.params import PRESETS
from lf_nav.core.sensing import Obstacles
from lf_sim.model.metrics import (
    METRIC_KEYS, compute_metrics, preserved_links, step_metrics, time_series,
)

P = PRESETS["simulation"]  # d_c 0.3, d_o 0.1, d_n 1.0, d_l 0.05
OBS = Obstacles(circles=np.array([[0.5, 0.5, 0.2]]), segments=np.zeros((0, 2, 2)))
X = np.array([
    [[0, 0], [0.5, 0], [1.0, 0]],        # chain; robot 1 is 0.3 from the circle
    [[0, 0], [0.5, 0.27], [1.2, 0]],     # robot 1 is 0.03 from the circle: d_o; both links los
    [[0, 0], [0.25, 0], [1.3, 0]],       # triangle: d_c (0-1), d_n (1-2 and 0-2)
], dtype=float)
CHAIN = np.array([[0, 1, 0], [1, 0, 1], [0, 1, 0]], dtype=bool)
FULL = ~np.eye(3, dtype=bool)
SIGMA = np.array([CHAIN, CHAIN, FULL])


def test_step_by_hand():
    m = step_metrics(X[0], CHAIN, OBS, P)
    assert m["fiedler"] == pytest.approx(1.0)  # path graph P3
    assert m["min_robot_distance"] == pytest.approx(0.5)
    assert m["min_obstacle_distance"] == pytest.approx(0.3)
    assert m["min_los_clearance"] == pytest.approx(0.3)
    assert m["violations"] == {"d_c": 0, "d_o": 0, "d_n": 0, "los": 0}
    m = step_metrics(X[1], CHAIN, OBS, P)
    assert m["min_robot_distance"] == pytest.approx(math.hypot(0.5, 0.27))
    assert m["min_obstacle_distance"] == pytest.approx(0.03)
    assert m["violations"] == {"d_c": 0, "d_o": 1, "d_n": 0, "los": 2}
    m = step_metrics(X[2], FULL, OBS, P)
    assert m["fiedler"] == pytest.approx(3.0)  # K3
    assert m["min_los_clearance"] == pytest.approx(0.3)  # link 0-2 passes under the circle
    assert m["violations"] == {"d_c": 1, "d_o": 0, "d_n": 2, "los": 0}


def test_run_by_hand():
    m = compute_metrics(X, ["a", "b", "c"], 2, OBS, P, SIGMA, outcome="stuck")
    assert list(m) == list(METRIC_KEYS)
    assert m["outcome"] == "stuck" and m["steps"] == 2 and m["along_step"] is True
    assert m["min_fiedler"] == pytest.approx(1.0)
    assert m["min_robot_distance"] == pytest.approx(0.25)
    assert m["min_obstacle_distance"] == pytest.approx(0.03)
    assert m["min_los_clearance"] == pytest.approx(0.03)
    # step 0 (X0 -> X1, chain): robot 1 ends 0.03 from the circle (d_o), both links end 0.03
    # from it (los 2). Step 1 (X1 -> X2, chain): it starts there (d_o, los 2 again), 0-1 ends
    # 0.25 apart (d_c), 1-2 ends 1.05 long (d_n). Step 2 (X2 alone, K3): d_c, d_n 1-2 and 0-2.
    assert m["violations"] == {"d_c": 2, "d_o": 2, "d_n": 3, "los": 4}


def test_lost_link_is_counted():
    """A link kept at k - 1 that is longer than d_n, or without line of sight, at k."""
    x = np.array([[[0, 0], [0.9, 0], [1.5, -0.5]],        # chain 0-1-2, all within d_n
                  [[0, 0], [1.05, 0], [1.6, -0.4]]], dtype=float)  # 0-1 now 1.05 > d_n
    s0 = CHAIN
    s1 = np.zeros((3, 3), dtype=bool)
    s1[1, 2] = s1[2, 1] = True  # the robots dropped 0-1 at k = 1 (G_n lost it)
    m = compute_metrics(x, ["a", "b", "c"], 0, OBS, P, np.array([s0, s1]), outcome="stuck")
    assert m["violations"] == {"d_c": 0, "d_o": 0, "d_n": 1, "los": 0}  # the end of step 0
    assert m["min_fiedler"] == pytest.approx(0.0, abs=1e-12)
    # robot 2 ends step 0 0.03 m below the circle: link 1-2 (kept through step 0 and at k = 1)
    # has clearance 0.03 < d_l there, so step 0 and the last step both count it (and d_o)
    x[:, 2] = [[0.3, 0.27], [0.5, 0.27]]
    m = compute_metrics(x, ["a", "b", "c"], 0, OBS, P, np.array([s0, s1]), outcome="stuck")
    assert m["violations"] == {"d_c": 0, "d_o": 2, "d_n": 1, "los": 2}
    assert m["min_los_clearance"] == pytest.approx(0.03)


def test_disconnected_sigma_has_zero_fiedler():
    s = np.zeros((3, 3), dtype=bool)
    s[0, 1] = s[1, 0] = True
    assert step_metrics(X[0], s, OBS, P)["fiedler"] == pytest.approx(0.0, abs=1e-12)


def test_link_needs_both_ends():
    s = np.zeros((3, 3), dtype=bool)
    s[0, 1] = True  # only robot 0 keeps it
    assert len(preserved_links(s)) == 0
    s[1, 0] = True
    assert preserved_links(s).tolist() == [[0, 1]]


def test_no_obstacles_gives_none():
    empty = Obstacles(circles=np.zeros((0, 3)), segments=np.zeros((0, 2, 2)))
    m = compute_metrics(X, ["a", "b", "c"], 0, empty, P, SIGMA, outcome="success")
    assert m["min_obstacle_distance"] is None and m["min_los_clearance"] is None
    assert m["violations"]["d_o"] == 0 and m["violations"]["los"] == 0


def test_time_series():
    """Entry k is step k: the minimum over X[k] -> X[k+1] (the last: X[2] alone)."""
    ts = time_series(X, SIGMA, OBS, P)
    assert_allclose(ts["fiedler"], [1, 1, 3])
    assert_allclose(ts["min_robot_distance"], [0.5, 0.25, 0.25])
    assert_allclose(ts["min_obstacle_distance"], [0.03, 0.03, math.hypot(0.25, 0.5) - 0.2])
    assert_allclose(ts["min_los_clearance"], [0.03, 0.03, 0.3])


def test_outcome_from_path():
    path = np.array([[0.0, 0.0], [2.0, 0.0]])
    m = compute_metrics(X, ["a", "b", "c"], 2, OBS, P, SIGMA, path=path, finish=0.2)
    assert m["outcome"] == "stuck"  # robot 0 stays at arc length 0 < 0.2
    m = compute_metrics(X[:, 1:], ["b", "c"], 1, OBS, P, SIGMA[:, 1:, 1:], path=path,
                        finish=0.25)
    assert m["outcome"] == "success"


@pytest.mark.parametrize("bad", [dict(positions=np.zeros((3, 2, 2))), dict(leader=5),
                                 dict(sigma=np.zeros((2, 3, 3), dtype=bool))])
def test_shape_errors(bad):
    kw = dict(positions=X, names=["a", "b", "c"], leader=0, obstacles=OBS, params=P,
              sigma=SIGMA, outcome="stuck")
    kw.update(bad)
    with pytest.raises(ValueError):
        compute_metrics(**kw)


# ------------------------------------------------------------------------- regrouping
def test_regroup_clock_counts_from_clear_to_cohesive() -> None:
    """clear_step: first sample with every robot >= d_s from every obstacle; regroup_steps:
    steps from it to the first sample with every robot within d_n sqrt(N) / 2 of the
    centroid (docs/BEYOND.md "Regrouping")."""
    from lf_nav.core.params import PRESETS
    from lf_nav.core.sensing import Obstacles
    from lf_sim.model.metrics import RegroupClock, cohesion_radius, spread
    p = PRESETS["simulation"]
    assert cohesion_radius(p, 4) == pytest.approx(1.0)
    clock = RegroupClock(Obstacles(circles=[[0.0, 0.0, 0.5]]), p)
    line = np.array([[1.0, 0.0], [2.0, 0.0], [3.0, 0.0], [4.0, 0.0]])
    near = line + [0.0, 0.0]                     # robot 0 at 0.5 m from the circle: not clear
    far = line + [2.0, 0.0]                      # 2.5 m from it: clear; spread 1.5 m > 1 m
    tight = np.array([[5.0, 0.0], [5.5, 0.0], [6.0, 0.0], [6.5, 0.0]])   # spread 0.75 m
    assert spread(far) == pytest.approx(1.5) and spread(tight) == pytest.approx(0.75)
    for x in (near, near, far, far, far, tight, far):
        clock.update(x)
    assert clock.clear_step == 2 and clock.regroup_steps == 3 and clock.done
    never = RegroupClock(Obstacles(circles=[[0.0, 0.0, 0.5]]), p)
    for x in (near, far, far):
        never.update(x)
    assert never.clear_step == 1 and never.regroup_steps is None and not never.done


def test_regroup_world_runs_on_after_success_until_regrouped() -> None:
    """A Fig. 6 world with a free path: success is decided as before, the run goes on until
    the group regroups, and the metric is reported; without the free path it is not."""
    from lf_sim.model.batch import simulate
    from lf_sim.model.envgen import Fig6Spec, fig6_world
    from lf_sim.model.world import world_from_mapping
    base = fig6_world(Fig6Spec(eta=0.3, ell_0=0.5), count=3, seed=0)
    regroup = fig6_world(Fig6Spec(eta=0.3, ell_0=0.5, free_path=4.0), count=3, seed=0)
    assert regroup["finish"] == {**base["finish"], "regroup": True}
    a = simulate(world_from_mapping(base), record=True)
    b = simulate(world_from_mapping(regroup), record=True)
    assert a.metrics["outcome"] == b.metrics["outcome"] == "success"
    assert b.metrics["regroup_steps"] is not None and b.metrics["clear_step"] is not None
    assert len(b.positions) - 1 == b.metrics["clear_step"] + b.metrics["regroup_steps"]
    assert b.metrics["steps"] < len(b.positions) - 1          # went on after success
