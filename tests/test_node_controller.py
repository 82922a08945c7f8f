"""lf_nav controller node, in-process with fake peers (odometry, sensor, mocap) over DDS.

The test plays the base: it publishes odom, waits for the controller's cmd_vel for that tick,
integrates it with Kobuki's acceleration limiter and publishes the next odom.
"""

from __future__ import annotations

import math
import os
import subprocess
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from geometry_msgs.msg import PoseStamped, Twist  # noqa: E402
from lf_msgs.msg import ControlState  # noqa: E402
from lf_msgs.msg import LocalObservation as LocalObservationMsg  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from std_msgs.msg import Header  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from lf_nav import conversions as conv  # noqa: E402
from lf_nav.core import PRESETS, LocalObservation, compute_input, params_from_mapping  # noqa
from lf_nav.core.extended import COMPACT, EXTENDED, PAPER  # noqa: E402
from lf_nav.core.leader import path_to_body  # noqa: E402
from lf_nav.drive import KOBUKI  # noqa: E402
from lf_nav.core.params import PARAMETER_TABLE, ParameterError  # noqa: E402
from lf_nav.nodes.controller import Controller  # noqa: E402
from lf_nav.ros_toolkit import DATA_QOS as QOS  # noqa: E402
from ros_helpers import spin_until  # noqa: E402

NS = "robot_0"
FRAME = f"{NS}/base_link"
DT = 0.02
NEIGHBOUR = np.array([[0.3, 0.85]])   # left-ahead, beyond d_r: the follower moves toward it


class Base:
    """Unicycle behind Kobuki's limiter (`drive.KOBUKI`), semi-implicit Euler."""

    def __init__(self, yaw: float = 0.0) -> None:
        self.xy, self.yaw, self.v, self.w = np.zeros(2), yaw, 0.0, 0.0

    def tick(self, cmd: Twist) -> None:
        a, alpha = KOBUKI.a_max * DT, KOBUKI.alpha_max * DT
        self.v += float(np.clip(cmd.linear.x - self.v, -a, a))
        self.w += float(np.clip(cmd.angular.z - self.w, -alpha, alpha))
        mid = self.yaw + 0.5 * self.w * DT
        self.xy = self.xy + self.v * DT * np.array([math.cos(mid), math.sin(mid)])
        self.yaw += self.w * DT


class Peer:
    """Fake simulator/sensor/mocap around one controller; records what the controller says."""

    def __init__(self, context, executor, overrides: dict) -> None:
        # This harness plays the base by hand: its sim time runs at whatever pace the test
        # has, so the latency budget (sim time from wall time) means nothing here; its own
        # tests set enforce_response_budget.
        overrides = {"enforce_response_budget": False, **overrides}
        params = [Parameter(k, value=v) for k, v in overrides.items()]
        self.controller = Controller(context=context, namespace=NS, parameter_overrides=params)
        self.node = rclpy.node.Node("peer", namespace=NS, context=context)
        self.executor = executor
        executor.add_node(self.controller)
        executor.add_node(self.node)
        self.events: list[tuple[str, object]] = []
        for kind, typ, topic in (("cmd", Twist, "cmd_vel"), ("state", ControlState,
                                 "control_state"), ("markers", MarkerArray, "markers"),
                                 ("done", Header, "tick_done")):
            self.node.create_subscription(typ, topic, self._recorder(kind), QOS)
        self.odom_pub = self.node.create_publisher(Odometry, "odom", QOS)
        self.obs_pub = self.node.create_publisher(LocalObservationMsg, "observation", QOS)
        self.mocap_pub = self.node.create_publisher(PoseStamped, f"/mocap/{NS}/pose", QOS)
        assert spin_until(executor, self._connected, 10.0), "controller did not connect"

    def _recorder(self, kind: str):
        return lambda msg: self.events.append((kind, msg))

    def _connected(self) -> bool:
        pubs = (self.odom_pub, self.obs_pub)
        return all(p.get_subscription_count() >= 1 for p in pubs) and \
            self.node.count_publishers("cmd_vel") >= 1 and \
            self.controller.count_subscribers("control_state") >= 1 and \
            self.controller._marker_pub.get_subscription_count() >= 1   # built only then

    def of(self, kind: str) -> list:
        return [m for k, m in self.events if k == kind]

    def publish_obs(self, t: float, robots=NEIGHBOUR, frame: str = FRAME,
                    msg: LocalObservationMsg | None = None) -> None:
        if msg is None:
            msg = conv.observation_msg(LocalObservation(robots=np.asarray(robots, float)),
                                          int(round(t * 1e9)), frame)
        self.obs_pub.publish(msg)

    def publish_mocap(self, t: float, xy, yaw: float) -> None:
        msg = PoseStamped()
        msg.header.stamp, msg.header.frame_id = conv.time_from_ns(int(round(t * 1e9))), "world"
        msg.pose.position.x, msg.pose.position.y = float(xy[0]), float(xy[1])
        msg.pose.orientation.z, msg.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
        self.mocap_pub.publish(msg)

    def odom(self, t: float, base: Base, wait_for: str = "cmd",
             timeout: float = 5.0, delay: float = 0.0) -> Twist | None:
        """Publish odom at t; return the cmd_vel answering it (None if none in `timeout`).
        ``delay`` [s; wall]: leave it unserved that long first (a late response)."""
        msg = Odometry()
        msg.header.stamp = conv.time_from_ns(int(round(t * 1e9)))
        msg.header.frame_id, msg.child_frame_id = f"{NS}/odom", FRAME
        msg.pose.pose.position.x, msg.pose.pose.position.y = float(base.xy[0]), float(base.xy[1])
        msg.pose.pose.orientation.z = math.sin(base.yaw / 2)
        msg.pose.pose.orientation.w = math.cos(base.yaw / 2)
        msg.twist.twist.linear.x, msg.twist.twist.angular.z = base.v, base.w
        n = len(self.of(wait_for))
        self.odom_pub.publish(msg)
        time.sleep(delay)              # the late response under test, not a wait for a condition
        if not spin_until(self.executor, lambda: len(self.of(wait_for)) > n, timeout):
            return None
        return self.of("cmd")[-1]

    def spin_for(self, seconds: float) -> None:
        spin_until(self.executor, lambda: False, seconds)


@pytest.fixture
def make_peer(ros_context, executor):
    peers = []

    def make(**overrides) -> Peer:
        peer = Peer(ros_context, executor, overrides)
        peers.append(peer)
        return peer

    yield make
    for p in peers:
        p.controller.destroy_node()
        p.node.destroy_node()


def run_period(peer: Peer, base: Base, period: float, obs_each_tick: bool = True):
    """Drive the base through one period from t = 0; return the commands."""
    cmds = []
    for k in range(int(round(period / DT))):
        if obs_each_tick:
            peer.publish_obs(k * DT)
        cmd = peer.odom(k * DT, base)
        assert cmd is not None, f"no cmd_vel for the odom at t={k * DT:.2f}"
        cmds.append((cmd.linear.x, cmd.angular.z))
        base.tick(cmd)
    return cmds


def test_follower_rotates_then_drives_u(make_peer) -> None:
    """Pure rotation toward u_i (left: w > 0), then pure forward motion of length ||u_i||."""
    period = 2.0
    # This base applies commands at once; planned for a base without a watchdog, the whole of
    # u_i fits in the period (with the Kobuki's 0.6 s one it takes several: tests/test_drive.py)
    peer = make_peer(T=period, command_latency=0.0, cmd_vel_timeout=0.0)
    params = params_from_mapping({"T": period})
    expected = compute_input(LocalObservation(robots=NEIGHBOUR), params)
    length = float(np.hypot(*expected.u))
    assert length > 1e-3, "the crafted observation should make the follower move"
    peer.publish_obs(0.0)
    assert spin_until(peer.executor, lambda: len(peer.controller._obs) > 0, 5.0)
    base = Base()
    cmds = run_period(peer, base, period)

    moving = [c for c in cmds if c != (0.0, 0.0)]
    assert moving and moving[0][0] == 0.0 and moving[0][1] > 0.0, \
        f"first command must be a pure left rotation, got {moving[:1]}"
    first_fwd = next(k for k, c in enumerate(moving) if c[0] > 0.0)
    assert all(c[0] == 0.0 and c[1] > 0.0 for c in moving[:first_fwd]), "not pure rotation"
    assert all(c[1] == 0.0 and c[0] > 0.0 for c in moving[first_fwd:]), "not pure forward"
    assert cmds[-1] == (0.0, 0.0) and abs(base.v) < 1e-9 and abs(base.w) < 1e-9

    travelled = float(np.hypot(*base.xy))
    assert travelled <= length + 1e-9, f"drove {travelled:.6f} m > ||u|| {length:.6f} m"
    assert travelled == pytest.approx(length, abs=5e-4)
    heading = math.atan2(expected.u[1], expected.u[0])
    assert abs(math.atan2(base.xy[1], base.xy[0]) - heading) <= 0.05 + 1e-6
    assert abs(base.yaw - heading) <= 0.05

    states = peer.of("state")
    assert len(states) == 1, "exactly one plan in one period"
    np.testing.assert_allclose([states[0].u.x, states[0].u.y], expected.u, atol=1e-12)
    assert states[0].header.frame_id == FRAME
    assert list(states[0].preserved) == [bool(s) for s in expected.sigma[expected.neighbors]]
    markers = peer.of("markers")[0].markers
    assert [m.id for m in markers] == [0, 1, 2, 3]
    assert all(m.header.frame_id == FRAME for m in markers)
    assert markers[3].points[1].x == pytest.approx(expected.u[0])


@pytest.mark.parametrize("enforce, rtf, held", [(True, 1.0, True), (False, 1.0, False),
                                                (True, 0.01, False)])
def test_inputs_too_old_for_the_latency_budget_are_not_driven(make_peer, enforce, rtf,
                                                              held) -> None:
    """Free-running: a plan whose odometry waited longer than the budget dt + command_latency
    (sim time = wall x real_time_factor) is not driven, a late command mid-drive becomes a
    stop, and both are counted in control_state; enforce_response_budget false only counts."""
    period, latency, late = 1.0, 0.25, 0.6        # late: 0.6 s wall > 0.05 + 0.25 s budget
    peer = make_peer(T=period, command_latency=latency, enforce_response_budget=enforce,
                     real_time_factor=rtf)
    base = Base()
    peer.publish_obs(0.0)
    first = peer.odom(0.0, base, delay=late)
    assert first is not None
    assert spin_until(peer.executor, lambda: len(peer.of("state")) == 1, 5.0)
    over = rtf * late > peer.controller.response_budget
    assert peer.controller.response_budget == pytest.approx(0.05 + latency)
    state = peer.of("state")[-1]
    assert state.held_periods == int(over) and state.driven is not held
    assert state.response >= rtf * late - 1e-9 and state.response < rtf * (late + 1.0)
    if held:
        assert (first.linear.x, first.angular.z) == (0.0, 0.0)
        cmds = run_period(peer, base, 0.5, obs_each_tick=False)
        assert all(c == (0.0, 0.0) for c in cmds), "a held period stays still"
        assert len(peer.of("state")) == 1, "no second plan in the held period"
    # The next period starts promptly: driven. A late odometry mid-drive: a stop (enforced).
    t0 = period if held else 0.0
    if held:
        assert peer.odom(t0 - DT, base) is not None
        peer.publish_obs(t0)
        assert peer.odom(t0, base) is not None
        assert spin_until(peer.executor, lambda: len(peer.of("state")) == 2, 5.0)
        assert peer.of("state")[-1].driven and peer.of("state")[-1].held_periods == 1
    for k in range(1, 6):
        cmd = peer.odom(t0 + k * DT, base)
        base.tick(cmd)
    assert cmd.angular.z != 0.0 or cmd.linear.x != 0.0, "the prompt plan drives"
    cmd = peer.odom(t0 + 6 * DT, base, delay=late)
    assert peer.controller.late_commands == int(over)
    if over:     # the plan's control_state is re-sent with the new total, for the status
        assert spin_until(peer.executor, lambda: peer.of("state")[-1].late_commands == 1, 5.0)
    stopped = (cmd.linear.x, cmd.angular.z) == (0.0, 0.0)
    assert stopped is (over and enforce), (cmd.linear.x, cmd.angular.z)


@pytest.mark.parametrize("method, terms, ext", [
    ("paper", "", PAPER), ("extended", "", EXTENDED), ("extended", "compact", COMPACT)])
def test_method_parameter_selects_the_control_law(make_peer, method, terms, ext) -> None:
    """``method`` / ``extended_terms`` reach compute_input: the planned u_i is the core's for
    that method, and the crafted view makes the methods differ (so the test can fail)."""
    robots = np.array([[0.3, 0.85], [0.45, 0.3]])
    period = 2.0
    peer = make_peer(T=period, command_latency=0.0, method=method, extended_terms=terms)
    params = params_from_mapping({"T": period})
    obs = LocalObservation(robots=robots)
    expected = compute_input(obs, params, ext=ext)
    other = compute_input(obs, params, ext=EXTENDED if ext == PAPER else PAPER)
    assert np.linalg.norm(expected.u - other.u) > 1e-4, "the view must tell the methods apart"
    peer.publish_obs(0.0, robots=robots)
    assert spin_until(peer.executor, lambda: len(peer.controller._obs) > 0, 5.0)
    base = Base()
    for k in range(int(round(period / DT))):
        peer.publish_obs(k * DT, robots=robots)
        peer.odom(k * DT, base)
        if peer.of("state"):
            break
    states = peer.of("state")
    assert states, "no plan"
    np.testing.assert_allclose([states[0].u.x, states[0].u.y], expected.u, atol=1e-12)


def test_stale_observation_gives_zero_twist(make_peer) -> None:
    peer = make_peer(observation_timeout=0.5)
    peer.publish_obs(0.0)
    assert spin_until(peer.executor, lambda: len(peer.controller._obs) > 0, 5.0)
    cmd = peer.odom(3.0, Base())
    assert cmd is not None and (cmd.linear.x, cmd.angular.z) == (0.0, 0.0)
    assert peer.controller._tracker is None and not peer.of("state")


def test_free_running_waits_for_an_observation_taken_after_the_boundary(make_peer) -> None:
    peer = make_peer(T=1.0, observation_timeout=5.0)
    base = Base()
    peer.publish_obs(0.0)
    assert spin_until(peer.executor, lambda: len(peer.controller._obs) > 0, 5.0)
    assert peer.odom(0.0, base) is not None
    assert spin_until(peer.executor, lambda: len(peer.of("state")) == 1, 5.0)
    # Period 1: the newest observation (t = 0) predates the boundary t = 1: no plan yet.
    cmd = peer.odom(1.0, base)
    assert (cmd.linear.x, cmd.angular.z) == (0.0, 0.0) and peer.controller.plans == 1
    peer.publish_obs(1.0)
    assert spin_until(peer.executor, lambda: len(peer.controller._obs) > 1, 5.0)
    cmd = peer.odom(1.0 + DT, base)
    assert peer.controller.plans == 2 and cmd.angular.z > 0.0


def test_free_running_plans_only_from_an_observation_taken_at_rest(make_peer) -> None:
    peer = make_peer(T=1.0, observation_timeout=5.0)
    base = Base()
    base.w = 0.2                      # still turning at the boundary
    peer.publish_obs(1.0)
    assert spin_until(peer.executor, lambda: len(peer.controller._obs) > 0, 5.0)
    cmd = peer.odom(1.0, base)
    assert (cmd.linear.x, cmd.angular.z) == (0.0, 0.0) and peer.controller.plans == 0
    base.w = 0.0                      # at rest from t = 1.04 on
    peer.odom(1.04, base)
    assert peer.controller.plans == 0, "planned from an observation taken while moving"
    peer.publish_obs(1.04)
    assert spin_until(peer.executor, lambda: len(peer.controller._obs) > 1, 5.0)
    cmd = peer.odom(1.06, base)
    assert peer.controller.plans == 1 and cmd.angular.z > 0.0


def test_no_observation_at_all_gives_zero_twist(make_peer) -> None:
    cmd = make_peer().odom(0.0, Base())
    assert cmd is not None and (cmd.linear.x, cmd.angular.z) == (0.0, 0.0)


def _bad_observations():
    nan = conv.observation_msg(LocalObservation(robots=np.array([[math.nan, 0.5]])), 0,
                                  FRAME)
    mismatched = conv.observation_msg(LocalObservation(robots=NEIGHBOUR), 0, FRAME)
    mismatched.robot_y = [0.5, 0.6]
    inf_obstacle = conv.observation_msg(
        LocalObservation(robots=NEIGHBOUR, obstacle_points=np.array([[math.inf, 0.0]])), 0,
        FRAME)
    wrong_frame = conv.observation_msg(LocalObservation(robots=NEIGHBOUR), 0,
                                          "robot_7/base_link")
    far_robot = conv.observation_msg(LocalObservation(robots=np.array([[1e300, 0.0]])), 0,
                                     FRAME)
    far_point = conv.observation_msg(        # d_s = 2 m in the simulation preset
        LocalObservation(robots=NEIGHBOUR, obstacle_points=np.array([[0.0, -2.01]])), 0, FRAME)
    return {"nan": nan, "mismatched": mismatched, "inf_obstacle": inf_obstacle,
            "wrong_frame": wrong_frame, "far_robot": far_robot, "far_point": far_point}


@pytest.mark.parametrize("case", sorted(_bad_observations()))
def test_bad_observation_gives_zero_twist_and_no_control_state(make_peer, case) -> None:
    peer = make_peer(T=2.0)
    peer.publish_obs(0.0, msg=_bad_observations()[case])
    assert spin_until(peer.executor, lambda: peer.controller.rejected.get("observation"), 5.0)
    assert not peer.controller._obs, "a rejected observation was kept"
    base = Base()
    for k in range(5):
        cmd = peer.odom(k * DT, base)
        assert cmd is not None and (cmd.linear.x, cmd.angular.z) == (0.0, 0.0), case
    assert not peer.of("state") and not peer.of("markers"), case
    assert peer.controller.plans == 0


@pytest.mark.parametrize("ahead", [1000.0, 0.31])
def test_observation_from_the_future_is_rejected(make_peer, ahead) -> None:
    """Stamped more than max_stamp_skew (0.3 s) ahead of the odometry: rejected, no plan."""
    peer = make_peer(T=2.0)
    base = Base()
    assert peer.odom(0.0, base) is not None
    peer.publish_obs(ahead)
    assert spin_until(peer.executor, lambda: peer.controller.rejected.get("observation"), 5.0)
    for k in range(1, 4):
        cmd = peer.odom(k * DT, base)
        assert cmd is not None and (cmd.linear.x, cmd.angular.z) == (0.0, 0.0)
    assert peer.controller.plans == 0


def test_observation_within_the_skew_is_used(make_peer) -> None:
    """The control: 0.2 s ahead (within the default 0.3 s) is kept, and the robot plans."""
    peer = make_peer(T=2.0)
    base = Base()
    assert peer.odom(0.0, base) is not None
    peer.publish_obs(0.2)
    assert spin_until(peer.executor, lambda: len(peer.controller._obs) > 0, 5.0)
    assert not peer.controller.rejected


def test_rejection_mid_drive_stops_the_robot(make_peer) -> None:
    """A malformed observation while driving drops the plan: the next command is zero."""
    peer = make_peer(T=2.0, command_latency=0.0)
    base = Base()
    moving = None
    for k in range(60):
        peer.publish_obs(k * DT)
        cmd = peer.odom(k * DT, base)
        base.tick(cmd)
        if cmd.linear.x > 0.0 or cmd.angular.z != 0.0:
            moving = k
            break
    assert moving is not None, "the follower never started to move"
    peer.publish_obs(0.0, msg=_bad_observations()["nan"])
    assert spin_until(peer.executor, lambda: peer.controller.rejected.get("observation"), 5.0)
    cmd = peer.odom((moving + 1) * DT, base)
    assert (cmd.linear.x, cmd.angular.z) == (0.0, 0.0)


@pytest.mark.parametrize("bad", ["nan", "frame", "future", "quaternion"])
def test_leader_rejects_a_malformed_mocap_pose(make_peer, bad) -> None:
    peer = make_peer(T=1.0, role="leader", path=[0.0, 0.0, 5.0, 0.0])
    assert spin_until(peer.executor, lambda: peer.mocap_pub.get_subscription_count(), 5.0)
    assert peer.odom(0.0, Base()) is not None
    msg = PoseStamped()
    msg.header.frame_id = "map" if bad == "frame" else "world"
    msg.header.stamp = conv.time_from_ns(int(1000e9) if bad == "future" else 0)
    msg.pose.position.x = math.nan if bad == "nan" else 0.0
    msg.pose.orientation.w = 0.0 if bad == "quaternion" else 1.0
    peer.mocap_pub.publish(msg)
    assert spin_until(peer.executor, lambda: peer.controller.rejected.get("mocap pose"), 5.0)
    assert not peer.controller._mocap


def test_lockstep_nan_odom_releases_the_waiting_boundary_once(make_peer) -> None:
    """A NaN odometry while a boundary waits for its observation: the tick is released once
    (stop + tick_done); the observation that arrives later plans nothing for it."""
    peer = make_peer(T=1.0, lockstep=True)
    base = Base()
    assert peer.odom(0.0, base, wait_for="done", timeout=0.5) is None     # waiting
    bad = Base()
    bad.xy = np.array([math.nan, 0.0])
    assert peer.odom(0.0, bad, wait_for="done", timeout=5.0) is not None
    assert peer.of("cmd")[-1].linear.x == 0.0 and peer.of("cmd")[-1].angular.z == 0.0
    peer.publish_obs(0.0)
    peer.spin_for(0.3)
    assert len(peer.of("done")) == 1, "the boundary was released twice"
    assert peer.controller.plans == 0


def test_lockstep_tick_done_only_after_the_boundary_observation(make_peer) -> None:
    peer = make_peer(T=1.0, lockstep=True)
    base = Base()
    # A bounded wait for something that must not happen.
    assert peer.odom(0.0, base, wait_for="done", timeout=0.5) is None, \
        "tick_done before the boundary observation arrived"
    assert not peer.of("cmd"), "cmd_vel before the boundary observation arrived"
    peer.publish_obs(0.2)   # not the boundary's stamp (within max_stamp_skew): still waiting
    peer.spin_for(0.2)
    assert not peer.of("done")
    # The simulator re-sends a tick nobody answered: keep waiting, do not release it.
    assert peer.odom(0.0, base, wait_for="done", timeout=0.3) is None
    peer.publish_obs(0.0)
    assert spin_until(peer.executor, lambda: peer.of("done"), 5.0), "no tick_done"
    kinds = [k for k, _ in peer.events if k in ("cmd", "done")]
    assert kinds == ["cmd", "done"], f"cmd_vel must precede tick_done, got {kinds}"
    assert conv.ns_from_time(peer.of("done")[0].stamp) == 0
    assert spin_until(peer.executor, lambda: len(peer.of("state")) == 1, 5.0)
    first = peer.of("cmd")[0]
    assert first.linear.x == 0.0 and first.angular.z > 0.0
    # Between boundaries tick_done follows every odom without a new observation.
    for k in range(1, 4):
        base.tick(peer.of("cmd")[-1])
        assert peer.odom(k * DT, base, wait_for="done") is not None
        assert conv.ns_from_time(peer.of("done")[-1].stamp) == int(round(k * DT * 1e9))
    assert len(peer.of("state")) == 1


def test_lockstep_releases_the_tick_when_the_observation_never_comes(make_peer) -> None:
    peer = make_peer(T=1.0, lockstep=True, lockstep_wait_timeout=0.3)
    assert peer.odom(0.0, Base(), wait_for="done", timeout=5.0) is not None, \
        "the tick was never released"
    cmd = peer.of("cmd")[-1]
    assert (cmd.linear.x, cmd.angular.z) == (0.0, 0.0) and not peer.of("state")


def test_leader_plans_from_mocap_and_path(make_peer) -> None:
    path = [0.0, 0.0, 0.0, 5.0]   # straight up the world y axis
    peer = make_peer(T=1.0, lockstep=True, role="leader", path=path)
    assert peer.controller.mocap_topic == f"/mocap/{NS}/pose"
    assert spin_until(peer.executor, lambda: peer.mocap_pub.get_subscription_count(), 5.0)
    base = Base()
    peer.publish_obs(0.0)
    assert peer.odom(0.0, base, wait_for="done", timeout=0.5) is None, \
        "planned without the mocap pose"
    peer.publish_mocap(0.0, (0.0, 0.0), 0.0)
    assert spin_until(peer.executor, lambda: peer.of("done"), 5.0)
    params = params_from_mapping({"T": 1.0})
    world = np.asarray(path, float).reshape(-1, 2)
    expected = compute_input(LocalObservation(robots=NEIGHBOUR), params,
                             path_body=path_to_body(world, np.zeros(2), 0.0))
    assert spin_until(peer.executor, lambda: peer.of("state"), 5.0)
    state = peer.of("state")[0]
    np.testing.assert_allclose([state.u.x, state.u.y], expected.u, atol=1e-12)
    assert peer.of("cmd")[0].angular.z > 0.0, "the path is to the left: rotate left"


def test_leader_with_stale_mocap_stops(make_peer) -> None:
    peer = make_peer(T=1.0, role="leader", path=[0.0, 0.0, 5.0, 0.0], observation_timeout=0.5)
    assert spin_until(peer.executor, lambda: peer.mocap_pub.get_subscription_count(), 5.0)
    peer.publish_mocap(0.0, (0.0, 0.0), 0.0)
    peer.publish_obs(2.0)
    assert spin_until(peer.executor, lambda: len(peer.controller._mocap) > 0
                      and len(peer.controller._obs) > 0, 5.0)
    cmd = peer.odom(2.0, Base())
    assert (cmd.linear.x, cmd.angular.z) == (0.0, 0.0) and not peer.of("state")


@pytest.mark.parametrize("overrides, name", [
    ({"d_s": -1.0}, "d_s"),
    ({"heading_tolerance": 3.0}, "heading_tolerance"),
    ({"a_max": 0.0}, "a_max"),
    ({"d_c": 0.95}, "d_c"),
    ({"T": 0.0}, "T"),
    ({"role": "boss"}, "role"),
    ({"role": "leader"}, "path"),
    ({"role": "leader", "path": [0.0, 1.0, 2.0]}, "path"),
    ({"method": "fancy"}, "method"),
    ({"extended_terms": "slide"}, "extended_terms"),             # terms need 'extended'
    ({"method": "extended", "extended_terms": "slide,warp"}, "extended_terms"),
])
def test_refuses_to_start_on_bad_parameters(ros_context, overrides, name) -> None:
    params = [Parameter(k, value=v) for k, v in overrides.items()]
    with pytest.raises(ParameterError, match=name):
        Controller(context=ros_context, namespace=NS, parameter_overrides=params)


def test_parameters_have_descriptors_with_ranges(make_peer) -> None:
    node = make_peer().controller
    names = [s.name for s in PARAMETER_TABLE] + ["v_max", "heading_tolerance",
                                                 "observation_timeout", "command_latency"]
    for spec_name in names:
        desc = node.describe_parameter(spec_name)
        assert desc.description and desc.floating_point_range, spec_name
    assert node.get_parameter("d_s").value == PRESETS["simulation"].d_s


def test_ros2_run_refuses_out_of_range_parameter(ros_domain) -> None:
    out = subprocess.run(["ros2", "run", "lf_nav", "controller", "--ros-args", "-r",
                          f"__ns:=/{NS}", "-p", "d_s:=-1.0"], capture_output=True, text=True,
                         timeout=60, env={**os.environ, "ROS_DOMAIN_ID": str(ros_domain)})
    assert out.returncode == 2, out
    assert "d_s" in out.stderr + out.stdout and "refusing to start" in out.stderr + out.stdout


@pytest.mark.parametrize("exchange_ticks", [1, 5])
def test_lockstep_closed_loop_over_many_periods(make_peer, exchange_ticks: int) -> None:
    """Experiment preset (T = 0.5 s): a fake sensor sees a static neighbour 90 degrees to the
    left; the follower turns over several periods, is at rest at every boundary, never moves
    more than the planned ||u_i|| in a period, and closes in on d_r. With exchange_ticks = 5
    the base is the simulator's 10 Hz exchange: odom every 0.1 s, each command held for five
    50 Hz limiter ticks (the controller plans with lf_nav.drive.lockstep_lag)."""
    exchange = exchange_ticks * DT
    peer = make_peer(preset="experiment", lockstep=True, physics_tick=DT,
                     odom_interval=exchange)
    params = PRESETS["experiment"]
    period_ticks = int(round(params.T / exchange))
    neighbour = np.array([0.0, 0.78])
    base = Base()
    start_xy, planned = base.xy.copy(), None
    for k in range(12 * period_ticks):
        t = k * exchange
        if k % period_ticks == 0:
            assert abs(base.v) < 1e-9 and abs(base.w) < 1e-9, f"moving at boundary t={t:.2f}"
            if planned is not None:
                moved = float(np.hypot(*(base.xy - start_xy)))
                assert moved <= planned + 1e-9, f"period moved {moved:.5f} > {planned:.5f}"
            c, s = math.cos(base.yaw), math.sin(base.yaw)
            rel = np.array([[c, s], [-s, c]]) @ (neighbour - base.xy)
            peer.publish_obs(t, robots=rel[None, :])
            start_xy = base.xy.copy()
        assert peer.odom(t, base, wait_for="done") is not None, f"no tick_done at t={t:.2f}"
        if k % period_ticks == 0:
            n_plans = k // period_ticks + 1
            assert spin_until(peer.executor, lambda: len(peer.of("state")) == n_plans, 5.0)
            state = peer.of("state")[-1]
            planned = math.hypot(state.u.x, state.u.y)
        for _ in range(exchange_ticks):
            base.tick(peer.of("cmd")[-1])
    assert len(peer.of("state")) == 12
    gap = float(np.hypot(*(neighbour - base.xy)))
    print(f"closed loop: final distance {gap:.4f} m, yaw {base.yaw:.3f} rad")
    # The 10 Hz exchange allows less rotation per period (the lag takes a larger share of
    # T = 0.5 s), so it closes in more slowly: 0.013 m against 0.045 m in 12 periods.
    closed_in = 0.02 if exchange_ticks == 1 else 0.008
    assert gap < 0.78 - closed_in, f"did not approach the neighbour: distance {gap:.3f}"
    assert gap > params.d_c
