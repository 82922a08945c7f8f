"""The ROS side shared by every lf node: parameters from a table, QoS, the Jazzy main().

- `declare_all` declares a node's table (`lf_nav.param_table.Spec` rows) with descriptors
  (description with unit, `FloatingPointRange` / `IntegerRange`, read-only) into its frozen
  config; `declare_core` does the same for the control law's `PARAMETER_TABLE` and runs the
  core `check` once. Every refusal is a `NodeConfigError` naming the parameter or rule.
- `DATA_QOS`, `CLOCK_QOS`, `STATUS_QOS`, `TF_QOS`, `TF_STATIC_QOS`, `POSE_QOS_PROFILES`;
  `make_publisher` without rclpy's default QoS-event handlers; `make_subscription` too; both
  watched by the node's `QosWatch`, which logs the first incompatible-QoS peer of each
  endpoint once.
- `run_node` (the Jazzy main: refusal -> exit status 2), `spin_nodes` (one executor for many
  nodes, composed mode) and `init_cli` (recorder, replay).
"""

from __future__ import annotations

import math
import signal
import sys
import threading
from typing import Any, Callable, Iterable, Mapping, Sequence

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy._rclpy_pybind11 import RCLError
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterUninitializedException)
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)

from lf_nav.core.params import ParameterError, Params, check, params_from_mapping
from lf_nav.param_table import REQUIRED, NodeConfigError, Spec, core_specs

__all__ = ["NodeConfigError", "DATA_QOS", "CLOCK_QOS", "STATUS_QOS", "TF_QOS", "TF_STATIC_QOS",
           "POSE_QOS_PROFILES", "make_publisher", "make_subscription", "make_pose_subscription",
           "QosWatch", "descriptor", "declare", "declare_all", "declare_core",
           "run_node", "spin_nodes", "init_cli", "init_ros", "stop_on_signals"]

#: Data topics: reliable, keep last 10 (the architecture's QoS).
DATA_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                      history=HistoryPolicy.KEEP_LAST)
#: /clock: rclpy's own clock subscription profile (TimeSource): best effort, depth 1.
CLOCK_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
#: Status topic: the last status is kept for late subscribers.
STATUS_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: /tf: tf2_ros's broadcaster profile (DynamicBroadcasterQoS): reliable, volatile, keep last 100.
TF_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)
#: /tf_static: tf2_ros's StaticBroadcasterQoS: reliable, transient local, keep last 1 (so the
#: one message must hold every static transform).
TF_STATIC_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL,
                           history=HistoryPolicy.KEEP_LAST)

_TYPE = {"double": Parameter.Type.DOUBLE, "integer": Parameter.Type.INTEGER,
         "bool": Parameter.Type.BOOL, "string": Parameter.Type.STRING}


def make_publisher(node: Node, msg_type: Any, topic: str, qos: QoSProfile = DATA_QOS) -> Any:
    """Create a publisher without rclpy's default QoS-event handlers, watched by its node's
    `QosWatch` (a subscriber whose QoS cannot match it is logged once).

    Each default handler is a waitable that rclpy's executors rebuild into the wait set at every
    spin; with 2 N per-robot topics they dominated the simulator's tick time (docs/ROS_STACK.md).
    """
    pub = node.create_publisher(msg_type, topic, qos, event_callbacks=PublisherEventCallbacks(
        use_default_callbacks=False))
    QosWatch.of(node).add(pub.topic_name, qos, publisher=True)
    return pub


def make_subscription(node: Node, msg_type: Any, topic: str, callback: Callable[[Any], None],
                      qos: QoSProfile = DATA_QOS, *, hint: str = "", raw: bool = False) -> Any:
    """Create a subscription without rclpy's default QoS-event handlers, watched by its node's
    `QosWatch`: a publisher whose QoS cannot match it is logged once (``hint`` ends that log
    line: what to change)."""
    sub = node.create_subscription(msg_type, topic, callback, qos, raw=raw,
                                   event_callbacks=SubscriptionEventCallbacks(
                                       use_default_callbacks=False))
    QosWatch.of(node).add(sub.topic_name, qos, hint)
    return sub


#: How often a node compares its subscriptions' QoS with the publishers' [s; wall time].
QOS_CHECK_PERIOD = 1.0
#: The policies that can make a publisher and a subscription incompatible, as `QoSProfile`
#: attributes (named in the log line with the offered and the requested value).
_POLICIES = ("reliability", "durability", "deadline", "liveliness",
             "liveliness_lease_duration")


#: The graph reports an unset duration as rmw's "infinite" (about 9.2e18 ns); an endpoint made
#: here has 0 ("unspecified") for the same thing.
_INFINITE_NS = 9_000_000_000 * 1_000_000_000


def _policy_value(profile: QoSProfile, field: str) -> str:
    value = getattr(profile, field)
    name = getattr(value, "name", None)
    if name is not None:
        return name.lower()
    ns = value.nanoseconds
    return "unset" if ns == 0 or ns >= _INFINITE_NS else f"{ns * 1e-9:g} s"


def _as_graph_reports(profile: QoSProfile) -> QoSProfile:
    """``profile`` with rmw's defaults spelled out as the graph reports them (an unset
    duration infinite, system-default liveliness automatic), so that an endpoint made here and
    one read from the graph compare as rmw matches them."""
    from rclpy.duration import Duration
    from rclpy.qos import LivelinessPolicy
    infinite = Duration(nanoseconds=2 ** 63 - 1)

    def duration(d: Any) -> Any:
        return infinite if d.nanoseconds == 0 or d.nanoseconds >= _INFINITE_NS else d
    liveliness = profile.liveliness
    if liveliness == LivelinessPolicy.SYSTEM_DEFAULT:
        liveliness = LivelinessPolicy.AUTOMATIC
    return QoSProfile(history=profile.history, depth=profile.depth,
                      reliability=profile.reliability, durability=profile.durability,
                      deadline=duration(profile.deadline), lifespan=duration(profile.lifespan),
                      liveliness=liveliness,
                      liveliness_lease_duration=duration(profile.liveliness_lease_duration))


class QosWatch:
    """The incompatible-QoS check of one node's endpoints (`make_subscription`,
    `make_publisher`).

    Every `QOS_CHECK_PERIOD` (a steady timer, so also in sim time) each watched subscription's
    QoS is compared with that of every publisher on its topic, and each publisher's with every
    subscriber's (`rclpy.qos.qos_check_compatible`). The first incompatible peer of an
    endpoint is logged once, at ERROR, with the topic, the peer's node, each policy that
    differs as offered vs requested, and the hint, e.g. ``incompatible QoS on
    /vrpn_mocap/robot_1/pose: the publisher (node ...) offers reliability best_effort, this
    subscription requests reliable; nothing it publishes arrives here``; later peers of the
    same endpoint at debug level.

    Why not rclpy's ``SubscriptionEventCallbacks(incompatible_qos=...)`` (and the publishers'
    ``incompatible_qos`` events): each such handler is a waitable that every executor wake-up
    rebuilds into its wait set, the cost this toolkit removed (docs/ROS_STACK.md
    "Performance"); measured 2.7 us per subscription and wake-up (40 subscriptions: 97-101 us
    per ``spin_once`` without, 203-210 us with them, 97-100 us with this). This costs one timer
    per node, a peer count per endpoint and second (about 20 us each) and the peers' QoS only
    when that count changed (a peer that replaces another between two checks is not seen).
    """

    def __init__(self, node: Node) -> None:
        from rclpy.clock import Clock, ClockType
        self.node = node
        # (publisher?, resolved topic, its QoS, hint), one per watched endpoint
        self.entries: list[tuple[bool, str, QoSProfile, str]] = []
        self.logged: set[int] = set()            # entries already reported at ERROR
        self.seen: set[tuple[int, bytes]] = set()   # (entry, peer gid) reported
        self.counts: dict[int, int] = {}         # entry -> its peer count at the last check
        self.timer = node.create_timer(QOS_CHECK_PERIOD, self.check,
                                       clock=Clock(clock_type=ClockType.STEADY_TIME))

    @classmethod
    def of(cls, node: Node) -> "QosWatch":
        """The node's watch (made with its first watched endpoint)."""
        watch = getattr(node, "_lf_qos_watch", None)
        if watch is None:
            watch = cls(node)
            node._lf_qos_watch = watch
        return watch

    def add(self, topic: str, qos: QoSProfile, hint: str = "", *,
            publisher: bool = False) -> None:
        """Watch a subscription (or ``publisher``) on ``topic`` (resolved) with ``qos``."""
        self.entries.append((publisher, topic, qos, hint))

    def check(self) -> None:
        """Compare every watched endpoint with its peers on the graph now."""
        from rclpy.qos import QoSCompatibility, qos_check_compatible
        node = self.node
        for k, (publisher, topic, qos, hint) in enumerate(self.entries):
            try:          # the peer count first: 20 us against 120-200 us for their QoS
                count = (node.count_subscribers(topic) if publisher
                         else node.count_publishers(topic))
                if count == self.counts.get(k, 0):
                    continue
                self.counts[k] = count
                peers = (node.get_subscriptions_info_by_topic(topic) if publisher
                         else node.get_publishers_info_by_topic(topic))
            except (RCLError, RuntimeError):       # shutting down
                return
            for peer in peers:
                key = (k, bytes(peer.endpoint_gid))
                if key in self.seen:
                    continue
                mine, theirs = _as_graph_reports(qos), _as_graph_reports(peer.qos_profile)
                offered, requested = (mine, theirs) if publisher else (theirs, mine)
                compatible, reason = qos_check_compatible(offered, requested)
                if compatible != QoSCompatibility.ERROR:
                    continue
                self.seen.add(key)
                self._log(k, publisher, topic, peer, offered, requested, reason, hint)

    def _log(self, k: int, publisher: bool, topic: str, peer: Any, offered: QoSProfile,
             requested: QoSProfile, reason: str, hint: str) -> None:
        who = f"{peer.node_namespace.rstrip('/')}/{peer.node_name}"
        if publisher:
            offers, requests = "this publisher offers", f"the subscriber (node {who}) requests"
            lost = "nothing published here reaches it"
        else:
            offers, requests = f"the publisher (node {who}) offers", "this subscription requests"
            lost = "nothing it publishes arrives here"
        differ = [f"{f} {_policy_value(offered, f)}, {requests} {_policy_value(requested, f)}"
                  for f in _POLICIES
                  if _policy_value(offered, f) != _policy_value(requested, f)]
        text = (f"incompatible QoS on {topic}: {offers} {'; '.join(differ) or reason}; "
                f"{lost}{hint}")
        if k in self.logged:
            self.node.get_logger().debug(text)
        else:
            self.logged.add(k)
            self.node.get_logger().error(text + " [logged once per endpoint]")


#: The QoS of each `lf_nav.param_table.POSE_QOS_CHOICES` (the parameter ``pose_qos``).
POSE_QOS_PROFILES = {"reliable": DATA_QOS, "sensor_data": qos_profile_sensor_data}


def make_pose_subscription(node: Node, topic: str, pose_qos: str,
                           callback: Callable[[Any], None]) -> Any:
    """Subscribe a mocap pose input (geometry_msgs/PoseStamped) with the QoS its parameter
    ``pose_qos`` names (`POSE_QOS_PROFILES`); an incompatible publisher's log line says which
    value to set."""
    from geometry_msgs.msg import PoseStamped
    hint = ("; a best-effort source (vrpn_mocap by default) needs the parameter pose_qos: "
            "sensor_data" if pose_qos == "reliable" else "")
    return make_subscription(node, PoseStamped, topic, callback, POSE_QOS_PROFILES[pose_qos],
                             hint=hint)


def descriptor(spec: Spec) -> ParameterDescriptor:
    """The descriptor of a table row: description [unit], range, read-only, typing."""
    desc = ParameterDescriptor(description=spec.text, read_only=spec.read_only)
    if spec.type == "numbers":
        desc.dynamic_typing = True
    if spec.min is not None or spec.max is not None:
        lo = -math.inf if spec.min is None else spec.min
        hi = math.inf if spec.max is None else spec.max
        if spec.type == "integer":
            big = 2 ** 62
            desc.integer_range = [IntegerRange(from_value=int(max(lo, -big)),
                                               to_value=int(min(hi, big)), step=1)]
        else:
            desc.floating_point_range = [FloatingPointRange(
                from_value=float(lo), to_value=float(hi), step=0.0)]
    return desc


def declare(node: Node, spec: Spec) -> Any:
    """Declare one parameter (or read it if declared already) and return its value.

    Raises `NodeConfigError` naming the parameter when it is out of range, of the wrong type
    or required and unset.
    """
    name = spec.name
    value = node.get_parameter(name).value if node.has_parameter(name) else _declare(node, spec)
    if spec.type == "numbers" and value is not None and not isinstance(value, (str, bytes)) \
            and hasattr(value, "__len__"):
        value = tuple(value)
    return value


def _declare(node: Node, spec: Spec) -> Any:
    name = spec.name
    default = _TYPE[spec.type] if spec.default is REQUIRED else spec.default
    try:
        value = node.declare_parameter(name, default, descriptor(spec)).value
    except ParameterUninitializedException:
        raise NodeConfigError(f"parameter {name!r} is required ({spec.text})") from None
    except InvalidParameterValueException as e:
        raise NodeConfigError(f"parameter {name!r} is out of range: {e}") from None
    except InvalidParameterTypeException as e:
        raise NodeConfigError(f"parameter {name!r} has the wrong type: {e} (write floats as "
                              f"1.0, not 1)") from None
    if value is None and spec.default is not None:
        raise NodeConfigError(f"parameter {name!r} is required ({spec.text})")
    return value


def declare_all(node: Node, cls: type, defaults: Mapping[str, Any] | None = None) -> Any:
    """Declare every row of ``cls.TABLE`` and return the frozen config ``cls``.

    ``defaults`` replaces table defaults by name (e.g. the world's ``sensing.n_rays``).
    """
    defaults = defaults or {}
    values = {s.name: declare(node, s.with_default(defaults[s.name]) if s.name in defaults
                              else s) for s in cls.TABLE}
    return cls(**values)


def declare_core(node: Node, base: Params, *, outside_guarantees: bool = False,
                 strict: bool = False) -> Params:
    """Declare the control law's parameters (defaults from ``base``), read and check them once.

    Theorem 3 warnings (when not ``strict``) are logged; a broken rule raises
    `NodeConfigError` naming the rule and equation.
    """
    values = {s.name: declare(node, s) for s in core_specs(base)}
    try:
        params = params_from_mapping(values, base=base)
        for warning in check(params, outside_guarantees=outside_guarantees, strict=strict):
            node.get_logger().warning(f"parameters outside the guarantees: {warning}")
    except ParameterError as e:
        raise NodeConfigError(str(e)) from None
    return params


def _close(nodes: Iterable[Node]) -> None:
    for node in nodes:
        on_exit = getattr(node, "on_exit", None)
        if on_exit is not None:
            on_exit()
        node.destroy_node()
    rclpy.try_shutdown()


class StopEvent(threading.Event):
    """A stop request; ``signal_name`` is the signal that made it (``"SIGINT"``, ...), if any."""

    signal_name: str | None = None


def stop_on_signals() -> StopEvent:
    """SIGINT and SIGTERM set the returned event (a second one raises KeyboardInterrupt).

    For processes that initialise rclpy without its signal handlers
    (``SignalHandlerOptions.NO``): rclpy's own handlers stop a spinning node on SIGINT but not
    on SIGTERM (a controller ignored SIGTERM for 20 s here), and a signal during construction
    left a half-built node raising ``RCLError: context is invalid``. With these, a signal at
    any moment ends the process the same clean way.
    """
    stop = StopEvent()

    def handler(signum: int, _frame: Any) -> None:
        if stop.is_set():
            raise KeyboardInterrupt
        stop.signal_name = signal.Signals(signum).name
        stop.set()

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, handler)
    return stop


def init_ros(args: Sequence[str] | None = None) -> StopEvent:
    """``rclpy.init`` with lf's signal handling (`stop_on_signals`); returns the stop event."""
    from rclpy.signals import SignalHandlerOptions
    stop = stop_on_signals()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    return stop


#: How often a spinning process looks at its stop event [s] (it wakes at once for work).
STOP_POLL = 0.1


def spin_nodes(nodes: Sequence[Node], stop: threading.Event | None = None) -> None:
    """Spin ``nodes`` in one executor until ``stop`` (from `init_ros`), Ctrl-C or shutdown;
    then `on_exit`, destroy, shut down."""
    executor = SingleThreadedExecutor()
    for node in nodes:
        executor.add_node(node)
    try:
        while rclpy.ok() and not (stop is not None and stop.is_set()):
            executor.spin_once(timeout_sec=STOP_POLL)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RCLError:
        if rclpy.ok():
            raise
        # Shut down (Ctrl-C) while a callback was publishing: a normal end.
    finally:
        _close(nodes)


def refuse(name: str, error: Exception) -> int:
    """Print the refusal of a node that did not start; return the exit status 2."""
    print(f"[ERROR] [{name}]: refusing to start: {error}", file=sys.stderr, flush=True)
    rclpy.try_shutdown()
    return 2


def run_node(factory: Callable[..., Node], args: Sequence[str] | None = None) -> int:
    """Jazzy main(): init, build, spin until Ctrl-C or shutdown, destroy, shut down.

    A `NodeConfigError` from the constructor is printed and gives exit status 2; otherwise the
    node's ``exit_code`` (0 by default).
    """
    stop = init_ros(args)
    try:
        node = factory()
    except NodeConfigError as e:
        return refuse(getattr(factory, "NODE_NAME", getattr(factory, "__name__", "node")), e)
    except KeyboardInterrupt:            # a second signal while starting
        rclpy.try_shutdown()
        return 0
    spin_nodes([node], stop)
    return int(getattr(node, "exit_code", 0))


def init_cli(parser: Any, argv: Sequence[str] | None = None) -> tuple[Any, StopEvent]:
    """Start a CLI node that finishes its work itself on SIGINT/SIGTERM (recorder, replay).

    Parses the node's own arguments (ROS arguments removed), initialises rclpy without its
    signal handlers, and returns ``(args, stop)``: ``stop`` is a ``threading.Event`` set by
    SIGINT or SIGTERM, so the caller can close its files cleanly instead of being interrupted.
    """
    from rclpy.utilities import remove_ros_args
    argv = list(sys.argv if argv is None else argv)
    args = parser.parse_args(remove_ros_args(argv)[1:])
    return args, init_ros(argv)
