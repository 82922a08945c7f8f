"""``lf_nav controller``: one robot's local observation -> u_i (Sec. IV) -> rotate-then-drive.

One process per robot, node ``controller`` in namespace ``/<robot>``. Every control period T it
plans u_i with `lf_nav.core.compute_input` from its newest observation (the leader also from its
mocap pose and its path) and executes it with `lf_nav.drive`; time is its odometry's stamp (sim
time). Parameters: `lf_nav.config`. Topics, parameters and why executed prefixes of u_i keep
Theorems 1-3: docs/CONTROLLER.md.
"""

from __future__ import annotations

import collections
import math
import time
from dataclasses import dataclass
from typing import Deque

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from lf_msgs.msg import ControlState
from lf_msgs.msg import LocalObservation as LocalObservationMsg
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from std_msgs.msg import Header
from visualization_msgs.msg import MarkerArray

from lf_nav import conversions as conv
from lf_nav import drive
from lf_nav.core.controller import compute_input
from lf_nav.core.leader import path_to_body
from lf_nav.core.observation import LocalObservation
from lf_nav.config import (DEFAULT_DT, ControllerConfig, drive_limits, leader_path, method_of,
                           validate)
from lf_nav.core.params import PRESETS
from lf_nav.param_table import NodeConfigError, require
from lf_nav.ros_toolkit import (declare_all, declare_core, make_pose_subscription,
                                make_publisher, make_subscription, run_node)
from lf_nav.rules import robot_topic

__all__ = ["Controller", "main"]

#: Two stamps closer than this are the same instant; a stamp this close to k T is boundary k.
STAMP_TOL_NS = 1000
#: Seconds between two warnings of the same kind.
WARN_PERIOD = 2.0


@dataclass(frozen=True)
class _Observed:
    """An accepted observation: its stamp [ns; sim time] and as a message Time, its arrays
    (`conv.observation_from_msg`, converted once on arrival), and when the sensor published it
    [ns; wall clock, the DDS source timestamp]."""

    stamp_ns: int
    stamp: Time
    obs: LocalObservation
    source_ns: int


def _source_ns(info) -> int:
    """The DDS source timestamp of a message (its publication) [ns; wall clock]; 0 where the
    middleware gives none (Fast DDS always does; the controller then warns once and measures
    from the reception)."""
    return int(info.get("source_timestamp") or 0)


class Controller(Node):
    """Decentralized leader/follower controller of one robot (see the module docstring)."""

    NODE_NAME = "controller"

    def __init__(self, **kwargs) -> None:
        super().__init__(self.NODE_NAME, **kwargs)
        self._robot = self.get_namespace().strip("/")
        self._frame = f"{self._robot}/base_link" if self._robot else "base_link"
        self._warned: dict[str, float] = {}
        self._declare_parameters()
        self._T_ns = int(round(self._params.T * 1e9))
        self._obs: Deque[_Observed] = collections.deque(maxlen=50)
        self._mocap: Deque[conv.Pose2D] = collections.deque(maxlen=50)
        self._tracker: drive.TrackerState | None = None
        self._last_index: int | None = None     # period index of the last plan
        self._last_odom_ns: int | None = None
        self._dt = min(self._odom_interval or DEFAULT_DT, self._params.T)
        self._rest_since_ns: int | None = None     # odom stamp since which it is at rest
        self._pending: conv.Pose2D | None = None    # lockstep: odom at a boundary, waiting
        self._pending_since = 0.0
        self.plans = 0
        self.rejected: dict[str, int] = {}          # malformed inputs, per kind
        self.held_periods = 0                       # plans not driven: inputs too old
        self.late_commands = 0                      # mid-drive commands over the budget
        self._odom_source_ns = 0                    # newest odometry's publication [ns; wall]
        self._plan_record: tuple | None = None      # the newest plan's control_state inputs
        self._outbox_due = False                    # its control_state/markers not yet sent
        self._counted_ns: int | None = None         # odom stamp already counted over budget

        # Remappable (Kobuki: -r cmd_vel:=commands/velocity); TwistStamped for
        # diff_drive_controller (parameter twist_stamped, docs/HARDWARE.md).
        self._stamped = self.config.twist_stamped
        self._cmd_pub = make_publisher(self, TwistStamped if self._stamped else Twist, "cmd_vel")
        self._state_pub = make_publisher(self, ControlState, "control_state")
        self._marker_pub = make_publisher(self, MarkerArray, "markers")
        self._done_pub = make_publisher(self, Header, "tick_done") if self._lockstep else None
        make_subscription(self, LocalObservationMsg, "observation", self._on_observation)
        make_subscription(self, Odometry, "odom", self._on_odom)
        self.mocap_topic = ""
        if self._leader:
            self.mocap_topic = self._mocap_topic()
            make_pose_subscription(self, self.mocap_topic, self.config.pose_qos, self._on_mocap)
        if self._observation_timeout < self._params.T:
            self.get_logger().warning(
                f"observation_timeout {self._observation_timeout:g} s < T "
                f"{self._params.T:g} s: the robot stops mid-period unless observations come "
                f"faster than 1/T")
        if self._lockstep:
            self.create_timer(0.25, self._check_wait,
                              clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._warm_up()
        self.get_logger().info(
            f"{self._role} controller for {self._robot or '/'}: T={self._params.T:g} s, "
            f"lockstep={self._lockstep}, deactivation={self._deactivation}, "
            f"use_circles={self._use_circles}"
            + (f", mocap {self.mocap_topic}, path of {len(self._path)} points"
               if self._leader else ""))

    def _warm_up(self) -> None:
        """Call the control law once on a made-up view, so that its compiled parts (numba)
        are loaded before the first real plan, not during the run."""
        obs = LocalObservation(robots=np.array([[0.6, 0.1]]),
                               obstacle_points=np.array([[0.8, -0.5], [0.9, 0.6]]))
        path = path_to_body(self._path, np.zeros(2), 0.0) if self._leader else None
        try:
            compute_input(obs, self._params, path_body=path, deactivation=self._deactivation,
                          use_circles=False, ext=self._ext)
        except (ValueError, FloatingPointError):
            pass                       # only the loading matters

    # ---------------------------------------------------------------- parameters
    def _declare_parameters(self) -> None:
        """Declare and check everything; raise NodeConfigError naming the culprit."""
        cfg = self.config = declare_all(self, ControllerConfig)
        require(validate(cfg))
        self._params = declare_core(self, PRESETS[cfg.preset],
                                    outside_guarantees=cfg.outside_guarantees,
                                    strict=cfg.strict)
        self._role = cfg.role
        self._leader = self._role == "leader"
        self._path = leader_path(cfg.path)[0] if self._leader else np.zeros((0, 2))
        self._deactivation, self._use_circles = cfg.deactivation, cfg.use_circles
        self._ext = method_of(cfg)
        self._lockstep = cfg.lockstep
        self._observation_timeout = cfg.observation_timeout
        self._max_skew = cfg.max_stamp_skew
        self._wait_timeout = cfg.lockstep_wait_timeout
        self._latency = 0.0 if cfg.lockstep else cfg.command_latency
        # The latency budget (free-running): the response the braking plan allows for.
        self._latency_budget = not cfg.lockstep
        self._rtf = cfg.real_time_factor
        self._enforce = cfg.enforce_response_budget
        self._physics_tick = cfg.physics_tick
        self._odom_interval = cfg.odom_interval
        self._limits = drive_limits(cfg)

    def _mocap_topic(self) -> str:
        """``mocap_pose`` if remapped, else ``pose_topic`` for this robot (default the
        architecture's ``/mocap/<robot>/pose``)."""
        remapped = self.resolve_topic_name("mocap_pose")
        if remapped != self.resolve_topic_name("mocap_pose", only_expand=True):
            return "mocap_pose"
        if not self._robot:
            raise NodeConfigError("the leader needs a namespace /<robot> (for its pose_topic "
                                  f"{self.config.pose_topic}) or a remap of mocap_pose")
        return robot_topic(self.config.pose_topic, self._robot)

    # ---------------------------------------------------------------- callbacks
    def _on_observation(self, msg: LocalObservationMsg, info: dict) -> None:
        try:       # converted once, on arrival: the plan uses the kept arrays
            obs = conv.observation_from_msg(msg, self._frame, self._params.d_s)
        except conv.ObservationError as exc:
            return self._reject("observation", exc.reason)
        seen = _Observed(conv.ns_from_time(msg.header.stamp), msg.header.stamp, obs,
                         self._published_at(info))
        problem = conv.stamp_problem(seen.stamp_ns, self._last_odom_ns, self._max_skew)
        if problem is not None:
            return self._reject("observation", problem)
        self._obs.append(seen)
        self._try_pending()

    def _on_mocap(self, msg: PoseStamped) -> None:
        problem = conv.pose_problem(msg) or conv.stamp_problem(
            conv.ns_from_time(msg.header.stamp), self._last_odom_ns, self._max_skew)
        if problem is not None:
            return self._reject("mocap pose", problem)
        self._mocap.append(conv.pose_from_pose_stamped(msg))
        self._try_pending()

    def _published_at(self, info: dict) -> int:
        """When an input was published [ns; wall]: its source timestamp, else (warned once:
        the latency budget then misses the transport) when it was received."""
        source = _source_ns(info)
        if source:
            return source
        if not self._warned.get("no source timestamp"):
            self._warned["no source timestamp"] = time.monotonic()
            self.get_logger().warning("the middleware gives no source timestamps: the latency "
                                      "budget measures from the reception of each input")
        return int(info.get("received_timestamp") or time.time_ns())

    def _reject(self, what: str, problem: str) -> None:
        """Malformed input (docs/ROS_STACK.md "Input rules"): not kept, the robot stops (a
        waiting lockstep boundary is released at once), one rate-limited warning."""
        reason = f"{what} rejected: {problem}"
        self.rejected[what] = self.rejected.get(what, 0) + 1
        if self._pending is not None:
            return self._release(self._pending, reason)
        moving = self._tracker is not None and self._tracker.phase != drive.DONE
        self._stop(reason)
        if moving:                            # zero now, not at the next odometry
            self._publish_cmd(0.0, 0.0, self._last_odom_ns)

    def _on_odom(self, msg: Odometry, info: dict) -> None:
        pose = conv.pose_from_odometry(msg)
        self._odom_source_ns = self._published_at(info)
        if not pose.is_finite():          # before it touches any state (dt, rest)
            if self._pending is not None:     # lockstep: release the waiting boundary once
                return self._release(self._pending, "odom contains NaN/inf")
            self._stop("odom contains NaN/inf")
            self._act(pose)
            return self._tick_done(pose.stamp_ns)
        if self._last_odom_ns is not None and pose.stamp_ns > self._last_odom_ns:
            self._dt = min(max((pose.stamp_ns - self._last_odom_ns) * 1e-9, 1e-3),
                           self._params.T)
        self._last_odom_ns = pose.stamp_ns
        if not self._at_rest(pose):
            self._rest_since_ns = None
        elif self._rest_since_ns is None:
            self._rest_since_ns = pose.stamp_ns
        if self._pending is not None:
            if pose.stamp_ns == self._pending.stamp_ns:   # the simulator re-sent the tick
                return self._try_pending()
            self._release(self._pending, "lockstep: a newer odom arrived while waiting for "
                                         "the boundary observation")
        index = self._period_index(pose.stamp_ns)
        if self._lockstep and self._on_boundary(pose.stamp_ns) and index != self._last_index:
            self._pending, self._pending_since = pose, time.monotonic()
            return self._try_pending()
        if not self._lockstep and (self._last_index is None or index > self._last_index):
            self._plan(pose, self._newest_observation(), self._newest_mocap(), index)
        self._check_fresh(pose.stamp_ns)
        self._act(pose)
        self._tick_done(pose.stamp_ns)

    def _try_pending(self) -> None:
        """Lockstep: plan at the waiting boundary once its observation (and mocap) arrived."""
        pose = self._pending
        if pose is None:
            return
        obs = next((m for m in reversed(self._obs)
                    if abs(m.stamp_ns - pose.stamp_ns) <= STAMP_TOL_NS), None)
        mocap = next((m for m in reversed(self._mocap)
                      if abs(m.stamp_ns - pose.stamp_ns) <= STAMP_TOL_NS), None)
        if obs is None or (self._leader and mocap is None):
            return
        self._pending = None
        self._plan(pose, obs, mocap, self._period_index(pose.stamp_ns))
        self._act(pose)
        self._tick_done(pose.stamp_ns)

    def _check_wait(self) -> None:
        """Lockstep safety net (wall clock): never block the simulator forever."""
        if self._pending is not None and \
                time.monotonic() - self._pending_since > self._wait_timeout:
            self._release(self._pending, f"lockstep: no observation"
                          f"{' / mocap pose' if self._leader else ''} stamped "
                          f"{self._pending.stamp_ns * 1e-9:.3f} s within "
                          f"{self._wait_timeout:g} s (wall)")

    def _release(self, pose: conv.Pose2D, reason: str) -> None:
        self._pending = None
        self._last_index = self._period_index(pose.stamp_ns)
        self._stop(reason)
        self._act(pose)
        self._tick_done(pose.stamp_ns)

    # ---------------------------------------------------------------- planning and acting
    def _period_index(self, stamp_ns: int) -> int:
        return (stamp_ns + STAMP_TOL_NS) // self._T_ns

    def _on_boundary(self, stamp_ns: int) -> bool:
        return (stamp_ns + STAMP_TOL_NS) % self._T_ns <= 2 * STAMP_TOL_NS

    def _newest_observation(self) -> _Observed | None:
        return self._obs[-1] if self._obs else None

    def _newest_mocap(self) -> conv.Pose2D | None:
        return self._mocap[-1] if self._mocap else None

    def _age(self, now_ns: int, stamp_ns: int) -> float:
        return (now_ns - stamp_ns) * 1e-9

    def _stale_reason(self, now_ns: int, obs: _Observed | None,
                      mocap: conv.Pose2D | None) -> str | None:
        timeout = self._observation_timeout
        if obs is None:
            return "no observation received yet"
        stamp = obs.stamp_ns
        age = self._age(now_ns, stamp)
        if age > timeout:
            return f"observation stale: {age:.3f} s old > observation_timeout {timeout:g} s"
        problem = conv.stamp_problem(stamp, now_ns, self._max_skew)
        if problem is not None:
            return f"observation rejected: {problem}"
        if self._leader:
            if mocap is None:
                return "no mocap pose received yet"
            age = self._age(now_ns, mocap.stamp_ns)
            if age > timeout:
                return f"mocap pose stale: {age:.3f} s old > observation_timeout {timeout:g} s"
            problem = conv.stamp_problem(mocap.stamp_ns, now_ns, self._max_skew)
            if problem is not None:       # (a non-finite pose was rejected on arrival)
                return f"mocap pose rejected: {problem}"
        return None

    def _predates_period(self, index: int, obs: _Observed,
                         mocap: conv.Pose2D | None) -> str | None:
        """The inputs must be taken at or after this period's boundary and while at rest.

        An older observation was taken before (or while) the robot made its last move, so its
        body frame is not the robot's current one; the plan waits for a newer one instead.
        """
        rest_ns = self._rest_since_ns if self._rest_since_ns is not None else 0
        start_ns = max(index * self._T_ns, rest_ns) - STAMP_TOL_NS
        if obs.stamp_ns < start_ns:
            return "waiting: newest observation predates the period boundary"
        if self._leader and mocap is not None and mocap.stamp_ns < start_ns:
            return "waiting: newest mocap pose predates the period boundary"
        return None

    def _check_fresh(self, now_ns: int) -> None:
        """Abort the period's motion when the inputs went stale while executing it."""
        if self._tracker is not None and self._tracker.phase != drive.DONE:
            reason = self._stale_reason(now_ns, self._newest_observation(), self._newest_mocap())
            if reason is not None:
                self._stop(reason)

    def _plan(self, pose: conv.Pose2D, seen: _Observed | None,
              mocap: conv.Pose2D | None, index: int) -> None:
        """Compute u_i from the observation and start tracking it; stop on any bad input."""
        if not self._at_rest(pose):
            self._stop(f"not at rest at the period boundary (v={pose.v:.3g} m/s, "
                       f"w={pose.w:.3g} rad/s); waiting")
            return
        reason = self._stale_reason(pose.stamp_ns, seen, mocap)
        if reason is None:
            reason = self._predates_period(index, seen, mocap)
        if reason is not None:
            return self._stop(reason)
        obs = seen.obs
        try:
            path_body = (path_to_body(self._path, mocap.xy, mocap.yaw)
                         if self._leader else None)
            result = compute_input(obs, self._params, path_body=path_body,
                                   deactivation=self._deactivation,
                                   use_circles=self._use_circles,
                                   vertex_tolerance=drive.vertex_tolerance(
                                       self._limits, self._params.u_max_leader),
                                   ext=self._ext)
        except (ValueError, FloatingPointError) as exc:
            return self._stop(f"compute_input refused the observation: {exc}")
        self._last_index = index
        response = self._response(min(self._odom_source_ns, seen.source_ns))
        late = self._over_budget(response)
        header = Header(stamp=seen.stamp, frame_id=self._frame)
        if late:
            self.held_periods += 1
            self._counted_ns = pose.stamp_ns      # not again as a late command
        if late and self._enforce:
            self._stop(f"latency: the plan's inputs were published {response * 1e3:.0f} ms "
                       f"(sim) before its command > the budget dt + command_latency = "
                       f"{self.response_budget:g} s; holding still this period "
                       f"({self.held_periods} held)")
        else:
            t_end = (index + 1) * self._T_ns * 1e-9
            self._tracker = drive.start(drive.plan_segment(pose.xy, pose.yaw, result.u, t_end),
                                        self._limits)
            self.plans += 1
        # Sent by _act after the plan's first command, so they do not delay it.
        self._plan_record = (result, obs, header, response, self._tracker is not None)
        self._outbox_due = True

    def _send_plan_record(self, markers: bool) -> None:
        """The newest plan's control_state (with the latency totals as of now) and, for a
        driven plan when someone listens (RViz, Foxglove, the recorder; ~5 ms), its markers."""
        if self._plan_record is None:
            return
        result, obs, header, response, driven = self._plan_record
        self._state_pub.publish(conv.control_state_msg(
            result, obs, header, driven=driven, response=response,
            held_periods=self.held_periods, late_commands=self.late_commands))
        if markers and driven and self._marker_pub.get_subscription_count() > 0:
            self._marker_pub.publish(conv.markers_msg(result, obs, self._params.d_s, header,
                                                      ns=self._robot or "lf"))

    def _response(self, source_ns: int) -> float:
        """Sim time from an input's publication to now [s]: 0 in lockstep (the simulator
        waits), else (wall now - source) x real_time_factor."""
        if not self._latency_budget:
            return 0.0
        return max(0.0, (time.time_ns() - source_ns) * 1e-9 * self._rtf)

    @property
    def response_budget(self) -> float | None:
        """The response the braking plan allows for [s; sim time]: one odometry interval dt
        plus command_latency (`drive.free_running_lag`); None in lockstep."""
        return self._dt + self._latency if self._latency_budget else None

    def _over_budget(self, response: float) -> bool:
        budget = self.response_budget
        return budget is not None and response > budget

    def _at_rest(self, pose: conv.Pose2D) -> bool:
        return abs(pose.v) <= self._limits.rest_speed and abs(pose.w) <= self._limits.rest_rate

    def _act(self, pose: conv.Pose2D) -> None:
        """Publish cmd_vel for [t, t + dt): the tracker's command, or zero without a plan."""
        late = False
        if self._tracker is not None and self._tracker.phase != drive.DONE:
            response = self._response(self._odom_source_ns)
            late = self._over_budget(response) and pose.stamp_ns != self._counted_ns
            if late:
                self.late_commands += 1
                if self._enforce:
                    self._stop(f"latency: odometry published {response * 1e3:.0f} ms (sim) "
                               f"before the command > the budget dt + command_latency = "
                               f"{self.response_budget:g} s; stopping ({self.late_commands} "
                               f"late)")
        self._command(pose)
        if self._outbox_due or late:       # the plan's record, or its totals updated
            self._send_plan_record(markers=self._outbox_due)
            self._outbox_due = False

    def _command(self, pose: conv.Pose2D) -> None:
        """Publish cmd_vel for [t, t + dt): the tracker's command, or zero without a plan."""
        if self._tracker is None:
            self._publish_cmd(0.0, 0.0, pose.stamp_ns)
            return
        lag = drive.lockstep_lag(self._dt, min(self._physics_tick, self._dt)) \
            if self._lockstep else None
        self._tracker, cmd = drive.step(self._tracker, pose.xy, pose.yaw, pose.v, pose.w,
                                        pose.stamp_ns * 1e-9, self._dt, self._limits,
                                        self._latency, lag=lag)
        self._publish_cmd(cmd.v, cmd.w, pose.stamp_ns)

    def _publish_cmd(self, v: float, w: float, stamp_ns: int | None) -> None:
        """cmd_vel (v [m/s], w [rad/s]): a Twist, or with ``twist_stamped`` a TwistStamped in
        the body frame stamped ``stamp_ns`` (the odometry's; None: the node's clock)."""
        if not self._stamped:
            self._cmd_pub.publish(conv.twist_msg(v, w))
            return
        if stamp_ns is None:
            stamp_ns = self.get_clock().now().nanoseconds
        self._cmd_pub.publish(conv.twist_stamped_msg(v, w, stamp_ns, self._frame))

    def _stop(self, reason: str) -> None:
        """Drop the plan (`_act` then commands zero twist); warn, throttled per kind.

        Reasons starting with ``"waiting"`` are normal (free-running, before the boundary
        observation arrived) and only logged at debug level.
        """
        self._tracker = None
        kind = reason.split(":")[0]
        now = time.monotonic()
        if kind == "waiting":
            self.get_logger().debug(reason)
        elif now - self._warned.get(kind, -math.inf) >= WARN_PERIOD:
            self._warned[kind] = now
            self.get_logger().warning(f"stopping: {reason}")

    def _tick_done(self, stamp_ns: int) -> None:
        if self._done_pub is not None:
            self._done_pub.publish(Header(stamp=conv.time_from_ns(stamp_ns),
                                          frame_id=self._frame))


def main(args: list[str] | None = None) -> int:
    """Run one controller; exit with status 2 when the parameters are refused."""
    return run_node(Controller, args)


if __name__ == "__main__":
    raise SystemExit(main())
