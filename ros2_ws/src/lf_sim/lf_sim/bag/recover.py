"""Recover a bag whose recorder died without closing it (SIGKILL, power loss).

Usage::

    python -m lf_sim.bag.recover BAG_DIR

The MCAP file of a killed recorder has every flushed chunk but no summary or footer, and its
``metadata.yaml`` holds the counts of the last periodic rewrite. This reads the file linearly up
to its last complete (CRC-valid) chunk, writes a complete MCAP with those messages (the torn file
is kept as ``<name>.mcap.torn``) and rebuilds ``metadata.yaml`` from it; metadata records such
as the run's world (``lf_sim``) are kept.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

import yaml
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer as McapWriter

from lf_sim.bag.reader import BagError, qos_list_from_yaml, mcap_path
from lf_sim.bag.run_record import RECORD, custom_data
from lf_sim.bag.writer import LIBRARY, PROFILE, TopicSpec, build_metadata, write_metadata_yaml


def _scan(path: Path) -> tuple[dict[int, Schema], dict[int, Channel], list[Message],
                              list[Metadata], str]:
    """Schemas, channels, messages and metadata records (but ``rosbag2``, which is rebuilt) of
    every complete record; and why the scan stopped."""
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    messages: list[Message] = []
    metadata: list[Metadata] = []
    reason = "end of file"
    with open(path, "rb") as f:
        try:
            for rec in StreamReader(f, validate_crcs=True).records:
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    channels[rec.id] = rec
                elif isinstance(rec, Message):
                    messages.append(rec)
                elif isinstance(rec, Metadata) and rec.name != "rosbag2":
                    metadata.append(rec)
        except Exception as e:  # noqa: BLE001 - a torn tail raises EndOfFile, CRC or length errors
            reason = f"{type(e).__name__} {e}".strip()
    return schemas, channels, messages, metadata, reason


def recover(bag_dir: str | os.PathLike) -> dict[str, Any]:
    """Rewrite the bag's MCAP from its complete chunks and rebuild ``metadata.yaml``.

    Returns
    -------
    dict
        ``messages`` recovered, ``topics`` and ``stopped`` (why the linear scan ended).
    """
    bag_dir = Path(bag_dir)
    path = mcap_path(bag_dir)
    schemas, channels, messages, metadata, reason = _scan(path)
    if not channels:
        raise BagError(f"{path}: no complete chunk with channel records ({reason})")
    torn = path.with_name(path.name + ".torn")
    os.replace(path, torn)
    messages.sort(key=lambda m: m.log_time)
    counts = {cid: 0 for cid in channels}
    with open(path, "wb") as f:
        w = McapWriter(f, compression=CompressionType.ZSTD)
        w.start(profile=PROFILE, library=LIBRARY + " (recovered)")
        schema_ids = {sid: w.register_schema(s.name, s.encoding, s.data)
                      for sid, s in schemas.items()}
        channel_ids = {cid: w.register_channel(c.topic, c.message_encoding,
                                               schema_ids.get(c.schema_id, 0), c.metadata)
                       for cid, c in channels.items()}
        for m in messages:
            if m.channel_id not in channel_ids:
                continue
            w.add_message(channel_ids[m.channel_id], m.log_time, m.data, m.publish_time,
                          m.sequence)
            counts[m.channel_id] += 1
        topics = [TopicSpec(name=c.topic, type=schemas[c.schema_id].name if c.schema_id in
                            schemas else "",
                            type_description_hash=c.metadata.get("topic_type_hash", ""),
                            offered_qos_profiles=qos_list_from_yaml(c.metadata.get(
                                "offered_qos_profiles", "")),
                            serialization_format=c.message_encoding,
                            message_count=counts[cid])
                  for cid, c in sorted(channels.items())]
        start = messages[0].log_time if messages else 1
        end = messages[-1].log_time if messages else 0
        records = {m.name: dict(m.metadata) for m in metadata}
        for name, data in records.items():
            w.add_metadata(name, data)
        info = build_metadata(topics, path.name, start, end,
                              custom_data={"recovered_from": torn.name,
                                           **custom_data(records.get(RECORD, {}))})
        w.add_metadata("rosbag2", {"serialized_metadata": yaml.safe_dump(
            info, sort_keys=False).strip()})
        w.finish()
    write_metadata_yaml(bag_dir, info)
    return {"messages": sum(counts.values()), "topics": len(channels), "stopped": reason}


def main(argv: list[str] | None = None) -> int:
    """CLI: ``python -m lf_sim.bag.recover BAG_DIR``."""
    parser = argparse.ArgumentParser(
        prog="python -m lf_sim.bag.recover",
        description="Make a bag of a killed recorder readable again: keep every complete MCAP "
                    "chunk, rewrite the summary and metadata.yaml (the torn file is kept as "
                    "*.mcap.torn).")
    parser.add_argument("bag", help="bag directory (holds metadata.yaml and the .mcap)")
    args = parser.parse_args(argv)
    try:
        result = recover(args.bag)
    except BagError as e:
        print(f"recover: {e}", file=sys.stderr)
        return 1
    print(f"recovered {result['messages']} messages on {result['topics']} topics "
          f"(scan stopped at: {result['stopped']})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
