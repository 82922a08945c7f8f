"""In-process tests of the simulator node with fake controllers (lockstep: deterministic)."""

import dataclasses
import json
import math
import time

import numpy as np
import pytest
from numpy.testing import assert_allclose

rclpy = pytest.importorskip('rclpy')

from geometry_msgs.msg import Twist  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rcl_interfaces.msg import Log  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from std_msgs.msg import Header, String  # noqa: E402

from lf_nav import conversions as conv  # noqa: E402
from lf_sim.kinematics import KobukiLimits, UnicycleState, step  # noqa: E402
from lf_sim.model.world import dump_world, load_world  # noqa: E402
from lf_sim.model.world_description import describe_world  # noqa: E402
from lf_nav.ros_toolkit import CLOCK_QOS, DATA_QOS, NodeConfigError  # noqa: E402
from lf_sim.engine import catch_up_plan  # noqa: E402
from lf_sim.nodes.simulator import Simulator  # noqa: E402
from ros_helpers import spin_until  # noqa: E402

DT = 0.02


#: Destroy the test's nodes before its context goes (tests/conftest.py).
pytestmark = pytest.mark.usefixtures("destroy_nodes")


def make_world(tmp_path, robots, path=((0.0, 0.0), (10.0, 0.0)), finish=9.0, obstacles=None):
    world = {'name': 'test', 'params': 'simulation',
             'robots': [{'name': n, 'x': x, 'y': y, 'yaw': yaw} for n, x, y, yaw in robots],
             'leader': robots[-1][0], 'path': [list(p) for p in path],
             'finish': {'arc_length': finish}, 'max_steps': 100000}
    if obstacles:
        world['obstacles'] = obstacles
    p = tmp_path / 'world.yaml'
    dump_world(world, p)
    return str(p)


class FakeControllers:
    """Per robot: on odom stamped t_k, publish cmd_vel (if any) then tick_done stamped t_k."""

    def __init__(self, node, names, command):
        self.node, self.command = node, command
        self.odom = {n: [] for n in names}
        self.hold = set()          # robots that do not answer
        self.cmd_pubs = {n: node.create_publisher(Twist, f'/{n}/cmd_vel', DATA_QOS)
                         for n in names}
        self.done_pubs = {n: node.create_publisher(Header, f'/{n}/tick_done', DATA_QOS)
                          for n in names}
        for n in names:
            node.create_subscription(Odometry, f'/{n}/odom',
                                     lambda m, n=n: self.on_odom(n, m), DATA_QOS)

    def on_odom(self, name, msg):
        self.odom[name].append(msg)
        if name in self.hold:
            return
        t = conv.ns_from_time(msg.header.stamp) / 1e9
        cmd = self.command(name, t)
        if cmd is not None:
            tw = Twist()
            tw.linear.x, tw.angular.z = cmd
            self.cmd_pubs[name].publish(tw)
        self.done_pubs[name].publish(Header(stamp=msg.header.stamp))

    def last_t(self, name):
        return conv.ns_from_time(self.odom[name][-1].header.stamp) / 1e9 if self.odom[name] \
            else -1.0


def start(ros_context, executor, world_file, **params):
    overrides = [Parameter('world_file', value=world_file), Parameter('lockstep', value=True),
                 Parameter('wait_for_graph', value=False), Parameter('exit_on_end', value=False)]
    overrides += [Parameter(k, value=v) for k, v in params.items()]
    sim = Simulator(context=ros_context, parameter_overrides=overrides)
    fake = rclpy.create_node('fake_controllers', context=ros_context)
    executor.add_node(sim)
    executor.add_node(fake)
    return sim, fake


def wait_matched(executor, fake, names, timeout=10.0):
    assert spin_until(executor, lambda: all(
        fake.count_subscribers(f'/{n}/tick_done') >= 1 and
        fake.count_publishers(f'/{n}/odom') >= 1 for n in names), timeout)


def test_cmd_vel_integrates_under_accel_limits(ros_context, executor, tmp_path):
    world = make_world(tmp_path, [('robot_1', 0.0, 0.0, 0.0)])
    fake = rclpy.create_node('fake_controllers', context=ros_context)
    ctl = FakeControllers(fake, ['robot_1'], lambda n, t: (0.5, 0.2))
    executor.add_node(fake)
    sim = Simulator(context=ros_context, parameter_overrides=[
        Parameter('world_file', value=world), Parameter('lockstep', value=True),
        Parameter('wait_for_graph', value=False), Parameter('exit_on_end', value=False)])
    executor.add_node(sim)
    assert spin_until(executor, lambda: ctl.last_t('robot_1') >= 2.0, 30.0)
    # The same commands through the pure kinematics, tick by tick.
    s = UnicycleState.at_rest([[0.0, 0.0, 0.0]])
    for _ in range(100):
        s = step(s, [0.5], [0.2], DT, KobukiLimits())
    msg = next(m for m in ctl.odom['robot_1']
               if conv.ns_from_time(m.header.stamp) == 2_000_000_000)
    _, x, y, yaw = conv.stamped_xy_yaw(msg)
    assert_allclose([x, y, yaw], [s.x[0], s.y[0], s.yaw[0]], atol=1e-9)
    assert_allclose(msg.twist.twist.linear.x, 0.5, atol=1e-9)   # 0.3 m/s^2: reached at 1.67 s
    assert msg.header.frame_id == 'robot_1/odom' and msg.child_frame_id == 'robot_1/base_link'
    first = ctl.odom['robot_1'][0]
    assert conv.ns_from_time(first.header.stamp) == 0
    assert first.pose.pose.position.x == 0.0, 'odom starts at its origin'
    # After 1 s: v = 0.3, x ~ a t^2 / 2 = 0.15 (discrete sum of the rate-limited speeds).
    m1 = next(m for m in ctl.odom['robot_1'] if conv.ns_from_time(m.header.stamp) == 10 ** 9)
    assert_allclose(m1.twist.twist.linear.x, 0.3, atol=1e-9)


def test_odom_is_relative_to_initial_pose_and_ground_truth_is_world(ros_context, executor,
                                                                    tmp_path):
    world = make_world(tmp_path, [('robot_1', 1.0, 2.0, math.pi / 2)],
                       path=((1.0, 2.0), (1.0, 12.0)))
    sim, fake = start(ros_context, executor, world)
    ctl = FakeControllers(fake, ['robot_1'], lambda n, t: (0.3, 0.0))
    gt = []
    fake.create_subscription(Odometry, '/robot_1/ground_truth', gt.append, DATA_QOS)
    assert spin_until(executor, lambda: ctl.last_t('robot_1') >= 1.0 and len(gt) > 50, 30.0)
    o, g = ctl.odom['robot_1'][50], gt[50]
    assert o.header.stamp == g.header.stamp
    assert g.header.frame_id == 'world'
    _, ox, oy, oyaw = conv.stamped_xy_yaw(o)
    _, gx, gy, gyaw = conv.stamped_xy_yaw(g)
    assert ox > 0.0 and abs(oy) < 1e-9 and abs(oyaw) < 1e-9
    assert_allclose([gx, gy - 2.0, gyaw], [1.0, ox, math.pi / 2], atol=1e-9)


def test_cmd_vel_timeout_stops_the_robot(ros_context, executor, tmp_path):
    world = make_world(tmp_path, [('robot_1', 0.0, 0.0, 0.0)])
    sim, fake = start(ros_context, executor, world)
    ctl = FakeControllers(fake, ['robot_1'], lambda n, t: (0.3, 0.0) if t < 1.0 else None)
    assert spin_until(executor, lambda: ctl.last_t('robot_1') >= 3.5, 30.0)
    by_t = {conv.ns_from_time(m.header.stamp): m for m in ctl.odom['robot_1']}
    v = {t: by_t[int(t * 1e9)].twist.twist.linear.x for t in (1.0, 1.5, 1.6, 2.0, 3.0)}
    assert v[1.5] == pytest.approx(0.3), 'the last command holds until the timeout'
    assert v[2.0] < 0.3, 'decelerating after the 0.6 s timeout'
    assert v[3.0] == 0.0, 'stopped'
    x3 = by_t[3_000_000_000].pose.pose.position.x
    x35 = by_t[3_500_000_000].pose.pose.position.x
    assert x35 == x3


def test_lockstep_waits_for_every_tick_done(ros_context, executor, tmp_path):
    world = make_world(tmp_path, [('robot_1', -0.5, 0.0, 0.0), ('robot_2', 0.0, 0.0, 0.0)])
    sim, fake = start(ros_context, executor, world, republish_period=0.0)
    ctl = FakeControllers(fake, ['robot_1', 'robot_2'], lambda n, t: None)
    ctl.hold.add('robot_2')
    clocks = []
    fake.create_subscription(Clock, '/clock', clocks.append, CLOCK_QOS)
    assert spin_until(executor, lambda: len(ctl.odom['robot_2']) >= 1, 10.0)
    deadline = time.monotonic() + 0.5
    spin_until(executor, lambda: time.monotonic() > deadline, 1.0)
    assert sim.engine.k == 0 and ctl.last_t('robot_1') == 0.0, 'no tick without robot_2'
    ctl.hold.clear()
    ctl.done_pubs['robot_2'].publish(Header(stamp=ctl.odom['robot_2'][0].header.stamp))
    assert spin_until(executor, lambda: ctl.last_t('robot_2') >= 0.2, 10.0)
    assert sim.engine.k >= 10
    # A stale tick_done (wrong stamp) does not advance.
    ctl.hold.update(['robot_1', 'robot_2'])
    deadline = time.monotonic() + 0.3
    spin_until(executor, lambda: time.monotonic() > deadline, 1.0)
    k = sim.engine.k
    for n in ('robot_1', 'robot_2'):
        ctl.done_pubs[n].publish(Header())
    deadline = time.monotonic() + 0.3
    spin_until(executor, lambda: time.monotonic() > deadline, 1.0)
    assert sim.engine.k == k


def test_contacts_and_violations_are_reported(ros_context, executor, tmp_path):
    world = make_world(tmp_path, [('robot_1', 0.0, 0.0, 0.0), ('robot_2', 0.6, 0.0, math.pi)],
                       path=((0.6, 0.0), (10.0, 0.0)))
    sim, fake = start(ros_context, executor, world)
    logs, status = [], []
    fake.create_subscription(Log, '/rosout', logs.append, 100)
    fake.create_subscription(String, '/sim/status', lambda m: status.append(json.loads(m.data)),
                             10)
    assert spin_until(executor, lambda: sim.count_subscribers('/rosout') >= 1
                      and sim.count_subscribers('/sim/status') >= 1, 10.0)
    FakeControllers(fake, ['robot_1', 'robot_2'], lambda n, t: (0.2, 0.0))
    assert spin_until(executor, lambda: sim.engine.counts['robot_contacts'] >= 1 and any(
        'CONTACT' in m.msg and m.level == Log.ERROR for m in logs), 30.0)
    # d_c = 0.3 m < the 0.35 m contact distance: the violation of (2) comes later.
    assert spin_until(executor, lambda: sim.engine.counts['d_c_violations'] >= 1, 30.0)
    assert spin_until(executor, lambda: status and status[-1]['robot_contacts'] >= 1, 10.0)
    assert status[-1]['min_robot_distance'] < 0.35


def test_obstacle_contact(ros_context, executor, tmp_path):
    wall = [[0.5, -1.0], [0.7, -1.0], [0.7, 1.0], [0.5, 1.0]]
    world = make_world(tmp_path, [('robot_1', 0.0, 0.0, 0.0)], path=((0.0, 0.0), (0.0, 5.0)),
                       finish=4.0, obstacles={'polygons': [wall]})
    sim, fake = start(ros_context, executor, world)
    FakeControllers(fake, ['robot_1'], lambda n, t: (0.3, 0.0))
    assert spin_until(executor, lambda: sim.engine.counts['obstacle_contacts'] >= 1, 30.0)
    assert sim.engine.state.x[0] < 0.5 - 0.175 + 0.02, 'contact when the disc touches the wall'
    assert spin_until(executor, lambda: sim.engine.counts['d_o_violations'] >= 1
                      and sim.engine.counts['d_o_violation_steps'] >= 1, 30.0)


def test_finish_gives_success(ros_context, executor, tmp_path):
    status_file = tmp_path / 'status.json'
    world = make_world(tmp_path, [('robot_1', 0.0, 0.0, 0.0)], path=((0.0, 0.0), (2.0, 0.0)),
                       finish=0.3)
    sim, fake = start(ros_context, executor, world, status_file=str(status_file),
                      trajectory_file=str(tmp_path / 'traj.csv'))
    ctl = FakeControllers(fake, ['robot_1'], lambda n, t: (0.5, 0.0))
    assert spin_until(executor, lambda: sim.finished, 30.0)
    st = json.loads(status_file.read_text())
    assert spin_until(executor, lambda: ctl.last_t('robot_1') == pytest.approx(st['sim_time']),
                      10.0), 'the final state is published too'
    assert st['outcome'] == 'success' and st['contacts'] == 0
    assert st['arc_lengths'][0] >= 0.3
    rows = (tmp_path / 'traj.csv').read_text().splitlines()
    assert rows[0].startswith('t,robot_1_x') and len(rows) >= 3


def test_max_duration_ends_the_run(ros_context, executor, tmp_path):
    world = make_world(tmp_path, [('robot_1', 0.0, 0.0, 0.0)])
    sim, fake = start(ros_context, executor, world, max_duration=0.5)
    FakeControllers(fake, ['robot_1'], lambda n, t: None)
    assert spin_until(executor, lambda: sim.finished, 30.0)
    assert sim.final_status['outcome'] == 'duration'
    assert sim.final_status['sim_time'] == pytest.approx(0.5)


@pytest.mark.parametrize('name, value, match', [
    ('physics_rate', -5.0, 'physics_rate'),
    ('physics_rate', 30.0, 'physics_rate'),       # T = 0.1 s is not a whole number of ticks
    ('cmd_vel_timeout', -1.0, 'cmd_vel_timeout'),
    ('d_c', 5.0, 'd_c'),                           # breaks d_c < d_n
    ('max_catch_up', -0.1, 'max_catch_up'),
])
def test_invalid_parameters_refuse_to_start(ros_context, tmp_path, name, value, match):
    world = make_world(tmp_path, [('robot_1', 0.0, 0.0, 0.0)])
    with pytest.raises(NodeConfigError, match=match):
        Simulator(context=ros_context, parameter_overrides=[
            Parameter('world_file', value=world), Parameter(name, value=value)])


def test_world_file_is_required(ros_context):
    with pytest.raises(NodeConfigError, match='world_file'):
        Simulator(context=ros_context)


def test_world_description_is_the_world_of_the_file(ros_context, tmp_path):
    world = make_world(tmp_path, [('robot_1', 0.0, 0.0, 0.0), ('robot_2', 0.6, 0.1, 1.0)],
                       obstacles={'circles': [{'x': 1.0, 'y': 1.5, 'r': 0.3}]})
    text = describe_world(load_world(world))
    a = Simulator(context=ros_context, parameter_overrides=[Parameter('world_file', value=world)])
    b = Simulator(context=ros_context, parameter_overrides=[
        Parameter('world_description', value=text), Parameter('d_c', value=0.32)])
    try:
        assert a.names == b.names == ['robot_1', 'robot_2']
        assert_allclose(b.engine.origin, a.engine.origin, atol=0)
        assert_allclose(b.engine.world.circles, [[1.0, 1.5, 0.3]])
        assert b.engine.params == dataclasses.replace(a.engine.params, d_c=0.32), \
            'a parameter given beside the description wins over its inlined value'
    finally:
        a.destroy_node()
        b.destroy_node()


@pytest.mark.parametrize('description, match', [
    ('name: [unclosed', r"(?s)parameter 'world_description': invalid world.*not valid YAML"),
    ('name: x\nparams: p.yaml\n', r"(?s)parameter 'world_description'.*absolute path"),
    ('name: x\nparams: simulation\n', r"(?s)parameter 'world_description'.*robots: is required"),
])
def test_a_bad_world_description_is_refused(ros_context, description, match):
    with pytest.raises(NodeConfigError, match=match):
        Simulator(context=ros_context, parameter_overrides=[
            Parameter('world_description', value=description)])


def test_world_description_and_world_file_together_are_refused(ros_context, tmp_path):
    world = make_world(tmp_path, [('robot_1', 0.0, 0.0, 0.0)])
    with pytest.raises(NodeConfigError, match="'world_description' and 'world_file' are both"):
        Simulator(context=ros_context, parameter_overrides=[
            Parameter('world_file', value=world),
            Parameter('world_description', value=describe_world(load_world(world)))])


def test_deterministic_in_lockstep(ros_context, executor, tmp_path):
    def run_once():
        world = make_world(tmp_path, [('robot_1', 0.0, 0.0, 0.0)])
        overrides = [Parameter('world_file', value=world), Parameter('lockstep', value=True),
                     Parameter('wait_for_graph', value=False),
                     Parameter('exit_on_end', value=False)]
        sim = Simulator(context=ros_context, parameter_overrides=overrides)
        fake = rclpy.create_node('fake_controllers', context=ros_context)
        ctl = FakeControllers(fake, ['robot_1'], lambda n, t: (0.4, math.sin(3 * t)))
        executor.add_node(sim)
        executor.add_node(fake)
        assert spin_until(executor, lambda: ctl.last_t('robot_1') >= 1.0, 30.0)
        executor.remove_node(sim)
        executor.remove_node(fake)
        out = np.array([conv.stamped_xy_yaw(m)[1:] for m in ctl.odom['robot_1'][:51]])
        sim.destroy_node()
        fake.destroy_node()
        return out
    assert_allclose(run_once(), run_once(), atol=0)


def test_exchange_rate_holds_commands_over_physics_ticks(ros_context, executor, tmp_path):
    """At a 10 Hz exchange with 50 Hz physics: odom every 0.1 s, the latched command held for
    five limiter ticks, the same result as the pure kinematics tick by tick."""
    world = make_world(tmp_path, [('robot_1', 0.0, 0.0, 0.0)])
    sim, fake = start(ros_context, executor, world, exchange_rate=10.0)
    ctl = FakeControllers(fake, ['robot_1'], lambda n, t: (0.5, math.sin(3 * t)))
    gt = []
    fake.create_subscription(Odometry, '/robot_1/ground_truth', gt.append, DATA_QOS)
    assert spin_until(executor, lambda: ctl.last_t('robot_1') >= 2.0 and gt and
                      conv.ns_from_time(gt[-1].header.stamp) >= 2 * 10 ** 9, 30.0)
    stamps = [conv.ns_from_time(m.header.stamp) for m in ctl.odom['robot_1']]
    assert stamps[:4] == [0, 100_000_000, 200_000_000, 300_000_000]
    assert [conv.ns_from_time(m.header.stamp) for m in gt[:3]] == stamps[:3]
    assert sim.engine.k == 5 * (len(stamps) - 1), 'five physics ticks per exchange'
    s = UnicycleState.at_rest([[0.0, 0.0, 0.0]])
    for k in range(20):
        cmd = (0.5, math.sin(3 * k * 0.1))           # latched at the exchange t = k 0.1 s
        for _ in range(5):
            s = step(s, [cmd[0]], [cmd[1]], DT, KobukiLimits())
    msg = next(m for m in ctl.odom['robot_1'] if conv.ns_from_time(m.header.stamp) == 2 * 10 ** 9)
    _, x, y, yaw = conv.stamped_xy_yaw(msg)
    assert_allclose([x, y, yaw], [s.x[0], s.y[0], s.yaw[0]], atol=1e-9)


def test_ground_truth_and_clock_rates_thin_only_their_topics(ros_context, executor, tmp_path):
    world = make_world(tmp_path, [('robot_1', 0.0, 0.0, 0.0)])
    sim, fake = start(ros_context, executor, world, ground_truth_rate=10.0, clock_rate=10.0)
    ctl = FakeControllers(fake, ['robot_1'], lambda n, t: (0.3, 0.0))
    gt, clocks = [], []
    fake.create_subscription(Odometry, '/robot_1/ground_truth', gt.append, DATA_QOS)
    fake.create_subscription(Clock, '/clock', clocks.append, CLOCK_QOS)
    assert spin_until(executor, lambda: ctl.last_t('robot_1') >= 1.0 and len(gt) >= 10, 30.0)
    assert [conv.ns_from_time(m.header.stamp) for m in gt[:4]] == [0, 10 ** 8, 2 * 10 ** 8,
                                                                   3 * 10 ** 8]
    assert clocks and all(conv.ns_from_time(m.clock) % 10 ** 8 == 0 for m in clocks)
    odom = [conv.ns_from_time(m.header.stamp) for m in ctl.odom['robot_1'][:3]]
    assert odom == [0, 20_000_000, 40_000_000], 'odom still every physics tick'


def test_max_duration_rounds_up_to_an_exchange(ros_context, executor, tmp_path):
    world = make_world(tmp_path, [('robot_1', 0.0, 0.0, 0.0)])
    sim, fake = start(ros_context, executor, world, max_duration=0.45, exchange_rate=10.0)
    FakeControllers(fake, ['robot_1'], lambda n, t: None)
    assert spin_until(executor, lambda: sim.finished, 30.0)
    assert sim.final_status['sim_time'] == pytest.approx(0.5)


@pytest.mark.parametrize('name, value', [('exchange_rate', 15.0),     # 0.0667 s: not whole ticks
                                         ('exchange_rate', 4.0),      # 0.25 s: does not divide T
                                         ('ground_truth_rate', 20.0),   # faster than the exchange
                                         ('clock_rate', 20.0)])
def test_exchange_and_ground_truth_rates_are_checked(ros_context, tmp_path, name, value):
    world = make_world(tmp_path, [('robot_1', 0.0, 0.0, 0.0)])
    overrides = [Parameter('world_file', value=world), Parameter(name, value=value)]
    if name in ('ground_truth_rate', 'clock_rate'):
        overrides.append(Parameter('exchange_rate', value=10.0))
    with pytest.raises(NodeConfigError, match=name):
        Simulator(context=ros_context, parameter_overrides=overrides)


# ------------------------------------------------------------------ free-running catch-up
class FakeWallClock:
    """A wall clock [s] the test moves by hand (the simulator's ``wall_clock`` seam)."""

    def __init__(self, t: float = 1000.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


def start_free(ros_context, executor, world_file, wall_clock=None, **params):
    """A free-running simulator (optionally on a fake wall clock) and a fake peer node."""
    overrides = [Parameter('world_file', value=world_file), Parameter('lockstep', value=False),
                 Parameter('wait_for_graph', value=False), Parameter('exit_on_end', value=False)]
    overrides += [Parameter(k, value=v) for k, v in params.items()]
    kwargs = {'wall_clock': wall_clock} if wall_clock is not None else {}
    sim = Simulator(context=ros_context, parameter_overrides=overrides, **kwargs)
    fake = rclpy.create_node('fake_controllers', context=ros_context)
    executor.add_node(sim)
    executor.add_node(fake)
    return sim, fake


@pytest.mark.parametrize('elapsed, done, cap, expected', [
    (0.0, 0, 5, (0, 0)),
    (0.02, 0, 5, (1, 0)),
    (0.0199999999, 0, 5, (1, 0)),       # a timer firing on the due instant (float rounding)
    (0.019, 0, 5, (0, 0)),
    (0.1, 2, 5, (3, 0)),
    (0.2, 2, 5, (5, 3)),
    (0.2, 12, 5, (0, 0)),               # ahead (after a drop shifted nothing): wait
])
def test_catch_up_plan(elapsed, done, cap, expected):
    assert catch_up_plan(elapsed, 1.0, 20_000_000, done, cap) == expected
    assert catch_up_plan(elapsed / 2.0, 2.0, 20_000_000, done, cap) == expected, 'rtf 2'


def test_free_running_catches_up_missed_ticks(ros_context, executor, tmp_path):
    """Wall-clock jumps of n exchanges give one callback of n ticks (at most max_catch_up):
    the pure kinematics tick by tick with the command in effect and the cmd_vel timeout per
    tick (1e-9), odometry only at the newest tick, ground truth at every 0.1 s stamp, the
    excess beyond the bound dropped and counted."""
    clock = FakeWallClock()
    world = make_world(tmp_path, [('robot_1', 0.0, 0.0, 0.0)])
    sim, fake = start_free(ros_context, executor, world, clock, max_catch_up=0.1,
                           ground_truth_rate=10.0, cmd_vel_timeout=0.05)
    cmd_of = lambda t: (0.5, math.sin(3.0 * t))         # noqa: E731
    ctl = FakeControllers(fake, ['robot_1'], lambda n, t: cmd_of(t))
    gt = []
    fake.create_subscription(Odometry, '/robot_1/ground_truth', gt.append, DATA_QOS)
    schedule = [1, 3, 1, 5, 2, 7, 1, 4, 6]       # exchanges the wall clock moves at a time
    dt_ns, cap, timeout_ns = 20_000_000, 5, 50_000_000
    s = UnicycleState.at_rest([[0.0, 0.0, 0.0]])
    states, k, ends, dropped = {0: s}, 0, [0], 0
    for n_wall in schedule:
        # The controller's answer to the odometry of the last batch is in before the next one.
        eng = sim.engine
        assert spin_until(executor, lambda: eng.started and eng.cmd_ns[0] == eng.t_ns
                          and ctl.last_t('robot_1') == pytest.approx(eng.t_ns / 1e9), 10.0)
        cmd_ns = k * dt_ns
        n = min(n_wall, cap)
        dropped += n_wall - n
        for _ in range(n):
            stale = k * dt_ns - cmd_ns > timeout_ns
            v, w = (0.0, 0.0) if stale else cmd_of(cmd_ns / 1e9)
            s = step(s, [v], [w], DT, KobukiLimits())
            k += 1
            states[k] = s
        ends.append(k)
        clock.t += n_wall * DT
        assert spin_until(executor, lambda: sim.engine.k == k and ctl.last_t('robot_1')
                          == pytest.approx(k * DT), 10.0), f'{n_wall} exchanges due'
    gt_ticks = list(range(0, k + 1, 5))
    assert spin_until(executor, lambda: len(gt) >= len(gt_ticks), 10.0)
    assert sim.engine.k == k, 'nothing beyond what the wall clock made due'
    odom_ticks = [conv.ns_from_time(m.header.stamp) // dt_ns for m in ctl.odom['robot_1']]
    assert odom_ticks == ends, 'odometry for the newest tick of each callback only'
    assert [conv.ns_from_time(m.header.stamp) // dt_ns for m in gt] == gt_ticks
    for m in gt:
        want = states[conv.ns_from_time(m.header.stamp) // dt_ns]
        _, x, y, yaw = conv.stamped_xy_yaw(m)
        assert_allclose([x, y, yaw, m.twist.twist.linear.x, m.twist.twist.angular.z],
                        [want.x[0], want.y[0], want.yaw[0], want.v[0], want.w[0]], atol=1e-9)
    _, x, y, yaw = conv.stamped_xy_yaw(ctl.odom['robot_1'][-1])
    assert_allclose([x, y, yaw], [s.x[0], s.y[0], s.yaw[0]], atol=1e-9)
    st = sim.engine.status('running')
    batches = [min(n, cap) for n in schedule]
    assert st['caught_up_ticks'] == sum(n - 1 for n in batches) == 18
    assert st['catch_ups'] == sum(n > 1 for n in batches)
    assert st['longest_catch_up'] == pytest.approx((cap - 1) * DT)
    assert st['drops'] == 2 and st['dropped_time'] == pytest.approx(dropped * DT)
    assert st['sim_time'] == pytest.approx(k * DT)


def stall_once(node, seconds, after):
    """Block the (shared) executor for ``seconds`` once, ``after`` s from now: a busy CPU."""
    state = {'stalled_at': None}

    def stall():
        if state['stalled_at'] is None:
            state['stalled_at'] = time.monotonic()
            time.sleep(seconds)      # the point: a callback that holds the executor
    node.create_timer(after, stall)
    return state


@pytest.mark.parametrize('max_catch_up', [0.4, 0.06])
def test_free_running_sim_time_keeps_with_a_stalled_wall_clock(ros_context, executor,
                                                               tmp_path, max_catch_up):
    """A 0.25 s stall of the executor: with max_catch_up 0.4 s the simulator integrates the
    missed ticks at the next callback and sim time stays with wall time; with 0.06 s at most
    three exchanges are integrated at once and the rest is dropped and counted."""
    world = make_world(tmp_path, [('robot_1', 0.0, 0.0, 0.0)])
    sim, fake = start_free(ros_context, executor, world, max_catch_up=max_catch_up)
    lags = []          # (wall, wall-clock sim time minus odom stamp) [s], per odom

    def on_odom(m):
        rtf = sim.config.real_time_factor
        lags.append((time.monotonic(), (time.monotonic() - sim.engine.pacer.wall0) * rtf
                     - conv.ns_from_time(m.header.stamp) / 1e9))
    fake.create_subscription(Odometry, '/robot_1/odom', on_odom, DATA_QOS)
    assert spin_until(executor, lambda: sim.engine.started, 10.0)
    stall = stall_once(fake, 0.25, 0.3)
    assert spin_until(executor, lambda: stall['stalled_at'] is not None
                      and sim.engine.t_ns >= 1.0e9, 20.0)
    st = sim.engine.status('running')
    after = [lag for wall, lag in lags if wall > stall['stalled_at'] + 0.25]
    if max_catch_up >= 0.25:
        assert st['caught_up_ticks'] >= 9, st
        assert st['longest_catch_up'] >= 0.18, 'the stall was caught up in one callback'
        assert float(np.median(after)) < 0.06, 'sim time keeps with the wall clock'
    else:
        assert st['longest_catch_up'] <= 2 * DT + 1e-9, 'at most 3 exchanges per callback'
        assert st['drops'] >= 1 and st['dropped_time'] >= 0.12, st
        assert float(np.median(after)) < 0.06, 'after dropping, on time again'
    # Whatever was dropped, sim time is wall time since t = 0 minus the dropped time.
    wall_sim = (time.monotonic() - sim.engine.pacer.wall0) * sim.config.real_time_factor
    assert wall_sim - sim.engine.t_ns / 1e9 < 0.1 + DT


def test_world_markers_are_latched_in_the_world_frame(ros_context, executor, tmp_path):
    """/world/markers: obstacles, the leader's path and the finish line, once, in frame world,
    kept for a subscriber that comes later (transient local)."""
    from visualization_msgs.msg import MarkerArray
    from lf_nav.ros_toolkit import STATUS_QOS
    wall = [[0.5, 1.0], [2.0, 1.0], [2.0, 1.5], [0.5, 1.5]]
    world = make_world(tmp_path, [('robot_1', 0.0, 0.0, 0.0)], path=((0.0, 0.0), (4.0, 0.0)),
                       finish=3.0, obstacles={'polygons': [wall],
                                              'circles': [{'x': 2.0, 'y': -1.0, 'r': 0.2}]})
    sim, fake = start(ros_context, executor, world)
    got = []
    fake.create_subscription(MarkerArray, '/world/markers', got.append, STATUS_QOS)
    assert spin_until(executor, lambda: got, 10.0), 'no latched /world/markers'
    markers = got[0].markers
    assert len(markers) == 4 and {m.header.frame_id for m in markers} == {'world'}
    circle, polygon, path, finish = markers
    assert max(abs(math.hypot(p.x - 2.0, p.y + 1.0) - 0.2) for p in circle.points) < 1e-9
    assert (polygon.points[0].x, polygon.points[0].y) == (polygon.points[-1].x,
                                                          polygon.points[-1].y) == (0.5, 1.0)
    assert [(p.x, p.y) for p in path.points] == [(0.0, 0.0), (4.0, 0.0)]
    assert [(round(p.x, 9), round(p.y, 9)) for p in finish.points] == [(3.0, -0.5), (3.0, 0.5)]
