"""Live view: every topic of the graph to Foxglove over its WebSocket protocol.

``ros2 run lf_sim foxglove [--host 127.0.0.1] [--port 8765] [--topics T ...]``

Thin node: the graph is polled for topics (`lf_sim.nodes.recorder.new_topics`, the recorder's
rule), each is subscribed raw (serialized CDR, never deserialized) with a QoS that matches its
publishers (`lf_sim.nodes.recorder.subscription_qos`: transient-local when they all are, so
``/sim/status`` and ``/world/markers`` arrive however late the bridge starts), and the bytes go
to `lf_sim.live.LiveView`, which serves them with the bags' ``ros2msg`` schemas. Works on a
live run and on ``ros2 run lf_sim replay BAG``.

Foxglove's log time of a message is the bridge's ROS time when it arrived: sim time (the
newest ``/clock``) by default, as every lf node but the simulator runs; ``--clock wall`` for
runs without a simulator (hardware). The header stamps are not read (that would need a
deserialization). The server also broadcasts the time on every ``/clock`` (its Time
capability).

The command line is checked first (`check_args`); a port that cannot be listened on is refused
in the same way (one line, exit status 2). SIGINT and SIGTERM stop it cleanly.
"""

from __future__ import annotations

import argparse
import sys
import threading
from typing import Any, Sequence

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy

from lf_nav.errors import cli_main
from lf_sim.bag import checks
from lf_sim.bag.msgdefs import MessageDefinitions, UnknownTypeError
from lf_sim.live import DEFAULT_HOST, DEFAULT_PORT, LiveView, is_loopback, parse_port
from lf_sim.nodes.recorder import message_class, new_topics, subscription_qos

#: Subscription queue depth [messages]: a live view drops rather than lags.
DEPTH = 100
#: How often the kept messages of latched topics are re-sent to new subscribers [s; wall].
LATCHED_PERIOD_S = 0.1
RULES = {"--discovery-period": "> 0"}
CLOCK_TOPIC = "/clock"


class FoxgloveBridge(Node):
    """Subscribes (raw) to every discovered topic and hands the bytes to a `LiveView`.

    Parameters
    ----------
    view : LiveView
        The server the messages go to.
    topics : sequence of str, optional
        Only these topics (absolute names); all when empty.
    discovery_period : float
        Graph polling period [s; wall time].
    sim_time : bool
        Run on sim time (``use_sim_time``: log times from ``/clock``); False: the system clock.
    context : rclpy.Context, optional
    **node_kwargs
        For `rclpy.node.Node`.
    """

    def __init__(self, view: LiveView, topics: Sequence[str] = (), *,
                 discovery_period: float = 0.5, sim_time: bool = True, context: Any = None,
                 **node_kwargs: Any) -> None:
        overrides = [*node_kwargs.pop("parameter_overrides", []),
                     Parameter("use_sim_time", Parameter.Type.BOOL, sim_time)]
        super().__init__("foxglove", context=context, start_parameter_services=False,
                         parameter_overrides=overrides, **node_kwargs)
        self.view = view
        self.only = set(topics)
        self.defs = MessageDefinitions()
        self.subscriptions_by_topic: dict[str, Any] = {}
        self.received: dict[str, int] = {}
        self._skipped: set[str] = set()
        # Wall-clock timers: sim time stands still until /clock, one of the topics to find.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(discovery_period, self.discover, clock=steady)
        self.create_timer(LATCHED_PERIOD_S, self.view.replay_latched, clock=steady)
        self.discover()

    def discover(self) -> None:
        """Bridge the topics that have publishers and are not bridged yet."""
        known = self.subscriptions_by_topic.keys() | self._skipped
        for name, msgtype, infos in new_topics(self, known, self.only):
            self._bridge(name, msgtype, infos)

    def _bridge(self, name: str, msgtype: str, infos: Sequence[Any]) -> None:
        try:
            cls = message_class(msgtype)
            msgdef, _ = self.defs.get(msgtype)
        except (ImportError, AttributeError, ValueError, UnknownTypeError) as e:
            self.get_logger().warning(f"not serving {name} [{msgtype}]: {e}")
            self._skipped.add(name)
            return
        qos = subscription_qos([i.qos_profile for i in infos], DEPTH)
        self.view.add_channel(name, msgtype, msgdef,
                              latched=qos.durability == DurabilityPolicy.TRANSIENT_LOCAL)
        self.received[name] = 0

        def on_message(data: bytes) -> None:
            now = self.get_clock().now().nanoseconds
            self.view.log(name, data, now)
            self.received[name] += 1
            if name == CLOCK_TOPIC:
                self.view.broadcast_time(now)

        self.subscriptions_by_topic[name] = self.create_subscription(cls, name, on_message, qos,
                                                                     raw=True)
        self.get_logger().info(f"serving {name} [{msgtype}]")


def build_parser() -> argparse.ArgumentParser:
    """The bridge's command line."""
    p = argparse.ArgumentParser(
        prog="ros2 run lf_sim foxglove",
        description="Serve every topic of the ROS graph (live, or from 'ros2 run lf_sim "
                    "replay BAG') to Foxglove: open Foxglove, 'Open connection', 'Foxglove "
                    "WebSocket', ws://HOST:PORT, then import the layout docs/foxglove/lf.json. "
                    "Messages go out as the CDR bytes received, with the message definitions "
                    "the bags embed; topics that appear later are picked up every "
                    "--discovery-period seconds. Stop with Ctrl-C or SIGTERM.",
        epilog="Security: the server has no authentication and no encryption, and anyone who "
               "reaches it sees every topic. It listens on loopback (127.0.0.1) by default; "
               "to view a robot's graph from another machine, prefer an SSH tunnel "
               "(ssh -L 8765:127.0.0.1:8765 robot) to --host 0.0.0.0. Refused (exit status 2, "
               "one line): a --port that is not an integer in [0, 65535], a host:port that "
               "cannot be listened on (unknown host, port in use), a --topics name that is not "
               "absolute, a --discovery-period that is not > 0. ROS arguments (--ros-args ...) "
               "are passed to rclpy.")
    p.add_argument("--host", default=DEFAULT_HOST,
                   help=f"address to listen on (default {DEFAULT_HOST}: this machine only)")
    p.add_argument("--port", default=str(DEFAULT_PORT),
                   help=f"TCP port, 0 = any free one (default {DEFAULT_PORT}, Foxglove's)")
    p.add_argument("--topics", nargs="+", default=[], metavar="T",
                   help="serve only these topics (absolute names); default: all")
    p.add_argument("--discovery-period", type=float, default=0.5, metavar="S",
                   help=checks.with_rule("seconds between graph polls for new topics", RULES,
                                         "--discovery-period", 0.5))
    p.add_argument("--clock", choices=("sim", "wall"), default="sim",
                   help="the messages' log time in Foxglove: the bridge's ROS time at receive, "
                        "sim = from /clock (use_sim_time; default), wall = the system clock "
                        "(runs without a simulator)")
    return p


def check_args(args: argparse.Namespace) -> None:
    """Refuse a command line the bridge cannot run with (before the server starts).

    Raises
    ------
    InputError
        Naming the flag and the rule (``--port`` first, then the others at once).
    """
    args.port = parse_port(args.port)
    checks.refuse(checks.number_errors(args, RULES)
                  + checks.topic_name_errors("--topics", args.topics))


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run lf_sim foxglove``."""
    return cli_main("foxglove", lambda: serve(argv))


def serve(argv: Sequence[str] | None = None) -> int:
    """Check the command line, start the server and the node, serve until SIGINT/SIGTERM."""
    from lf_nav.ros_toolkit import init_cli
    args, stop = init_cli(build_parser(), argv)
    view = node = None
    try:
        check_args(args)
        view = LiveView(args.host, args.port)
        if not is_loopback(args.host):
            print(f"foxglove: warning: listening on {args.host}, not loopback: anyone who "
                  "reaches this port sees every topic (no authentication, no encryption)",
                  file=sys.stderr, flush=True)
        node = FoxgloveBridge(view, args.topics, discovery_period=args.discovery_period,
                              sim_time=args.clock == "sim")
        print(f"foxglove: serving on {view.url} (Foxglove: Open connection, Foxglove "
              f"WebSocket; layout docs/foxglove/lf.json)", flush=True)
        spin_until_stopped(node, stop)
    except ExternalShutdownException:
        pass
    finally:
        if node is not None:
            print(f"foxglove: served {sum(node.received.values())} messages on "
                  f"{len(node.received)} topics", flush=True)
            node.destroy_node()
        if view is not None:
            view.stop()
        rclpy.try_shutdown()
    return 0


def spin_until_stopped(node: Node, stop: threading.Event) -> None:
    """Spin a dedicated executor until ``stop`` (SIGINT/SIGTERM) or shutdown."""
    from lf_nav.ros_toolkit import STOP_POLL
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    try:
        while not stop.is_set() and node.context.ok():
            executor.spin_once(timeout_sec=STOP_POLL)
    finally:
        executor.remove_node(node)
        executor.shutdown()


if __name__ == "__main__":
    sys.exit(main())
