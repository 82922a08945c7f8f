"""Messages a recording missed, from the publishers' sequence numbers; the bag's end record.

No ROS here (the recorder hands over numbers). Every DDS writer numbers its samples 1, 2, 3, ...
and rmw reports the number with each message (``MessageInfo`` ``publication_sequence_number``).
A gap in one publisher's numbers is a message the recorder did not get: dropped from a full
subscription queue, replaced in a reliable writer's full history, or lost by a best-effort link.

rclpy of ROS 2 Jazzy reports the sequence number but not the publisher's GID (rmw has it;
rclpy's message info dict leaves it out), so the samples of several publishers on one topic are
told apart by their numbers (`SequenceGaps`): each publisher's numbers increase by one, so a
sample continues the stream whose last number is one below it; a sample that fills a counted
gap (a late, reordered one) is taken back; a number at or below every stream's last is a new
(or restarted) publisher; a number above is a gap in the stream closest below it, unless fewer
streams are known than the topic has publishers, when it is a publisher that joined late (its
earlier samples were sent before the recorder matched it, which is no loss).

With one publisher on a topic (every topic of the stack but ``/rosout`` and
``/parameter_events``) the count is exact. With several it is an estimate, and flagged as one
(`SequenceGaps.estimated`, ``loss_estimated_topics``): without the GID, "publisher A stopped
after 3 and B lost its 3" and "A went on with 4, B stopped after 2" are the same numbers.
Messages after the last one received are never seen, so a loss at the very end of a recording
cannot be counted.

The end record (`end_record`): when and why the recording ended, the counts, stored as the MCAP
metadata record `RECORD` and in ``metadata.yaml`` ``custom_data`` under ``lf_sim.recording.``.
"""

from __future__ import annotations

import dataclasses
import json
from typing import Callable, Mapping

__all__ = ["SequenceGaps", "LossCounter", "RECORD", "END_REASONS", "LOSS_KEYS", "END_KEYS",
           "end_record", "loss_custom_data", "custom_data", "from_custom_data"]

#: The MCAP metadata record with the recording's end and losses (`end_record`).
RECORD = "lf_sim.recording"
_PREFIX = RECORD + "."
#: Why a recording ended: a signal (SIGINT, SIGTERM), the program closed it (``stop``), rclpy
#: was shut down from outside (``shutdown``), or an error stopped the recorder (``error``).
END_REASONS = ("SIGINT", "SIGTERM", "stop", "shutdown", "error")
#: The record's keys: totals and per-topic counts (JSON objects topic -> count) and the end.
LOSS_KEYS = ("lost_messages", "lost_by_topic", "loss_estimated_topics", "unnumbered_messages")
END_KEYS = ("end_time_ns", "end_reason", "end_detail")

_MAX_OPEN_GAPS = 256


@dataclasses.dataclass
class _Stream:
    """One publisher's sequence numbers as seen so far: the last, and gaps still open."""

    last: int
    used: int
    gaps: list[list[int]] = dataclasses.field(default_factory=list)   # [first, last] missing

    def gap(self, seq: int) -> int:
        """``seq`` follows ``last`` with a gap: the number of messages missed."""
        missed = seq - self.last - 1
        self.gaps.append([self.last + 1, seq - 1])
        del self.gaps[:-_MAX_OPEN_GAPS]    # older gaps are final
        self.last = seq
        return missed

    def fill(self, seq: int) -> bool:
        """Take ``seq`` out of an open gap (a late sample); whether it was in one."""
        for k, (lo, hi) in enumerate(self.gaps):
            if lo <= seq <= hi:
                parts = [[lo, seq - 1]] if seq > lo else []
                parts += [[seq + 1, hi]] if seq < hi else []
                self.gaps[k:k + 1] = parts
                return True
        return False


class SequenceGaps:
    """Messages missed on one topic, counted from its publishers' sequence numbers.

    See the module docstring for how the samples of several publishers are told apart.
    """

    def __init__(self) -> None:
        self.lost = 0
        self.received = 0
        self.unnumbered = 0
        self._streams: list[_Stream] = []
        self._hot: _Stream | None = None
        self._tick = 0
        self.estimated = False

    @property
    def streams(self) -> int:
        """Publishers (sequence streams) told apart so far."""
        return len(self._streams)

    def add(self, seq: int | None, publishers: int | Callable[[], int] = 1) -> int:
        """Account one received message; return how many more are counted lost (-1: a late
        one filled a gap).

        Parameters
        ----------
        seq : int or None
            Its ``publication_sequence_number``; None or 0 when the rmw gives none.
        publishers : int or callable
            The topic's publishers now (called only when ``seq`` continues no stream).
        """
        self.received += 1
        if not seq or seq < 0:
            self.unnumbered += 1
            return 0
        self._tick += 1
        hot = self._hot
        if hot is not None and seq == hot.last + 1:
            hot.last, hot.used = seq, self._tick
            return 0
        for s in self._streams:
            if seq == s.last + 1:
                s.last, s.used, self._hot = seq, self._tick, s
                return 0
        for s in self._streams:
            if s.fill(seq):
                s.used = self._tick
                self.lost -= 1
                return -1
        known = publishers() if callable(publishers) else publishers
        below = [s for s in self._streams if s.last < seq]
        if below and len(self._streams) >= known:
            s = max(below, key=lambda b: b.last)
            missed = s.gap(seq)
            s.used, self._hot = self._tick, s
            self.lost += missed
            return missed
        if self._streams and len(self._streams) >= max(known, 1):
            # a restarted publisher: forget the stream heard from least recently
            self._streams.remove(min(self._streams, key=lambda b: b.used))
        self._hot = _Stream(seq, self._tick)
        self._streams.append(self._hot)
        self.estimated = self.estimated or len(self._streams) > 1
        return 0


class LossCounter:
    """`SequenceGaps` of every topic of a recording, and what is new since the last warning."""

    def __init__(self) -> None:
        self.topics: dict[str, SequenceGaps] = {}
        self._warned: dict[str, int] = {}

    def add(self, topic: str, seq: int | None,
            publishers: int | Callable[[], int] = 1) -> int:
        """Account one message of ``topic`` (see `SequenceGaps.add`)."""
        gaps = self.topics.get(topic)
        if gaps is None:
            gaps = self.topics[topic] = SequenceGaps()
        return gaps.add(seq, publishers)

    @property
    def lost(self) -> int:
        """Messages missed on every topic."""
        return sum(g.lost for g in self.topics.values())

    def lost_by_topic(self) -> dict[str, int]:
        """Topic -> messages missed, topics with losses only (sorted by name)."""
        return {t: g.lost for t, g in sorted(self.topics.items()) if g.lost}

    def new_losses(self) -> dict[str, int]:
        """Topic -> messages missed since the previous call (for a rate-limited warning)."""
        out = {}
        for topic, gaps in sorted(self.topics.items()):
            new = gaps.lost - self._warned.get(topic, 0)
            if new > 0:
                out[topic] = new
                self._warned[topic] = gaps.lost
        return out

    def estimated_topics(self) -> list[str]:
        """Topics heard from several publishers: their counts are estimates."""
        return sorted(t for t, g in self.topics.items() if g.estimated)

    def summary(self) -> str:
        """One line for the end of a recording."""
        by_topic = self.lost_by_topic()
        unnumbered = sum(g.unnumbered for g in self.topics.values())
        tail = (f"; {unnumbered} messages without a sequence number were not checked"
                if unnumbered else "")
        if not by_topic:
            return f"no message lost (no gap in the publishers' sequence numbers){tail}"
        estimated = set(self.estimated_topics())
        return (f"lost {self.lost} messages (gaps in the publishers' sequence numbers): "
                + ", ".join(f"{t} {n}" + (" (estimated: several publishers)"
                                          if t in estimated else "")
                            for t, n in by_topic.items()) + tail)


def loss_custom_data(counter: LossCounter) -> dict[str, str]:
    """The loss keys of the end record (`LOSS_KEYS`), as ``custom_data`` strings."""
    return {"lost_messages": str(counter.lost),
            "lost_by_topic": json.dumps(counter.lost_by_topic(), sort_keys=True),
            "loss_estimated_topics": json.dumps(counter.estimated_topics()),
            "unnumbered_messages": str(sum(g.unnumbered for g in counter.topics.values()))}


def end_record(counter: LossCounter, end_time_ns: int | None = None, reason: str = "",
               detail: str = "") -> dict[str, str]:
    """The record `RECORD`: the loss counts and, once the recording ended, when and why."""
    record = loss_custom_data(counter)
    if reason:
        if reason not in END_REASONS:
            raise ValueError(f"end reason must be one of {END_REASONS}, got {reason!r}")
        record.update(end_time_ns=str(int(end_time_ns or 0)), end_reason=reason,
                      end_detail=detail)
    return record


def custom_data(record: Mapping[str, str]) -> dict[str, str]:
    """The ``metadata.yaml`` ``custom_data`` entries mirroring the end record."""
    return {_PREFIX + k: str(v) for k, v in record.items()}


def from_custom_data(custom: Mapping[str, str]) -> dict[str, str]:
    """The end record back from ``custom_data`` (empty when the bag has none)."""
    return {k[len(_PREFIX):]: str(v) for k, v in custom.items() if k.startswith(_PREFIX)}
