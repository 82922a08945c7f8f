"""End to end: a bag recorded by ``scripts/spawn_robots.sh`` (the whole stack, lockstep) opens in
rosbags and in mcap + mcap_ros2, analyzes into the metrics and figures, and replays with its
recorded timing into the same messages.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess

import numpy as np
import pytest
import yaml

rclpy = pytest.importorskip("rclpy")

from ros_helpers import leased_domain, spin_until  # noqa: E402

from lf_sim.bag.reader import BagReader, read_metadata, typestore_from_bag  # noqa: E402
from lf_sim.model.metrics import METRIC_KEYS  # noqa: E402

pytestmark = pytest.mark.e2e

DURATION_S = 4.0
# replay timing tolerance, end to end (replay -> DDS -> recorder process), see docs/BAGS.md
MEDIAN_ERROR_S = 0.005
P95_ERROR_S = 0.025
MAX_ERROR_S = 0.150


@pytest.fixture(scope="module")
def stack_run(tmp_path_factory, repo_root_module):
    run = tmp_path_factory.mktemp("e2e") / "run"
    with leased_domain() as domain:
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
        res = subprocess.run(
            [os.path.join(repo_root_module, "scripts", "spawn_robots.sh"), "3", "--world",
             os.path.join(repo_root_module, "worlds", "short_corridor.yaml"), "--lockstep",
             "--duration", str(DURATION_S), "--timeout", "180", "--out", str(run)],
            env=env, capture_output=True, text=True, timeout=300)
    assert (run / "bag" / "metadata.yaml").is_file(), res.stdout + res.stderr
    return run


@pytest.fixture(scope="module")
def repo_root_module():
    return os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_stack_bag_opens_in_rosbags_with_only_its_embedded_definitions(stack_run):
    from rosbags.rosbag2 import Reader
    bag = stack_run / "bag"
    status = json.loads((stack_run / "status.json").read_text())
    store = typestore_from_bag(bag)
    counts: dict[str, int] = {}
    stamps: dict[str, set] = {}                 # distinct header / clock stamps per topic
    with Reader(bag) as reader:
        for conn, _, data in reader.messages():
            msg = store.deserialize_cdr(data, conn.msgtype)
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            t = msg.clock if conn.topic == "/clock" else getattr(msg, "header", None)
            t = getattr(t, "stamp", t)
            if t is not None:
                stamps.setdefault(conn.topic, set()).add((t.sec, t.nanosec))
        types = {c.topic: c.msgtype for c in reader.connections}
    info = read_metadata(bag)
    assert sum(counts.values()) == info["message_count"]
    sim = yaml.safe_load((stack_run / "params.yaml").read_text())["simulator"]["ros__parameters"]
    gt_rate = sim["ground_truth_rate"] or sim["exchange_rate"] or sim["physics_rate"]
    gt_ticks = round(sim["physics_rate"] / gt_rate)       # spawn_robots: the mocap rate
    for robot in status["robots"]:
        assert types[f"/{robot}/ground_truth"] == "nav_msgs/msg/Odometry"
        assert types[f"/{robot}/observation"] == "lf_msgs/msg/LocalObservation"
        assert types[f"/{robot}/control_state"] == "lf_msgs/msg/ControlState"
        # every ground truth the simulator published is in the bag (lockstep: nothing may be
        # missed): the states at 0, 1, 2, ... ground-truth periods up to the final state. A
        # lockstep wait longer than republish_after (a loaded machine) republishes the current
        # state, so a stamp may be recorded twice: count distinct stamps.
        assert len(stamps[f"/{robot}/ground_truth"]) == status["ticks"] // gt_ticks + 1
    assert stamps["/clock"] == stamps["/robot_1/ground_truth"]


def test_stack_bag_holds_tf_with_its_schema(stack_run):
    """/tf and /tf_static are recorded like every topic: type, embedded ros2msg schema, Jazzy
    type hash, offered QoS; one /tf_static message with every robot, one /tf per ground
    truth stamp."""
    from test_tf import JAZZY_TFMESSAGE_HASH
    status = json.loads((stack_run / "status.json").read_text())
    robots = status["robots"]
    with BagReader(stack_run / "bag") as r:
        for topic, durability in (("/tf", "volatile"), ("/tf_static", "transient_local")):
            spec = r.topics[topic]
            assert spec.type == "tf2_msgs/msg/TFMessage"
            assert spec.type_description_hash == JAZZY_TFMESSAGE_HASH
            assert [(q.reliability, q.durability) for q in spec.offered_qos_profiles] == \
                [("reliable", durability)], topic
        schema = r.msgdefs["tf2_msgs/msg/TFMessage"]
        assert schema.startswith("geometry_msgs/TransformStamped[] transforms\n")
        for dep in ("geometry_msgs/TransformStamped", "std_msgs/Header",
                    "geometry_msgs/Transform", "geometry_msgs/Quaternion"):
            assert f"\nMSG: {dep}\n" in schema, dep
        (static,) = [m for _, m in r.decoded(["/tf_static"])]
        assert [(t.header.frame_id, t.child_frame_id) for t in static.transforms] == \
            [("world", f"{n}/odom") for n in robots]
        tf_stamps = [(m.transforms[0].header.stamp.sec, m.transforms[0].header.stamp.nanosec)
                     for _, m in r.decoded(["/tf"])]
        gt_stamps = {(m.header.stamp.sec, m.header.stamp.nanosec)
                     for _, m in r.decoded([f"/{robots[0]}/ground_truth"])}
    assert tf_stamps == sorted(gt_stamps), "one /tf per ground-truth stamp"


def test_stack_bag_decodes_in_mcap_ros2(stack_run):
    with BagReader(stack_run / "bag") as r:
        n = sum(1 for _ in r.decoded())
        assert n == r.message_count
        obs = next(m for raw, m in r.decoded(["/robot_1/observation"]))
        assert obs.header.frame_id == "robot_1/base_link"


def test_stack_bag_analyzes_into_the_metrics_and_figures(stack_run):
    out = stack_run / "analysis"
    res = subprocess.run(["ros2", "run", "lf_sim", "analyze", str(stack_run / "bag"), "--out",
                          str(out), "--no-progress"], capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 0, res.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    status = json.loads((stack_run / "status.json").read_text())
    assert list(metrics) == [*METRIC_KEYS, "method"] and metrics["method"] == "paper"
    # the simulator checks every physics tick, the analysis every control period (a subset)
    assert metrics["min_robot_distance"] >= status["min_robot_distance"] - 1e-5
    assert metrics["min_robot_distance"] == pytest.approx(status["min_robot_distance"],
                                                          abs=0.02)
    assert metrics["steps"] >= status["steps"] - 2
    for png in ("trajectories.png", "time_series.png", "snapshots.png"):
        assert (out / png).stat().st_size > 10_000, png


def test_stack_bag_copied_alone_analyses_as_with_its_world_file(stack_run, repo_root_module,
                                                                tmp_path):
    """The bag holds the run's world: copied to an empty folder it needs no other file, and
    gives the metrics of the world file it ran (the lookup of older bags)."""
    alone = tmp_path / "empty" / "bag"
    shutil.copytree(stack_run / "bag", alone)
    res = subprocess.run(["ros2", "run", "lf_sim", "analyze", str(alone), "--out",
                          str(tmp_path / "alone"), "--no-progress"], capture_output=True,
                         text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    world = os.path.join(repo_root_module, "worlds", "short_corridor.yaml")
    res = subprocess.run(["ros2", "run", "lf_sim", "analyze", str(stack_run / "bag"), "--out",
                          str(tmp_path / "file"), "--world", world, "--no-progress"],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "alone" / "metrics.json").read_text() == \
        (tmp_path / "file" / "metrics.json").read_text()
    sim = yaml.safe_load((stack_run / "params.yaml").read_text())["simulator"]
    from lf_sim.bag.run_record import read_run_record
    assert read_run_record(alone)["world_description"] == \
        sim["ros__parameters"]["world_description"]
    assert "world_file" not in sim["ros__parameters"]


def _metadata_counts(bag):
    try:
        info = read_metadata(bag)
    except Exception:  # noqa: BLE001 - not written yet, or being replaced
        return {}
    return {t["topic_metadata"]["name"]: t["message_count"]
            for t in info.get("topics_with_message_count") or []}


def _replay_and_record(bag, topics, ros_context, executor, ros_domain, again):
    """Replay ``topics`` of ``bag`` here; record them with ``ros2 run lf_sim recorder``."""
    from lf_sim.nodes.replay import Replay
    with BagReader(bag) as r:
        want = {t: r.topics[t].message_count for t in topics}
    replay = Replay(str(bag), topics=topics, context=ros_context)
    proc = subprocess.Popen(["ros2", "run", "lf_sim", "recorder", "--out", str(again),
                             "--discovery-period", "0.1", "--flush-period", "0.2", "--topics",
                             *topics], env=dict(os.environ, ROS_DOMAIN_ID=str(ros_domain)),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        executor.add_node(replay)
        assert spin_until(executor, lambda: all(p.get_subscription_count() for p in
                                                replay.publishers_by_topic.values()), 30.0)
        stats = replay.play()
        assert spin_until(executor, lambda: all(_metadata_counts(again).get(t) == n
                                                for t, n in want.items()), 60.0), \
            {t: (_metadata_counts(again).get(t), n) for t, n in want.items()}
    finally:
        proc.send_signal(2)
        out, _ = proc.communicate(timeout=30)
        executor.remove_node(replay)
        replay.destroy_node()
    assert proc.returncode == 0, out
    return stats


def test_stack_bag_replays_into_the_same_messages(stack_run, ros_context, executor, ros_domain,
                                                  tmp_path):
    bag = tmp_path / "empty" / "bag"        # copied alone: replay needs no other file either
    shutil.copytree(stack_run / "bag", bag)
    with BagReader(bag) as r:
        topics = [t for t in r.topics if t not in ("/rosout", "/parameter_events")]
        original = {t: [m.data for m in r.messages([t])] for t in topics}
    assert {"/tf", "/tf_static", "/world/markers"} <= set(topics)
    _replay_and_record(bag, topics, ros_context, executor, ros_domain, tmp_path / "again")
    with BagReader(tmp_path / "again") as r:
        for t in topics:
            assert [m.data for m in r.messages([t])] == original[t], t


def test_stack_bag_replays_with_its_timing(stack_run, ros_context, executor, ros_domain,
                                           tmp_path):
    """Arrival times at a recorder process against the original send times, /clock + robot_1."""
    bag = stack_run / "bag"
    topic = "/robot_1/ground_truth"
    with BagReader(bag) as r:
        recorded = [m.publish_time_ns for m in r.messages([topic])]  # the original send times
    stats = _replay_and_record(bag, ["/clock", topic], ros_context, executor, ros_domain,
                               tmp_path / "again")
    with BagReader(tmp_path / "again") as r:
        # the second recording's log times are the replayed messages' arrival times
        arrivals = [m.log_time_ns for m in r.messages([topic])]
    # arrival minus recorded time, aligned by its median (the constant latency is not an error)
    lag = (np.array(arrivals, dtype=np.int64) - np.array(recorded, dtype=np.int64)) / 1e9
    errors = np.abs(lag - np.median(lag))
    sent = np.abs(np.array(stats.errors_s))
    report = (f"arrival error median {np.median(errors) * 1e3:.1f} ms, p95 "
              f"{np.percentile(errors, 95) * 1e3:.1f} ms, max {errors.max() * 1e3:.1f} ms; "
              f"publish error median {np.median(sent) * 1e3:.1f} ms, max "
              f"{sent.max() * 1e3:.1f} ms")
    print(report)
    assert np.median(errors) < MEDIAN_ERROR_S, report
    assert np.percentile(errors, 95) < P95_ERROR_S, report
    assert errors.max() < MAX_ERROR_S, report
