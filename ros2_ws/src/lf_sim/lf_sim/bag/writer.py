"""Write rosbag2 directories: ``metadata.yaml`` (version 9) plus one MCAP file (ros2 profile).

The layout is the one ``ros2 bag record -s mcap`` of ROS 2 Jazzy produces, so ``ros2 bag info``
and ``ros2 bag play`` open it, and so do the rosbags Reader and the mcap library with
mcap_ros2 decoding:

* ``<bag>/<bag>_0.mcap``: header profile ``ros2``; one schema per type, named ``pkg/msg/Type``,
  encoding ``ros2msg``, data the full ``.msg`` text with its dependencies separated by
  ``====...\\nMSG: pkg/Type`` blocks; one channel per topic, message encoding ``cdr``, channel
  metadata ``offered_qos_profiles`` (YAML string) and ``topic_type_hash`` (RIHS01); messages
  with ``log_time`` = receive time and ``publish_time`` = source time [ns]; a metadata record
  ``rosbag2`` holding ``serialized_metadata`` (and any other the caller adds, `add_metadata`);
  chunked (default 1 MiB, zstd) with a summary.
* ``<bag>/metadata.yaml``: ``rosbag2_bagfile_information`` version 9, every field rosbag2 Jazzy
  decodes (``rosbag2_storage/yaml.hpp``), offered QoS profiles as a YAML list (v9 convention).

No ROS imports here: the recorder node hands over serialized bytes, QoS as
:class:`QosProfileSpec`, and definitions from :mod:`lf_sim.bag.msgdefs`.
"""

from __future__ import annotations

import dataclasses
import os
import time
from pathlib import Path
from typing import Any, Iterable, Mapping

import yaml
from mcap.writer import CompressionType, Writer as McapWriter

METADATA_VERSION = 9
STORAGE_IDENTIFIER = "mcap"
SERIALIZATION_FORMAT = "cdr"
SCHEMA_ENCODING = "ros2msg"
PROFILE = "ros2"
LIBRARY = "lf_sim.bag.writer"
DEFAULT_ROS_DISTRO = "jazzy"
DEFAULT_CHUNK_SIZE = 1 << 20
# rmw's "infinite" duration, RMW_DURATION_INFINITE {9223372036 s, 854775807 ns}.
DURATION_INFINITE_NS = 2**63 - 1

_COMPRESSION = {"none": CompressionType.NONE, "zstd": CompressionType.ZSTD,
                "lz4": CompressionType.LZ4}


@dataclasses.dataclass(frozen=True)
class QosProfileSpec:
    """One offered QoS profile, in rosbag2's vocabulary (lower-case policy names).

    Durations are [ns]; 0 means "default", ``DURATION_INFINITE_NS`` infinite.
    """

    history: str = "unknown"
    depth: int = 0
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline_ns: int = 0
    lifespan_ns: int = 0
    liveliness: str = "automatic"
    liveliness_lease_duration_ns: int = 0
    avoid_ros_namespace_conventions: bool = False


def _duration(ns: int) -> dict[str, int]:
    return {"sec": int(ns) // 1_000_000_000, "nsec": int(ns) % 1_000_000_000}


def qos_to_dict(q: QosProfileSpec) -> dict[str, Any]:
    """A QoS profile as rosbag2 (metadata version 9) writes it in ``offered_qos_profiles``."""
    return {
        "history": q.history,
        "depth": int(q.depth),
        "reliability": q.reliability,
        "durability": q.durability,
        "deadline": _duration(q.deadline_ns),
        "lifespan": _duration(q.lifespan_ns),
        "liveliness": q.liveliness,
        "liveliness_lease_duration": _duration(q.liveliness_lease_duration_ns),
        "avoid_ros_namespace_conventions": bool(q.avoid_ros_namespace_conventions),
    }


def qos_from_dict(d: Mapping[str, Any]) -> QosProfileSpec:
    """Inverse of :func:`qos_to_dict` (unknown keys ignored, missing ones default)."""
    def ns(key: str) -> int:
        v = d.get(key) or {}
        return int(v.get("sec", 0)) * 1_000_000_000 + int(v.get("nsec", 0))
    return QosProfileSpec(
        history=str(d.get("history", "unknown")), depth=int(d.get("depth", 0)),
        reliability=str(d.get("reliability", "reliable")),
        durability=str(d.get("durability", "volatile")),
        deadline_ns=ns("deadline"), lifespan_ns=ns("lifespan"),
        liveliness=str(d.get("liveliness", "automatic")),
        liveliness_lease_duration_ns=ns("liveliness_lease_duration"),
        avoid_ros_namespace_conventions=bool(d.get("avoid_ros_namespace_conventions", False)))


@dataclasses.dataclass
class TopicSpec:
    """A topic of the bag: ``rosbag2_storage::TopicMetadata`` plus its message count."""

    name: str
    type: str
    type_description_hash: str = ""
    offered_qos_profiles: list[QosProfileSpec] = dataclasses.field(default_factory=list)
    serialization_format: str = SERIALIZATION_FORMAT
    message_count: int = 0


class _Dumper(getattr(yaml, "CSafeDumper", yaml.SafeDumper)):  # type: ignore[misc]
    """The fast dumper; texts of several lines (the run's world in ``custom_data``) as literal
    blocks."""


_Dumper.add_representer(str, lambda d, s: d.represent_scalar(
    "tag:yaml.org,2002:str", s, style="|" if "\n" in s else None))
_DUMPER = _Dumper


def _dump_yaml(data: Any) -> str:
    return yaml.dump(data, Dumper=_DUMPER, sort_keys=False, default_flow_style=False)


def _indent(text: str, spaces: int) -> str:
    pad = " " * spaces
    return "".join(pad + line if line.strip() else line
                   for line in text.rstrip("\n").splitlines(True)) + "\n"


class MetadataRenderer:
    """Renders ``metadata.yaml`` fast for many topics: each topic's block is rendered once.

    The recorder rewrites ``metadata.yaml`` every second; rendering 180 topics' QoS profiles
    with a YAML emitter each time would stall the recording for ~0.1-1 s. The text equals
    ``yaml.dump({"rosbag2_bagfile_information": info})`` up to formatting (tested).
    """

    _TOPICS_AFTER = "message_count"

    def __init__(self) -> None:
        self._blocks: dict[str, str] = {}

    def _topic_block(self, entry: Mapping[str, Any]) -> str:
        md = entry["topic_metadata"]
        key = md["name"]
        block = self._blocks.get(key)
        if block is None:
            block = "  - topic_metadata:\n" + _indent(_dump_yaml(dict(md)), 6)
            self._blocks[key] = block
        return block + f"    message_count: {int(entry['message_count'])}\n"

    def render(self, info: Mapping[str, Any]) -> str:
        """The whole ``metadata.yaml`` text of ``info`` (from :func:`build_metadata`)."""
        keys = list(info)
        cut = keys.index("topics_with_message_count")
        head = {k: info[k] for k in keys[:cut]}
        tail = {k: info[k] for k in keys[cut + 1:]}
        topics = info["topics_with_message_count"]
        parts = ["rosbag2_bagfile_information:\n", _indent(_dump_yaml(head), 2)]
        if topics:
            parts.append("  topics_with_message_count:\n")
            parts.extend(self._topic_block(t) for t in topics)
        else:
            parts.append("  topics_with_message_count: []\n")
        parts.append(_indent(_dump_yaml(tail), 2))
        return "".join(parts)


def build_metadata(topics: Iterable[TopicSpec], file_name: str, start_ns: int, end_ns: int, *,
                   compression_format: str = "", ros_distro: str = DEFAULT_ROS_DISTRO,
                   custom_data: Mapping[str, str] | None = None) -> dict[str, Any]:
    """``rosbag2_bagfile_information`` (version 9) of a single-file MCAP bag.

    Parameters
    ----------
    topics : iterable of TopicSpec
        Every topic, with its ``message_count``.
    file_name : str
        The MCAP file name, relative to the bag directory.
    start_ns, end_ns : int
        First and last message log time [ns since epoch]; ``start_ns > end_ns`` means empty.
    compression_format : str
        rosbag2's file/message compression (always "" for MCAP: MCAP compresses chunks itself).
    """
    topics = list(topics)
    count = sum(t.message_count for t in topics)
    if count == 0 or start_ns > end_ns:
        start_ns, end_ns = 0, 0
    duration = {"nanoseconds": int(end_ns - start_ns)}
    starting_time = {"nanoseconds_since_epoch": int(start_ns)}
    return {
        "version": METADATA_VERSION,
        "storage_identifier": STORAGE_IDENTIFIER,
        "duration": duration,
        "starting_time": starting_time,
        "message_count": int(count),
        "topics_with_message_count": [
            {"topic_metadata": {
                "name": t.name,
                "type": t.type,
                "serialization_format": t.serialization_format,
                "offered_qos_profiles": [qos_to_dict(q) for q in t.offered_qos_profiles],
                "type_description_hash": t.type_description_hash,
            }, "message_count": int(t.message_count)}
            for t in topics],
        "compression_format": compression_format,
        "compression_mode": "",
        "relative_file_paths": [file_name],
        "files": [{"path": file_name, "starting_time": dict(starting_time),
                   "duration": dict(duration), "message_count": int(count)}],
        "custom_data": dict(custom_data) if custom_data else None,
        "ros_distro": ros_distro,
    }


def write_metadata_yaml(bag_dir: str | os.PathLike, info: Mapping[str, Any],
                        renderer: MetadataRenderer | None = None) -> Path:
    """Write ``<bag_dir>/metadata.yaml`` atomically (temp file + rename)."""
    path = Path(bag_dir) / "metadata.yaml"
    tmp = path.with_suffix(".yaml.tmp")
    text = (renderer.render(info) if renderer is not None
            else _dump_yaml({"rosbag2_bagfile_information": dict(info)}))
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)
    return path


def mcap_file_name(bag_dir: str | os.PathLike) -> str:
    """rosbag2's name for the first (only) file of a bag: ``<dirname>_0.mcap``."""
    return f"{Path(bag_dir).resolve().name}_0.mcap"


class BagWriter:
    """Writes one rosbag2 MCAP bag; not thread-safe (call from one thread).

    Parameters
    ----------
    bag_dir : path
        Directory to create; must not exist (rosbag2 refuses to overwrite too).
    chunk_size : int
        MCAP chunk size [bytes]. A chunk is complete on disk once written; see :meth:`flush`.
    compression : {"zstd", "lz4", "none"}
        MCAP chunk compression.
    ros_distro : str
        Written to ``metadata.yaml`` ``ros_distro``.
    custom_data : mapping of str to str, optional
        ``metadata.yaml`` ``custom_data``.
    """

    def __init__(self, bag_dir: str | os.PathLike, *, chunk_size: int = DEFAULT_CHUNK_SIZE,
                 compression: str = "zstd", ros_distro: str = DEFAULT_ROS_DISTRO,
                 custom_data: Mapping[str, str] | None = None) -> None:
        if compression not in _COMPRESSION:
            raise ValueError(f"compression must be one of {sorted(_COMPRESSION)}, "
                             f"got {compression!r}")
        if chunk_size <= 0:
            raise ValueError(f"chunk_size must be > 0 bytes, got {chunk_size}")
        self.bag_dir = Path(bag_dir)
        if self.bag_dir.exists():
            raise FileExistsError(f"{self.bag_dir} exists already, not overwriting")
        self.bag_dir.mkdir(parents=True)
        self.file_name = mcap_file_name(self.bag_dir)
        self.ros_distro = ros_distro
        self.custom_data = dict(custom_data or {})
        self._file = open(self.bag_dir / self.file_name, "wb")
        self._mcap = McapWriter(self._file, chunk_size=chunk_size,
                                compression=_COMPRESSION[compression])
        self._mcap.start(profile=PROFILE, library=LIBRARY)
        self.topics: dict[str, TopicSpec] = {}
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self._start_ns = 2**63 - 1
        self._end_ns = 0
        self._closed = False
        self._renderer = MetadataRenderer()
        self.write_metadata()

    def add_topic(self, topic: TopicSpec, msgdef: str, encoding: str = SCHEMA_ENCODING) -> None:
        """Register a topic (and its type's schema once); a second call for a topic is an error.

        Parameters
        ----------
        topic : TopicSpec
            Name, type ``pkg/msg/Type``, type hash and offered QoS profiles.
        msgdef : str
            The full message definition (``ros2msg`` with dependencies).
        """
        if topic.name in self.topics:
            raise ValueError(f"topic {topic.name} is already in the bag")
        if topic.type not in self._schemas:
            self._schemas[topic.type] = self._mcap.register_schema(
                name=topic.type, encoding=encoding, data=msgdef.encode("utf-8"))
        qos_yaml = _dump_yaml([qos_to_dict(q) for q in topic.offered_qos_profiles]).strip() \
            if topic.offered_qos_profiles else ""
        self._channels[topic.name] = self._mcap.register_channel(
            topic=topic.name, message_encoding=topic.serialization_format,
            schema_id=self._schemas[topic.type],
            metadata={"offered_qos_profiles": qos_yaml,
                      "topic_type_hash": topic.type_description_hash})
        topic = dataclasses.replace(topic, message_count=0)
        self.topics[topic.name] = topic

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Write an MCAP metadata record ``name`` (string -> string) now.

        ``rosbag2`` is the record `close` writes (the bagfile information); other names are
        the writer's caller's (``lf_sim``: the run's world, `lf_sim.bag.run_record`).
        """
        if name == "rosbag2":
            raise ValueError("the metadata record 'rosbag2' is written by close()")
        self._mcap.add_metadata(name, {str(k): str(v) for k, v in data.items()})

    def has_topic(self, name: str) -> bool:
        """Whether ``name`` was added."""
        return name in self.topics

    def write(self, topic: str, data: bytes, log_time_ns: int,
              publish_time_ns: int | None = None) -> None:
        """Append one serialized (CDR) message of a registered topic.

        ``log_time_ns`` is the receive time [ns since epoch] (what rosbag2 replays by);
        ``publish_time_ns`` the source time, ``log_time_ns`` when unknown.
        """
        spec = self.topics[topic]
        self._mcap.add_message(channel_id=self._channels[topic], log_time=int(log_time_ns),
                               data=data, publish_time=int(publish_time_ns or log_time_ns),
                               sequence=spec.message_count)
        spec.message_count += 1
        if log_time_ns < self._start_ns:
            self._start_ns = int(log_time_ns)
        if log_time_ns > self._end_ns:
            self._end_ns = int(log_time_ns)

    @property
    def closed(self) -> bool:
        """Whether `close` was called."""
        return self._closed

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return sum(t.message_count for t in self.topics.values())

    def metadata(self) -> dict[str, Any]:
        """The current ``rosbag2_bagfile_information``."""
        return build_metadata(self.topics.values(), self.file_name, self._start_ns,
                              self._end_ns, ros_distro=self.ros_distro,
                              custom_data=self.custom_data)

    def write_metadata(self) -> None:
        """Rewrite ``metadata.yaml`` with the counts so far (the recorder does it periodically)."""
        write_metadata_yaml(self.bag_dir, self.metadata(), self._renderer)

    def flush(self) -> None:
        """Finish the chunk in progress and flush it to the OS.

        Everything written before a flush survives a SIGKILL (recover with
        ``python -m lf_sim.bag.recover BAG``).
        """
        if not self._closed:
            self._mcap.flush()

    def close(self) -> None:
        """Write the MCAP summary and footer and the final ``metadata.yaml``. Idempotent."""
        if self._closed:
            return
        self._closed = True
        info = self.metadata()
        text = self._renderer.render(info)
        # the MCAP copy is the bagfile information itself (no top-level key), as rosbag2 does
        inner = "".join(line[2:] if line.startswith("  ") else line
                        for line in text.splitlines(True)[1:])
        self._mcap.add_metadata("rosbag2", {"serialized_metadata": inner.strip()})
        self._mcap.finish()
        self._file.flush()
        os.fsync(self._file.fileno())
        self._file.close()
        write_metadata_yaml(self.bag_dir, info, self._renderer)

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def now_ns() -> int:
    """Wall-clock time [ns since epoch] (the recorder's receive time)."""
    return time.time_ns()
