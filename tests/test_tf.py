"""TF of the stack (REP-105): the simulator's /tf_static world -> <robot>/odom and /tf
<robot>/odom -> <robot>/base_link, the tf2_msgs stand-in's type hash, and every marker frame
resolving to world."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

rclpy = pytest.importorskip('rclpy')

from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from tf2_msgs.msg import TFMessage  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from lf_nav import conversions as conv  # noqa: E402
from lf_nav.conversions import PlanarTransform  # noqa: E402
from lf_nav.ros_toolkit import DATA_QOS, STATUS_QOS, TF_QOS, TF_STATIC_QOS  # noqa: E402
from ros_helpers import spin_until  # noqa: E402
from test_node_simulator import FakeControllers, make_world, start  # noqa: E402

#: RIHS01 hash of ROS 2 Jazzy's tf2_msgs/msg/TFMessage (ros2/geometry2, as the Jazzy install
#: reports it for /tf and /tf_static).
JAZZY_TFMESSAGE_HASH = 'RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087'
WORLD = 'world'


#: Destroy the test's nodes before its context goes (tests/conftest.py).
pytestmark = pytest.mark.usefixtures("destroy_nodes")


# ------------------------------------------------------------------ a small transform tree
def compose(a: tuple[float, float, float], b: tuple[float, float, float]
            ) -> tuple[float, float, float]:
    """Planar a * b: pose b [m, rad; frame F] seen from a's parent, with a the pose of F."""
    ax, ay, ayaw = a
    bx, by, byaw = b
    c, s = math.cos(ayaw), math.sin(ayaw)
    return ax + c * bx - s * by, ay + s * bx + c * by, ayaw + byaw


def wrap(angle: float) -> float:
    """An angle in (-pi, pi] [rad]."""
    return math.atan2(math.sin(angle), math.cos(angle))


class TfTree:
    """What a tf2 buffer would hold: the latest static transforms, the dynamic ones by stamp.

    A frame's parent is the one transform that names it as child (tf2's rule: one parent).
    """

    def __init__(self) -> None:
        self.static: dict[str, PlanarTransform] = {}
        self.dynamic: dict[str, dict[int, PlanarTransform]] = {}

    def add(self, msg: TFMessage, static: bool) -> None:
        for t in conv.transforms_from_tf_message(msg):
            if static:
                self.static[t.child] = t
            else:
                self.dynamic.setdefault(t.child, {})[t.stamp_ns] = t

    def parent(self, frame: str) -> str | None:
        if frame in self.static:
            return self.static[frame].parent
        if frame in self.dynamic:
            return next(iter(self.dynamic[frame].values())).parent
        return None

    def chain(self, frame: str) -> list[str]:
        """``frame``, its parent, ... up to the root."""
        out = [frame]
        while (p := self.parent(out[-1])) is not None:
            assert p not in out, f'a loop in the tree: {out + [p]}'
            out.append(p)
        return out

    def pose_in_root(self, frame: str, stamp_ns: int) -> tuple[str, tuple[float, float, float]]:
        """(root, pose of ``frame`` in the root) at ``stamp_ns`` (dynamic: that exact stamp)."""
        pose = (0.0, 0.0, 0.0)
        for child in self.chain(frame)[:-1]:
            t = self.static.get(child) or self.dynamic[child][stamp_ns]
            assert t.z == 0.0
            pose = compose((t.x, t.y, t.yaw), pose)
        return self.chain(frame)[-1], pose


# ------------------------------------------------------------------ pure: the conversion
def test_tf_message_round_trip_and_refill():
    parents, children = ['world', 'world'], ['robot_1/odom', 'robot_2/odom']
    msg = conv.tf_message(parents, children, 1_500_000_000, [1.0, -2.0], [0.5, 3.0],
                          [0.3, -3.0])
    got = conv.transforms_from_tf_message(msg)
    assert [(t.parent, t.child, t.stamp_ns) for t in got] == \
        [('world', 'robot_1/odom', 1_500_000_000), ('world', 'robot_2/odom', 1_500_000_000)]
    assert_allclose([[t.x, t.y, t.yaw, t.z] for t in got],
                    [[1.0, 0.5, 0.3, 0.0], [-2.0, 3.0, -3.0, 0.0]], atol=1e-15)
    for t in msg.transforms:
        q = t.transform.rotation
        assert (q.x, q.y) == (0.0, 0.0) and math.isclose(q.z ** 2 + q.w ** 2, 1.0)
    conv.fill_tf_message(msg, conv.time_from_ns(2_000_000_001), np.array([4.0, 5.0]),
                         np.array([6.0, 7.0]), np.array([math.pi, -0.5]))
    got = conv.transforms_from_tf_message(deserialize_message(serialize_message(msg),
                                                              TFMessage))
    assert [(t.parent, t.child, t.stamp_ns) for t in got] == \
        [(p, c, 2_000_000_001) for p, c in zip(parents, children)], 'frames kept'
    assert_allclose([[t.x, t.y, wrap(t.yaw)] for t in got],
                    [[4.0, 6.0, math.pi], [5.0, 7.0, -0.5]], atol=1e-12)


@pytest.mark.parametrize('names', [['robot_1'], [f'robot_{i}' for i in range(1, 13)],
                                   ['a', 'bb', 'ccc', 'dddd', 'r\u00e9']])
def test_serialized_tf_is_the_serialized_message(names):
    """The simulator's in-place /tf bytes decode to the message `fill_tf_message` makes, for
    frame names of every length modulo the CDR alignment (and a non-ASCII one)."""
    parents, children = [f'{r}/odom' for r in names], [f'{r}/base_link' for r in names]
    n, zeros = len(names), [0.0] * len(names)
    cdr = conv.SerializedTF(parents, children, 0, zeros, zeros, zeros)
    msg = conv.tf_message(parents, children, 0, zeros, zeros, zeros)
    rng = np.random.default_rng(len(names))
    for ns in (0, 1, 999_999_999, 1_000_000_000, 86_400 * 10 ** 9 + 7):
        x, y, yaw = rng.normal(0.0, 5.0, (3, n))
        cdr.fill(ns, x, y, yaw)
        conv.fill_tf_message(msg, conv.time_from_ns(ns), x, y, yaw)
        assert deserialize_message(cdr.data, TFMessage) == msg, ns
        assert len(cdr.data) == len(serialize_message(msg))


def test_tf_message_refuses_mismatched_lengths():
    with pytest.raises(ValueError, match='2 parents, 1 children'):
        conv.tf_message(['world', 'world'], ['a'], 0, [0.0, 0.0], [0.0, 0.0], [0.0, 0.0])


def test_compose_matches_the_odometry_frame():
    """The test's own tree arithmetic, against lf_sim.kinematics.world_to_odom."""
    from lf_sim.kinematics import UnicycleState, world_to_odom
    origin = np.array([[1.0, 2.0, 2.5], [-3.0, 0.5, -1.0]])
    state = UnicycleState(x=[1.7, -2.0], y=[2.9, 1.5], yaw=[-2.9, 0.4])
    ox, oy, oyaw = world_to_odom(state, origin)
    for i in range(2):
        x, y, yaw = compose(tuple(origin[i]), (ox[i], oy[i], oyaw[i]))
        assert_allclose([x, y, wrap(yaw - state.yaw[i])], [state.x[i], state.y[i], 0.0],
                        atol=1e-12)


# ------------------------------------------------------------------ the tf2_msgs interface
def _built_tfmessage_json() -> Path:
    """The generated type description of the tf2_msgs/msg/TFMessage in use."""
    import tf2_msgs
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        path = Path(prefix) / 'share' / 'tf2_msgs' / 'msg' / 'TFMessage.json'
        if path.is_file():
            return path
    pytest.fail(f'no share/tf2_msgs/msg/TFMessage.json on AMENT_PREFIX_PATH ({tf2_msgs})')


def test_tf2_msgs_is_jazzys_type():
    """The stand-in (or the system package) has real tf2's definition and type hash."""
    data = json.loads(_built_tfmessage_json().read_text())
    hashes = {h['type_name']: h['hash_string'] for h in data['type_hashes']}
    assert hashes['tf2_msgs/msg/TFMessage'] == JAZZY_TFMESSAGE_HASH
    fields = data['type_description_msg']['type_description']['fields']
    assert [(f['name'], f['type']['nested_type_name']) for f in fields] == \
        [('transforms', 'geometry_msgs/msg/TransformStamped')]
    # rosbags' built-in Jazzy type store computes the same hash independently.
    from rosbags.typesys import Stores, get_typestore
    assert get_typestore(Stores.ROS2_JAZZY).hash_rihs01('tf2_msgs/msg/TFMessage') == \
        JAZZY_TFMESSAGE_HASH


# ------------------------------------------------------------------ the simulator's TF
def _type_hash(info) -> str:
    h = info.topic_type_hash
    return f'RIHS{int(h.version):02d}_' + bytes(h.value).hex()


def test_simulator_publishes_rep105_tf(ros_context, executor, tmp_path):
    """/tf_static once (latched) with every robot's world -> odom; /tf with odom -> base_link at
    every ground-truth stamp, which composed give the ground truth (within 1e-9)."""
    robots = [('robot_1', 0.2, 0.6, 2.5), ('robot_2', -0.4, 0.0, -1.0),
              ('robot_3', 0.5, -0.2, 0.0)]
    world = make_world(tmp_path, robots, path=((0.5, -0.2), (10.0, -0.2)))
    names = [r[0] for r in robots]
    sim, fake = start(ros_context, executor, world, ground_truth_rate=10.0)
    ctl = FakeControllers(fake, names, lambda n, t: (0.3, 0.4 if n == 'robot_1' else -0.2))
    statics, dynamics, gt = [], [], {n: {} for n in names}
    fake.create_subscription(TFMessage, '/tf_static', statics.append, TF_STATIC_QOS)
    fake.create_subscription(TFMessage, '/tf', dynamics.append, TF_QOS)
    for n in names:
        fake.create_subscription(
            Odometry, f'/{n}/ground_truth',
            lambda m, n=n: gt[n].__setitem__(conv.ns_from_time(m.header.stamp), m), DATA_QOS)
    assert spin_until(executor, lambda: all(len(gt[n]) >= 20 for n in names)
                      and statics and len(dynamics) >= 20, 30.0)

    assert len(statics) == 1, 'one TFMessage with every robot, once'
    tree = TfTree()
    tree.add(statics[0], static=True)
    for msg in dynamics:
        tree.add(msg, static=False)
    for n, x, y, yaw in robots:
        # (a) REP-105: world -> <r>/odom (static, the initial pose) -> <r>/base_link
        assert tree.chain(f'{n}/base_link') == [f'{n}/base_link', f'{n}/odom', WORLD]
        s = tree.static[f'{n}/odom']
        assert_allclose([s.x, s.y, s.yaw], [x, y, yaw], atol=1e-12)
    stamps = [conv.ns_from_time(m.transforms[0].header.stamp) for m in dynamics]
    assert stamps == sorted(set(stamps)), 'one /tf per stamp, in order'
    assert stamps[:3] == [0, 100_000_000, 200_000_000], 'at the ground-truth rate, from t = 0'
    for msg in dynamics:
        assert len(msg.transforms) == len(names), 'every robot in one message'
        assert [t.header.frame_id for t in msg.transforms] == [f'{n}/odom' for n in names]
    # (b) world -> odom -> base_link is the ground truth at the same stamp
    moved, both = 0, [t for t in stamps if all(t in gt[n] for n in names)]
    assert len(both) >= 15
    for stamp in both:
        for n in names:
            root, (x, y, yaw) = tree.pose_in_root(f'{n}/base_link', stamp)
            _, gx, gy, gyaw = conv.stamped_xy_yaw(gt[n][stamp])
            assert root == WORLD
            assert_allclose([x, y, wrap(yaw - gyaw)], [gx, gy, 0.0], atol=1e-9,
                            err_msg=f'{n} at {stamp} ns')
            moved += math.hypot(gx - tree.static[f'{n}/odom'].x,
                                gy - tree.static[f'{n}/odom'].y) > 0.1
    assert moved, 'the robots moved, so the check composes real odometry'
    # QoS of tf2_ros' broadcasters, and the type (hash) that tf2 expects
    for topic, durability in (('/tf', DurabilityPolicy.VOLATILE),
                              ('/tf_static', DurabilityPolicy.TRANSIENT_LOCAL)):
        (info,) = fake.get_publishers_info_by_topic(topic)
        assert info.topic_type == 'tf2_msgs/msg/TFMessage'
        assert _type_hash(info) == JAZZY_TFMESSAGE_HASH
        q = info.qos_profile
        assert (q.reliability, q.durability) == (ReliabilityPolicy.RELIABLE, durability), topic
    # the history depth is not in the discovery data: the publishers' own profiles
    assert (sim.tf_pub.qos_profile.depth, sim.tf_static_pub.qos_profile.depth) == (100, 1)


def test_tf_static_reaches_a_late_subscriber(ros_context, executor, tmp_path):
    world = make_world(tmp_path, [('robot_1', 1.0, 2.0, 0.5)], path=((1.0, 2.0), (11.0, 2.0)))
    sim, fake = start(ros_context, executor, world)
    ctl = FakeControllers(fake, ['robot_1'], lambda n, t: (0.2, 0.0))
    assert spin_until(executor, lambda: ctl.last_t('robot_1') >= 0.5, 20.0)
    late = []
    fake.create_subscription(TFMessage, '/tf_static', late.append, TF_STATIC_QOS)
    assert spin_until(executor, lambda: late, 10.0), 'transient local: kept for late joiners'
    (t,) = conv.transforms_from_tf_message(late[0])
    assert (t.parent, t.child, t.stamp_ns) == ('world', 'robot_1/odom', 0)


def test_a_resent_lockstep_tick_is_not_resent_on_tf(ros_context, executor, tmp_path):
    """tf2 refuses a transform whose stamp it has (TF_REPEATED_DATA): the lockstep re-send of
    a stalled tick repeats odometry and ground truth, not /tf."""
    world = make_world(tmp_path, [('robot_1', 0.0, 0.0, 0.0)])
    sim, fake = start(ros_context, executor, world, republish_period=0.1)
    ctl = FakeControllers(fake, ['robot_1'], lambda n, t: None)
    ctl.hold.add('robot_1')
    tf = []
    fake.create_subscription(TFMessage, '/tf', tf.append, TF_QOS)
    assert spin_until(executor, lambda: len(ctl.odom['robot_1']) >= 3, 20.0), 'no re-sends'
    assert {conv.ns_from_time(m.header.stamp) for m in ctl.odom['robot_1']} == {0}
    assert [conv.ns_from_time(m.transforms[0].header.stamp) for m in tf] == [0]


# ------------------------------------------------------------------ every marker resolves
def _stack_nodes(context, repo_root: str, tmp_path: Path) -> tuple[list, list[str]]:
    """Mocap, sensor, the controllers and the simulator of a lockstep run, as composed mode
    builds them (`lf_sim.nodes.composed`), from the run's params file."""
    from lf_nav.nodes.controller import Controller
    from lf_sim.launch_tools import leader_arguments, node_parameters, write_params
    from lf_sim.model.world import load_world
    from lf_sim.nodes.mocap import Mocap
    from lf_sim.nodes.sensor import Sensor
    from lf_sim.nodes.simulator import Simulator
    world = load_world(os.path.join(repo_root, 'worlds', 'short_corridor.yaml'))
    params = tmp_path / 'params.yaml'
    write_params(node_parameters(world, lockstep=True, physics_rate=50.0, real_time_factor=1.0,
                                 mocap_rate=None, run_dir=str(tmp_path)), str(params))
    files = ['--params-file', str(params)]
    nodes = [Mocap(context=context, cli_args=['--ros-args', *files]),
             Sensor(context=context, cli_args=['--ros-args', *files])]
    for name in world.names:
        extra = leader_arguments(world) if name == world.leader else []
        nodes.append(Controller(context=context,
                                cli_args=['--ros-args', '-r', f'__ns:=/{name}', *files, *extra]))
    nodes.append(Simulator(context=context, cli_args=['--ros-args', *files, '-p',
                                                      'exit_on_end:=false']))
    return nodes, list(world.names)


def test_every_marker_frame_resolves_to_world(ros_context, executor, repo_root, tmp_path):
    """(c) the frames of /world/markers and of each controller's /<robot>/markers all reach
    world through /tf_static and /tf, at the markers' stamps."""
    nodes, names = _stack_nodes(ros_context, repo_root, tmp_path)
    for node in nodes:
        executor.add_node(node)
    probe = rclpy.create_node('tf_probe', context=ros_context)
    executor.add_node(probe)
    tree = TfTree()
    world_markers, robot_markers = [], {n: [] for n in names}
    probe.create_subscription(TFMessage, '/tf_static', lambda m: tree.add(m, True),
                              TF_STATIC_QOS)
    probe.create_subscription(TFMessage, '/tf', lambda m: tree.add(m, False), TF_QOS)
    probe.create_subscription(MarkerArray, '/world/markers', world_markers.append, STATUS_QOS)
    for n in names:
        probe.create_subscription(MarkerArray, f'/{n}/markers', robot_markers[n].append,
                                  DATA_QOS)

    def have_all() -> bool:
        return bool(world_markers and tree.static and all(robot_markers.values())
                    and all(conv.ns_from_time(ms[-1].markers[0].header.stamp)
                            in tree.dynamic.get(f'{n}/base_link', {})
                            for n, ms in robot_markers.items()))

    assert spin_until(executor, have_all, 90.0), \
        f'world {len(world_markers)}, robots {[len(v) for v in robot_markers.values()]}, ' \
        f'static {sorted(tree.static)}, dynamic {sorted(tree.dynamic)}'
    frames = {(m.header.frame_id, conv.ns_from_time(m.header.stamp))
              for arr in [*world_markers, *(a for v in robot_markers.values() for a in v)]
              for m in arr.markers}
    assert {f for f, _ in frames} == {WORLD, *(f'{n}/base_link' for n in names)}
    for frame, stamp in sorted(frames):
        if frame == WORLD:
            continue
        if stamp not in tree.dynamic[frame]:
            continue           # a plan whose /tf has not arrived yet; the newest one is checked
        root, _ = tree.pose_in_root(frame, stamp)
        assert root == WORLD, f'{frame} at {stamp} ns resolves to {root}, not world'
