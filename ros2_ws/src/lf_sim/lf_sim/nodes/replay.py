"""Replay node: publish a bag's messages with their recorded timing (scaled) and ``/clock``.

``ros2 run lf_sim replay BAG [--rate X] [--topics ...] [--loop] [--start S]``

The schedule is :func:`lf_sim.bag.replay.plan`; this node only creates one publisher per topic
(with the recorded offered reliability/durability) and publishes the serialized bytes when due.
A message published more than `LATE_S` after its due time is late: the replay warns (at most
every `LATE_WARN_PERIOD_S`) and its final line says how many were late and by how much. The
command line and the bag are checked before anything is published (`check_args`).
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import sys
import threading
import time
from typing import Any, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from lf_nav.errors import cli_main
from lf_sim.bag import checks, replay as schedule
from lf_sim.bag.reader import BagReader
from lf_sim.bag.writer import QosProfileSpec
from lf_sim.nodes.recorder import message_class

REPLAY_DEPTH = 1000
# Bags up to this MCAP size are read into memory before the replay clock starts.
PRELOAD_BYTES = 512 * 2**20
#: A message published more than this after its due time is late [s; wall time].
LATE_S = 0.25
#: Late messages are warned about at most this often [s; wall time].
LATE_WARN_PERIOD_S = 2.0


def publisher_qos(offered: Sequence[QosProfileSpec]) -> QoSProfile:
    """The QoS to replay a topic with: what its (first) recorded publisher offered."""
    q = offered[0] if offered else QosProfileSpec()
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=REPLAY_DEPTH,
        reliability=(ReliabilityPolicy.BEST_EFFORT if q.reliability == "best_effort"
                     else ReliabilityPolicy.RELIABLE),
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if q.durability == "transient_local"
                    else DurabilityPolicy.VOLATILE))


@dataclasses.dataclass
class PlayStats:
    """What one :meth:`Replay.play` did: counts and the timing error [s] of each publish."""

    published: int = 0
    loops: int = 0
    errors_s: list[float] = dataclasses.field(default_factory=list)
    late: int = 0
    max_lag_s: float = 0.0

    def summary(self, rate: float) -> str:
        """The replay's final line: counts, timing error, and whether it kept its rate."""
        errs = sorted(abs(e) for e in self.errors_s) or [0.0]
        line = (f"published {self.published} messages, timing error median "
                f"{errs[len(errs) // 2] * 1e3:.2f} ms, max {errs[-1] * 1e3:.2f} ms")
        if not self.late:
            return line + f"; none more than {LATE_S * 1e3:.0f} ms late"
        return (line + f"; {self.late} messages ({100 * self.late / self.published:.1f} %) more "
                f"than {LATE_S * 1e3:.0f} ms late, up to {self.max_lag_s:.3f} s: could not "
                f"keep --rate {rate:g}")


class Replay(Node):
    """Publishers for a bag's topics; :meth:`play` runs the schedule (no spinning needed).

    Parameters
    ----------
    bag : str
        Bag directory.
    topics : sequence of str, optional
        Only these topics (``/clock`` of the bag always).
    rate : float
        Speed factor.
    start_s : float
        Bag seconds to skip.
    loop : bool
        Start over at the end, until stopped.
    clock_hz : float
        Synthesized ``/clock`` rate when the bag has no ``/clock`` (0 = none).
    timing : {"publish", "log"}
        Replay by the recorded publish (source) times (default) or receive times.
    preload_bytes : int
        Read bags whose MCAP is at most this big into memory first (else stream) [bytes].
    """

    def __init__(self, bag: str, *, topics: Sequence[str] = (), rate: float = 1.0,
                 start_s: float = 0.0, loop: bool = False, clock_hz: float = 100.0,
                 timing: str = "publish", preload_bytes: int = PRELOAD_BYTES,
                 context: Any = None) -> None:
        super().__init__("replay", context=context, start_parameter_services=False)
        checks.refuse(schedule.validate_options(rate, start_s, timing, clock_hz=clock_hz))
        self.bag, self.topics, self.rate = bag, list(topics), rate
        self.start_s, self.loop, self.clock_hz = start_s, loop, clock_hz
        self.preload_bytes = preload_bytes
        self.timing = timing
        with BagReader(bag) as reader:
            schedule.check_bag_options(reader, self.topics, start_s)
            offered = {n: t.offered_qos_profiles for n, t in reader.topics.items()}
            types = schedule.replay_topics(reader, self.topics)
            if schedule.CLOCK_TOPIC not in reader.topics and clock_hz <= 0:
                types.pop(schedule.CLOCK_TOPIC)
        self.publishers_by_topic = {
            name: self.create_publisher(message_class(msgtype), name,
                                        publisher_qos(offered.get(name, [])))
            for name, msgtype in types.items()}

    def play(self, stop: threading.Event | None = None) -> PlayStats:
        """Publish the schedule in real time (times ``1/rate``), once or until ``stop``."""
        stop = stop or threading.Event()
        stats = PlayStats()
        while not stop.is_set():
            with BagReader(self.bag) as reader:
                items: Any = schedule.plan(reader, topics=self.topics, rate=self.rate,
                                           start_s=self.start_s, clock_hz=self.clock_hz,
                                           timing=self.timing)
                preload = reader.path.stat().st_size <= self.preload_bytes
                if preload:
                    # read (and decompress) before the clock starts, and keep the garbage
                    # collector off these objects: no stalls while publishing
                    items = list(items)
                    gc.collect()
                    gc.freeze()
                try:
                    if not self._publish_in_time(items, stop, stats):
                        return stats
                finally:
                    if preload:
                        gc.unfreeze()
            stats.loops += 1
            if not self.loop:
                break
        return stats

    def _publish_in_time(self, items: Any, stop: threading.Event, stats: PlayStats) -> bool:
        """Publish each item at its due time; False when stopped."""
        t0 = time.monotonic()
        pubs = self.publishers_by_topic
        warned_at, late_at_warning = float("-inf"), stats.late
        for item in items:
            delay = t0 + item.offset_s - time.monotonic()
            if delay > 0 and stop.wait(delay):
                return False
            pubs[item.topic].publish(item.data)
            now = time.monotonic()
            lag = now - t0 - item.offset_s
            stats.errors_s.append(lag)
            stats.published += 1
            if lag > LATE_S:
                stats.late += 1
                stats.max_lag_s = max(stats.max_lag_s, lag)
                if now - warned_at >= LATE_WARN_PERIOD_S:
                    self.get_logger().warning(
                        f"behind schedule: {stats.late - late_at_warning} more messages over "
                        f"{LATE_S * 1e3:.0f} ms late (now {lag:.3f} s): cannot keep --rate "
                        f"{self.rate:g}")
                    warned_at, late_at_warning = now, stats.late
        return True

    def wait_for_delivery(self, timeout_s: float = 2.0) -> bool:
        """Wait until every reliable subscriber acknowledged what was published."""
        from rclpy.duration import Duration
        ok = True
        for pub in self.publishers_by_topic.values():
            if pub.qos_profile.reliability == ReliabilityPolicy.RELIABLE:
                ok = pub.wait_for_all_acked(Duration(seconds=timeout_s)) and ok
        return ok


def build_parser() -> argparse.ArgumentParser:
    """The replay command line."""
    rules = schedule.RULES
    p = argparse.ArgumentParser(
        prog="ros2 run lf_sim replay",
        description="Publish a bag's messages with their recorded timing (divided by --rate). "
                    "/clock: replayed from the bag when it holds one (bags of the stack do), "
                    "else synthesized from the bag time at --clock-hz; never both. Messages "
                    f"published more than {LATE_S * 1e3:.0f} ms after their due time are "
                    "warned about and counted in the final line.",
        epilog="Refused before anything is published (exit status 2, one line): a BAG that "
               "does not exist or is not a readable, complete rosbag2 MCAP bag (a truncated "
               "one names the recover command); a --topics name that is not absolute or not "
               "in the bag; a --start past the bag's end; a number flag outside its rule "
               "(shown with each flag) or not finite.")
    p.add_argument("bag", help="bag directory (metadata.yaml + .mcap)")
    p.add_argument("--rate", type=float, default=1.0,
                   help=checks.with_rule("speed factor", rules, "--rate", 1))
    p.add_argument("--topics", nargs="+", default=[], metavar="T",
                   help="replay only these topics (and /clock)")
    p.add_argument("--loop", action="store_true", help="start over at the end until stopped")
    p.add_argument("--start", type=float, default=0.0, metavar="S",
                   help=checks.with_rule("skip the first S seconds of the bag, at most its "
                                         "length", rules, "--start", 0))
    p.add_argument("--clock-hz", type=float, default=100.0, metavar="HZ",
                   help=checks.with_rule("rate of the synthesized /clock for bags without one, "
                                         "0 = none", rules, "--clock-hz", 100))
    p.add_argument("--timing", choices=schedule.TIMINGS, default="publish",
                   help="replay by the messages' recorded publish (source) times: the original "
                        "timing and order (default); or by their receive (log) times, like "
                        "ros2 bag play")
    p.add_argument("--delay", type=float, default=1.0, metavar="S",
                   help=checks.with_rule("wall seconds to wait before publishing, for "
                                         "discovery", rules, "--delay", 1))
    return p


def check_args(args: argparse.Namespace) -> None:
    """Refuse a command line the replay cannot run with: the numbers and names, then the bag
    (readable, complete, every chunk intact, holding ``--topics``, longer than ``--start``)."""
    checks.refuse(schedule.validate_options(args.rate, args.start, args.timing,
                                            clock_hz=args.clock_hz, delay_s=args.delay)
                  + checks.topic_name_errors("--topics", args.topics))
    with BagReader(args.bag) as reader:
        reader.check_chunks()
        schedule.check_bag_options(reader, args.topics, args.start)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run lf_sim replay``."""
    return cli_main("replay", lambda: replay(argv))


def replay(argv: Sequence[str] | None = None) -> int:
    """Check the command line and the bag, then publish it (until done or SIGINT/SIGTERM)."""
    from lf_nav.ros_toolkit import init_cli
    args, stop = init_cli(build_parser(), argv)
    node = None
    try:
        check_args(args)
        node = Replay(args.bag, topics=args.topics, rate=args.rate, start_s=args.start,
                      loop=args.loop, clock_hz=args.clock_hz, timing=args.timing)
        if not stop.wait(args.delay):
            stats = node.play(stop)
            node.wait_for_delivery()
            print(f"replay: {stats.summary(args.rate)}", flush=True)
    except ExternalShutdownException:
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
