"""The simulator's violation counters check each tick's motion with the metrics' rule.

The simulator node's engine (`lf_sim.engine.SimEngine`, no ROS) is built (not started) and its
tick check ``check_tick`` is driven by hand with chosen states, so a tick can be as long as the
case needs: both ends of the tick are clear, only its middle breaks (2) or (3).
"""

import math

import numpy as np
import pytest

from lf_nav.param_table import config_defaults
from lf_sim.config import SimulatorConfig
from lf_sim.engine import Log, SimEngine
from lf_sim.kinematics import UnicycleState
from lf_sim.model.metrics import check_step, count_violations
from lf_sim.model.world import dump_world, load_world

WALL = [[1.0, -1.0], [1.02, -1.0], [1.02, 1.0], [1.0, 1.0]]


@pytest.fixture
def sim(tmp_path):
    world = {'name': 'ticks', 'params': 'simulation',
             'robots': [{'name': f'robot_{i + 1}', 'x': -0.5 * i, 'y': 0.0, 'yaw': 0.0}
                        for i in range(3)],
             'leader': 'robot_1', 'path': [[0.0, 0.0], [0.0, 10.0]],
             'finish': {'arc_length': 9.0}, 'max_steps': 1000,
             'obstacles': {'polygons': [WALL], 'circles': [{'x': -0.5, 'y': 1.0, 'r': 0.2}]}}
    path = tmp_path / 'world.yaml'
    dump_world(world, path)
    w = load_world(path)
    return SimEngine(w, w.params, config_defaults(SimulatorConfig, world_file=str(path),
                                                  lockstep=True, wait_for_graph=False,
                                                  exit_on_end=False))


def visit(sim, positions):
    """Put the robots at ``positions`` (N, 2) and run the tick check; its log events."""
    p = np.asarray(positions, dtype=float)
    sim.state = UnicycleState(p[:, 0], p[:, 1], np.zeros(len(p)))
    events = []
    sim.check_tick(events)
    assert all(isinstance(e, Log) for e in events)
    return events


def test_robots_crossing_inside_a_tick_are_counted(sim):
    a = [[0.0, 0.05], [0.5, -0.05], [-1.0, 0.0]]     # robots 1, 2 0.51 m apart
    b = [[0.5, 0.05], [0.0, -0.05], [-1.0, 0.0]]     # swapped; halfway 0.1 m apart
    visit(sim, a)
    assert sim.counts['d_c_violations'] == 0 and sim.counts['robot_contacts'] == 0
    events = visit(sim, b)
    assert sim.counts['d_c_violations'] == 1 and sim.counts['robot_contacts'] == 1
    assert [e.level for e in events] == ['warning', 'error'], 'violation WARN, contact ERROR'
    assert 'CONTACT between robots robot_1 and robot_2' in events[1].text
    assert sim.minima['min_robot_distance'] == pytest.approx(0.1)
    sim.evaluate_period([])
    st = sim.status('running')
    assert st['d_c_violation_steps'] == 1 and st['step_violations']['d_c'] == 1
    assert st['along_step'] is True and st['violations'] == 1 and st['contacts'] == 1


def test_robot_through_a_wall_inside_a_tick_is_counted(sim):
    visit(sim, [[0.8, 0.0], [0.0, 0.0], [-1.0, 0.0]])    # 0.2 m before the wall
    visit(sim, [[1.22, 0.0], [0.0, 0.0], [-1.0, 0.0]])   # 0.2 m behind it
    assert sim.counts['obstacle_contacts'] == 1 and sim.counts['d_o_violations'] == 1
    assert sim.minima['min_obstacle_distance'] == 0.0
    sim.evaluate_period([])
    assert sim.counts['d_o_violation_steps'] == 1 and sim.step_violations['d_o'] == 1


def test_inside_an_obstacle_counts_while_it_lasts(sim):
    """Inside the circle the boundary can be farther than d_o; inside is a violation (3)."""
    visit(sim, [[0.0, 0.0], [0.5, 0.0], [-0.5, 1.0]])    # robot 3 at the circle's centre
    assert sim.counts['d_o_violations'] == 1
    assert sim.minima['min_obstacle_distance'] == pytest.approx(-0.2)
    visit(sim, [[0.0, 0.0], [0.5, 0.0], [-0.5, 1.0]])
    assert sim.counts['d_o_violations'] == 1, 'one event while it lasts'
    sim.evaluate_period([])
    assert sim.counts['d_o_violation_steps'] == 1


def test_a_period_is_counted_as_the_batch_counts_a_step(sim):
    """The ticks of one period are the chain of straight steps of one metrics step: the node's
    per-period pair and robot counts are ``count_violations`` of that chain."""
    ticks = [np.array(t) for t in (               # robots 1, 2 pass; robot 3 nears the circle
        [[0.0, 0.0], [0.5, 0.0], [-0.5, 0.6]], [[0.1, 0.0], [0.45, 0.0], [-0.5, 0.65]],
        [[0.2, 0.05], [0.3, -0.05], [-0.45, 0.72]], [[0.4, 0.05], [0.1, -0.05], [-0.4, 0.6]],
        [[0.6, 0.0], [-0.1, 0.0], [-0.3, 0.5]])]
    visit(sim, ticks[0])
    sim.evaluate_period([])                                # period 0: the state at t = 0
    expected0 = count_violations(check_step(ticks[0], None, sim.obstacles), sim.params)
    assert sim.step_violations == {k: expected0[k] for k in ('d_c', 'd_o')}
    for x in ticks[1:]:
        visit(sim, x)
    sim.evaluate_period([])
    chain = check_step(ticks[0], None, sim.obstacles, ticks[-1], between=np.array(ticks[1:-1]))
    expected = count_violations(chain, sim.params)
    assert expected['d_c'] == 1 and expected['d_o'] == 1
    assert sim.step_violations == {k: expected0[k] + expected[k] for k in ('d_c', 'd_o')}
    assert sim.minima['min_robot_distance'] == pytest.approx(chain.robot_distance.min())
    assert math.isfinite(sim.minima['min_obstacle_distance'])
