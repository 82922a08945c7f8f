"""Replay schedule: bag in, ``(time, topic, message bytes)`` out. No ROS here.

Message k of the bag, sent at ``t_k`` [ns], is due ``((t_k - t_0) / 1e9 - start) / rate``
seconds [wall] after replay starts, where ``t_0`` is the bag's first such time and ``start``
[s of bag time] skips the head of the bag. ``t_k`` is the message's publish time (the source
timestamp the recorder stored: when the original was sent) by default, so the replay has the
original timing and order even where the recorder received a burst late; ``timing="log"``
replays by receive time (what ``ros2 bag play`` does). ``/clock``:

* the bag holds ``/clock`` (every bag of the stack: the simulator publishes it): it is replayed
  like any topic, and no other clock is made (never two clocks);
* the bag has none: a ``rosgraph_msgs/Clock`` carrying the bag time ``t_k`` is scheduled at
  ``clock_hz`` (what ``ros2 bag play --clock`` does), before the data due at the same time.

A replay that skips the head of the bag (``start`` > 0) first publishes, at once, the last
skipped message of each latched topic (every recorded publisher offered transient-local
durability: ``/tf_static``, ``/world/markers``, ``/sim/status``), so that a viewer joining there
still has the static transforms and the world, as a late subscriber of the run would have.
"""

from __future__ import annotations

import dataclasses
import heapq
import itertools
import struct
from typing import Callable, Iterable, Iterator, Sequence

from lf_sim.bag.checks import number_errors, refuse
from lf_sim.bag.reader import BagError, BagReader, RawMessage, in_publish_order

CLOCK_TOPIC = "/clock"
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
TIMINGS = ("publish", "log")


@dataclasses.dataclass(frozen=True)
class Scheduled:
    """One publication of a replay: due ``offset_s`` [s; wall, since replay start]."""

    offset_s: float
    bag_time_ns: int
    topic: str
    type: str
    data: bytes


def clock_cdr(t_ns: int) -> bytes:
    """CDR (little endian) of ``rosgraph_msgs/Clock{clock: builtin_interfaces/Time(t_ns)}``."""
    sec, nsec = divmod(int(t_ns), 1_000_000_000)
    return b"\x00\x01\x00\x00" + struct.pack("<iI", sec, nsec)


def _offset(t_ns: int, t0_ns: int, rate: float, start_s: float) -> float:
    return ((t_ns - t0_ns) / 1e9 - start_s) / rate


def _log_time(m: RawMessage) -> int:
    return m.log_time_ns


def _publish_time(m: RawMessage) -> int:
    return m.publish_time_ns


def message_schedule(messages: Iterable[RawMessage], t0_ns: int, *, rate: float = 1.0,
                     start_s: float = 0.0,
                     time_of: Callable[[RawMessage], int] = _log_time) -> Iterator[Scheduled]:
    """Due times of recorded messages (in ``time_of`` order in, same order out)."""
    for m in messages:
        t = time_of(m)
        off = _offset(t, t0_ns, rate, start_s)
        if off >= 0.0:
            yield Scheduled(off, t, m.topic, m.type, m.data)


def clock_schedule(t0_ns: int, t1_ns: int, *, rate: float = 1.0, start_s: float = 0.0,
                   clock_hz: float = 100.0) -> Iterator[Scheduled]:
    """A synthesized ``/clock`` every ``1/clock_hz`` s of bag time over [t0 + start, t1]."""
    if clock_hz <= 0:
        return
    step_ns = int(round(1e9 / clock_hz))
    t = t0_ns + int(round(start_s * 1e9))
    while t <= t1_ns:
        yield Scheduled(_offset(t, t0_ns, rate, start_s), t, CLOCK_TOPIC, CLOCK_TYPE,
                        clock_cdr(t))
        t += step_ns


#: The rules of the replay's numbers (`lf_sim.bag.checks`); every value must be finite too.
RULES = {"--rate": "> 0", "--start": ">= 0", "--clock-hz": (">= 0", "<= 10000"),
         "--delay": ">= 0"}


def validate_options(rate: float, start_s: float, timing: str = "publish", *,
                     clock_hz: float = 100.0, delay_s: float = 0.0) -> list[str]:
    """Every broken rule of the replay options (empty when fine)."""
    errors = number_errors({"--rate": rate, "--start": start_s, "--clock-hz": clock_hz,
                            "--delay": delay_s}, RULES)
    if timing not in TIMINGS:
        errors.append(f"--timing must be one of {TIMINGS}, got {timing!r}")
    return errors


def check_bag_options(reader: BagReader, topics: Sequence[str], start_s: float) -> None:
    """Refuse options the bag cannot serve: ``topics`` it does not hold, a ``start_s`` past
    its end."""
    missing = [t for t in topics if t not in reader.topics]
    if missing:
        raise BagError(f"{reader.path}: no topic {missing} (has {sorted(reader.topics)})")
    length_s = (reader.end_ns - reader.start_ns) / 1e9
    if start_s > length_s:
        raise BagError(f"--start {start_s:g} s is past the end of {reader.path} "
                       f"({length_s:.3f} s long)")


def plan(reader: BagReader, *, topics: Sequence[str] | None = None, rate: float = 1.0,
         start_s: float = 0.0, clock_hz: float = 100.0,
         timing: str = "publish") -> Iterator[Scheduled]:
    """The whole replay of one pass over ``reader``'s bag, in due-time order.

    Parameters
    ----------
    topics : sequence of str, optional
        Replay only these (``/clock`` from the bag is always kept when present).
    rate : float
        Playback speed factor (2 = twice as fast).
    start_s : float
        Seconds of bag time to skip.
    clock_hz : float
        Rate [Hz of bag time] of the synthesized ``/clock`` when the bag has none; 0 = none.
    timing : {"publish", "log"}
        Replay by the messages' publish (source) times, or by their receive (log) times.
    """
    refuse(validate_options(rate, start_s, timing, clock_hz=clock_hz))
    wanted = None
    if topics:
        wanted = list(dict.fromkeys(list(topics) + ([CLOCK_TOPIC] if CLOCK_TOPIC in
                                                    reader.topics else [])))
    if timing == "log":
        t0 = reader.start_ns
        raw: Iterator[RawMessage] = reader.messages(wanted,
                                                    start_ns=t0 + int(start_s * 1e9))
        time_of = _log_time
    else:
        raw = in_publish_order(reader.messages(wanted))
        first = next(raw, None)
        if first is None:
            return iter(())
        t0 = first.publish_time_ns
        raw = itertools.chain([first], raw)
        time_of = _publish_time
    msgs: Iterator[Scheduled] = message_schedule(raw, t0, rate=rate, start_s=start_s,
                                                 time_of=time_of)
    latched = latched_topics(reader, wanted)
    if start_s > 0 and latched:
        msgs = itertools.chain(_latched_at_start(reader, latched, t0, start_s, time_of), msgs)
    if CLOCK_TOPIC in reader.topics:
        return msgs
    clock = clock_schedule(t0, reader.end_ns, rate=rate, start_s=start_s, clock_hz=clock_hz)
    # clock first on equal due times, so consumers see the time before the data stamped at it
    return heapq.merge(clock, msgs, key=lambda s: (s.offset_s, s.topic != CLOCK_TOPIC))


def latched_topics(reader: BagReader, topics: Sequence[str] | None = None) -> list[str]:
    """The bag's topics (of ``topics``, if given) whose every recorded publisher offered
    transient-local durability."""
    return [n for n, t in reader.topics.items() if (not topics or n in topics)
            and t.offered_qos_profiles
            and all(q.durability == "transient_local" for q in t.offered_qos_profiles)]


def _latched_at_start(reader: BagReader, latched: Sequence[str], t0_ns: int, start_s: float,
                      time_of: Callable[[RawMessage], int]) -> list[Scheduled]:
    """The last message of each latched topic before bag second ``start_s``, due at once."""
    cut = t0_ns + int(round(start_s * 1e9))
    last: dict[str, RawMessage] = {}
    for m in reader.messages(latched):
        if time_of(m) < cut and (m.topic not in last or time_of(m) >= time_of(last[m.topic])):
            last[m.topic] = m
    return [Scheduled(0.0, time_of(m), m.topic, m.type, m.data)
            for m in sorted(last.values(), key=time_of)]


def replay_topics(reader: BagReader, topics: Sequence[str] | None = None) -> dict[str, str]:
    """Topic -> type of everything a replay publishes (including a synthesized ``/clock``)."""
    out = {n: t.type for n, t in reader.topics.items() if not topics or n in topics
           or n == CLOCK_TOPIC}
    out.setdefault(CLOCK_TOPIC, CLOCK_TYPE)
    return out
