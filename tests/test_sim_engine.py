"""The simulator's engine without ROS: one step() per exchange, schedule, gate, pacing, the end.

The engine is driven as the node drives it (`lf_sim.nodes.simulator`), and checked against the
pure kinematics, the exchange schedule of docs/ARCHITECTURE.md and the batch's decision of
success and stuck (`lf_sim.model.stuck.RunEnd`).
"""

import json
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from lf_nav.param_table import NodeConfigError, config_defaults
from lf_sim.config import SimulatorConfig
from lf_sim.engine import (ExchangeSchedule, Finished, FreeRunPacer, LockstepGate, LockstepWatch,
                           Log, Publish, SimEngine, StartupGate, Status, required_endpoints)
from lf_sim.kinematics import KobukiLimits, UnicycleState, step
from lf_sim.model.stuck import NO_PROGRESS, SUCCESS, RunEnd, StuckRule, outcome_of
from lf_sim.model.world import world_from_mapping

DT = 0.02


def make_world(robots, finish=4.0, max_steps=1000, **extra):
    return world_from_mapping({
        'name': 'e', 'params': 'simulation',
        'robots': [{'name': n, 'x': x, 'y': y, 'yaw': yaw} for n, x, y, yaw in robots],
        'leader': robots[0][0], 'path': [[0.0, 0.0], [5.0, 0.0]],
        'finish': {'arc_length': finish}, 'max_steps': max_steps, **extra})


def engine(world, **cfg):
    return SimEngine(world, world.params,
                     config_defaults(SimulatorConfig, world_file='-', **cfg))


def publishes(events):
    return [e for e in events if isinstance(e, Publish)]


def test_step_integrates_the_latched_command_with_the_kinematics():
    eng = engine(make_world([('robot_1', 0.0, 0.0, 0.0)]), exchange_rate=10.0)
    start = eng.start()
    assert isinstance(start[0], Log) and any(isinstance(e, Status) for e in start)
    (p0,) = publishes(start)
    assert (p0.t_ns, p0.clock_ns, p0.odom, p0.ground_truth) == (0, 0, True, True)
    eng.command(0, 0.5, 0.2)
    events = eng.step()
    s = UnicycleState.at_rest(np.array([[0.0, 0.0, 0.0]]))
    for _ in range(5):                    # 10 Hz exchange at 50 Hz physics: five ticks
        s = step(s, [0.5], [0.2], DT, KobukiLimits())
    (p1,) = publishes(events)
    assert eng.k == 5 and p1.t_ns == 100_000_000 and p1.clock_ns == 100_000_000
    assert_allclose([p1.state.x[0], p1.state.y[0], p1.state.yaw[0]], [s.x[0], s.y[0], s.yaw[0]],
                    atol=1e-12)


def test_a_stale_command_stops_the_robot():
    eng = engine(make_world([('robot_1', 0.0, 0.0, 0.0)]), cmd_vel_timeout=0.1)
    eng.start()
    eng.command(0, 0.3, 0.0)
    for _ in range(40):
        eng.step()
    assert eng.state.v[0] == pytest.approx(0.0, abs=1e-12), 'no cmd_vel for 0.8 s: at rest'


@pytest.mark.parametrize('bad', [(math.nan, 0.0), (0.1, math.inf), (-math.inf, math.nan)])
def test_a_non_finite_command_is_a_zero_command_and_counted(bad):
    eng = engine(make_world([('robot_1', 0.0, 0.0, 0.0)]))
    eng.start()
    eng.command(0, 0.3, 0.5)
    eng.step()
    assert eng.state.v[0] > 0.0
    assert eng.command(0, *bad) is False
    for _ in range(20):
        eng.step()
    assert eng.state.v[0] == 0.0 and eng.state.w[0] == 0.0
    assert np.isfinite(eng.state.positions).all()
    assert eng.status('x')['rejected_cmd_vel'] == 1
    assert eng.command(0, 0.1, 0.0) is True and eng.status('x')['rejected_cmd_vel'] == 1


def test_the_controllers_latency_totals_reach_the_status():
    eng = engine(make_world([('robot_1', 0.0, 0.0, 0.0), ('robot_2', 1.0, 0.0, 0.0)]))
    st = eng.status('x')
    assert (st['held_periods'], st['late_commands'], st['max_response']) == (0, 0, 0.0)
    eng.controller_report(0, 2, 1, 0.31)
    eng.controller_report(1, 1, 0, 0.02)
    eng.controller_report(0, 1, 0, math.nan)     # totals never go back (reordered messages)
    st = eng.status('x')
    assert (st['held_periods'], st['late_commands'], st['max_response']) == (3, 1, 0.31)
    assert st['held_periods_by_robot'] == [2, 1]


def test_schedule_sends_a_due_clock_with_the_next_exchange():
    eng = engine(make_world([('robot_1', 0.0, 0.0, 0.0)], param_overrides={'T': 0.4}),
                 exchange_rate=10.0, ground_truth_rate=5.0, clock_rate=5.0)
    sched = ExchangeSchedule(eng.timing)
    s = eng.state
    p = sched.publish(200_000_000, s, exchange=False)     # in a catch-up: due, not sent yet
    assert (p.clock_ns, p.odom, p.ground_truth) == (None, False, True)
    p = sched.publish(300_000_000, s)
    assert (p.clock_ns, p.odom, p.ground_truth) == (200_000_000, True, False)
    assert sched.publish(400_000_000, s).clock_ns == 400_000_000


def test_lockstep_gate():
    gate = LockstepGate(2)
    assert not gate.mark(0, 5, 6), 'a stale stamp is ignored'
    assert not gate.mark(0, 6, 6) and not gate.mark(0, 6, 6)
    assert gate.missing(['a', 'b']) == ['b']
    assert gate.mark(1, 6, 6) and gate.open()
    gate.reset()
    assert not gate.open()


def test_lockstep_gate_stops_waiting_for_a_controller_that_left():
    gate = LockstepGate(3)
    assert not gate.mark(0, 6, 6)
    assert not gate.drop(2) and gate.missing(['a', 'b', 'c']) == ['b']
    assert gate.mark(1, 6, 6) and gate.open()
    gate.reset()                      # the next exchange: still not waited for
    assert gate.missing(['a', 'b', 'c']) == ['a', 'b']
    gate.mark(0, 7, 7)
    assert gate.mark(1, 7, 7)
    gate.reset()
    gate.mark(2, 8, 8)                # it came back: waited for again
    assert gate.missing(['a', 'b', 'c']) == ['a', 'b'] and not gate.gone[2]


def test_engine_ignores_tick_done_before_start():
    eng = engine(make_world([('robot_1', 0.0, 0.0, 0.0)]), lockstep=True)
    assert not eng.tick_done(0, 0)
    eng.start()
    assert eng.tick_done(0, 0)


def test_pacer_catches_up_and_drops():
    p = FreeRunPacer(rtf=1.0, exchange_ns=20_000_000, max_exchanges=3)
    assert p.plan(0.1) == (3, 2)
    assert p.drop(2) == pytest.approx(0.04) and p.wall0 == pytest.approx(0.04)
    assert p.plan(0.1) == (3, 0)
    p.caught_up(3, 1, 20_000_000)
    assert p.catch['caught_up_ticks'] == 2 and p.catch['longest_catch_up'] == pytest.approx(0.04)


def test_startup_gate_waits_delays_and_gives_up():
    gate = StartupGate(gated=True, startup_delay=0.5, startup_timeout=10.0, since=100.0)
    assert gate.update(100.1, ['/a/cmd_vel (publisher)'], 4) == ('wait', [])
    verdict, logs = gate.update(105.0, ['/a/cmd_vel (publisher)'], 4)
    assert verdict == 'wait' and logs[0].text.startswith(
        'startup: 3/4 ready, waiting 5 s for 1 endpoint(s), e.g. /a/cmd_vel')
    assert gate.update(107.0, ['/a/cmd_vel (publisher)'], 4) == ('wait', []), 'every 5 s'
    assert gate.update(108.0, [], 4)[0] == 'wait', 'complete: the delay starts'
    assert gate.update(108.4, [], 4)[0] == 'wait'
    verdict, logs = gate.update(108.5, [], 4)
    assert verdict == 'start' and gate.took == pytest.approx(8.5)
    assert logs[0].text == ('startup: the graph was complete after 8.0 s (4 endpoints and '
                            'nodes); t = 0 after 8.5 s')
    assert gate.update(108.6, ['x'])[0] == 'wait' and gate.ready_at is None, 'lost: again'
    verdict, logs = gate.update(110.1, ['x'])
    assert verdict == 'failed' and logs[0].level == 'error' and 'x' in logs[0].text
    assert 'gave up after 10.1 s' in logs[0].text
    assert StartupGate(False, 0.5, 0.0, since=0.0).update(0.0, []) == ('start', [])


def test_lockstep_watch_warns_and_resends():
    watch = LockstepWatch(warn_after=5.0, republish_after=2.0)
    watch.published(0.0)
    assert watch.check(1.0) == (None, False)
    assert watch.check(2.5) == (None, True)
    watch.published(2.5)                       # the re-sent tick went out
    assert watch.check(4.0) == (None, False)
    waited, _ = watch.check(7.6)
    assert waited == pytest.approx(5.1)
    assert watch.check(8.0)[0] is None, 'one warning per warn_after'
    assert LockstepWatch(5.0, 0.0).check(100.0)[1] is False, 'republish_period 0: never'


def test_required_endpoints():
    assert len(required_endpoints(['a', 'b'], False)) == 10
    need = required_endpoints(['a'], True)
    assert ('/a/tick_done', 'pub') in need and ('/mocap/a/pose', 'sub') in need


def test_max_duration_ends_on_an_exchange(tmp_path):
    status, traj = tmp_path / 's.json', tmp_path / 't.csv'
    eng = engine(make_world([('robot_1', 0.0, 0.0, 0.0)]), exchange_rate=10.0, max_duration=0.45,
                 status_file=str(status), trajectory_file=str(traj))
    eng.start()
    ends = []
    while not eng.finished:
        ends += [e for e in eng.step() if isinstance(e, Finished)]
    assert eng.t_ns == 500_000_000 and len(ends) == 1
    assert ends[0].status['outcome'] == 'duration' and ends[0].status['reason'] == 'max_duration'
    assert json.loads(status.read_text()) == ends[0].status
    rows = traj.read_text().splitlines()
    assert rows[0] == 't,robot_1_x,robot_1_y,robot_1_yaw' and len(rows) == 1 + 6
    assert eng.summary().startswith('outcome=duration (max_duration) sim_time=0.50s steps=5')


def test_success_is_the_batch_decision():
    """A robot driven past the finish: the engine ends with success at the period the
    batch's RunEnd says, and a catch-up that ends the run publishes the final state."""
    eng = engine(make_world([('robot_1', 0.0, 0.0, 0.0)], finish=0.05))
    eng.start()
    eng.command(0, 0.3, 0.0)
    arcs, events = [], []
    while not eng.finished:
        got = eng.step(last=False)
        events += got
        if eng.k % eng.timing.ticks_per_T == 0:
            arcs.append(eng.arcs.copy())
        eng.command(0, 0.3, 0.0)
    outcome, k = outcome_of(np.array([[0.0]] + arcs), 0.05, eng.stuck_rule)
    assert outcome == SUCCESS and eng.final_status['steps'] == k
    assert isinstance(events[-1], Publish) and events[-1].odom and not events[-1].ground_truth


def test_run_end_is_one_decision():
    end = RunEnd(1.0, StuckRule(window=3, eps=0.1))
    assert [end.update(k, np.array([0.0])) for k in range(4)] == [None, None, None, NO_PROGRESS]
    assert RunEnd(1.0, StuckRule()).update(0, np.array([1.0, 1.2])) == SUCCESS


def test_contacts_are_logged_once_per_event():
    eng = engine(make_world([('robot_1', 0.0, 0.0, 0.0), ('robot_2', -0.5, 0.0, 0.0)]))
    eng.state = UnicycleState(np.array([0.0, 0.2]), np.zeros(2), np.array([0.0, math.pi]))
    logs = [e for e in eng.start() if isinstance(e, Log) and e.level == 'error']
    assert len(logs) == 1 and eng.counts['robot_contacts'] == 1
    assert not [e for e in eng.step() if isinstance(e, Log) and e.level == 'error']


def test_rates_that_do_not_fit_are_refused():
    with pytest.raises(NodeConfigError, match='exchange_rate'):
        engine(make_world([('robot_1', 0.0, 0.0, 0.0)]), exchange_rate=15.0)


def test_pure_modules_import_without_ros():
    """The engine, the tables and the model import with rclpy and the message packages
    blocked (STYLE rule 1), so the simulator's logic is testable without ROS."""
    import subprocess
    import sys
    import textwrap
    script = textwrap.dedent("""
        import importlib.abc, sys
        BLOCKED = ("rclpy", "lf_msgs", "rosidl_runtime_py", "geometry_msgs", "nav_msgs",
                   "std_msgs", "rosgraph_msgs", "builtin_interfaces", "rcl_interfaces")
        class Block(importlib.abc.MetaPathFinder):
            def find_spec(self, name, path=None, target=None):
                if name.split(".")[0] in BLOCKED:
                    raise ImportError("blocked for the test: " + name)
        sys.meta_path.insert(0, Block())
        import lf_nav.config, lf_nav.param_table, lf_nav.params_file, lf_nav.drive
        import lf_sim.engine, lf_sim.config, lf_sim.launch_tools, lf_sim.studies, lf_sim.sweep
        import lf_sim.model.world, lf_sim.model.batch, lf_sim.model.stuck
        leaked = sorted(m for m in sys.modules if m.split(".")[0] in BLOCKED)
        assert not leaked, leaked
        print("OK")
    """)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0 and proc.stdout.strip() == "OK", proc.stderr


def test_status_carries_the_fiedler_value_of_g_sigma():
    """/sim/status' fiedler is lambda_2 of G_sigma at the last control period, as the batch
    metrics and the bag analysis compute it; min_fiedler its minimum so far; a lone robot has
    neither."""
    from lf_nav.core.graph import sigma_graph
    from lf_sim.model.metrics import step_metrics
    world = make_world([('robot_1', 0.0, 0.0, 0.0), ('robot_2', -0.5, 0.1, 0.3),
                        ('robot_3', -0.9, -0.2, -0.2)])
    eng = engine(world)
    status = next(e.status for e in eng.start() if isinstance(e, Status))
    x = world.positions
    sigma = sigma_graph(x, world.yaws, world.obstacles, world.params, world.n_rays)
    expected = step_metrics(x, sigma, world.obstacles, world.params)["fiedler"]
    assert expected > 0
    assert status['fiedler'] == pytest.approx(expected, abs=1e-6)
    assert status['min_fiedler'] == status['fiedler']
    json.dumps(status)
    lone = engine(make_world([('robot_1', 0.0, 0.0, 0.0)]))
    status = next(e.status for e in lone.start() if isinstance(e, Status))
    assert status['fiedler'] is None and status['min_fiedler'] is None
