"""Recover a bag whose recorder died without closing it (SIGKILL, power loss).

Usage::

    python -m lf_sim.bag.recover BAG_DIR

The MCAP file of a killed recorder has every flushed chunk but no summary or footer, and its
``metadata.yaml`` holds the counts of the last periodic rewrite. This reads the file linearly up
to its last complete (CRC-valid) chunk, writes a complete MCAP with those messages (the torn file
is kept as ``<name>.mcap.torn``) and rebuilds ``metadata.yaml`` from it; metadata records such
as the run's world (``lf_sim``) are kept, and so are the ``custom_data`` entries of the last
periodic ``metadata.yaml`` (the loss counters of `lf_sim.bag.loss` up to then). A bag whose
MCAP is complete but whose ``metadata.yaml`` is missing or damaged gets ``metadata.yaml``
rebuilt from the MCAP's own copy. A complete MCAP with damaged chunks (changed bytes: a CRC
or decoding failure; `lf_sim.bag.reader.BagReader.chunk_records`) is rewritten from its
readable chunks, its summary's schemas and channels and its metadata records (the damaged file
kept as ``<name>.mcap.torn`` too); the messages of a damaged chunk are lost, and said so. A
complete, intact bag is left as it is.

Checked before anything is written (exit status 2, one line, nothing changed): the bag exists,
its MCAP starts like an MCAP, it holds at least one complete chunk with messages, and no
``<name>.mcap.torn`` of an earlier recovery would be overwritten. A recovery that fails part
way leaves the bag as it was.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
from pathlib import Path
from typing import Any

import yaml
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer as McapWriter

from lf_nav.errors import cli_main
from lf_sim.bag.reader import (DAMAGED, BagError, BagReader, check_mcap, mcap_path,
                               qos_list_from_yaml, read_metadata)
from lf_sim.bag.run_record import RECORD, custom_data
from lf_sim.bag.writer import LIBRARY, PROFILE, TopicSpec, build_metadata, write_metadata_yaml

TORN_SUFFIX = ".torn"


@dataclasses.dataclass
class Scan:
    """The complete records of a (torn) MCAP, read linearly, and why the reading stopped.

    ``metadata`` holds every metadata record but ``rosbag2`` (rebuilt by `recover`);
    ``damaged``: the chunks skipped as damaged (`scan_chunks`).
    """

    schemas: dict[int, Schema]
    channels: dict[int, Channel]
    messages: list[Message]
    metadata: list[Metadata]
    stopped: str
    damaged: int = 0


def scan(path: str | os.PathLike) -> Scan:
    """Every complete, CRC-valid record of the MCAP at ``path``, in file order."""
    found = Scan({}, {}, [], [], "end of file")
    with open(path, "rb") as f:
        try:
            for rec in StreamReader(f, validate_crcs=True).records:
                if isinstance(rec, Schema):
                    found.schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    found.channels[rec.id] = rec
                elif isinstance(rec, Message):
                    found.messages.append(rec)
                elif isinstance(rec, Metadata) and rec.name != "rosbag2":
                    found.metadata.append(rec)
        except DAMAGED as e:  # a torn tail: EndOfFile, CRC or length errors
            found.stopped = f"{type(e).__name__} {e}".strip()
    return found


def scan_chunks(path: Path) -> Scan | None:
    """A complete MCAP with damaged chunks (bytes changed, CRC or decoding failed): the
    records of its readable chunks, with the schemas, channels and metadata records of its
    summary; None when every chunk reads (nothing to rebuild)."""
    with BagReader(path) as reader:
        chunks = list(reader.chunk_records())
        bad = [at for at, records, _ in chunks if records is None]
        if not bad:
            return None
        summary = reader._summary
        found = Scan(dict(summary.schemas), dict(summary.channels), [], [],
                     f"{len(bad)} of {len(chunks)} chunks damaged (at bytes "
                     f"{', '.join(map(str, bad[:5]))}{' ...' if len(bad) > 5 else ''}), "
                     f"skipped", damaged=len(bad))
        for _, records, _ in chunks:
            found.messages += [r for r in records or () if isinstance(r, Message)]
        try:
            records = reader.metadata_records()
        except BagError:                            # damaged metadata records: not kept
            records = {}
    found.metadata = [Metadata(name, data) for name, data in records.items()
                      if name != "rosbag2"]
    return found


def _bag_files(bag: str | os.PathLike) -> tuple[Path, Path]:
    """(bag directory, its MCAP file); a damaged ``metadata.yaml`` is not needed for this."""
    bag = Path(bag)
    if not bag.exists():
        raise BagError(f"{bag}: no such bag directory or file")
    if bag.is_file():
        return bag.parent, bag
    try:
        return bag, mcap_path(bag)
    except BagError:
        files = sorted(f for f in bag.glob("*.mcap") if f.is_file())
        if not files:
            raise
        return bag, files[0]


def _old_custom_data(bag_dir: Path) -> dict[str, str]:
    """``custom_data`` of the bag's last ``metadata.yaml``, if it is readable."""
    try:
        return {str(k): str(v) for k, v in
                (read_metadata(bag_dir).get("custom_data") or {}).items()}
    except (BagError, AttributeError):
        return {}


def recover(bag_dir: str | os.PathLike) -> dict[str, Any]:
    """Rewrite the bag's MCAP from its complete chunks and rebuild ``metadata.yaml``.

    Returns
    -------
    dict
        ``messages`` recovered, ``topics``, ``stopped`` (why the linear scan ended, or
        which chunks were damaged), ``damaged`` (chunks skipped) and ``done``:
        ``recovered``, ``metadata rebuilt`` or ``nothing to do``.

    Raises
    ------
    BagError
        The input is no torn bag that can be recovered; nothing was changed.
    """
    bag_dir, path = _bag_files(bag_dir)
    found = None
    if check_mcap(path, torn_ok=True):
        found = scan_chunks(path)
        if found is None:
            return _complete(bag_dir, path)
    torn = path.with_name(path.name + TORN_SUFFIX)
    if torn.exists():
        raise BagError(f"{torn}: exists already (an earlier recovery?); move it away first, "
                       f"it would be overwritten")
    found = found or scan(path)
    if not found.channels or not found.messages:
        raise BagError(f"{path}: no complete chunk with messages, nothing to recover "
                       f"(scan stopped at: {found.stopped})")
    tmp = path.with_name(path.name + ".recovering")
    try:
        info, counts = _write_recovered(tmp, path.name, found, torn.name,
                                        _old_custom_data(bag_dir))
        os.replace(path, torn)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    write_metadata_yaml(bag_dir, info)
    return {"messages": sum(counts.values()), "topics": len(found.channels),
            "stopped": found.stopped, "damaged": found.damaged, "done": "recovered"}


def _complete(bag_dir: Path, path: Path) -> dict[str, Any]:
    """A complete MCAP: rebuild a missing or damaged ``metadata.yaml``, else nothing."""
    with BagReader(path) as reader:
        records = reader.metadata_records()
        result = {"messages": reader.message_count, "topics": len(reader.topics),
                  "stopped": "complete MCAP (footer present)", "damaged": 0}
    try:
        read_metadata(bag_dir)
        return {**result, "done": "nothing to do"}
    except BagError:
        pass
    text = records.get("rosbag2", {}).get("serialized_metadata")
    info = yaml.safe_load(text) if text else None
    if not isinstance(info, dict):
        raise BagError(f"{path}: complete, but without the rosbag2 metadata record to rebuild "
                       f"{bag_dir / 'metadata.yaml'} from")
    write_metadata_yaml(bag_dir, info)
    return {**result, "done": "metadata rebuilt"}


def _write_recovered(out: Path, file_name: str, found: Scan, torn_name: str,
                     old_custom: dict[str, str]) -> tuple[dict[str, Any], dict[int, int]]:
    """Write the complete MCAP of ``found`` to ``out`` (to be renamed ``file_name``); its
    bagfile information and counts."""
    schemas, channels = found.schemas, found.channels
    messages = sorted(found.messages, key=lambda m: m.log_time)
    counts = {cid: 0 for cid in channels}
    with open(out, "wb") as f:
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
        records = {m.name: dict(m.metadata) for m in found.metadata}
        for name, data in records.items():
            w.add_metadata(name, data)
        info = build_metadata(topics, file_name, start, end,
                              custom_data={**old_custom, "recovered_from": torn_name,
                                           **custom_data(records.get(RECORD, {}))})
        w.add_metadata("rosbag2", {"serialized_metadata": yaml.safe_dump(
            info, sort_keys=False).strip()})
        w.finish()
    return info, counts


def build_parser() -> argparse.ArgumentParser:
    """The recover command line."""
    p = argparse.ArgumentParser(
        prog="python -m lf_sim.bag.recover",
        description="Make a bag of a killed recorder readable again: keep every complete MCAP "
                    "chunk, rewrite the summary and metadata.yaml (the torn file is kept as "
                    "*.mcap.torn). A complete MCAP with damaged chunks (CRC or decoding "
                    "failure) is rewritten from its readable chunks (their messages lost, "
                    "the damaged file kept as *.mcap.torn). A complete MCAP with a missing or "
                    "damaged metadata.yaml gets metadata.yaml rebuilt; a complete, intact bag "
                    "is left alone.",
        epilog="Refused (exit status 2, nothing changed): a path that does not exist; a file "
               "that does not start with the MCAP magic (0-byte, garbage, not an MCAP); a torn "
               "MCAP without one complete chunk of messages; an existing *.mcap.torn (an "
               "earlier recovery), which would be overwritten.")
    p.add_argument("bag", help="bag directory (holds metadata.yaml and the .mcap), or the "
                               ".mcap file")
    return p


def main(argv: list[str] | None = None) -> int:
    """CLI: ``python -m lf_sim.bag.recover BAG_DIR``."""
    parser = build_parser()
    return cli_main("recover", lambda: _run(parser.parse_args(argv)))


def _run(args: argparse.Namespace) -> int:
    result = recover(args.bag)
    if result["done"] == "recovered":
        print(f"recovered {result['messages']} messages on {result['topics']} topics "
              f"({'' if result['damaged'] else 'scan stopped at: '}{result['stopped']})")
    else:
        print(f"recover: {args.bag}: {result['done']} ({result['messages']} messages on "
              f"{result['topics']} topics, {result['stopped']})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
