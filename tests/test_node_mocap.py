"""In-process tests of the mocap node: ground truth in, PoseStamped out."""

import math

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from geometry_msgs.msg import PoseStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from lf_nav import conversions as conv  # noqa: E402
from lf_sim.model.world import dump_world  # noqa: E402
from lf_nav.ros_toolkit import DATA_QOS, NodeConfigError  # noqa: E402
from lf_sim.nodes.mocap import Mocap  # noqa: E402
from ros_helpers import spin_until  # noqa: E402

NAMES = ['robot_1', 'robot_2']


#: Destroy the test's nodes before its context goes (tests/conftest.py).
pytestmark = pytest.mark.usefixtures("destroy_nodes")


@pytest.fixture
def world_file(tmp_path):
    p = tmp_path / 'world.yaml'
    dump_world({'name': 't', 'params': 'simulation',
                'robots': [{'name': 'robot_1', 'x': 0.0, 'y': 0.0, 'yaw': 0.0},
                           {'name': 'robot_2', 'x': 0.5, 'y': 0.0, 'yaw': 0.0}],
                'leader': 'robot_2', 'path': [[0.5, 0.0], [5.0, 0.0]],
                'finish': {'arc_length': 4.0}, 'max_steps': 1000}, p)
    return str(p)


class Rig:
    def __init__(self, ros_context, executor, world_file, **params):
        overrides = [Parameter('world_file', value=world_file)]
        overrides += [Parameter(k, value=v) for k, v in params.items()]
        self.mocap = Mocap(context=ros_context, parameter_overrides=overrides)
        self.fake = rclpy.create_node('fake', context=ros_context)
        self.gt = {n: self.fake.create_publisher(Odometry, f'/{n}/ground_truth', DATA_QOS)
                   for n in NAMES}
        self.poses = {n: [] for n in NAMES}
        for n in NAMES:
            self.fake.create_subscription(PoseStamped, f'/mocap/{n}/pose',
                                          self.poses[n].append, 1000)
        self.executor = executor
        executor.add_node(self.mocap)
        executor.add_node(self.fake)
        assert spin_until(executor, lambda: all(
            self.fake.count_subscribers(f'/{n}/ground_truth') >= 1
            and self.mocap.count_subscribers(f'/mocap/{n}/pose') >= 1 for n in NAMES), 10.0)

    def feed(self, ticks, dt_ns=20_000_000, pose=lambda n, k: (k * 0.01, 1.0, 0.2)):
        for k in range(ticks):
            for n in NAMES:
                x, y, yaw = pose(n, k)
                self.gt[n].publish(conv.odometry_msg(k * dt_ns, 'world', f'{n}/base_link',
                                                     x, y, yaw, 0.0, 0.0))
            expected = (k + 1) * len(NAMES)
            assert spin_until(self.executor, lambda: self.mocap.received >= expected, 5.0)


def test_publishes_at_the_rate_with_measurement_stamps(ros_context, executor, world_file):
    rig = Rig(ros_context, executor, world_file, rate=10.0)
    rig.feed(51)   # 0 .. 1.0 s at 50 Hz
    assert spin_until(executor, lambda: all(len(rig.poses[n]) == 11 for n in NAMES), 10.0)
    stamps = [conv.ns_from_time(p.header.stamp) for p in rig.poses['robot_1']]
    assert stamps == [k * 100_000_000 for k in range(11)]
    p = rig.poses['robot_1'][3]
    assert p.header.frame_id == 'world'
    _, x, y, yaw = conv.stamped_xy_yaw(p)
    assert (x, y, yaw) == pytest.approx((0.15, 1.0, 0.2))


@pytest.mark.parametrize('bad', ['nan', 'frame'])
def test_malformed_ground_truth_is_not_measured(ros_context, executor, world_file, bad):
    """A NaN pose or one in another frame: no mocap pose for it, counted, the rest go on."""
    rig = Rig(ros_context, executor, world_file, rate=50.0)
    msg = conv.odometry_msg(0, 'map' if bad == 'frame' else 'world', 'robot_1/base_link',
                            math.nan if bad == 'nan' else 0.0, 1.0, 0.0, 0.0, 0.0)
    rig.gt['robot_1'].publish(msg)
    assert spin_until(executor, lambda: rig.mocap.rejected[0] == 1, 5.0)
    rig.feed(3)
    assert spin_until(executor, lambda: len(rig.poses['robot_2']) == 3, 5.0)
    assert spin_until(executor, lambda: len(rig.poses['robot_1']) == 3, 5.0)
    assert all(math.isfinite(conv.stamped_xy_yaw(p)[1]) for p in rig.poses['robot_1'])
    assert rig.mocap.rejected == [1, 0]


def test_noise_statistics_and_seeded_determinism(ros_context, executor, world_file):
    rig = Rig(ros_context, executor, world_file, rate=50.0, noise_std_xy=0.1,
              noise_std_yaw=0.05, seed=7)
    rig.feed(300, pose=lambda n, k: (1.0, 2.0, 0.0))
    assert spin_until(executor, lambda: all(len(rig.poses[n]) == 300 for n in NAMES), 20.0)
    xyz = np.array([conv.stamped_xy_yaw(p)[1:] for p in rig.poses['robot_1']])
    assert abs(xyz[:, 0].mean() - 1.0) < 0.02 and abs(xyz[:, 1].mean() - 2.0) < 0.02
    assert xyz[:, 0].std() == pytest.approx(0.1, rel=0.15)
    assert xyz[:, 2].std() == pytest.approx(0.05, rel=0.15)
    # robot i draws from default_rng([seed, i]): x noise, y noise, yaw noise per pose
    rng = np.random.default_rng([7, 0])
    first = rng.normal(0.0, 0.1, 2)
    assert xyz[0, :2] == pytest.approx([1.0 + first[0], 2.0 + first[1]])


def test_dropout_and_latency(ros_context, executor, world_file):
    rig = Rig(ros_context, executor, world_file, rate=50.0, dropout=0.5, latency=0.1, seed=1)
    rig.feed(200)
    assert spin_until(executor, lambda: len(rig.poses['robot_1']) > 50, 10.0)
    spin_until(executor, lambda: False, 0.3)
    n = len(rig.poses['robot_1'])
    assert 60 < n < 140, f'about half of 195 delivered poses kept, got {n}'
    last = conv.ns_from_time(rig.poses['robot_1'][-1].header.stamp)
    assert last <= 199 * 20_000_000 - 100_000_000, 'the last 0.1 s is still in flight'


@pytest.mark.parametrize('name', ['latency', 'dropout'])
def test_lockstep_refuses_latency_and_dropout(ros_context, world_file, name):
    with pytest.raises(NodeConfigError, match=name):
        Mocap(context=ros_context, parameter_overrides=[
            Parameter('world_file', value=world_file), Parameter('lockstep', value=True),
            Parameter(name, value=0.1)])


def test_lockstep_accepts_noise(ros_context, world_file):
    node = Mocap(context=ros_context, parameter_overrides=[
        Parameter('world_file', value=world_file), Parameter('lockstep', value=True),
        Parameter('noise_std_xy', value=0.01)])
    node.destroy_node()


def test_out_of_range_parameter(ros_context, world_file):
    with pytest.raises(NodeConfigError, match='dropout'):
        Mocap(context=ros_context, parameter_overrides=[
            Parameter('world_file', value=world_file), Parameter('dropout', value=1.5)])
    assert math.isfinite(0.0)


def test_rate_not_dividing_the_physics_is_reported(ros_context, executor, world_file, capfd):
    rig = Rig(ros_context, executor, world_file, rate=20.0)   # 50 ms on a 20 ms grid
    rig.feed(11)
    assert spin_until(executor, lambda: len(rig.poses['robot_1']) == 3, 10.0)
    stamps = [conv.ns_from_time(p.header.stamp) for p in rig.poses['robot_1']]
    assert stamps == [0, 100_000_000, 200_000_000], 'multiples of 50 ms on the 20 ms grid'
    assert "poses come every 0.1 s" in capfd.readouterr().err
