"""The bag writer, definitions and recovery as plain functions (no ROS graph, no spinning)."""

from __future__ import annotations

import shutil

import pytest
import yaml

from lf_sim.bag.msgdefs import MessageDefinitions, dependencies_of
from lf_sim.bag.reader import BagError, BagReader, read_metadata, split_msgdef
from lf_sim.bag.recover import recover
from lf_sim.bag.writer import (BagWriter, MetadataRenderer, QosProfileSpec, TopicSpec,
                               build_metadata, qos_from_dict, qos_to_dict)


def test_dependencies_of_a_msg_text():
    text = ("# comment\nstd_msgs/Header header\nfloat64[] x  # [m]\nVector3 v\n"
            "int32 LIMIT=3\nstring<=8 name\ngeometry_msgs/Point[<=4] pts\nbool flag true\n")
    assert dependencies_of(text, "geometry_msgs") == [
        "std_msgs/Header", "geometry_msgs/Vector3", "geometry_msgs/Point"]


def test_definitions_embed_every_dependency_once():
    defs = MessageDefinitions()
    text, rihs = defs.get("lf_msgs/msg/ControlState")
    blocks = split_msgdef(text, "lf_msgs/msg/ControlState")
    names = [n for n, _ in blocks]
    assert names[0] == "lf_msgs/msg/ControlState"
    assert sorted(names[1:]) == ["builtin_interfaces/msg/Time", "geometry_msgs/msg/Vector3",
                                 "std_msgs/msg/Header"]
    assert rihs.startswith("RIHS01_") and len(rihs) == 7 + 64
    # the hash rosidl generated for the type (the .json next to the .msg) is the one we use
    _, odom = defs.get("nav_msgs/msg/Odometry")
    assert odom == "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0"


def test_qos_dict_round_trip_and_v9_layout():
    q = QosProfileSpec(history="keep_last", depth=7, reliability="best_effort",
                       durability="transient_local", deadline_ns=1_500_000_000,
                       lifespan_ns=2**63 - 1)
    d = qos_to_dict(q)
    assert list(d) == ["history", "depth", "reliability", "durability", "deadline", "lifespan",
                       "liveliness", "liveliness_lease_duration",
                       "avoid_ros_namespace_conventions"]
    assert d["deadline"] == {"sec": 1, "nsec": 500_000_000}
    assert d["lifespan"] == {"sec": 9223372036, "nsec": 854775807}  # RMW_DURATION_INFINITE
    assert qos_from_dict(d) == q


@pytest.mark.parametrize("n_topics", [0, 1, 180])
def test_fast_metadata_renderer_equals_the_yaml_emitter(n_topics):
    topics = [TopicSpec(f"/robot_{i}/odom", "nav_msgs/msg/Odometry", "RIHS01_ab",
                        [QosProfileSpec(), QosProfileSpec(reliability="best_effort")],
                        message_count=i) for i in range(n_topics)]
    info = build_metadata(topics, "b_0.mcap", 5, 10, custom_data={"k": "v"})
    text = MetadataRenderer().render(info)
    assert yaml.safe_load(text) == {"rosbag2_bagfile_information": info}


def _bag(path, n, chunk_size=4096):
    w = BagWriter(path, chunk_size=chunk_size)
    w.add_topic(TopicSpec("/a", "std_msgs/msg/Header", "", [QosProfileSpec()]),
                "builtin_interfaces/Time stamp\nstring frame_id\n================================"
                "================================================\nMSG: builtin_interfaces/Time\n"
                "int32 sec\nuint32 nanosec\n")
    for k in range(n):
        # CDR of std_msgs/Header{stamp: {k, 0}, frame_id: "f"}
        data = b"\x00\x01\x00\x00" + k.to_bytes(4, "little") + b"\x00" * 4 + \
            (2).to_bytes(4, "little") + b"f\x00"
        w.write("/a", data, 1_000_000_000 + k * 1000)
    return w


def test_writer_refuses_an_existing_directory(tmp_path):
    with pytest.raises(FileExistsError):
        BagWriter(tmp_path)


def test_closed_bag_metadata_counts(tmp_path):
    _bag(tmp_path / "b", 50).close()
    info = read_metadata(tmp_path / "b")
    assert info["message_count"] == 50
    assert info["duration"]["nanoseconds"] == 49_000
    with BagReader(tmp_path / "b") as r:
        assert [m.log_time_ns for m in r.messages()][:2] == [1_000_000_000, 1_000_001_000]


@pytest.mark.parametrize("cut", [0.3, 0.6, 0.95])
def test_recover_keeps_every_complete_chunk_of_a_torn_file(tmp_path, cut):
    w = _bag(tmp_path / "b", 2000, chunk_size=4096)
    w.flush()  # what the recorder does every --flush-period
    flushed = w.message_count
    torn = tmp_path / "torn"
    shutil.copytree(tmp_path / "b", torn)  # a copy of the bag as a SIGKILL would leave it
    w.close()
    mcap = torn / "torn_0.mcap"
    shutil.move(str(torn / "b_0.mcap"), str(mcap))
    data = mcap.read_bytes()
    mcap.write_bytes(data[:int(len(data) * cut)])
    with pytest.raises(BagError):
        BagReader(torn)
    result = recover(torn)
    with BagReader(torn) as r:
        got = [m.log_time_ns for m in r.messages()]
    assert 0 < result["messages"] == len(got) <= flushed
    # a prefix of what was written, nothing invented, nothing reordered
    assert got == [1_000_000_000 + k * 1000 for k in range(len(got))]
    assert read_metadata(torn)["message_count"] == len(got)


def test_metadata_records_are_stored_and_survive_recovery(tmp_path):
    from lf_sim.bag.run_record import custom_data, read_run_record
    record = {"world_description": "name: w\nmax_steps: 3\n", "parameters": "/**: {}\n"}
    w = _bag(tmp_path / "b", 0, chunk_size=4096)
    w.add_metadata("lf_sim", record)
    with pytest.raises(ValueError, match="rosbag2"):
        w.add_metadata("rosbag2", {})
    for k in range(300):
        w.write("/a", b"\x00\x01\x00\x00" + bytes(14), 1_000_000_000 + k)
    w.flush()
    torn = tmp_path / "torn"
    shutil.copytree(tmp_path / "b", torn)  # as a SIGKILL after the flush would leave it
    w.close()
    with BagReader(tmp_path / "b") as r:
        records = r.metadata_records()
    assert records["lf_sim"] == record and "serialized_metadata" in records["rosbag2"]
    assert read_run_record(tmp_path / "b") == record
    (torn / "b_0.mcap").rename(torn / "torn_0.mcap")
    recover(torn)
    with BagReader(torn) as r:
        assert r.metadata_records()["lf_sim"] == record
    custom = read_metadata(torn)["custom_data"]
    assert custom == {"recovered_from": "torn_0.mcap.torn", **custom_data(record)}
    assert custom["lf_sim.world_description"] == record["world_description"]
