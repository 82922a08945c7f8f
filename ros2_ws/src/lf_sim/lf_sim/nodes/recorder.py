"""Recorder node: every topic (or the listed ones) to a rosbag2 MCAP bag.

``ros2 run lf_sim recorder --out DIR [--topics T ...]``

Thin node: discovery and QoS matching here, serialized bytes straight to
:class:`lf_sim.bag.writer.BagWriter` (no deserialization); the run's world and parameters
(ROS parameters ``world_description`` / ``world_file``) go into the bag once, at the start
(`lf_sim.bag.run_record`). Topics that appear later are picked
up by a discovery timer. SIGINT and SIGTERM stop spinning, drain the queues and close the bag
(MCAP summary + ``metadata.yaml``); after SIGKILL run ``python -m lf_sim.bag.recover DIR``.

Loss is never silent: every message's publication sequence number goes to
`lf_sim.bag.loss.LossCounter`; gaps are warned about while recording (at most every
`LOSS_WARN_PERIOD_S`), printed at the end per topic, and stored with the end of the recording
(when, why) in the bag (`lf_sim.bag.loss.RECORD`, mirrored in ``metadata.yaml``).
The command line is checked before anything is written (`check_args`).
"""

from __future__ import annotations

import argparse
import importlib
import sys
import threading
import time
from typing import Any, Collection, Container, Sequence

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                       ReliabilityPolicy)

from lf_nav.errors import InputError, check_output_dir, cli_main
from lf_nav.ros_toolkit import declare_core, init_cli, make_subscription
from lf_sim.bag import checks, loss
from lf_sim.bag.msgdefs import MessageDefinitions, UnknownTypeError
from lf_sim.bag.run_record import RECORD, custom_data, run_record
from lf_sim.bag.writer import (DEFAULT_CHUNK_SIZE, QosProfileSpec, TopicSpec, BagWriter,
                               now_ns)
from lf_sim.nodes.world_param import declare_world

DEFAULT_DEPTH = 1000
#: Losses are warned about at most this often while recording [s; wall time].
LOSS_WARN_PERIOD_S = 5.0
#: The rules of the numeric flags (`lf_sim.bag.checks`), checked before the bag is created.
RULES = {"--discovery-period": "> 0", "--flush-period": "> 0",
         "--depth": (">= 1", "<= 1000000"), "--chunk-size": (">= 1", f"<= {2**30}")}

_RELIABILITY = {ReliabilityPolicy.RELIABLE: "reliable",
                ReliabilityPolicy.BEST_EFFORT: "best_effort",
                ReliabilityPolicy.SYSTEM_DEFAULT: "system_default",
                ReliabilityPolicy.BEST_AVAILABLE: "best_available"}
_DURABILITY = {DurabilityPolicy.TRANSIENT_LOCAL: "transient_local",
               DurabilityPolicy.VOLATILE: "volatile",
               DurabilityPolicy.SYSTEM_DEFAULT: "system_default",
               DurabilityPolicy.BEST_AVAILABLE: "best_available"}
_HISTORY = {HistoryPolicy.KEEP_LAST: "keep_last", HistoryPolicy.KEEP_ALL: "keep_all",
            HistoryPolicy.SYSTEM_DEFAULT: "system_default"}
_LIVELINESS = {LivelinessPolicy.AUTOMATIC: "automatic",
               LivelinessPolicy.MANUAL_BY_TOPIC: "manual_by_topic",
               LivelinessPolicy.SYSTEM_DEFAULT: "system_default",
               LivelinessPolicy.BEST_AVAILABLE: "best_available"}


def qos_spec(q: QoSProfile) -> QosProfileSpec:
    """rclpy QoS profile (as offered by a publisher) -> rosbag2 metadata profile."""
    return QosProfileSpec(
        history=_HISTORY.get(q.history, "unknown"), depth=int(q.depth),
        reliability=_RELIABILITY.get(q.reliability, "unknown"),
        durability=_DURABILITY.get(q.durability, "unknown"),
        deadline_ns=int(q.deadline.nanoseconds), lifespan_ns=int(q.lifespan.nanoseconds),
        liveliness=_LIVELINESS.get(q.liveliness, "unknown"),
        liveliness_lease_duration_ns=int(q.liveliness_lease_duration.nanoseconds),
        avoid_ros_namespace_conventions=bool(q.avoid_ros_namespace_conventions))


def subscription_qos(offered: Sequence[QoSProfile], depth: int = DEFAULT_DEPTH) -> QoSProfile:
    """A QoS that matches every offered profile, reliable/transient-local when all offer it.

    rosbag2's rule: reliable only if every publisher is reliable (a reliable reader does not
    match a best-effort writer), transient-local only if every publisher is.
    """
    reliable = bool(offered) and all(q.reliability == ReliabilityPolicy.RELIABLE
                                     for q in offered)
    latched = bool(offered) and all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL
                                    for q in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def message_class(msgtype: str) -> Any:
    """``pkg/msg/Type`` -> the generated Python class."""
    pkg, _, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def new_topics(node: Node, known: Container[str],
               only: Collection[str] = ()) -> list[tuple[str, str, list[Any]]]:
    """The graph's topics to follow: not in ``known``, in ``only`` (when given), and with at
    least one publisher other than ``node``.

    Returns
    -------
    list of (name, type, publishers)
        The topic name, its (first) type ``pkg/msg/Type`` and the `TopicEndpointInfo` of its
        other publishers (their offered QoS: `subscription_qos`).
    """
    own = node.get_fully_qualified_name()
    found = []
    for name, types in node.get_topic_names_and_types():
        if name in known or (only and name not in only):
            continue
        infos = [i for i in node.get_publishers_info_by_topic(name)
                 if f"{i.node_namespace.rstrip('/')}/{i.node_name}" != own]
        if infos:
            found.append((name, types[0], infos))
    return found


def _hash_string(type_hash: Any) -> str:
    """rclpy's TypeHash (or dict) -> ``RIHS01_<hex>``; "" when unset."""
    version = getattr(type_hash, "version", None)
    value = getattr(type_hash, "value", None)
    if isinstance(type_hash, dict):
        version, value = type_hash.get("version"), type_hash.get("value")
    if not version or not value:
        return ""
    return f"RIHS{int(version):02d}_" + bytes(value).hex()


class Recorder(Node):
    """Subscribes (raw) to every discovered topic and writes what arrives to a bag.

    Parameters
    ----------
    out : str
        Bag directory to create.
    topics : sequence of str, optional
        Only these topics (absolute names); all when empty.
    discovery_period : float
        Graph polling period [s; wall time].
    flush_period : float
        Period [s] of MCAP flushes and ``metadata.yaml`` rewrites (bounds SIGKILL loss).
    **node_kwargs
        For `rclpy.node.Node` (e.g. ``parameter_overrides``).

    With the ROS parameter ``world_description`` or ``world_file`` (`RECORDER_PARAMETERS`) it
    declares the control law's parameters too (defaults: the world's) and stores both in the bag
    (`lf_sim.bag.run_record`); a bad world or parameter raises `NodeConfigError`.
    """

    def __init__(self, out: str, topics: Sequence[str] = (), *, discovery_period: float = 0.5,
                 flush_period: float = 1.0, depth: int = DEFAULT_DEPTH,
                 chunk_size: int = DEFAULT_CHUNK_SIZE, compression: str = "zstd",
                 context: Any = None, **node_kwargs: Any) -> None:
        super().__init__("recorder", context=context, start_parameter_services=False,
                         **node_kwargs)
        self.only = set(topics)
        self.depth = depth
        self.loss = loss.LossCounter()
        self.ended: dict[str, str] = {}
        self._last_loss_warning = float("-inf")
        world = declare_world(self, required=False)
        self.run_record = {} if world is None else run_record(world,
                                                              declare_core(self, world.params))
        self.writer = BagWriter(out, chunk_size=chunk_size, compression=compression,
                                custom_data={"recorded_by": "lf_sim recorder",
                                             **custom_data(self.run_record)})
        if self.run_record:
            self.writer.add_metadata(RECORD, self.run_record)
        self.defs = MessageDefinitions()
        self._recording: dict[str, Any] = {}
        self._skipped: set[str] = set()
        self.received: dict[str, int] = {}
        self._lock = threading.Lock()
        # Wall-clock timers even with use_sim_time (spawn_robots.sh sets it): sim time stands
        # still until /clock arrives, and /clock is one of the topics to discover.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(discovery_period, self.discover, clock=steady)
        self.create_timer(flush_period, self.flush, clock=steady)
        self.discover()

    @property
    def recorded_topics(self) -> list[str]:
        """Topics subscribed so far."""
        return sorted(self._recording)

    def discover(self) -> None:
        """Subscribe to topics that have publishers and are not recorded yet."""
        for name, msgtype, infos in new_topics(self, self._recording.keys() | self._skipped,
                                               self.only):
            self._subscribe(name, msgtype, infos)

    def _subscribe(self, name: str, msgtype: str, infos: Sequence[Any]) -> None:
        try:
            cls = message_class(msgtype)
            msgdef, type_hash = self.defs.get(msgtype)
        except (ImportError, AttributeError, ValueError, UnknownTypeError) as e:
            self.get_logger().warning(f"not recording {name} [{msgtype}]: {e}")
            self._skipped.add(name)
            return
        type_hash = _hash_string(infos[0].topic_type_hash) or type_hash
        offered = [i.qos_profile for i in infos]
        self.writer.add_topic(TopicSpec(name=name, type=msgtype, type_description_hash=type_hash,
                                        offered_qos_profiles=[qos_spec(q) for q in offered]),
                              msgdef)
        self.received[name] = 0

        def on_message(data: bytes, info: Any) -> None:
            self._write(name, data, info)
            self._drain(name, cls)

        # QoS chosen to match every publisher seen now; one that comes later and cannot match
        # is logged (make_subscription).
        self._recording[name] = make_subscription(
            self, cls, name, on_message, subscription_qos(offered, self.depth), raw=True)
        self.get_logger().info(f"recording {name} [{msgtype}]")

    def _drain(self, name: str, cls: Any, limit: int = 256) -> None:
        """Take what else is queued on this subscription now (up to ``limit``).

        One executor wake-up per message costs more than the write itself (rclpy rebuilds its
        wait set each time); taking the queued rest in the same callback roughly doubles the
        sustained rate. Uses the subscription handle's ``take_message`` (what the executor
        calls); without it this is a no-op.
        """
        handle = getattr(self._recording.get(name), "handle", None)
        take = getattr(handle, "take_message", None)
        if take is None:
            return
        with handle:
            for _ in range(limit):
                taken = take(cls, True)
                if taken is None:
                    return
                self._write(name, taken[0], taken[1])

    def _write(self, name: str, data: bytes, info: Any) -> None:
        source = seq = None
        if isinstance(info, dict):
            source, seq = info.get("source_timestamp"), info.get("publication_sequence_number")
        with self._lock:
            self.writer.write(name, data, now_ns(), source)
            self.received[name] += 1
            self.loss.add(name, seq, lambda: self._publisher_count(name))

    def _publisher_count(self, name: str) -> int:
        sub = self._recording.get(name)
        return int(sub.get_publisher_count()) if sub is not None else 1

    def flush(self) -> None:
        """Flush the MCAP and rewrite ``metadata.yaml`` (counts and losses so far); warn about
        losses (at most every `LOSS_WARN_PERIOD_S`)."""
        with self._lock:
            self.writer.flush()
            self.writer.custom_data.update(loss.custom_data(loss.end_record(self.loss)))
            self.writer.write_metadata()
        if time.monotonic() - self._last_loss_warning >= LOSS_WARN_PERIOD_S:
            new = self.loss.new_losses()
            if new:
                self._last_loss_warning = time.monotonic()
                self.get_logger().warning(
                    f"lost {sum(new.values())} messages since the last warning (gaps in the "
                    f"publishers' sequence numbers): "
                    + ", ".join(f"{t} {n}" for t, n in new.items())
                    + f"; {self.loss.lost} in all")

    def close(self, reason: str = "stop", detail: str = "") -> None:
        """Close the bag: the end record (when, ``reason``: `lf_sim.bag.loss.END_REASONS`;
        the losses), summary, footer, final ``metadata.yaml``. Idempotent."""
        with self._lock:
            if self.writer.closed:
                return
            record = loss.end_record(self.loss, now_ns(), reason, detail)
            self.ended = record
            self.writer.add_metadata(loss.RECORD, record)
            self.writer.custom_data.update(loss.custom_data(record))
            self.writer.close()


def build_parser() -> argparse.ArgumentParser:
    """The recorder's command line."""
    p = argparse.ArgumentParser(
        prog="ros2 run lf_sim recorder",
        description="Record every topic (or --topics) to a rosbag2 directory: metadata.yaml "
                    "(version 9) + an MCAP file with the message definitions embedded. Topics "
                    "that appear later are picked up every --discovery-period seconds. "
                    "Messages missed (gaps in the publishers' sequence numbers) are warned "
                    "about while recording, printed per topic at the end and stored in the bag "
                    "with when and why the recording ended. Stop with Ctrl-C or SIGTERM: the "
                    "bag is closed cleanly. After SIGKILL, run: python -m lf_sim.bag.recover DIR",
        epilog="Refused before anything is written (exit status 2, one line): an --out that "
               "exists, is a file, lies below a file or in a folder that cannot be written; a "
               "--topics name that is not an absolute topic name; a number flag outside its "
               "rule (shown with each flag) or not finite. ROS arguments (--ros-args ...) are "
               "passed to rclpy.")
    p.add_argument("--out", required=True,
                   help="bag directory to create (must not exist; created with its parents)")
    p.add_argument("--topics", nargs="+", default=[], metavar="T",
                   help="record only these topics (absolute names); default: all")
    p.add_argument("--discovery-period", type=float, default=0.5, metavar="S",
                   help=checks.with_rule("seconds between graph polls for new topics", RULES,
                                         "--discovery-period", 0.5))
    p.add_argument("--flush-period", type=float, default=1.0, metavar="S",
                   help=checks.with_rule("seconds between MCAP flushes / metadata.yaml "
                                         "rewrites: the most a SIGKILL can lose", RULES,
                                         "--flush-period", 1.0))
    p.add_argument("--depth", type=int, default=DEFAULT_DEPTH,
                   help=checks.with_rule("subscription queue depth [messages]", RULES,
                                         "--depth", DEFAULT_DEPTH))
    p.add_argument("--chunk-size", type=int, default=DEFAULT_CHUNK_SIZE, metavar="BYTES",
                   help=checks.with_rule("MCAP chunk size [bytes]", RULES, "--chunk-size",
                                         DEFAULT_CHUNK_SIZE))
    p.add_argument("--compression", choices=("zstd", "lz4", "none"), default="zstd",
                   help="MCAP chunk compression (default zstd)")
    return p


def check_args(args: argparse.Namespace) -> None:
    """Refuse a command line the recorder cannot run with, before the bag is created.

    Raises
    ------
    InputError
        Naming the flag and the rule (every broken number rule at once).
    """
    out = check_output_dir(args.out)
    if out.exists():
        raise InputError(f"--out {str(out)!r} exists already: the recorder creates a new bag "
                         f"directory and never writes into an existing one")
    checks.refuse(checks.number_errors(args, RULES)
                  + checks.topic_name_errors("--topics", args.topics))


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run lf_sim recorder``."""
    return cli_main("recorder", lambda: record(argv))


def record(argv: Sequence[str] | None = None) -> int:
    """Check the command line, record until SIGINT/SIGTERM, close the bag with its end."""
    args, stop = init_cli(build_parser(), argv)
    ended = {"reason": "stop", "detail": ""}
    node = None
    try:
        check_args(args)
        node = Recorder(args.out, args.topics, discovery_period=args.discovery_period,
                        flush_period=args.flush_period, depth=args.depth,
                        chunk_size=args.chunk_size, compression=args.compression)
        spin_until_stopped(node, stop)
    except ExternalShutdownException:
        ended["reason"] = "shutdown"
    except Exception as e:
        ended.update(reason="error", detail=f"{type(e).__name__}: {e}")
        raise
    finally:
        if stop.signal_name and ended["reason"] == "stop":
            ended["reason"] = stop.signal_name          # "SIGINT", "SIGTERM"
        if node is not None:
            node.close(ended["reason"], ended["detail"])
            print(f"recorder: wrote {node.writer.message_count} messages on "
                  f"{len(node.recorded_topics)} topics to {args.out}; ended by "
                  f"{ended['reason']}", flush=True)
            print(f"recorder: {node.loss.summary()}", flush=True)
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


def spin_until_stopped(node: Recorder, stop: threading.Event, drain_s: float = 2.0) -> None:
    """Spin a dedicated executor until ``stop``; then drain what is queued (up to drain_s)."""
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    try:
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.1)
        # Drain: spin until nothing new arrived for 0.2 s (queued messages are not lost).
        deadline = time.monotonic() + drain_s
        last, idle_since = node.writer.message_count, time.monotonic()
        while time.monotonic() < deadline and time.monotonic() - idle_since < 0.2:
            executor.spin_once(timeout_sec=0.02)
            if node.writer.message_count != last:
                last, idle_since = node.writer.message_count, time.monotonic()
    finally:
        executor.remove_node(node)
        executor.shutdown()


if __name__ == "__main__":
    sys.exit(main())
