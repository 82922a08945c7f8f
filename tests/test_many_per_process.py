"""Several robots' controllers in one process (`lf_sim composed --controllers I:J`,
``spawn_robots.sh --processes P``): still decentralized.

Each controller subscribes and publishes only in its own namespace (the leader also reads its
own mocap pose), and no mutable object is shared between the controller nodes of a process: what
one robot receives never reaches another's state. The lockstep run with P processes equals the
one with a process per node byte for byte (tests/test_composed.py).
"""

from __future__ import annotations

import collections

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from lf_msgs.msg import LocalObservation as LocalObservationMsg  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from lf_nav import conversions as conv  # noqa: E402
from lf_nav.core.observation import LocalObservation  # noqa: E402
from lf_nav.nodes.controller import Controller  # noqa: E402
from lf_nav.ros_toolkit import DATA_QOS  # noqa: E402
from ros_helpers import spin_until  # noqa: E402

ROBOTS = ("robot_0", "robot_1", "robot_2")
LEADER = "robot_0"
#: Graph-wide topics every rclpy node may use.
COMMON = {"/clock", "/parameter_events", "/rosout"}
#: Types whose objects are immutable or are the process's shared infrastructure.
_SHAREABLE = (str, bytes, int, float, bool, complex, type(None), tuple, frozenset, type)


def _controllers(context) -> list[Controller]:
    out = []
    for name in ROBOTS:
        params = [Parameter("use_sim_time", value=True)]
        if name == LEADER:
            params += [Parameter("role", value="leader"),
                       Parameter("path", value=[0.0, 0.0, 5.0, 0.0])]
        out.append(Controller(context=context, namespace=name, parameter_overrides=params))
    return out


def _own_objects(node: Node, depth: int = 3) -> dict[int, str]:
    """id -> attribute path of every mutable object reachable from the controller's own
    attributes (not rclpy's Node internals), ``depth`` levels deep."""
    base = set(vars(Node.__new__(Node)).keys()) | {
        "_Node__" + k for k in ("handle", "context", "executor_weakref")}
    found: dict[int, str] = {}

    def walk(obj, path: str, level: int) -> None:
        if isinstance(obj, _SHAREABLE) or id(obj) in found:
            if isinstance(obj, tuple) and level > 0:
                for i, item in enumerate(obj):
                    walk(item, f"{path}[{i}]", level - 1)
            return
        if type(obj).__module__.startswith("rclpy") or callable(obj):
            return                            # publishers, subscriptions, timers, loggers
        found[id(obj)] = path
        if level == 0:
            return
        if isinstance(obj, dict):
            items = obj.items()
        elif isinstance(obj, (list, collections.deque, set)):
            items = enumerate(obj)
        elif isinstance(obj, np.ndarray):
            items = []
        elif hasattr(obj, "__dict__"):
            items = vars(obj).items()
        elif hasattr(obj, "__slots__"):
            items = ((k, getattr(obj, k)) for k in obj.__slots__ if hasattr(obj, k))
        else:
            items = []
        for k, v in items:
            walk(v, f"{path}.{k}", level - 1)

    for name, value in vars(node).items():
        if name not in base and not name.startswith("_Node__"):
            walk(value, name, depth)
    return found


def _shared(nodes: list[Node]) -> list[str]:
    """Attribute paths of objects that two nodes hold (empty when nothing is shared)."""
    seen: dict[int, str] = {}
    clashes = []
    for node in nodes:
        for oid, path in _own_objects(node).items():
            if oid in seen:
                clashes.append(f"{seen[oid]} of one node is {path} of {node.get_namespace()}")
        seen.update({oid: f"{path} ({node.get_namespace()})"
                     for oid, path in _own_objects(node).items()})
    return clashes


@pytest.fixture
def hosted(ros_context):
    nodes = _controllers(ros_context)
    yield nodes
    for node in nodes:
        node.destroy_node()


def test_each_controller_uses_only_its_own_namespace(hosted):
    for node in hosted:
        robot = node.get_namespace().strip("/")
        subs = {s.topic_name for s in node.subscriptions} - COMMON
        pubs = {p.topic_name for p in node.publishers} - COMMON
        own = {f"/{robot}/observation", f"/{robot}/odom"}
        if robot == LEADER:
            own.add(f"/mocap/{robot}/pose")
        assert subs == own, (robot, subs)
        assert pubs and all(t.startswith(f"/{robot}/") for t in pubs), (robot, pubs)


def test_no_state_is_shared_between_the_controllers_of_a_process(hosted):
    assert _shared(hosted) == []
    # The check can fail: alias one robot's observation buffer into another's.
    aliased = hosted[2]._obs
    hosted[1]._obs = aliased
    try:
        clashes = _shared(hosted)
        assert clashes and any("_obs" in c for c in clashes), clashes
    finally:
        hosted[1]._obs = collections.deque(maxlen=aliased.maxlen)


def test_what_one_robot_receives_reaches_only_its_own_state(hosted, ros_context, executor):
    for node in hosted:
        executor.add_node(node)
    peer = rclpy.create_node("peer", context=ros_context)
    executor.add_node(peer)
    odom = peer.create_publisher(Odometry, "/robot_1/odom", DATA_QOS)
    obs = peer.create_publisher(LocalObservationMsg, "/robot_1/observation", DATA_QOS)
    assert spin_until(executor, lambda: odom.get_subscription_count() == 1
                      and obs.get_subscription_count() == 1, 10.0)
    odom.publish(conv.odometry_msg(0, "robot_1/odom", "robot_1/base_link", 0, 0, 0, 0, 0))
    obs.publish(conv.observation_msg(LocalObservation(robots=np.array([[0.6, 0.1]])), 0,
                                     "robot_1/base_link"))
    assert spin_until(executor, lambda: len(hosted[1]._obs) == 1
                      and hosted[1]._last_odom_ns == 0, 10.0)
    for other in (hosted[0], hosted[2]):
        assert len(other._obs) == 0 and other._last_odom_ns is None, other.get_namespace()
    peer.destroy_node()
