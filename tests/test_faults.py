"""Fault injection through the ROS stack started by hand (lf_sim.faults; the longer, randomised
version with every scenario is benchmarks/chaos.py).

- A follower's controller killed (SIGKILL) mid-drive: the simulator's watchdog stops the robot
  within t_w plus braking, inside the step its controller last planned (measured on ground
  truth from the plan's pose), and the other robots keep planning, free-running and in
  lockstep (where the simulator stops waiting for the dead controller's tick_done).
- The sensor killed: every robot comes to rest within its budget.
- Malformed messages on every input topic: no robot moves on them, each rejection is logged.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rclpy")

from lf_sim import faults  # noqa: E402

WORLD = "worlds/short_corridor.yaml"


@pytest.fixture
def stack(repo_root, ros_domain, ros_context, tmp_path):
    made = []

    def make(**kw):
        s = faults.Stack(f"{repo_root}/{WORLD}", tmp_path / "run", ros_domain, n=3, **kw)
        mon = faults.Monitor(ros_context, s.names)
        made.append((s, mon))
        return s, mon

    yield make
    for s, mon in made:
        mon.close()
        s.close()
        assert s.leftover() == 0, "a process of the run survived close()"


def test_a_killed_follower_controller_stops_on_its_step(stack):
    s, mon = stack()
    # Killed as its straight drive starts: a plan that ignores the watchdog overruns there (the
    # negative control, checked by hand: with 'brake_speed(remaining, accel, lag)' in
    # lf_nav.drive this test fails, 19.1 mm moved on a 10 mm step).
    out = faults.kill_scenario(s, mon, "follower", rng=np.random.default_rng(1), into_drive=0.0)
    assert out.ok, out
    follower = out.scenario.split()[-1]
    assert out.robots_stopped == "1/1" and out.step_bound_kept.startswith("yes")
    assert out.survivors_planned == "yes"
    assert not s.running(follower)


def test_lockstep_goes_on_without_a_killed_controller(stack):
    """Lockstep: the simulator stops waiting for a controller that left the graph, so the
    other robots keep planning; the orphan stops on its step (its cmd_vel times out)."""
    s, mon = stack(lockstep=True)
    out = faults.kill_scenario(s, mon, "follower", rng=np.random.default_rng(3), into_drive=0.0)
    assert out.ok, out
    assert out.survivors_planned == "yes"
    assert "no longer waited for" in s.log("simulator")


def test_a_killed_sensor_stops_every_robot(stack):
    s, mon = stack()
    out = faults.kill_scenario(s, mon, "sensor", rng=np.random.default_rng(2))
    assert out.ok, out
    assert out.robots_stopped == f"{len(s.names)}/{len(s.names)}"


def test_malformed_messages_on_every_input_topic_move_no_robot(stack, ros_context):
    s, mon = stack()
    out = faults.inject_scenario(s, mon, ros_context)
    assert out.ok, out
    assert all(s.running(n) for n in s.procs), "a node died of a malformed message"


def test_the_stop_budget_is_the_watchdog_or_the_period_then_braking():
    assert faults.stop_budget(0.5, 0.6, 0.0) == pytest.approx(0.7)
    assert faults.stop_budget(1.0, 0.6, 0.03) == pytest.approx(1.2)
