"""lf_nav.conversions: messages <-> arrays (no executor needed)."""

from __future__ import annotations

import array
import math

import numpy as np
import pytest

pytest.importorskip("rclpy")

from geometry_msgs.msg import PoseStamped  # noqa: E402
from lf_msgs.msg import LocalObservation as LocalObservationMsg  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from std_msgs.msg import Header  # noqa: E402
from visualization_msgs.msg import Marker  # noqa: E402

from lf_nav import conversions as conv  # noqa: E402
from lf_nav.core import LocalObservation, compute_input, params_from_mapping  # noqa: E402

FRAME = "robot_3/base_link"


def _obs() -> LocalObservation:
    return LocalObservation(robots=np.array([[0.5, 0.1], [-0.4, 0.6], [1.5, 0.0]]),
                            obstacle_points=np.array([[0.3, -0.4]]),
                            obstacle_circles=np.array([[0.2, -0.6, 0.1]]))


def test_observation_round_trip() -> None:
    obs = _obs()
    msg = conv.observation_msg(obs, 1_500_000_000, FRAME)
    assert isinstance(msg.robot_x, array.array)
    assert msg.header.stamp.sec == 1 and msg.header.stamp.nanosec == 500_000_000
    back = conv.observation_from_msg(msg, FRAME)
    np.testing.assert_array_equal(back.robots, obs.robots)
    np.testing.assert_array_equal(back.obstacle_points, obs.obstacle_points)
    np.testing.assert_array_equal(back.obstacle_circles, obs.obstacle_circles)
    assert back.robots.dtype == np.float64 and back.robots.shape == (3, 2)


def test_empty_observation_has_the_core_shapes() -> None:
    back = conv.observation_from_msg(LocalObservationMsg(), None)
    assert back.robots.shape == (0, 2) and back.obstacle_points.shape == (0, 2)
    assert back.obstacle_circles.shape == (0, 3)


@pytest.mark.parametrize("field, values, reason", [
    ("robot_y", [0.1], "different lengths"),
    ("obstacle_x", [0.1, 0.2], "different lengths"),
    ("circle_r", [], "different lengths"),
    ("robot_x", [math.nan, 0.0, 1.0], "NaN"),
    ("obstacle_y", [math.inf], "NaN/inf"),
    ("circle_r", [-0.1], "radius"),
])
def test_malformed_observation_is_rejected_with_a_reason(field, values, reason) -> None:
    msg = conv.observation_msg(_obs(), 0, FRAME)
    setattr(msg, field, values)
    with pytest.raises(conv.ObservationError, match=reason):
        conv.observation_from_msg(msg, FRAME)


def test_wrong_frame_and_robot_at_origin_are_rejected() -> None:
    msg = conv.observation_msg(_obs(), 0, FRAME)
    with pytest.raises(conv.ObservationError, match="frame_id"):
        conv.observation_from_msg(msg, "robot_4/base_link")
    msg.robot_x[0], msg.robot_y[0] = 0.0, 0.0
    with pytest.raises(conv.ObservationError, match="origin"):
        conv.observation_from_msg(msg, FRAME)


def test_control_state_and_markers() -> None:
    obs = _obs()
    result = compute_input(obs, params_from_mapping({}))
    header = Header(frame_id=FRAME)
    header.stamp.sec = 7
    msg = conv.control_state_msg(result, obs, header)
    assert (msg.u.x, msg.u.y) == (result.u[0], result.u[1])
    assert (msg.v.x, msg.v.y) == (result.v[0], result.v[1])
    assert msg.u_bar == result.bounds["u_bar"] and msg.u_bar_col == result.bounds["u_bar_col"]
    n = int(result.neighbors.sum())
    assert n == 2, "the robot at 1.5 m is beyond d_n = 1"
    assert len(msg.neighbor_x) == len(msg.neighbor_y) == len(msg.preserved) == n
    np.testing.assert_array_equal(np.column_stack([msg.neighbor_x, msg.neighbor_y]),
                                  obs.robots[result.neighbors])
    assert msg.header.stamp.sec == 7 and msg.header.frame_id == FRAME

    markers = conv.markers_msg(result, obs, 2.0, header, ns="robot_3").markers
    assert [m.type for m in markers] == [Marker.LINE_STRIP, Marker.LINE_LIST, Marker.LINE_LIST,
                                         Marker.ARROW]
    radii = [math.hypot(p.x, p.y) for p in markers[0].points]
    np.testing.assert_allclose(radii, 2.0)
    preserved = int((result.neighbors & result.sigma).sum())
    assert len(markers[1].points) == 2 * preserved
    assert len(markers[2].points) == 2 * (n - preserved)
    assert markers[1].color != markers[2].color
    assert (markers[3].points[1].x, markers[3].points[1].y) == (result.u[0], result.u[1])


def test_pose_conversions() -> None:
    odom = Odometry()
    odom.header.stamp.sec, odom.header.stamp.nanosec = 2, 10
    odom.pose.pose.position.x, odom.pose.pose.position.y = 1.0, -2.0
    yaw = 2.5
    odom.pose.pose.orientation.z, odom.pose.pose.orientation.w = math.sin(yaw / 2), \
        math.cos(yaw / 2)
    odom.twist.twist.linear.x, odom.twist.twist.angular.z = 0.2, -0.3
    pose = conv.pose_from_odometry(odom)
    assert pose.stamp_ns == 2_000_000_010
    np.testing.assert_array_equal(pose.xy, [1.0, -2.0])
    assert pose.yaw == pytest.approx(yaw) and (pose.v, pose.w) == (0.2, -0.3)
    assert pose.is_finite()
    ps = PoseStamped()
    ps.pose.orientation.z, ps.pose.orientation.w = math.sin(-1.0), math.cos(-1.0)
    ps.pose.position.x = math.nan
    p2 = conv.pose_from_pose_stamped(ps)
    assert p2.yaw == pytest.approx(-2.0) and not p2.is_finite()


def test_twist_and_time() -> None:
    t = conv.twist_msg(0.1, -0.2)
    assert (t.linear.x, t.angular.z, t.linear.y, t.angular.x) == (0.1, -0.2, 0.0, 0.0)
    assert conv.ns_from_time(conv.time_from_ns(12_345_678_901)) == 12_345_678_901


def test_yaw_of_quaternion() -> None:
    """One quaternion-to-yaw for rclpy messages and the bag tools' decoded ones (duck-typed)."""
    from types import SimpleNamespace
    for yaw in (-3.0, -1.0, 0.0, 0.4, 2.9):
        q = SimpleNamespace(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))
        assert conv.yaw_from_quaternion(q) == pytest.approx(yaw)
        assert conv.yaw_from_quaternion(conv.yaw_to_quaternion(yaw)) == pytest.approx(yaw)


def test_stamped_xy_yaw_and_the_writers_agree() -> None:
    """Odometry and PoseStamped writers and the one reader of both round-trip exactly."""
    odom = conv.odometry_msg(3_000_000_007, "world", "r/base_link", 1.5, -0.25, 2.0, 0.1, -0.2)
    assert (odom.header.frame_id, odom.child_frame_id) == ("world", "r/base_link")
    ns, x, y, yaw = conv.stamped_xy_yaw(odom)
    assert (ns, x, y) == (3_000_000_007, 1.5, -0.25) and yaw == pytest.approx(2.0)
    assert conv.twist_to_command(conv.twist_msg(0.3, -0.4)) == (0.3, -0.4)
    conv.fill_odometry(odom, conv.time_from_ns(5), 0.5, 0.75, -1.0, 0.0, 0.0)
    assert conv.stamped_xy_yaw(odom)[:3] == (5, 0.5, 0.75)
    ps = conv.pose_stamped_msg(9, "world", 2.0, 3.0, 0.5)
    ns, x, y, yaw = conv.stamped_xy_yaw(ps)
    assert (ns, x, y) == (9, 2.0, 3.0) and yaw == pytest.approx(0.5)
    assert conv.seconds_from_time(conv.time_from_ns(2_500_000_000)) == 2.5
    assert conv.ns_from_time(conv.clock_msg(7_000_000_001).clock) == 7_000_000_001


@pytest.mark.parametrize("names", [["robot_1"], [f"robot_{i}" for i in range(1, 8)],
                                   [f"robot_{i}" for i in range(1, 51)],
                                   ["a", "bb", "ccc", "dddd", "eeeee", "r\u00e9",
                                    "\u00e9\u00e9\u00e9"]])
def test_serialized_odometry_is_the_filled_message(names) -> None:
    """Each robot's in-place Odometry bytes decode to exactly the message `fill_odometry`
    makes (bit for bit, covariances included), for frame names of every length modulo the CDR
    alignment (and non-ASCII ones), negative and large values and stamps."""
    for frames in ([f"{r}/odom" for r in names], [conv.WORLD_FRAME] * len(names)):
        children = [f"{r}/base_link" for r in names]
        cdr = conv.SerializedOdometry(frames, children)
        msgs = [conv.odometry_msg(0, f, c, 0, 0, 0, 0, 0) for f, c in zip(frames, children)]
        n = len(names)
        assert len(cdr) == n
        rng = np.random.default_rng(n)
        for ns in (0, 1, 999_999_999, 1_000_000_000, 86_400 * 10 ** 9 + 7):
            x, y, yaw, v, w = rng.normal(0.0, 5.0, (5, n)) * np.array([[1.0], [1e3], [1.0],
                                                                       [-1.0], [1e-9]])
            cdr.fill(ns, x, y, yaw, v, w)
            for i, msg in enumerate(msgs):
                conv.fill_odometry(msg, conv.time_from_ns(ns), x[i], y[i], yaw[i], v[i], w[i])
                data = cdr.serialized(i)
                assert isinstance(data, bytes)            # Publisher.publish takes bytes
                got = deserialize_message(data, Odometry)
                assert got == msg, (ns, i)
                q = got.pose.pose.orientation             # == on floats: the same bits
                assert (q.z, q.w) == (msg.pose.pose.orientation.z,
                                      msg.pose.pose.orientation.w)
                assert len(data) == len(serialize_message(msg))
        again = conv.SerializedOdometry(frames, children)
        again.fill(ns, x, y, yaw, v, w)
        assert [again.serialized(i) for i in range(n)] == \
            [cdr.serialized(i) for i in range(n)], "padding zeroed: deterministic bytes"


def test_serialized_odometry_refuses_an_unexpected_layout(monkeypatch) -> None:
    """A size the layout does not predict, or offsets that do not decode back, raise."""
    with pytest.raises(ValueError, match="2 frame ids, 1 child"):
        conv.SerializedOdometry(["world", "world"], ["a/base_link"])
    monkeypatch.setattr(conv.SerializedOdometry, "_V", 44)
    with pytest.raises(RuntimeError, match="offsets do not match"):
        conv.SerializedOdometry(["world"], ["a/base_link"])
    monkeypatch.undo()
    monkeypatch.setattr(conv, "serialize_message", lambda m: serialize_message(m) + b"\0")
    with pytest.raises(RuntimeError, match="unexpected serialization of Odometry"):
        conv.SerializedOdometry(["world"], ["a/base_link"])
    with pytest.raises(RuntimeError, match="unexpected serialization of TFMessage"):
        conv.SerializedTF(["world"], ["a/odom"], 0, [0.0], [0.0], [0.0])
