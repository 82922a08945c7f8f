"""The hardware-facing inputs and outputs of the nodes, in-process over DDS (docs/HARDWARE.md).

- an incompatible-QoS publisher on any lf input is logged once, naming topic and policies
  (`lf_nav.ros_toolkit.make_subscription`, `QosWatch`);
- the sensor's and the leader's ``pose_topic`` template and ``pose_qos`` (vrpn_mocap publishes
  best effort on ``/vrpn_mocap/<robot>/pose``), refused with the parameter named when bad;
- the controller's ``cmd_vel`` remapped to the Kobuki's ``commands/velocity``, and
  ``twist_stamped``: the same commands as Twist (rotate, drive, zero on a rejection), stamped
  with the odometry.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from geometry_msgs.msg import PoseStamped, Twist, TwistStamped  # noqa: E402
from lf_msgs.msg import LocalObservation as LocalObservationMsg  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rcl_interfaces.msg import Log  # noqa: E402
from rclpy.logging import LoggingSeverity  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import qos_profile_sensor_data  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from lf_nav import conversions as conv  # noqa: E402
from lf_nav.core import LocalObservation  # noqa: E402
from lf_nav.core.params import ParameterError  # noqa: E402
from lf_nav.nodes.controller import Controller  # noqa: E402
from lf_nav.ros_toolkit import DATA_QOS, make_publisher, make_subscription  # noqa: E402
from lf_sim.model.world import dump_world  # noqa: E402
from lf_sim.nodes.sensor import Sensor  # noqa: E402
from ros_helpers import spin_until  # noqa: E402
from test_node_controller import DT, NEIGHBOUR, Base  # noqa: E402

NS = "robot_0"
FRAME = f"{NS}/base_link"
VRPN = "/vrpn_mocap/{robot}/pose"


#: Destroy the test's nodes before its context goes (tests/conftest.py).
pytestmark = pytest.mark.usefixtures("destroy_nodes")


def _rosout(node) -> list:
    logs: list = []
    node.create_subscription(Log, "/rosout", logs.append, 100)
    return logs


# ------------------------------------------------------------------ incompatible QoS
def test_best_effort_publisher_on_a_reliable_input_is_logged_once(ros_context, executor):
    listener = rclpy.create_node("listener", context=ros_context)
    listener.get_logger().set_level(LoggingSeverity.DEBUG)   # to see the second event too
    make_subscription(listener, String, "/probe", lambda m: None)        # reliable (DATA_QOS)
    peer = rclpy.create_node("peer", context=ros_context)
    logs = _rosout(peer)
    executor.add_node(listener)
    executor.add_node(peer)
    assert spin_until(executor, lambda: listener.count_subscribers("/rosout") >= 1
                      and peer.count_publishers("/rosout") >= 2, 10.0)

    def lines(level=None):
        return [m for m in logs if m.name == "listener" and "incompatible QoS" in m.msg
                and (level is None or m.level == level)]
    first = peer.create_publisher(String, "/probe", qos_profile_sensor_data)
    assert spin_until(executor, lambda: lines(), 10.0), "the incompatible publisher was silent"
    second = peer.create_publisher(String, "/probe", qos_profile_sensor_data)
    assert spin_until(executor, lambda: len(lines()) >= 2, 10.0), "second event not handled"
    errors = lines(Log.ERROR)
    assert len(errors) == 1, [m.msg for m in errors]
    text = errors[0].msg
    assert "/probe" in text and "reliability best_effort" in text and "requests reliable" \
        in text, text
    assert lines()[1].level == Log.DEBUG
    assert first and second


def test_a_reliable_subscriber_of_a_best_effort_lf_publisher_is_logged_once(ros_context,
                                                                          executor):
    talker = rclpy.create_node("talker", context=ros_context)
    make_publisher(talker, String, "/probe_pub", qos_profile_sensor_data)
    peer = rclpy.create_node("peer", context=ros_context)
    logs = _rosout(peer)
    executor.add_node(talker)
    executor.add_node(peer)
    assert spin_until(executor, lambda: talker.count_subscribers("/rosout") >= 1, 10.0)
    peer.create_subscription(String, "/probe_pub", lambda m: None, DATA_QOS)
    peer.create_subscription(String, "/probe_pub", lambda m: None, DATA_QOS)

    def lines():
        return [m for m in logs if m.name == "talker" and "incompatible QoS" in m.msg]
    assert spin_until(executor, lambda: lines(), 10.0), "the incompatible subscriber was silent"
    spin_until(executor, lambda: len(lines()) > 1, 2.5)      # two watch periods
    assert len(lines()) == 1, [m.msg for m in lines()]
    text = lines()[0].msg
    assert ("this publisher offers reliability best_effort" in text
            and "the subscriber (node /peer) requests reliable" in text), text


# ------------------------------------------------------------------ sensor
@pytest.fixture
def world_file(tmp_path):
    p = tmp_path / "world.yaml"
    dump_world({"name": "t", "params": "simulation",
                "robots": [{"name": "robot_1", "x": 0.0, "y": 0.0, "yaw": 0.0},
                           {"name": "robot_2", "x": 0.6, "y": 0.0, "yaw": 0.0}],
                "leader": "robot_2", "path": [[0.6, 0.0], [5.0, 0.0]],
                "finish": {"arc_length": 4.0}, "max_steps": 1000}, p)
    return str(p)


def _sensor_rig(ros_context, executor, world_file, **params):
    overrides = [Parameter("world_file", value=world_file)]
    overrides += [Parameter(k, value=v) for k, v in params.items()]
    sensor = Sensor(context=ros_context, parameter_overrides=overrides)
    fake = rclpy.create_node("fake_vrpn", context=ros_context)
    logs = _rosout(fake)
    pubs = {n: fake.create_publisher(PoseStamped, f"/vrpn_mocap/{n}/pose",
                                     qos_profile_sensor_data) for n in ("robot_1", "robot_2")}
    obs: list = []
    fake.create_subscription(LocalObservationMsg, "/robot_1/observation", obs.append, 10)
    executor.add_node(sensor)
    executor.add_node(fake)
    return sensor, fake, pubs, obs, logs


def _publish_frame(pubs, ns):
    for n, pub in pubs.items():
        pub.publish(conv.pose_stamped_msg(ns, "world", 0.0 if n == "robot_1" else 0.6, 0.0, 0.0))


def test_sensor_takes_vrpn_poses_with_sensor_data_qos(ros_context, executor, world_file):
    sensor, fake, pubs, obs, _ = _sensor_rig(ros_context, executor, world_file,
                                             pose_topic=VRPN, pose_qos="sensor_data")
    assert sensor.pose_topics == ["/vrpn_mocap/robot_1/pose", "/vrpn_mocap/robot_2/pose"]
    assert spin_until(executor, lambda: all(p.get_subscription_count() >= 1
                                            for p in pubs.values()), 10.0)
    k = [0]

    def seen() -> bool:      # best effort: publish frames until one gets through
        k[0] += 1
        _publish_frame(pubs, k[0] * 50_000_000)
        return bool(obs)
    assert spin_until(executor, seen, 10.0, step_s=0.05)
    np.testing.assert_allclose([obs[0].robot_x[0], obs[0].robot_y[0]], [0.6, 0.0], atol=1e-12)


def test_sensor_reliable_against_vrpn_says_which_parameter_to_set(ros_context, executor,
                                                                  world_file):
    sensor, fake, pubs, obs, logs = _sensor_rig(ros_context, executor, world_file,
                                                pose_topic=VRPN)
    assert spin_until(executor, lambda: any(
        m.name == "sensor" and "incompatible QoS on /vrpn_mocap/robot_1/pose" in m.msg
        for m in logs), 10.0)
    line = next(m.msg for m in logs if m.name == "sensor" and "robot_1" in m.msg)
    assert "pose_qos: sensor_data" in line, line
    _publish_frame(pubs, 0)
    spin_until(executor, lambda: bool(obs), 0.5)
    assert not obs, "no pose can reach a reliable subscription from a best-effort publisher"


@pytest.mark.parametrize("params, name", [
    ({"pose_topic": "/vrpn_mocap/pose"}, "pose_topic"),           # no {robot}
    ({"pose_topic": "vrpn_mocap/{robot}/pose"}, "pose_topic"),    # relative
    ({"pose_topic": "/vrpn mocap/{robot}/pose"}, "pose_topic"),   # not a topic name
    ({"pose_topic": "/mocap/{robot}//pose"}, "pose_topic"),
    ({"pose_qos": "best_effort"}, "pose_qos"),
])
def test_sensor_refuses_a_bad_pose_input(ros_context, world_file, params, name):
    overrides = [Parameter("world_file", value=world_file)]
    overrides += [Parameter(k, value=v) for k, v in params.items()]
    with pytest.raises(ParameterError, match=f"parameter '{name}'"):
        Sensor(context=ros_context, parameter_overrides=overrides)


# ------------------------------------------------------------------ controller
class Rig:
    """One controller (namespace /robot_0) and a peer that plays odometry and sensor and
    records what arrives on ``cmd_topic`` as ``cmd_type``."""

    def __init__(self, context, executor, cmd_topic="cmd_vel", cmd_type=Twist, cli_args=(),
                 **overrides) -> None:
        params = [Parameter(k, value=v) for k, v in overrides.items()]
        self.controller = Controller(context=context, namespace=NS, parameter_overrides=params,
                                     cli_args=["--ros-args", *cli_args] if cli_args else None)
        self.node = rclpy.create_node("peer", namespace=NS, context=context)
        self.executor = executor
        executor.add_node(self.controller)
        executor.add_node(self.node)
        self.cmds: list = []
        self.node.create_subscription(cmd_type, cmd_topic, self.cmds.append, DATA_QOS)
        self.odom_pub = self.node.create_publisher(Odometry, "odom", DATA_QOS)
        self.obs_pub = self.node.create_publisher(LocalObservationMsg, "observation", DATA_QOS)
        assert spin_until(executor, lambda: self.odom_pub.get_subscription_count() >= 1
                          and self.obs_pub.get_subscription_count() >= 1
                          and self.node.count_publishers(cmd_topic) >= 1, 10.0), \
            f"the controller's {cmd_topic} did not connect"

    def obs(self, t: float, msg: LocalObservationMsg | None = None) -> None:
        """Publish an observation and wait until the controller has taken it (kept or
        rejected), so that every run sees the same order of inputs."""
        c, ns = self.controller, int(round(t * 1e9))
        rejected = sum(c.rejected.values())
        self.obs_pub.publish(msg or conv.observation_msg(
            LocalObservation(robots=NEIGHBOUR), ns, FRAME))
        assert spin_until(self.executor, lambda: sum(c.rejected.values()) > rejected or (
            bool(c._obs) and c._obs[-1].stamp_ns == ns), 5.0)

    def odom(self, t: float, base: Base):
        msg = conv.odometry_msg(int(round(t * 1e9)), f"{NS}/odom", FRAME, base.xy[0],
                                base.xy[1], base.yaw, base.v, base.w)
        n = len(self.cmds)
        self.odom_pub.publish(msg)
        assert spin_until(self.executor, lambda: len(self.cmds) > n, 5.0), f"no cmd at {t}"
        return self.cmds[-1]


def _twist(cmd) -> Twist:
    return cmd.twist if isinstance(cmd, TwistStamped) else cmd


def _drive(rig: Rig, ticks: int, t0: float = 100.0) -> list[tuple[float, float]]:
    base, out = Base(), []
    for k in range(ticks):
        rig.obs(t0 + k * DT)
        cmd = rig.odom(t0 + k * DT, base)
        out.append((_twist(cmd).linear.x, _twist(cmd).angular.z))
        base.tick(_twist(cmd))
    return out


def test_cmd_vel_remaps_to_the_kobuki_topic(ros_context, executor):
    rig = Rig(ros_context, executor, cmd_topic="commands/velocity",
              cli_args=["-r", "cmd_vel:=commands/velocity"], T=1.0)
    topics = {t for t, _ in rig.node.get_publisher_names_and_types_by_node("controller",
                                                                          f"/{NS}")}
    assert f"/{NS}/commands/velocity" in topics and f"/{NS}/cmd_vel" not in topics, topics
    assert rig.controller.count_subscribers(f"/{NS}/commands/velocity") >= 1
    assert any(c != (0.0, 0.0) for c in _drive(rig, 10)), "the robot was never commanded"


def test_twist_stamped_gives_the_same_commands_stamped_with_the_odometry(ros_context,
                                                                        executor):
    plain = Rig(ros_context, executor, T=1.0, command_latency=0.0)
    expected = _drive(plain, 25)
    for node in (plain.controller, plain.node):
        executor.remove_node(node)
        node.destroy_node()
    rig = Rig(ros_context, executor, cmd_type=TwistStamped, T=1.0, command_latency=0.0,
              twist_stamped=True)
    got = _drive(rig, 25)
    assert got == expected and any(c != (0.0, 0.0) for c in got), (got, expected)
    for k, cmd in enumerate(rig.cmds):
        assert cmd.header.frame_id == FRAME
        assert conv.ns_from_time(cmd.header.stamp) == int(round((100.0 + k * DT) * 1e9))


def test_twist_stamped_zero_at_once_on_a_rejection(ros_context, executor):
    """A malformed observation mid-drive: a zero TwistStamped at once, before the next odom,
    stamped with the newest odometry."""
    rig = Rig(ros_context, executor, cmd_type=TwistStamped, T=1.0, command_latency=0.0,
              twist_stamped=True)
    base, t = Base(), 100.0
    for k in range(50):
        t = 100.0 + k * DT
        rig.obs(t)
        cmd = rig.odom(t, base)
        base.tick(cmd.twist)
        if cmd.twist.linear.x != 0.0 or cmd.twist.angular.z != 0.0:
            break
    else:
        pytest.fail("the follower never started to move")
    n = len(rig.cmds)
    bad = conv.observation_msg(LocalObservation(robots=NEIGHBOUR), int(round(t * 1e9)), FRAME)
    bad.robot_x[0] = math.nan
    rig.obs(t, bad)
    assert spin_until(executor, lambda: len(rig.cmds) > n, 5.0), "no zero command at once"
    zero = rig.cmds[n]
    assert (zero.twist.linear.x, zero.twist.angular.z) == (0.0, 0.0)
    assert conv.ns_from_time(zero.header.stamp) == int(round(t * 1e9))


def test_leader_takes_its_pose_from_the_template_with_sensor_data_qos(ros_context, executor):
    rig = Rig(ros_context, executor, T=1.0, role="leader", path=[0.0, 0.0, 5.0, 0.0],
              pose_topic=VRPN, pose_qos="sensor_data")
    assert rig.controller.mocap_topic == f"/vrpn_mocap/{NS}/pose"
    pub = rig.node.create_publisher(PoseStamped, f"/vrpn_mocap/{NS}/pose",
                                    qos_profile_sensor_data)
    assert spin_until(executor, lambda: pub.get_subscription_count() >= 1, 10.0)

    def arrived() -> bool:
        pub.publish(conv.pose_stamped_msg(0, "world", 0.0, 0.0, 0.0))
        return bool(rig.controller._mocap)
    assert spin_until(executor, arrived, 10.0, step_s=0.05)


def test_a_remap_of_mocap_pose_wins_over_the_template(ros_context, executor):
    rig = Rig(ros_context, executor, T=1.0, role="leader", path=[0.0, 0.0, 5.0, 0.0],
              pose_topic=VRPN, cli_args=["-r", "mocap_pose:=/elsewhere/pose"])
    assert rig.controller.mocap_topic == "mocap_pose"
    assert spin_until(executor, lambda: rig.node.count_subscribers("/elsewhere/pose") >= 1,
                      10.0)


@pytest.mark.parametrize("params, name", [
    ({"pose_topic": "/vrpn_mocap/pose"}, "pose_topic"),
    ({"pose_topic": "/vrpn_mocap/{robot}/pose/"}, "pose_topic"),
    ({"pose_qos": "fast"}, "pose_qos"),
])
def test_controller_refuses_a_bad_pose_input(ros_context, params, name):
    overrides = [Parameter(k, value=v) for k, v in
                 {"role": "leader", "path": [0.0, 0.0, 5.0, 0.0], **params}.items()]
    with pytest.raises(ParameterError, match=f"parameter '{name}'"):
        Controller(context=ros_context, namespace=NS, parameter_overrides=overrides)
