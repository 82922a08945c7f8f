"""Messages <-> arrays for the simulator, mocap and sensor nodes (the only place they meet).

Time is carried as integer nanoseconds of sim time, so "t is a multiple of the period" is an
exact integer test. Planar poses are (x [m], y [m], yaw [rad]) in the frame named by the message.
"""

from __future__ import annotations

import array
import math

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, Quaternion, Twist
from lf_msgs.msg import LocalObservation as LocalObservationMsg
from nav_msgs.msg import Odometry
from numpy.typing import NDArray
from rosgraph_msgs.msg import Clock

__all__ = [
    "time_from_ns", "ns_from_time", "clock_msg", "yaw_to_quaternion", "quaternion_to_yaw",
    "twist_to_command", "odometry_msg", "pose_stamped_msg", "pose_from_pose_stamped",
    "pose_from_odometry", "observation_msg", "fill_odometry",
]

_NS = 1_000_000_000


def time_from_ns(ns: int) -> Time:
    """Return a builtin_interfaces/Time for ``ns`` nanoseconds."""
    return Time(sec=int(ns // _NS), nanosec=int(ns % _NS))


def ns_from_time(stamp: Time) -> int:
    """Return the integer nanoseconds of a builtin_interfaces/Time."""
    return int(stamp.sec) * _NS + int(stamp.nanosec)


def clock_msg(ns: int) -> Clock:
    """Return a rosgraph_msgs/Clock at ``ns`` nanoseconds."""
    return Clock(clock=time_from_ns(ns))


def yaw_to_quaternion(yaw: float) -> Quaternion:
    """Return the quaternion of a rotation by ``yaw`` [rad] about z."""
    return Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * yaw), w=math.cos(0.5 * yaw))


def quaternion_to_yaw(q: Quaternion) -> float:
    """Return the yaw [rad] (rotation about z) of a quaternion; roll and pitch are ignored."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def twist_to_command(msg: Twist) -> tuple[float, float]:
    """Return (v [m/s], w [rad/s]) of a body-frame Twist (linear.x, angular.z)."""
    return float(msg.linear.x), float(msg.angular.z)


def odometry_msg(ns: int, frame_id: str, child_frame_id: str, x: float, y: float, yaw: float,
                 v: float, w: float) -> Odometry:
    """Return an Odometry: pose in ``frame_id``, twist (v, w) in ``child_frame_id``."""
    msg = Odometry()
    msg.header.stamp = time_from_ns(ns)
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    msg.pose.pose.position.x = float(x)
    msg.pose.pose.position.y = float(y)
    msg.pose.pose.orientation = yaw_to_quaternion(float(yaw))
    msg.twist.twist.linear.x = float(v)
    msg.twist.twist.angular.z = float(w)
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


def pose_stamped_msg(ns: int, frame_id: str, x: float, y: float, yaw: float) -> PoseStamped:
    """Return a planar PoseStamped."""
    msg = PoseStamped()
    msg.header.stamp = time_from_ns(ns)
    msg.header.frame_id = frame_id
    msg.pose.position.x = float(x)
    msg.pose.position.y = float(y)
    msg.pose.orientation = yaw_to_quaternion(float(yaw))
    return msg


def pose_from_pose_stamped(msg: PoseStamped) -> tuple[int, float, float, float]:
    """Return (stamp [ns], x [m], y [m], yaw [rad]) of a PoseStamped."""
    p = msg.pose
    return (ns_from_time(msg.header.stamp), float(p.position.x), float(p.position.y),
            quaternion_to_yaw(p.orientation))


def pose_from_odometry(msg: Odometry) -> tuple[int, float, float, float]:
    """Return (stamp [ns], x [m], y [m], yaw [rad]) of an Odometry's pose."""
    p = msg.pose.pose
    return (ns_from_time(msg.header.stamp), float(p.position.x), float(p.position.y),
            quaternion_to_yaw(p.orientation))


def _doubles(a: NDArray[np.float64]) -> array.array:
    return array.array('d', np.ascontiguousarray(a, dtype=np.float64).tobytes())


def observation_msg(obs, ns: int, frame_id: str) -> LocalObservationMsg:
    """Return the lf_msgs/LocalObservation of an ``lf_nav.core.observation.LocalObservation``.

    Parameters
    ----------
    obs : lf_nav.core.observation.LocalObservation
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
