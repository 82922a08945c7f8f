"""Read rosbag2 MCAP bags from the files alone (no ROS install needed to read or decode).

* :class:`BagReader`: topics, types, counts, offered QoS and embedded definitions from the MCAP
  summary; metadata records; raw messages in log-time order; decoded messages through
  mcap_ros2.
* :func:`typestore_from_bag`: a rosbags type store built only from the definitions embedded in
  the bag (so lf_msgs decode without lf_msgs installed).
"""

from __future__ import annotations

import contextlib
import dataclasses
import heapq
import os
import struct
from pathlib import Path
from typing import Any, Iterable, Iterator

import yaml
from mcap.exceptions import McapError
from mcap.reader import make_reader

from lf_nav.errors import InputError
from lf_sim.bag.msgdefs import SEPARATOR
from lf_sim.bag.writer import QosProfileSpec, TopicSpec, qos_from_dict


class BagError(InputError, RuntimeError):
    """A bag that cannot be read (missing, truncated without recovery, ...)."""


#: The 8 bytes an MCAP file starts and ends with.
MCAP_MAGIC = b"\x89MCAP0\r\n"


def _damage_types() -> tuple[type[BaseException], ...]:
    """What the mcap library (and its decompressors) raise on damaged bytes."""
    # ArithmeticError: a damaged length read as a huge size (OverflowError: "cannot fit 'int'
    # into an index-sized integer"); MemoryError: such a size allocated; OSError: a damaged
    # offset seeked to (EINVAL); RuntimeError: what the lz4 binding raises on damaged frames
    # (it has no type of its own); the rest: damaged records, opcodes and compressed data.
    # tests/test_bad_input_bags.py inverts bytes at offsets all over zstd, lz4 and plain bags.
    types: list[type[BaseException]] = [McapError, struct.error, EOFError, ValueError,
                                         IndexError, KeyError, ArithmeticError, MemoryError,
                                         OSError, RuntimeError]
    try:
        import zstandard
        types.append(zstandard.ZstdError)
    except ImportError:  # pragma: no cover - zstandard comes with mcap's zstd support
        pass
    return tuple(types)


#: Exceptions that mean "these bytes are not a valid MCAP" (not a bug of lf).
DAMAGED = _damage_types()


def recover_command(bag: str | os.PathLike) -> str:
    """The command that repairs ``bag`` (a bag directory or its MCAP file)."""
    bag = Path(bag)
    return f"python -m lf_sim.bag.recover {bag.parent if bag.is_file() else bag}"


def check_mcap(path: str | os.PathLike, *, torn_ok: bool = False) -> bool:
    """Refuse a file that is not a complete MCAP, with one line: which file, what is wrong.

    Complete: it starts and ends with the MCAP magic. A file that starts like an MCAP but has
    no end (a recorder killed by SIGKILL, an interrupted copy) is torn: refused with the
    recovery command when it holds at least one complete chunk, else as having nothing to
    recover; with ``torn_ok`` it is accepted and False returned (`lf_sim.bag.recover`).
    The rest (the summary, the chunks) is checked where it is read (`BagReader`).

    Returns
    -------
    bool
        True when the file is complete.
    """
    path = Path(path)
    try:
        size = path.stat().st_size
        with open(path, "rb") as f:
            head = f.read(len(MCAP_MAGIC))
            f.seek(max(size - len(MCAP_MAGIC), 0))
            tail = f.read(len(MCAP_MAGIC))
    except OSError as e:
        raise BagError(f"{path}: cannot be read ({e.strerror})") from e
    if size == 0:
        raise BagError(f"{path}: empty file (0 bytes), not an MCAP bag")
    if head != MCAP_MAGIC:
        raise BagError(f"{path}: not an MCAP file (does not start with the MCAP magic "
                       f"bytes; {size} bytes)")
    if size >= 2 * len(MCAP_MAGIC) and tail == MCAP_MAGIC:
        return True
    if torn_ok:
        return False
    raise BagError(truncated_message(path))


def truncated_message(path: Path) -> str:
    """Why a torn MCAP is refused, and whether (and how) it can be recovered."""
    from lf_sim.bag.recover import scan
    found = scan(path)
    what = (f"{path}: truncated MCAP (no footer: its recorder was killed, or the copy is "
            f"incomplete)")
    if not found.channels or not found.messages:
        return f"{what}; no complete chunk with messages, nothing to recover"
    return (f"{what}; {len(found.messages)} messages in complete chunks can be recovered "
            f"with: {recover_command(path)}")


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
    if not bag.exists():
        raise BagError(f"{bag}: no such bag directory or file")
    if not bag.is_dir():
        raise BagError(f"{bag}: not a bag directory or an MCAP file")
    if (bag / "metadata.yaml").exists():
        info = read_metadata(bag)
        for rel in info.get("relative_file_paths") or []:
            if (bag / rel).is_file():
                return bag / rel
    files = sorted(f for f in bag.glob("*.mcap") if f.is_file())
    if not files:
        raise BagError(f"{bag}: not a bag: no .mcap file in the directory"
                       + ("" if (bag / "metadata.yaml").exists() else " (and no metadata.yaml)"))
    return files[0]


def read_metadata(bag_dir: str | os.PathLike) -> dict[str, Any]:
    """``rosbag2_bagfile_information`` of ``<bag_dir>/metadata.yaml``."""
    path = Path(bag_dir) / "metadata.yaml"
    rebuild = f"(rebuild it from the MCAP with: {recover_command(bag_dir)})"
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as e:
        raise BagError(f"{path}: cannot be read ({e.strerror})") from e
    except UnicodeDecodeError as e:
        raise BagError(f"{path}: not a text file ({e.reason}) {rebuild}") from e
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise BagError(f"{path}: not valid YAML{where} "
                       f"({getattr(e, 'problem', None) or e}) {rebuild}") from e
    info = data.get("rosbag2_bagfile_information") if isinstance(data, dict) else None
    if not isinstance(info, dict):
        raise BagError(f"{path}: not a rosbag2 metadata file (no rosbag2_bagfile_information "
                       f"mapping) {rebuild}")
    paths = info.get("relative_file_paths")
    if paths is not None and not (isinstance(paths, list)
                                  and all(isinstance(p, str) for p in paths)):
        raise BagError(f"{path}: relative_file_paths must be a list of file names, got "
                       f"{paths!r} {rebuild}")
    return info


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
        check_mcap(self.path)
        self._file = open(self.path, "rb")
        # chunk CRCs checked: a damaged chunk is refused, never analysed as data
        self._reader = make_reader(self._file, validate_crcs=True)
        try:
            self._summary = self._reader.get_summary()
        except DAMAGED as e:
            self._file.close()
            raise BagError(f"{self.path}: damaged MCAP summary ({type(e).__name__}: {e}); "
                           f"the complete chunks can be recovered with: "
                           f"{recover_command(self.path)}") from e
        if self._summary is None:
            self._file.close()
            raise BagError(f"{self.path}: no MCAP summary (recording cut short?); recover "
                           f"it with: {recover_command(self.path)}")
        counts = (self._summary.statistics.channel_message_counts
                  if self._summary.statistics else {})
        self.topics: dict[str, TopicSpec] = {}
        self.msgdefs: dict[str, str] = {}
        try:
            self._read_channels(counts)
        except (*DAMAGED, yaml.YAMLError, TypeError, AttributeError, UnicodeDecodeError) as e:
            self._file.close()
            raise BagError(f"{self.path}: damaged channel or schema records "
                           f"({type(e).__name__}: {e})") from e
        stats = self._summary.statistics
        self.start_ns = int(stats.message_start_time) if stats else 0
        self.end_ns = int(stats.message_end_time) if stats else 0

    def _read_channels(self, counts: dict[int, int]) -> None:
        assert self._summary is not None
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

    def metadata_records(self) -> dict[str, dict[str, str]]:
        """The MCAP metadata records by name (``rosbag2``, ``lf_sim``, ...); the last of a
        name wins."""
        with self._damage_is_bag_error():
            return {m.name: dict(m.metadata) for m in self._reader.iter_metadata()}

    @property
    def message_count(self) -> int:
        """Messages in the bag."""
        return sum(t.message_count for t in self.topics.values())

    def messages(self, topics: Iterable[str] | None = None,
                 start_ns: int | None = None) -> Iterator[RawMessage]:
        """Raw messages in log-time order, optionally only ``topics`` and from ``start_ns``."""
        wanted = list(topics) if topics is not None else None
        with self._damage_is_bag_error():
            for schema, channel, msg in self._reader.iter_messages(
                    topics=wanted, starting_at=start_ns, log_time_order=True):
                yield RawMessage(int(msg.log_time), int(msg.publish_time), channel.topic,
                                 schema.name if schema else "", bytes(msg.data))

    def chunk_records(self) -> Iterator[tuple[int, list[Any] | None, str]]:
        """Every chunk the summary indexes, in file order, read alone with its CRC checked:
        ``(start offset, its records, "")``, or ``(start offset, None, why)`` for a damaged one
        (`lf_sim.bag.recover` keeps the readable ones)."""
        from mcap.data_stream import ReadDataStream
        from mcap.records import Chunk
        from mcap.stream_reader import breakup_chunk
        assert self._summary is not None
        for index in sorted(self._summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            at = int(index.chunk_start_offset)
            try:
                self._file.seek(at + 1 + 8)                 # past the opcode and the length
                records = breakup_chunk(Chunk.read(ReadDataStream(self._file)),
                                        validate_crc=True)
            except DAMAGED as e:
                yield at, None, f"{type(e).__name__}: {e}"
            else:
                yield at, records, ""

    def check_chunks(self) -> None:
        """Refuse a bag with a damaged chunk before any work: a `BagError` naming the file, how
        many chunks are damaged, the first one's offset and the recovery command."""
        total, bad = 0, []                  # the records are not kept: one chunk at a time
        for at, records, why in self.chunk_records():
            total += 1
            if records is None:
                bad.append((at, why))
        if bad:
            raise BagError(f"{self.path}: damaged MCAP data: {len(bad)} of {total} "
                           f"chunks damaged (the first at byte {bad[0][0]}: {bad[0][1]}); the "
                           f"readable chunks can be recovered with: "
                           f"{recover_command(self.path)}")

    @contextlib.contextmanager
    def _damage_is_bag_error(self) -> Iterator[None]:
        """Damaged chunks found while reading: one `BagError` naming the file."""
        try:
            yield
        except DAMAGED as e:
            raise BagError(f"{self.path}: damaged MCAP data ({type(e).__name__}: {e})") from e

    def decoded(self, topics: Iterable[str] | None = None) -> Iterator[tuple[RawMessage, Any]]:
        """(raw message, mcap_ros2-decoded message) pairs in log-time order."""
        from mcap_ros2.decoder import DecoderFactory
        factory = DecoderFactory()
        decoders: dict[int, Any] = {}
        wanted = list(topics) if topics is not None else None
        with self._damage_is_bag_error():
            for schema, channel, msg in self._reader.iter_messages(topics=wanted,
                                                                   log_time_order=True):
                dec = decoders.get(channel.id)
                if dec is None:
                    dec = decoders[channel.id] = factory.decoder_for(
                        channel.message_encoding, schema)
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
