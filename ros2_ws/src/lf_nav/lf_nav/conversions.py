"""Messages <-> arrays: the one module where ROS messages meet numpy, for every lf node and the
bag tools (the model is ``sensor_msgs_py/point_cloud2.py``).

Time is carried as integer nanoseconds of sim time, so "t is a multiple of the period" is an
exact integer test. Planar poses are (x [m], y [m], yaw [rad]) in the frame named by the message;
readers are duck-typed, so they take rclpy messages and the bag tools' decoded ones alike. Array
fields of messages arrive as ``array.array('d')``; they are read with `numpy.asarray`.
"""

from __future__ import annotations

import array
import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import (Point, PoseStamped, Quaternion, TransformStamped, Twist,
                               TwistStamped, Vector3)
from lf_msgs.msg import ControlState as ControlStateMsg
from lf_msgs.msg import LocalObservation as LocalObservationMsg
from nav_msgs.msg import Odometry
from numpy.typing import NDArray
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from std_msgs.msg import ColorRGBA, Header
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import Marker, MarkerArray

from lf_nav.core.controller import ControlResult
from lf_nav.core.observation import LocalObservation

__all__ = [
    "ObservationError", "Pose2D", "ns_from_time", "time_from_ns", "seconds_from_time",
    "clock_msg", "yaw_to_quaternion", "yaw_from_quaternion", "stamped_xy_yaw",
    "pose_from_odometry", "pose_from_pose_stamped", "odometry_msg", "fill_odometry",
    "pose_stamped_msg", "twist_msg", "twist_stamped_msg", "twist_to_command",
    "observation_from_msg", "observation_msg", "control_state_msg", "markers_msg",
    "WORLD_FRAME", "RANGE_TOLERANCE", "stamp_problem", "pose_problem", "twist_problem",
    "world_markers_msg", "tf_message", "fill_tf_message", "transforms_from_tf_message",
    "PlanarTransform", "SerializedTF", "SerializedOdometry",
]

_NS = 1_000_000_000

#: The frame of mocap poses and ground truth.
WORLD_FRAME = "world"
#: How far beyond the sensing range d_s an observed coordinate may lie [m] (rounding of the
#: sensor's body-frame transform; docs/ROS_STACK.md "Input rules").
RANGE_TOLERANCE = 1e-6

#: Marker colours (RGBA): preserved link, deactivated link, sensing range, u_i.
COLOR_PRESERVED = (0.1, 0.8, 0.1, 1.0)
COLOR_DEACTIVATED = (0.9, 0.2, 0.2, 0.6)
COLOR_RANGE = (0.3, 0.5, 1.0, 0.5)
COLOR_INPUT = (1.0, 0.8, 0.0, 1.0)
_CIRCLE_POINTS = 72


class ObservationError(ValueError):
    """A LocalObservation message that must not be used; ``reason`` says why."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


@dataclass(frozen=True)
class Pose2D:
    """A planar pose and (optionally) its body-frame velocity.

    Attributes
    ----------
    stamp_ns : int
        Header stamp [ns; sim time].
    xy : NDArray[np.float64], shape (2,)
        Position [m; the message's frame].
    yaw : float
        Heading [rad; the message's frame].
    v, w : float
        Forward speed [m/s] and yaw rate [rad/s] (body frame); 0 for a PoseStamped.
    """

    stamp_ns: int
    xy: NDArray[np.float64]
    yaw: float
    v: float = 0.0
    w: float = 0.0

    def is_finite(self) -> bool:
        """Return True when every component is finite."""
        return bool(np.isfinite(self.xy).all() and math.isfinite(self.yaw)
                    and math.isfinite(self.v) and math.isfinite(self.w))


def ns_from_time(stamp: Time) -> int:
    """Return a builtin_interfaces/Time as integer nanoseconds."""
    return int(stamp.sec) * _NS + int(stamp.nanosec)


def time_from_ns(ns: int) -> Time:
    """Return integer nanoseconds as builtin_interfaces/Time."""
    sec, nanosec = divmod(int(ns), _NS)
    return Time(sec=sec, nanosec=nanosec)


def seconds_from_time(stamp: Time) -> float:
    """Return a builtin_interfaces/Time as float seconds, sec + nanosec 1e-9 (the bag tools)."""
    return stamp.sec + stamp.nanosec * 1e-9


def clock_msg(ns: int) -> Clock:
    """Return a rosgraph_msgs/Clock at ``ns`` nanoseconds."""
    return Clock(clock=time_from_ns(ns))


def _column(values: Sequence[float]) -> NDArray[np.float64]:
    return np.asarray(values, dtype=np.float64).reshape(-1)


def _stack(name: str, *columns: Sequence[float]) -> NDArray[np.float64]:
    cols = [_column(c) for c in columns]
    if len({c.size for c in cols}) != 1:
        raise ObservationError(f"malformed: {name} arrays have different lengths "
                               f"{[c.size for c in cols]}")
    out = np.column_stack(cols) if cols[0].size else np.zeros((0, len(cols)))
    if not np.isfinite(out).all():
        raise ObservationError(f"non-finite (NaN/inf) value in {name}")
    return out


def observation_from_msg(msg: LocalObservationMsg, expected_frame: str | None = None,
                         max_range: float | None = None) -> LocalObservation:
    """Return the core observation of a LocalObservation message.

    Parameters
    ----------
    msg : lf_msgs.msg.LocalObservation
        The message [m; body frame of robot i].
    expected_frame : str, optional
        Required ``header.frame_id`` (``"<robot>/base_link"``); None skips the check.
    max_range : float, optional
        The sensing range d_s [m]: a robot or obstacle point farther than d_s +
        `RANGE_TOLERANCE`, or a circle whose nearest boundary point is, cannot have been
        sensed; None skips the check.

    Returns
    -------
    LocalObservation
        robots (n, 2), obstacle_points (p, 2), obstacle_circles (c, 3) [m; body frame].

    Raises
    ------
    ObservationError
        Wrong frame, arrays of different lengths, NaN/inf, a robot at the origin, a circle
        radius <= 0 or a coordinate beyond ``max_range``; ``reason`` names the field and rule.
    """
    if expected_frame is not None and msg.header.frame_id != expected_frame:
        raise ObservationError(f"malformed: frame_id {msg.header.frame_id!r}, expected "
                               f"{expected_frame!r}")
    robots = _stack("robot_x/robot_y", msg.robot_x, msg.robot_y)
    points = _stack("obstacle_x/obstacle_y", msg.obstacle_x, msg.obstacle_y)
    circles = _stack("circle_x/circle_y/circle_r", msg.circle_x, msg.circle_y, msg.circle_r)
    if robots.size and np.any(np.all(robots == 0.0, axis=1)):
        raise ObservationError("malformed: a robot at the origin (x_ji = 0)")
    if circles.size and np.any(circles[:, 2] <= 0.0):
        raise ObservationError("malformed: circle radius <= 0")
    if max_range is not None:
        limit = max_range + RANGE_TOLERANCE
        for name, dist in (("robot_x/robot_y", np.hypot(robots[:, 0], robots[:, 1])),
                           ("obstacle_x/obstacle_y", np.hypot(points[:, 0], points[:, 1])),
                           ("circle_x/circle_y/circle_r",
                            np.hypot(circles[:, 0], circles[:, 1]) - circles[:, 2])):
            if dist.size and dist.max() > limit:
                raise ObservationError(f"malformed: {name} at {dist.max():.6g} m, beyond the "
                                       f"sensing range d_s = {max_range:g} m (+ "
                                       f"{RANGE_TOLERANCE:g} m)")
    return LocalObservation(robots=robots, obstacle_points=points, obstacle_circles=circles)


def _doubles(values: NDArray[np.float64]) -> array.array:
    return array.array("d", np.ascontiguousarray(values, dtype=np.float64).tobytes())


def observation_msg(obs: LocalObservation, ns: int, frame_id: str) -> LocalObservationMsg:
    """Return the lf_msgs/LocalObservation of a core observation.

    Parameters
    ----------
    obs : LocalObservation
        Robot i's view [m; body frame of robot i].
    ns : int
        Stamp: when the poses behind it were measured [ns of sim time].
    frame_id : str
        ``<robot>/base_link``.
    """
    msg = LocalObservationMsg()
    msg.header.stamp = time_from_ns(ns)
    msg.header.frame_id = frame_id
    r = np.asarray(obs.robots, dtype=np.float64).reshape(-1, 2)
    o = np.asarray(obs.obstacle_points, dtype=np.float64).reshape(-1, 2)
    c = np.asarray(obs.obstacle_circles, dtype=np.float64).reshape(-1, 3)
    msg.robot_x, msg.robot_y = _doubles(r[:, 0]), _doubles(r[:, 1])
    msg.obstacle_x, msg.obstacle_y = _doubles(o[:, 0]), _doubles(o[:, 1])
    msg.circle_x, msg.circle_y, msg.circle_r = _doubles(c[:, 0]), _doubles(c[:, 1]), \
        _doubles(c[:, 2])
    return msg


def _vector3(xy: NDArray[np.float64]) -> Vector3:
    return Vector3(x=float(xy[0]), y=float(xy[1]), z=0.0)


def control_state_msg(result: ControlResult, obs: LocalObservation, header: Header, *,
                      driven: bool = True, response: float = 0.0, held_periods: int = 0,
                      late_commands: int = 0) -> ControlStateMsg:
    """Return the ControlState of one plan.

    Parameters
    ----------
    result : ControlResult
        From `compute_input` [m; body frame at plan time].
    obs : LocalObservation
        The observation `result` was computed from (its rows index ``result.neighbors``).
    header : std_msgs.msg.Header
        Stamp of the observation, frame ``"<robot>/base_link"``.
    driven, response, held_periods, late_commands
        The latency budget's record (ControlState.msg): whether the plan was driven, its
        response [s; sim time], and the controller's totals so far.

    Returns
    -------
    lf_msgs.msg.ControlState
        u, v, the bounds of (49) (+inf where a bound does not apply), the neighbours N_i and
        whether each link is preserved (sigma_ij = 1), and the latency record.
    """
    msg = ControlStateMsg()
    msg.header = header
    msg.driven, msg.response = bool(driven), float(response)
    msg.held_periods, msg.late_commands = int(held_periods), int(late_commands)
    msg.u, msg.v = _vector3(result.u), _vector3(result.v)
    for key in ("u_bar", "u_bar_con1", "u_bar_con2", "u_bar_col", "u_bar_obs", "u_bar_los"):
        setattr(msg, key, float(result.bounds.get(key, math.inf)))
    robots = np.asarray(obs.robots, dtype=np.float64).reshape(-1, 2)
    mask = np.asarray(result.neighbors, dtype=bool)
    msg.neighbor_x, msg.neighbor_y = _doubles(robots[mask, 0]), _doubles(robots[mask, 1])
    msg.preserved = [bool(s) for s in np.asarray(result.sigma, dtype=bool)[mask]]
    return msg


def _color(rgba: tuple[float, float, float, float]) -> ColorRGBA:
    return ColorRGBA(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])


def _marker(header: Header, ns: str, marker_id: int, kind: int, width: float,
            rgba: tuple[float, float, float, float], points: NDArray[np.float64]) -> Marker:
    m = Marker()
    m.header = header
    m.ns, m.id, m.type, m.action = ns, marker_id, kind, Marker.ADD
    m.pose.orientation.w = 1.0
    m.scale.x = width
    if kind == Marker.ARROW:
        m.scale.y, m.scale.z = 2.0 * width, 2.0 * width
    m.color = _color(rgba)
    m.points = [Point(x=float(p[0]), y=float(p[1]), z=0.0) for p in points]
    return m


def markers_msg(result: ControlResult, obs: LocalObservation, d_s: float,
                header: Header, ns: str = "lf") -> MarkerArray:
    """Return RViz/Foxglove markers of one plan, in robot i's body frame ``header.frame_id``.

    Markers (namespace `ns`): id 0 the sensing range circle of radius `d_s` [m]; id 1 the
    preserved links (sigma_ij = 1, green LINE_LIST); id 2 the deactivated links (j in N_i with
    sigma_ij = 0, red LINE_LIST); id 3 the u_i arrow [m; body frame]. An empty LINE_LIST is
    published with action DELETE so that stale links disappear.
    """
    angles = np.linspace(0.0, 2.0 * math.pi, _CIRCLE_POINTS + 1)
    circle = d_s * np.column_stack([np.cos(angles), np.sin(angles)])
    robots = np.asarray(obs.robots, dtype=np.float64).reshape(-1, 2)
    neighbors = np.asarray(result.neighbors, dtype=bool)
    sigma = np.asarray(result.sigma, dtype=bool)
    out = MarkerArray()
    out.markers.append(_marker(header, ns, 0, Marker.LINE_STRIP, 0.01, COLOR_RANGE, circle))
    for marker_id, mask, rgba in ((1, neighbors & sigma, COLOR_PRESERVED),
                                  (2, neighbors & ~sigma, COLOR_DEACTIVATED)):
        ends = robots[mask]
        pts = np.zeros((2 * ends.shape[0], 2))
        pts[1::2] = ends
        m = _marker(header, ns, marker_id, Marker.LINE_LIST, 0.015, rgba, pts)
        if not ends.shape[0]:
            m.action = Marker.DELETE
        out.markers.append(m)
    u = np.asarray(result.u, dtype=np.float64).reshape(2)
    out.markers.append(_marker(header, ns, 3, Marker.ARROW, 0.01, COLOR_INPUT,
                               np.vstack([np.zeros(2), u])))
    return out


#: World marker colours (RGBA): obstacles, the leader's path, the finish line.
COLOR_OBSTACLE = (0.45, 0.45, 0.5, 1.0)
COLOR_PATH = (0.2, 0.6, 1.0, 0.8)
COLOR_FINISH = (1.0, 0.3, 0.8, 1.0)


def world_markers_msg(circles: NDArray[np.float64], polygons: Sequence[NDArray[np.float64]],
                      path: NDArray[np.float64], finish_arc_length: float,
                      stamp: Time, frame_id: str = WORLD_FRAME,
                      finish_half_width: float = 0.5) -> MarkerArray:
    """Return the world's markers in ``frame_id`` (namespace ``world``), for /world/markers.

    Ids: 0 .. C-1 the obstacle circles (C, 3) [x, y, r] as closed outlines; C .. C+P-1 the
    polygons (V, 2) as closed outlines; then the leader's path (K, 2) as a LINE_STRIP; then the
    finish line: a segment of 2 ``finish_half_width`` across the path at arc length
    ``finish_arc_length`` [m; world frame].
    """
    from lf_nav.core.leader import point_at_arc_length
    header = Header(stamp=stamp, frame_id=frame_id)
    out, k = MarkerArray(), 0
    angles = np.linspace(0.0, 2.0 * math.pi, _CIRCLE_POINTS + 1)
    for c in np.asarray(circles, dtype=np.float64).reshape(-1, 3):
        pts = c[:2] + c[2] * np.column_stack([np.cos(angles), np.sin(angles)])
        out.markers.append(_marker(header, "world", k, Marker.LINE_STRIP, 0.02,
                                   COLOR_OBSTACLE, pts))
        k += 1
    for poly in polygons:
        v = np.asarray(poly, dtype=np.float64).reshape(-1, 2)
        out.markers.append(_marker(header, "world", k, Marker.LINE_STRIP, 0.02,
                                   COLOR_OBSTACLE, np.vstack([v, v[:1]])))
        k += 1
    path = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    out.markers.append(_marker(header, "world", k, Marker.LINE_STRIP, 0.01, COLOR_PATH, path))
    p = point_at_arc_length(path, finish_arc_length)
    ahead = point_at_arc_length(path, finish_arc_length + 1e-3) - p
    if not np.hypot(*ahead) > 0.0:                       # at the path's end: the last segment
        ahead = path[-1] - path[-2] if len(path) > 1 else np.array([1.0, 0.0])
    normal = np.array([-ahead[1], ahead[0]]) / max(float(np.hypot(*ahead)), 1e-12)
    out.markers.append(_marker(header, "world", k + 1, Marker.LINE_STRIP, 0.03, COLOR_FINISH,
                               np.vstack([p - finish_half_width * normal,
                                          p + finish_half_width * normal])))
    return out


def yaw_to_quaternion(yaw: float) -> Quaternion:
    """Return the quaternion of a rotation by ``yaw`` [rad] about z."""
    return Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * yaw), w=math.cos(0.5 * yaw))


def yaw_from_quaternion(q: Quaternion) -> float:
    """Return the yaw [rad] of a quaternion (rotation about z; roll and pitch ignored)."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def stamped_xy_yaw(msg: Odometry | PoseStamped) -> tuple[int, float, float, float]:
    """Return (stamp [ns], x [m], y [m], yaw [rad]) of an Odometry's or a PoseStamped's pose."""
    pose = msg.pose.pose if hasattr(msg.pose, "pose") else msg.pose
    return (ns_from_time(msg.header.stamp), float(pose.position.x), float(pose.position.y),
            yaw_from_quaternion(pose.orientation))


def pose_from_odometry(msg: Odometry) -> Pose2D:
    """Return the planar pose [m, rad; ``header.frame_id``] and body twist of an Odometry."""
    ns, x, y, yaw = stamped_xy_yaw(msg)
    return Pose2D(stamp_ns=ns, xy=np.array([x, y], dtype=np.float64), yaw=yaw,
                  v=float(msg.twist.twist.linear.x), w=float(msg.twist.twist.angular.z))


def pose_from_pose_stamped(msg: PoseStamped) -> Pose2D:
    """Return the planar pose [m, rad; ``header.frame_id``] of a PoseStamped (zero twist)."""
    ns, x, y, yaw = stamped_xy_yaw(msg)
    return Pose2D(stamp_ns=ns, xy=np.array([x, y], dtype=np.float64), yaw=yaw)


def odometry_msg(ns: int, frame_id: str, child_frame_id: str, x: float, y: float, yaw: float,
                 v: float, w: float) -> Odometry:
    """Return an Odometry: pose in ``frame_id``, twist (v, w) in ``child_frame_id``."""
    msg = Odometry()
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    msg.pose.pose.orientation = yaw_to_quaternion(0.0)
    fill_odometry(msg, time_from_ns(ns), x, y, yaw, v, w)
    return msg


def fill_odometry(msg: Odometry, stamp: Time, x: float, y: float, yaw: float, v: float,
                  w: float) -> None:
    """Refill an Odometry made by `odometry_msg` (frames kept) with a new stamp, pose, twist."""
    msg.header.stamp = stamp
    p = msg.pose.pose
    p.position.x = float(x)
    p.position.y = float(y)
    q = p.orientation
    q.z = math.sin(0.5 * float(yaw))
    q.w = math.cos(0.5 * float(yaw))
    t = msg.twist.twist
    t.linear.x = float(v)
    t.angular.z = float(w)


@dataclass(frozen=True)
class PlanarTransform:
    """One transform of a TFMessage, read back as a planar pose: where ``child`` is in
    ``parent``.

    Attributes
    ----------
    stamp_ns : int
        Header stamp [ns; sim time].
    parent, child : str
        ``header.frame_id`` and ``child_frame_id``.
    x, y : float
        Translation [m; parent frame].
    yaw : float
        Rotation about z [rad; parent frame] (roll and pitch ignored, as in
        `yaw_from_quaternion`).
    z : float
        Translation along z [m] (0 for every lf transform).
    """

    stamp_ns: int
    parent: str
    child: str
    x: float
    y: float
    yaw: float
    z: float = 0.0


def tf_message(parents: Sequence[str], children: Sequence[str], ns: int,
               x: Sequence[float], y: Sequence[float], yaw: Sequence[float]) -> TFMessage:
    """Return a tf2_msgs/TFMessage with one planar transform per frame pair, in order.

    Transform k says where frame ``children[k]`` is in ``parents[k]`` (REP-105: the pose of the
    child's origin and axes): translation (``x[k]``, ``y[k]``, 0) [m; parent frame], rotation
    ``yaw[k]`` [rad] about z, stamped ``ns`` [ns of sim time]. Refill it with
    `fill_tf_message` (frames kept) rather than building a new one per publication.

    Raises
    ------
    ValueError
        The sequences have different lengths.
    """
    n = len(parents)
    if not len(children) == len(x) == len(y) == len(yaw) == n:
        raise ValueError(f"tf_message: {n} parents, {len(children)} children, {len(x)}, "
                         f"{len(y)}, {len(yaw)} x, y, yaw")
    msg = TFMessage()
    transforms = []
    for parent, child in zip(parents, children):
        t = TransformStamped()
        t.header.frame_id = parent
        t.child_frame_id = child
        t.transform.rotation.w = 1.0
        transforms.append(t)
    msg.transforms = transforms
    fill_tf_message(msg, time_from_ns(ns), x, y, yaw)
    return msg


def fill_tf_message(msg: TFMessage, stamp: Time, x: Sequence[float], y: Sequence[float],
                    yaw: Sequence[float]) -> None:
    """Refill a TFMessage made by `tf_message` (frames kept): every transform gets ``stamp``
    and transform k the translation (``x[k]``, ``y[k]``, 0) [m; its parent frame] and the
    rotation ``yaw[k]`` [rad] about z."""
    half = 0.5 * np.asarray(yaw, dtype=np.float64)
    rows = zip(msg.transforms, np.asarray(x, dtype=np.float64).tolist(),
               np.asarray(y, dtype=np.float64).tolist(), np.sin(half).tolist(),
               np.cos(half).tolist())
    for t, tx, ty, qz, qw in rows:
        t.header.stamp = stamp
        tf = t.transform
        tr, q = tf.translation, tf.rotation
        tr.x = tx
        tr.y = ty
        q.z = qz
        q.w = qw


class _SerializedStamped:
    """Messages kept serialized and refilled in place through numpy views: the one mechanism
    behind `SerializedTF` and `SerializedOdometry`.

    rclpy's conversion of a message to C walks every nested field in Python-level calls
    (about 6 us per TransformStamped, 15 us per Odometry), while publishing bytes costs a few
    us. So each message is built once, serialized by the middleware
    (`rclpy.serialization.serialize_message`), and the subclass's ``fill`` writes only stamps
    and float64 fields into the bytes, for `Publisher.publish(bytes)`.

    The messages handled are sequences of *stamped records*: a std_msgs/Header-like stamp
    (int32 sec, uint32 nanosec), two strings (frame ids) and a run of float64 fields. The
    offsets follow CDR (``XCDR1``, what ROS 2's middlewares use): after the 4-byte
    encapsulation header, an optional uint32 sequence length, then per record the stamp
    (4-byte aligned), each string as a uint32 length with the NUL, the UTF-8 bytes and the NUL
    (4-byte aligned), and the doubles, 8-byte aligned. All messages live in one buffer, each
    body 8-byte aligned in it, so one numpy write fills a field of every message. The
    alignment padding, which the middleware leaves unset, is zeroed (deterministic bytes).

    Parameters
    ----------
    kind : str
        The subclass's name, for the error messages.
    msgs : sequence of messages
        One message per buffer, as built with the frames it keeps.
    records : sequence of sequences of (str, str, int)
        Per message, per record: frame_id, child_frame_id, number of float64 after them.
    sequence : bool
        The records follow a uint32 sequence length (a TFMessage's transforms).

    Raises
    ------
    RuntimeError
        A serialization of a size or encapsulation the layout does not predict.
    """

    def __init__(self, kind: str, msgs: Sequence[object],
                 records: Sequence[Sequence[tuple[str, str, int]]], sequence: bool) -> None:
        self._kind = kind
        chunks, bodies, spans, stamps, doubles = [], [], [], [], []
        pos = 0
        for msg, recs in zip(msgs, records):
            data = bytearray(serialize_message(msg))
            size, rec_stamps, rec_doubles, pads = self._layout(recs, sequence)
            if len(data) != 4 + size or data[1] != 1:
                raise RuntimeError(
                    f"{kind}: unexpected serialization of {type(msg).__name__} ({len(data)} "
                    f"bytes, expected {4 + size}, encapsulation {bytes(data[:4]).hex()}); "
                    f"publish the message instead")
            for a, b in pads:
                data[4 + a:4 + b] = bytes(b - a)
            start = pos + (4 - pos) % 8                   # the body 8-byte aligned
            chunks.append(bytes(start - pos))
            chunks.append(bytes(data))
            body = start + 4
            bodies.append(body)
            spans.append((start, start + len(data)))
            stamps.extend(body + r for r in rec_stamps)
            doubles.extend(body + r for r in rec_doubles)
            pos = start + len(data)
        chunks.append(bytes(-pos % 8))
        self._data = bytearray(b"".join(chunks))
        self._view = memoryview(self._data)
        self._spans = spans
        self._u32 = np.frombuffer(self._data, dtype="<u4")
        self._f64 = np.frombuffer(self._data, dtype="<f8")
        self._sec = np.asarray(stamps, dtype=np.intp) // 4
        self._nanosec = self._sec + 1
        self._doubles = np.asarray(doubles, dtype=np.intp) // 8

    @staticmethod
    def _layout(records: Sequence[tuple[str, str, int]], sequence: bool
                ) -> tuple[int, list[int], list[int], list[tuple[int, int]]]:
        """Return the body size [bytes], per record the stamp's and the first double's body
        offsets, and the alignment padding [from, to)."""
        pads: list[tuple[int, int]] = []

        def align(r: int, to: int) -> int:
            pads.append((r, -(-r // to) * to))
            return pads[-1][1]

        stamps, doubles, r = [], [], 4 if sequence else 0
        for frame, child, count in records:
            r = align(r, 4)
            stamps.append(r)
            r += 8
            for name in (frame, child):
                r = align(r, 4) + 4 + len(name.encode("utf-8")) + 1
            r = align(r, 8)
            doubles.append(r)
            r += 8 * count
        return r, stamps, doubles, pads

    def _fill_stamps(self, ns: int) -> None:
        """Write stamp ``ns`` [ns; sim time] into every record."""
        sec, nanosec = divmod(int(ns), _NS)
        self._u32[self._sec] = sec & 0xFFFFFFFF           # int32, two's complement
        self._u32[self._nanosec] = nanosec

    def _verify(self, msg_type: type, want: Sequence[object]) -> None:
        """Check that every buffer, as filled last, decodes to the message in ``want``.

        Raises
        ------
        RuntimeError
            A buffer decodes to another message: the offsets are not the middleware's.
        """
        if any(deserialize_message(self.serialized(i), msg_type) != m
               for i, m in enumerate(want)):
            raise RuntimeError(f"{self._kind}: the CDR offsets do not match the middleware's "
                               f"serialization of {msg_type.__name__}; publish the message "
                               f"instead")

    def __len__(self) -> int:
        """The number of serialized messages."""
        return len(self._spans)

    def serialized(self, i: int) -> bytes:
        """Message ``i`` as filled last (for ``Publisher.publish``)."""
        a, b = self._spans[i]
        return self._view[a:b].tobytes()


class SerializedTF(_SerializedStamped):
    """A `tf_message` kept serialized, refilled in place: the simulator's /tf at every
    ground-truth stamp.

    One TFMessage, its transforms the records of `_SerializedStamped` (seven float64 each:
    translation, rotation). The bytes decode to the message `fill_tf_message` would make
    (`tests/test_tf.py` compares them). The constructor fills distinct values and decodes them
    back, and refuses (RuntimeError) a layout it does not recognise.

    Parameters
    ----------
    parents, children, ns, x, y, yaw
        As for `tf_message`: frames, stamp [ns; sim time], planar poses [m, m, rad; parent
        frame].
    """

    def __init__(self, parents: Sequence[str], children: Sequence[str], ns: int,
                 x: Sequence[float], y: Sequence[float], yaw: Sequence[float]) -> None:
        msg = tf_message(parents, children, ns, x, y, yaw)
        super().__init__("SerializedTF", [msg], [[(p, c, 7) for p, c in zip(parents, children)]],
                         sequence=True)
        d = self._doubles
        self._tx, self._ty, self._qz, self._qw = d, d + 1, d + 5, d + 6
        # the offsets, checked: distinct values written here must read back from the bytes
        probe = np.arange(1.0, 1.0 + len(parents)) + 0.25
        half = np.full(len(parents), 0.5)
        self.fill(ns + 1, probe, -probe, half)
        self._verify(TFMessage, [tf_message(parents, children, ns + 1, probe, -probe, half)])
        self.fill(ns, x, y, yaw)

    def fill(self, ns: int, x: Sequence[float], y: Sequence[float],
             yaw: Sequence[float]) -> None:
        """Write stamp ``ns`` [ns; sim time] into every transform, and transform k's
        translation (``x[k]``, ``y[k]``, 0) [m; parent frame] and rotation ``yaw[k]`` [rad]
        about z (as `fill_tf_message`)."""
        self._fill_stamps(ns)
        half = 0.5 * np.asarray(yaw, dtype=np.float64)
        f = self._f64
        f[self._tx] = x
        f[self._ty] = y
        f[self._qz] = np.sin(half)
        f[self._qw] = np.cos(half)

    @property
    def data(self) -> bytes:
        """The serialized TFMessage as filled last (for ``Publisher.publish``)."""
        return self.serialized(0)


class SerializedOdometry(_SerializedStamped):
    """One `odometry_msg` per robot kept serialized, refilled in place: the simulator's
    ``/<robot>/odom`` and ``/<robot>/ground_truth`` at every exchange.

    Each Odometry is one record of `_SerializedStamped`: header, child_frame_id, then 85
    float64 (pose: position 3, orientation 4, covariance 36; twist: linear 3, angular 3,
    covariance 36). `fill` writes the fields `fill_odometry` writes, with the same arithmetic
    (``math.sin``/``math.cos`` of half the yaw), so message k decodes to exactly the message
    `fill_odometry` would make (`tests/test_conversions_nav.py` compares them); the
    covariances stay zero. The constructor fills distinct values and decodes them back, and
    refuses (RuntimeError) a layout it does not recognise.

    Parameters
    ----------
    frame_ids, child_frame_ids : sequence of str
        Per robot, the pose's frame and the twist's (body) frame.
    ns : int
        The first stamp [ns; sim time]; every pose and twist starts at 0 (identity rotation).
    """

    #: float64 indices in an Odometry's run: position x, y; orientation z, w; linear.x;
    #: angular.z
    _X, _Y, _QZ, _QW, _V, _W = 0, 1, 5, 6, 43, 48

    def __init__(self, frame_ids: Sequence[str], child_frame_ids: Sequence[str],
                 ns: int = 0) -> None:
        if len(frame_ids) != len(child_frame_ids):
            raise ValueError(f"SerializedOdometry: {len(frame_ids)} frame ids, "
                             f"{len(child_frame_ids)} child frame ids")
        pairs = list(zip(frame_ids, child_frame_ids))
        super().__init__("SerializedOdometry",
                         [odometry_msg(ns, f, c, 0.0, 0.0, 0.0, 0.0, 0.0) for f, c in pairs],
                         [[(f, c, 85)] for f, c in pairs], sequence=False)
        d = self._doubles
        self._x, self._y, self._qz, self._qw, self._v, self._w = (
            d + k for k in (self._X, self._Y, self._QZ, self._QW, self._V, self._W))
        # the offsets, checked: distinct values written here must read back from the bytes
        n = len(pairs)
        probe = np.arange(1.0, 1.0 + n) + 0.25
        self.fill(ns + 1, probe, -probe, probe / n, 2.0 * probe, -0.5 * probe)
        self._verify(Odometry, [odometry_msg(ns + 1, f, c, p, -p, p / n, 2.0 * p, -0.5 * p)
                                for (f, c), p in zip(pairs, probe.tolist())])
        zeros = np.zeros(n)
        self.fill(ns, zeros, zeros, zeros, zeros, zeros)

    def fill(self, ns: int, x: Sequence[float], y: Sequence[float], yaw: Sequence[float],
             v: Sequence[float], w: Sequence[float]) -> None:
        """Write stamp ``ns`` [ns; sim time] into every message, and into message k the
        position (``x[k]``, ``y[k]``, 0) [m; its frame_id], the rotation ``yaw[k]`` [rad] about
        z and the twist: linear.x ``v[k]`` [m/s], angular.z ``w[k]`` [rad/s] (body frame), as
        `fill_odometry`."""
        self._fill_stamps(ns)
        f = self._f64
        f[self._x] = x
        f[self._y] = y
        half = (0.5 * np.asarray(yaw, dtype=np.float64)).tolist()
        f[self._qz] = [math.sin(h) for h in half]       # math's, as fill_odometry: same bits
        f[self._qw] = [math.cos(h) for h in half]
        f[self._v] = v
        f[self._w] = w


def transforms_from_tf_message(msg: TFMessage) -> list[PlanarTransform]:
    """Return the transforms of a TFMessage (rclpy's or a bag's decoded one) as planar poses
    [m, rad; each transform's parent frame], in message order."""
    out = []
    for t in msg.transforms:
        tr, q = t.transform.translation, t.transform.rotation
        out.append(PlanarTransform(stamp_ns=ns_from_time(t.header.stamp),
                                   parent=str(t.header.frame_id), child=str(t.child_frame_id),
                                   x=float(tr.x), y=float(tr.y), yaw=yaw_from_quaternion(q),
                                   z=float(tr.z)))
    return out


def pose_stamped_msg(ns: int, frame_id: str, x: float, y: float, yaw: float) -> PoseStamped:
    """Return a planar PoseStamped."""
    msg = PoseStamped()
    msg.header.stamp = time_from_ns(ns)
    msg.header.frame_id = frame_id
    msg.pose.position.x = float(x)
    msg.pose.position.y = float(y)
    msg.pose.orientation = yaw_to_quaternion(float(yaw))
    return msg


def stamp_problem(stamp_ns: int, now_ns: int | None, max_skew: float,
                  field: str = "header.stamp") -> str | None:
    """The rule for input stamps: not more than ``max_skew`` [s] ahead of ``now_ns`` (the
    receiver's sim time; None: not known yet, no check). Returns the problem or None."""
    if now_ns is None:
        return None
    ahead = (stamp_ns - now_ns) / _NS
    if ahead > max_skew:
        return (f"{field} {stamp_ns / _NS:.3f} s is {ahead:.3f} s in the future (> max skew "
                f"{max_skew:g} s)")
    return None


def pose_problem(msg: PoseStamped | Odometry, frame: str = WORLD_FRAME) -> str | None:
    """The rule for mocap poses and ground truth: ``header.frame_id`` is ``frame`` and the
    position and orientation are finite (a unit quaternion up to 1e-3). None when good."""
    if msg.header.frame_id != frame:
        return f"header.frame_id {msg.header.frame_id!r}, expected {frame!r}"
    pose = msg.pose.pose if hasattr(msg.pose, "pose") else msg.pose
    p, q = pose.position, pose.orientation
    if not all(math.isfinite(float(c)) for c in (p.x, p.y, p.z)):
        return "pose.position is not finite (NaN/inf)"
    values = [float(c) for c in (q.x, q.y, q.z, q.w)]
    if not all(math.isfinite(c) for c in values):
        return "pose.orientation is not finite (NaN/inf)"
    if abs(math.fsum(c * c for c in values) - 1.0) > 1e-3:
        return "pose.orientation is not a unit quaternion"
    return None


def twist_problem(msg: Twist) -> str | None:
    """The rule for cmd_vel: linear.x and angular.z are finite. None when good."""
    v, w = float(msg.linear.x), float(msg.angular.z)
    if not (math.isfinite(v) and math.isfinite(w)):
        return f"cmd_vel not finite (linear.x = {v!r}, angular.z = {w!r})"
    return None


def twist_to_command(msg: Twist) -> tuple[float, float]:
    """Return (v [m/s], w [rad/s]) of a body-frame Twist (linear.x, angular.z)."""
    return float(msg.linear.x), float(msg.angular.z)


def twist_msg(v: float = 0.0, w: float = 0.0) -> Twist:
    """Return a Twist with forward speed `v` [m/s] and yaw rate `w` [rad/s]."""
    msg = Twist()
    msg.linear.x, msg.angular.z = float(v), float(w)
    return msg


def twist_stamped_msg(v: float, w: float, ns: int, frame_id: str) -> TwistStamped:
    """Return a TwistStamped (stamp ``ns`` [ns], frame ``frame_id``, the body frame) with
    forward speed `v` [m/s] and yaw rate `w` [rad/s] (the twist of `twist_msg`)."""
    msg = TwistStamped()
    msg.header.stamp = time_from_ns(ns)
    msg.header.frame_id = frame_id
    msg.twist = twist_msg(v, w)
    return msg
