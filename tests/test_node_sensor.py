"""In-process tests of the sensor node: crafted mocap poses + world -> body-frame observations."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

rclpy = pytest.importorskip('rclpy')

from geometry_msgs.msg import PoseStamped  # noqa: E402
from lf_msgs.msg import LocalObservation  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from lf_nav import conversions as conv  # noqa: E402
from lf_sim.model.world import dump_world  # noqa: E402
from lf_nav.ros_toolkit import DATA_QOS, NodeConfigError  # noqa: E402
from lf_sim.nodes.sensor import Sensor  # noqa: E402
from ros_helpers import spin_until  # noqa: E402

NAMES = ['robot_1', 'robot_2', 'robot_3']


#: Destroy the test's nodes before its context goes (tests/conftest.py).
pytestmark = pytest.mark.usefixtures("destroy_nodes")
# A wall between robot_1 at the origin and robot_3; robot_2 sees robot_3 past the wall's end.
WALL = [[-0.5, 0.45], [0.3, 0.45], [0.3, 0.55], [-0.5, 0.55]]
POSES = {'robot_1': (0.0, 0.0, math.pi / 2), 'robot_2': (0.5, 0.0, 0.0),
         'robot_3': (0.5, 0.95, 0.0)}


@pytest.fixture
def world_file(tmp_path):
    p = tmp_path / 'world.yaml'
    dump_world({'name': 't', 'params': 'simulation',
                'robots': [{'name': n, 'x': POSES[n][0], 'y': POSES[n][1], 'yaw': POSES[n][2]}
                           for n in NAMES],
                'leader': 'robot_3', 'path': [[0.5, 0.95], [5.0, 0.95]],
                'finish': {'arc_length': 4.0}, 'max_steps': 1000,
                'obstacles': {'polygons': [WALL]}, 'sensing': {'n_rays': 720}}, p)
    return str(p)


class Rig:
    def __init__(self, ros_context, executor, world_file, **params):
        overrides = [Parameter('world_file', value=world_file)]
        overrides += [Parameter(k, value=v) for k, v in params.items()]
        self.sensor = Sensor(context=ros_context, parameter_overrides=overrides)
        self.fake = rclpy.create_node('fake', context=ros_context)
        self.pubs = {n: self.fake.create_publisher(PoseStamped, f'/mocap/{n}/pose', DATA_QOS)
                     for n in NAMES}
        self.obs = {n: [] for n in NAMES}
        for n in NAMES:
            self.fake.create_subscription(LocalObservation, f'/{n}/observation',
                                          self.obs[n].append, 100)
        self.executor = executor
        executor.add_node(self.sensor)
        executor.add_node(self.fake)
        assert spin_until(executor, lambda: all(
            self.fake.count_subscribers(f'/mocap/{n}/pose') >= 1
            and self.sensor.count_subscribers(f'/{n}/observation') >= 1 for n in NAMES), 10.0)

    def pose(self, name, ns, x=None, y=None, yaw=None):
        px, py, pyaw = POSES[name]
        self.pubs[name].publish(conv.pose_stamped_msg(
            ns, 'world', px if x is None else x, py if y is None else y,
            pyaw if yaw is None else yaw))


def body(msg, kind):
    x, y = getattr(msg, f'{kind}_x'), getattr(msg, f'{kind}_y')
    return np.column_stack([np.array(x), np.array(y)]).reshape(-1, 2)


def test_observation_in_body_frame_with_occlusion(ros_context, executor, world_file):
    rig = Rig(ros_context, executor, world_file)
    rig.pose('robot_1', 0)
    rig.pose('robot_2', 0)
    spin_until(executor, lambda: False, 0.3)
    assert not any(rig.obs.values()), 'no observation before the frame is complete'
    rig.pose('robot_3', 0)
    assert spin_until(executor, lambda: all(rig.obs[n] for n in NAMES), 10.0)
    m1 = rig.obs['robot_1'][0]
    assert m1.header.frame_id == 'robot_1/base_link' and conv.ns_from_time(m1.header.stamp) == 0
    # robot_1 faces +y: robot_2 at world (0.5, 0) is at body (0, -0.5); robot_3 is behind the
    # wall (its line of sight crosses the wall) and is culled, (8).
    assert_allclose(body(m1, 'robot'), [[0.0, -0.5]], atol=1e-12)
    # The ray straight ahead (world +y) hits the wall's near face at 0.45 m: body (0.45, 0).
    pts = body(m1, 'obstacle')
    assert np.min(np.linalg.norm(pts, axis=1)) == pytest.approx(0.45)
    ahead = pts[np.argmin(np.abs(np.arctan2(pts[:, 1], pts[:, 0])))]
    assert_allclose(ahead, [0.45, 0.0], atol=1e-9)
    assert np.all(np.linalg.norm(pts, axis=1) <= 2.0 + 1e-9), 'within d_s, (9)'
    # No ray passes the wall: nothing detected beyond y = 0.45 within the wall's x range.
    world = pts @ np.array([[0.0, 1.0], [-1.0, 0.0]])  # body -> world rotation by +pi/2
    assert not np.any((world[:, 1] > 0.46) & (world[:, 0] < 0.29) & (world[:, 0] > -0.49))
    m2 = rig.obs['robot_2'][0]
    assert_allclose(sorted(map(tuple, body(m2, 'robot'))), [(-0.5, 0.0), (0.0, 0.95)],
                    atol=1e-12)
    assert len(m2.circle_x) == 0


def test_lockstep_never_publishes_incomplete_frames(ros_context, executor, world_file):
    rig = Rig(ros_context, executor, world_file, lockstep=True)
    for ns in (0, 100_000_000, 200_000_000):
        rig.pose('robot_1', ns)
        rig.pose('robot_2', ns)
    spin_until(executor, lambda: False, 0.3)
    assert not any(rig.obs.values())
    rig.pose('robot_3', 200_000_000)
    assert spin_until(executor, lambda: all(rig.obs[n] for n in NAMES), 10.0)
    assert [conv.ns_from_time(m.header.stamp) for m in rig.obs['robot_1']] == [200_000_000]


def test_free_running_publishes_incomplete_frame_with_fresh_poses(ros_context, executor,
                                                                   world_file):
    rig = Rig(ros_context, executor, world_file, max_pose_age=0.15, frame_timeout=0.1)
    for n in NAMES:
        rig.pose(n, 0)
    assert spin_until(executor, lambda: all(len(rig.obs[n]) == 1 for n in NAMES), 10.0)
    # robot_3's pose at 0.1 s is lost; its 0 s pose is 0.1 s old (<= max_pose_age): kept.
    rig.pose('robot_1', 100_000_000)
    rig.pose('robot_2', 100_000_000)
    for n in NAMES:
        rig.pose(n, 200_000_000)
    assert spin_until(executor, lambda: len(rig.obs['robot_1']) == 3
                      and len(rig.obs['robot_3']) == 2, 10.0)
    stamps = [conv.ns_from_time(m.header.stamp) for m in rig.obs['robot_1']]
    assert stamps == [0, 100_000_000, 200_000_000]
    assert [conv.ns_from_time(m.header.stamp) for m in rig.obs['robot_3']] == \
        [0, 200_000_000], 'no observation for the robot without a pose'
    assert len(rig.obs['robot_2'][1].robot_x) == 2, 'robot_3 at its last-known pose'
    # Now robot_3 goes silent for longer than max_pose_age: it is left out.
    for ns in (300_000_000, 400_000_000, 500_000_000):
        rig.pose('robot_1', ns)
        rig.pose('robot_2', ns)
    assert spin_until(executor, lambda: len(rig.obs['robot_2']) >= 5, 10.0)
    assert len(rig.obs['robot_2'][-1].robot_x) == 1, 'stale robot_3 is not sensed'


def test_circles_mode(ros_context, executor, tmp_path):
    p = tmp_path / 'w.yaml'
    dump_world({'name': 't', 'params': 'simulation',
                'robots': [{'name': 'robot_1', 'x': 0.0, 'y': 0.0, 'yaw': 0.0}],
                'leader': 'robot_1', 'path': [[0.0, 0.0], [5.0, 0.0]],
                'finish': {'arc_length': 4.0}, 'max_steps': 1000,
                'obstacles': {'circles': [{'x': 1.0, 'y': 0.0, 'r': 0.2},
                                          {'x': 1.5, 'y': 0.0, 'r': 0.1}]}}, p)
    sensor = Sensor(context=ros_context, parameter_overrides=[
        Parameter('world_file', value=str(p)), Parameter('circles', value=True),
        Parameter('n_rays', value=90)])
    fake = rclpy.create_node('fake', context=ros_context)
    got = []
    fake.create_subscription(LocalObservation, '/robot_1/observation', got.append, 10)
    pub = fake.create_publisher(PoseStamped, '/mocap/robot_1/pose', DATA_QOS)
    executor.add_node(sensor)
    executor.add_node(fake)
    assert spin_until(executor, lambda: fake.count_subscribers('/mocap/robot_1/pose') >= 1
                      and sensor.count_subscribers('/robot_1/observation') >= 1, 10.0)
    pub.publish(conv.pose_stamped_msg(0, 'world', 0.0, 0.0, math.pi))
    assert spin_until(executor, lambda: got, 10.0)
    # Facing -x: the near circle (the far one is hidden behind it) is at body (-1, 0).
    assert_allclose(list(zip(got[0].circle_x, got[0].circle_y, got[0].circle_r)),
                    [(-1.0, 0.0, 0.2)], atol=1e-9)


def test_bad_n_rays_refused(ros_context, world_file):
    with pytest.raises(NodeConfigError, match='n_rays'):
        Sensor(context=ros_context, parameter_overrides=[
            Parameter('world_file', value=world_file), Parameter('n_rays', value=0)])
