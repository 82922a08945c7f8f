"""Read rosbag2 MCAP bags from the files alone (no ROS install needed to read or decode).

* :class:`BagReader`: topics, types, counts, offered QoS and embedded definitions from the MCAP
  summary; metadata records; raw messages in log-time order; decoded messages through
  mcap_ros2.
* :func:`typestore_from_bag`: a rosbags type store built only from the definitions embedded in
  the bag (so lf_msgs decode without lf_msgs installed).
"""

from __future__ import annotations

import dataclasses
import heapq
import os
from pathlib import Path
from typing import Any, Iterable, Iterator

import yaml
from mcap.reader import make_reader

from lf_nav.errors import InputError
from lf_sim.bag.msgdefs import SEPARATOR
from lf_sim.bag.writer import QosProfileSpec, TopicSpec, qos_from_dict


class BagError(InputError, RuntimeError):
    """A bag that cannot be read (missing, truncated without recovery, ...)."""


@dataclasses.dataclass(frozen=True)
class RawMessage:
    """One recorded message: times [ns since epoch], topic, type and CDR bytes."""

    log_time_ns: int
    publish_time_ns: int
    topic: str
    type: str
    data: bytes


def mcap_path(bag: str | os.PathLike) -> Path:
    """The MCAP file of a bag directory (from ``metadata.yaml`` when present) or the file."""
    bag = Path(bag)
    if bag.is_file():
        return bag
    if not bag.is_dir():
        raise BagError(f"{bag}: no such bag directory or file")
    meta = bag / "metadata.yaml"
    if meta.is_file():
        info = read_metadata(bag)
        for rel in info.get("relative_file_paths") or []:
            if (bag / rel).is_file():
                return bag / rel
    files = sorted(bag.glob("*.mcap"))
    if not files:
        raise BagError(f"{bag}: no .mcap file in the bag directory")
    return files[0]


def read_metadata(bag_dir: str | os.PathLike) -> dict[str, Any]:
    """``rosbag2_bagfile_information`` of ``<bag_dir>/metadata.yaml``."""
    path = Path(bag_dir) / "metadata.yaml"
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as e:
        raise BagError(f"{path}: {e.strerror}") from e
    if not isinstance(data, dict) or "rosbag2_bagfile_information" not in data:
        raise BagError(f"{path}: no rosbag2_bagfile_information")
    return data["rosbag2_bagfile_information"]


def qos_list_from_yaml(text: str) -> list[QosProfileSpec]:
    """The ``offered_qos_profiles`` channel metadata (a YAML list) as profiles."""
    if not text:
        return []
    data = yaml.safe_load(text)
    return [qos_from_dict(d) for d in data or []]


def split_msgdef(msgdef: str, msgtype: str) -> list[tuple[str, str]]:
    """A ``ros2msg`` schema -> [(``pkg/msg/Type``, single .msg text)], top type first."""
    blocks = msgdef.split(SEPARATOR + "\n")
    out = [(msgtype, blocks[0])]
    for block in blocks[1:]:
        head, _, body = block.partition("\n")
        if not head.startswith("MSG: "):
            raise BagError(f"schema {msgtype}: block without 'MSG: pkg/Type' line: {head!r}")
        pkg, _, name = head[5:].strip().rpartition("/")
        out.append((f"{pkg}/msg/{name}", body))
    return out


# Receive time - source time is below this for every message of a healthy recording [ns].
REORDER_WINDOW_NS = 5 * 10**9


def in_publish_order(messages: Iterable[RawMessage],
                     window_ns: int = REORDER_WINDOW_NS) -> Iterator[RawMessage]:
    """Messages (log-time order in) re-sorted by publish (source) time, streaming.

    The log time of a recorded message is when the recorder received it, so a recorder that
    fell behind for a moment logs a burst of messages microseconds apart, in the order it
    happened to take them from its subscriptions. The publish time is when each was sent.
    Every message is sent before it is received (same clock on one machine), so holding
    messages until the log time has passed their publish time by ``window_ns`` sorts them
    exactly, as long as no message waited longer than that (ties keep log-time order).
    """
    heap: list[tuple[int, int, RawMessage]] = []
    for n, m in enumerate(messages):
        heapq.heappush(heap, (m.publish_time_ns, n, m))
        while heap and heap[0][0] < m.log_time_ns - window_ns:
            yield heapq.heappop(heap)[2]
    while heap:
        yield heapq.heappop(heap)[2]


class BagReader:
    """Read access to a bag directory (or a bare ``.mcap``); use as a context manager."""

    def __init__(self, bag: str | os.PathLike) -> None:
        self.path = mcap_path(bag)
        self._file = open(self.path, "rb")
        self._reader = make_reader(self._file)
        try:
            self._summary = self._reader.get_summary()
        except Exception as e:  # noqa: BLE001 - mcap raises several types on a torn file
            self._file.close()
            raise BagError(f"{self.path}: unreadable summary ({e}); a recorder killed by "
                           f"SIGKILL leaves no summary: python -m lf_sim.bag.recover "
                           f"{self.path.parent}") from e
        if self._summary is None:
            self._file.close()
            raise BagError(f"{self.path}: no MCAP summary (recording cut short?): run "
                           f"python -m lf_sim.bag.recover {self.path.parent}")
        counts = (self._summary.statistics.channel_message_counts
                  if self._summary.statistics else {})
        self.topics: dict[str, TopicSpec] = {}
        self.msgdefs: dict[str, str] = {}
        for cid, ch in sorted(self._summary.channels.items()):
            schema = self._summary.schemas.get(ch.schema_id)
            msgtype = schema.name if schema else ""
            if schema is not None:
                self.msgdefs[msgtype] = schema.data.decode("utf-8")
            self.topics[ch.topic] = TopicSpec(
                name=ch.topic, type=msgtype,
                type_description_hash=ch.metadata.get("topic_type_hash", ""),
                offered_qos_profiles=qos_list_from_yaml(
                    ch.metadata.get("offered_qos_profiles", "")),
                serialization_format=ch.message_encoding,
                message_count=int(counts.get(cid, 0)))
        stats = self._summary.statistics
        self.start_ns = int(stats.message_start_time) if stats else 0
        self.end_ns = int(stats.message_end_time) if stats else 0

    def metadata_records(self) -> dict[str, dict[str, str]]:
        """The MCAP metadata records by name (``rosbag2``, ``lf_sim``, ...); the last of a
        name wins."""
        return {m.name: dict(m.metadata) for m in self._reader.iter_metadata()}

    @property
    def message_count(self) -> int:
        """Messages in the bag."""
        return sum(t.message_count for t in self.topics.values())

    def messages(self, topics: Iterable[str] | None = None,
                 start_ns: int | None = None) -> Iterator[RawMessage]:
        """Raw messages in log-time order, optionally only ``topics`` and from ``start_ns``."""
        wanted = list(topics) if topics is not None else None
        for schema, channel, msg in self._reader.iter_messages(
                topics=wanted, starting_at=start_ns, log_time_order=True):
            yield RawMessage(int(msg.log_time), int(msg.publish_time), channel.topic,
                             schema.name if schema else "", bytes(msg.data))

    def decoded(self, topics: Iterable[str] | None = None) -> Iterator[tuple[RawMessage, Any]]:
        """(raw message, mcap_ros2-decoded message) pairs in log-time order."""
        from mcap_ros2.decoder import DecoderFactory
        factory = DecoderFactory()
        decoders: dict[int, Any] = {}
        wanted = list(topics) if topics is not None else None
        for schema, channel, msg in self._reader.iter_messages(topics=wanted,
                                                               log_time_order=True):
            dec = decoders.get(channel.id)
            if dec is None:
                dec = decoders[channel.id] = factory.decoder_for(channel.message_encoding,
                                                                 schema)
            raw = RawMessage(int(msg.log_time), int(msg.publish_time), channel.topic,
                             schema.name, bytes(msg.data))
            yield raw, dec(msg.data)

    def close(self) -> None:
        """Close the file."""
        self._file.close()

    def __enter__(self) -> "BagReader":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def typestore_from_msgdefs(msgdefs: dict[str, str]):
    """A rosbags type store holding exactly the given embedded definitions."""
    from rosbags.typesys import Stores, get_typestore, get_types_from_msg
    store = get_typestore(Stores.EMPTY)
    types: dict[str, Any] = {}
    for msgtype, msgdef in msgdefs.items():
        for name, text in split_msgdef(msgdef, msgtype):
            types.update(get_types_from_msg(text, name))
    store.register(types)
    return store


def typestore_from_bag(bag: str | os.PathLike):
    """A rosbags type store of the definitions embedded in ``bag`` (nothing else)."""
    with BagReader(bag) as r:
        return typestore_from_msgdefs(r.msgdefs)
