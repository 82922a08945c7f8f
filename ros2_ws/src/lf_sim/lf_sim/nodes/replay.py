"""Replay node: publish a bag's messages with their recorded timing (scaled) and ``/clock``.

``ros2 run lf_sim replay BAG [--rate X] [--topics ...] [--loop] [--start S]``

The schedule is :func:`lf_sim.bag.replay.plan`; this node only creates one publisher per topic
(with the recorded offered reliability/durability) and publishes the serialized bytes when due.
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

from lf_sim.bag import replay as schedule
from lf_sim.bag.reader import BagError, BagReader
from lf_sim.bag.writer import QosProfileSpec
from lf_sim.nodes.recorder import message_class

REPLAY_DEPTH = 1000
# Bags up to this MCAP size are read into memory before the replay clock starts.
PRELOAD_BYTES = 512 * 2**20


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
        errors = schedule.validate_options(rate, start_s, timing)
        if errors:
            raise ValueError("; ".join(errors))
        self.bag, self.topics, self.rate = bag, list(topics), rate
        self.start_s, self.loop, self.clock_hz = start_s, loop, clock_hz
        self.preload_bytes = preload_bytes
        self.timing = timing
        with BagReader(bag) as reader:
            missing = [t for t in self.topics if t not in reader.topics]
            if missing:
                raise BagError(f"{bag}: no topic {missing} (has {sorted(reader.topics)})")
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
        for item in items:
            delay = t0 + item.offset_s - time.monotonic()
            if delay > 0 and stop.wait(delay):
                return False
            pubs[item.topic].publish(item.data)
            stats.errors_s.append(time.monotonic() - t0 - item.offset_s)
            stats.published += 1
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
    p = argparse.ArgumentParser(
        prog="ros2 run lf_sim replay",
        description="Publish a bag's messages with their recorded timing (divided by --rate). "
                    "/clock: replayed from the bag when it holds one (bags of the stack do), "
                    "else synthesized from the bag time at --clock-hz; never both.")
    p.add_argument("bag", help="bag directory (metadata.yaml + .mcap)")
    p.add_argument("--rate", type=float, default=1.0, help="speed factor (default 1)")
    p.add_argument("--topics", nargs="+", default=[], metavar="T",
                   help="replay only these topics (and /clock)")
    p.add_argument("--loop", action="store_true", help="start over at the end until stopped")
    p.add_argument("--start", type=float, default=0.0, metavar="S",
                   help="skip the first S seconds of the bag")
    p.add_argument("--clock-hz", type=float, default=100.0, metavar="HZ",
                   help="rate of the synthesized /clock for bags without one (0 = none)")
    p.add_argument("--timing", choices=schedule.TIMINGS, default="publish",
                   help="replay by the messages' recorded publish (source) times: the original "
                        "timing and order (default); or by their receive (log) times, like "
                        "ros2 bag play")
    p.add_argument("--delay", type=float, default=1.0, metavar="S",
                   help="wall seconds to wait before publishing, for discovery (default 1)")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run lf_sim replay``."""
    from lf_nav.ros_toolkit import init_cli
    args, stop = init_cli(build_parser(), argv)
    node = None
    try:
        node = Replay(args.bag, topics=args.topics, rate=args.rate, start_s=args.start,
                      loop=args.loop, clock_hz=args.clock_hz, timing=args.timing)
        if not stop.wait(max(args.delay, 0.0)):
            stats = node.play(stop)
            node.wait_for_delivery()
            errs = sorted(abs(e) for e in stats.errors_s) or [0.0]
            print(f"replay: published {stats.published} messages, timing error median "
                  f"{errs[len(errs) // 2] * 1e3:.2f} ms, max {errs[-1] * 1e3:.2f} ms",
                  flush=True)
    except (BagError, ValueError) as e:
        print(f"replay: {e}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
