"""The recorder: every message type of the stack, zero loss under load, clean stop, recovery.

In-process tests spin the Recorder node on the test's private context; the signal tests run
``ros2 run lf_sim recorder`` as a subprocess on the test's ROS domain.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time

import pytest

rclpy = pytest.importorskip("rclpy")

from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402

from ros_helpers import spin_until  # noqa: E402

from builtin_interfaces.msg import Time  # noqa: E402
from geometry_msgs.msg import PoseStamped, Twist  # noqa: E402
from lf_msgs.msg import ControlState, LocalObservation  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from std_msgs.msg import Header  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402

from lf_sim.bag.reader import BagError, BagReader, read_metadata, typestore_from_bag  # noqa
from lf_sim.nodes.recorder import Recorder  # noqa: E402


def _stamp(k: int) -> Time:
    return Time(sec=k // 10, nanosec=(k % 10) * 100_000_000)


def sample(kind: str, k: int):
    """Message number k of each type the stack uses, with k-dependent content."""
    if kind == "clock":
        return Clock(clock=_stamp(k))
    if kind == "twist":
        m = Twist()
        m.linear.x, m.angular.z = 0.01 * k, -0.02 * k
        return m
    if kind == "odom":
        m = Odometry()
        m.header.stamp, m.header.frame_id = _stamp(k), "world"
        m.child_frame_id = "robot_0/base_link"
        m.pose.pose.position.x, m.pose.pose.position.y = 0.5 * k, -0.25 * k
        return m
    if kind == "pose":
        m = PoseStamped()
        m.header.stamp, m.header.frame_id = _stamp(k), "world"
        m.pose.position.x = 1.0 + k
        return m
    if kind == "observation":
        m = LocalObservation()
        m.header.stamp, m.header.frame_id = _stamp(k), "robot_0/base_link"
        m.robot_x, m.robot_y = [1.0 * k, 2.0], [0.5, -0.5]
        m.obstacle_x, m.obstacle_y = [3.0], [float(k)]
        return m
    if kind == "control_state":
        m = ControlState()
        m.header.stamp = _stamp(k)
        m.u.x, m.u_bar, m.u_bar_los = 0.001 * k, 0.05, float("inf")
        m.neighbor_x, m.neighbor_y, m.preserved = [1.0, float(k)], [0.0, 1.0], [True, False]
        return m
    if kind == "markers":
        mk = Marker()
        mk.header.frame_id, mk.ns, mk.id, mk.type = "world", "lf", k, Marker.SPHERE
        mk.pose.position.x = float(k)
        return MarkerArray(markers=[mk])
    if kind == "tick_done":
        return Header(stamp=_stamp(k), frame_id="robot_0")
    raise KeyError(kind)


# topic, kind, message class: the stack's topics (docs/ARCHITECTURE.md)
STACK_TOPICS = [
    ("/clock", "clock", Clock),
    ("/robot_0/cmd_vel", "twist", Twist),
    ("/robot_0/odom", "odom", Odometry),
    ("/robot_0/ground_truth", "odom", Odometry),
    ("/mocap/robot_0/pose", "pose", PoseStamped),
    ("/robot_0/observation", "observation", LocalObservation),
    ("/robot_0/control_state", "control_state", ControlState),
    ("/robot_0/markers", "markers", MarkerArray),
    ("/robot_0/tick_done", "tick_done", Header),
]


def _expected_value(kind: str, k: int) -> float:
    """One number per message that the decoded checks compare (see _decoded_value)."""
    return {"clock": k // 10 + (k % 10) / 10, "twist": 0.01 * k, "odom": 0.5 * k,
            "pose": 1.0 + k, "observation": 1.0 * k, "control_state": float(k),
            "markers": float(k), "tick_done": k // 10 + (k % 10) / 10}[kind]


def _decoded_value(kind: str, m) -> float:
    if kind in ("clock", "tick_done"):
        t = m.clock if kind == "clock" else m.stamp
        return t.sec + t.nanosec / 1e9
    return {"twist": lambda: m.linear.x, "odom": lambda: m.pose.pose.position.x,
            "pose": lambda: m.pose.position.x, "observation": lambda: m.robot_x[0],
            "control_state": lambda: m.neighbor_x[1],
            "markers": lambda: m.markers[0].pose.position.x}[kind]()


@pytest.fixture
def pub_node(ros_context):
    node = rclpy.create_node("bag_test_publisher", context=ros_context)
    yield node
    node.destroy_node()


def _record_stack_topics(ros_context, executor, pub_node, out, n):
    pubs = [(topic, kind, pub_node.create_publisher(cls, topic, 10))
            for topic, kind, cls in STACK_TOPICS]
    rec = Recorder(str(out), context=ros_context, discovery_period=0.1)
    executor.add_node(rec)
    executor.add_node(pub_node)
    assert spin_until(executor, lambda: all(p.get_subscription_count() > 0 for _, _, p in pubs),
                      15.0), f"recorder did not subscribe to all of {rec.recorded_topics}"
    for k in range(n):
        for _, kind, p in pubs:
            p.publish(sample(kind, k))
    ok = spin_until(executor, lambda: all(rec.received.get(t, 0) == n for t, _, _ in pubs), 15.0)
    assert ok, f"recorded {rec.received}, published {n} on each"
    executor.remove_node(rec)
    rec.close()
    rec.destroy_node()
    return rec


def test_records_every_stack_message_type_and_opens_in_rosbags_and_mcap_ros2(
        ros_context, executor, pub_node, tmp_path):
    n = 30
    bag = tmp_path / "bag"
    _record_stack_topics(ros_context, executor, pub_node, bag, n)

    info = read_metadata(bag)
    counts = {t["topic_metadata"]["name"]: t["message_count"]
              for t in info["topics_with_message_count"]}
    for topic, _, _ in STACK_TOPICS:
        assert counts[topic] == n, (topic, counts)

    # rosbags: its own Reader, with a type store built ONLY from the embedded definitions
    from rosbags.rosbag2 import Reader
    store = typestore_from_bag(bag)
    kinds = {t: kind for t, kind, _ in STACK_TOPICS}
    seen = {t: [] for t in kinds}
    with Reader(bag) as reader:
        assert reader.message_count == info["message_count"]
        conns = [c for c in reader.connections if c.topic in kinds]
        for conn, _, data in reader.messages(connections=conns):
            seen[conn.topic].append(_decoded_value(kinds[conn.topic],
                                                   store.deserialize_cdr(data, conn.msgtype)))
    for topic, kind in kinds.items():
        assert seen[topic] == pytest.approx([_expected_value(kind, k) for k in range(n)]), topic

    # mcap + mcap_ros2 decoding (the schema alone defines the types)
    seen = {t: [] for t in kinds}
    with BagReader(bag) as r:
        for raw, msg in r.decoded(list(kinds)):
            seen[raw.topic].append(_decoded_value(kinds[raw.topic], msg))
        assert r.topics["/robot_0/observation"].type == "lf_msgs/msg/LocalObservation"
        assert r.topics["/robot_0/odom"].type_description_hash.startswith("RIHS01_")
    for topic, kind in kinds.items():
        assert seen[topic] == pytest.approx([_expected_value(kind, k) for k in range(n)]), topic


def test_mcap_follows_the_ros2_profile(ros_context, executor, pub_node, tmp_path):
    bag = tmp_path / "bag"
    _record_stack_topics(ros_context, executor, pub_node, bag, 3)
    from mcap.reader import make_reader
    with open(bag / "bag_0.mcap", "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        for ch in summary.channels.values():
            schema = summary.schemas[ch.schema_id]
            assert ch.message_encoding == "cdr"
            assert schema.encoding == "ros2msg"
            assert schema.name.count("/msg/") == 1, schema.name
            assert set(ch.metadata) == {"offered_qos_profiles", "topic_type_hash"}
            assert "reliability: reliable" in ch.metadata["offered_qos_profiles"]
        obs = next(s for s in summary.schemas.values()
                   if s.name == "lf_msgs/msg/LocalObservation")
        text = obs.data.decode()
        assert "float64[] robot_x" in text and "MSG: std_msgs/Header" in text
        assert "MSG: builtin_interfaces/Time" in text
        records = list(reader.iter_metadata())
        # the end of the recording and its losses (lf_sim.bag.loss), then rosbag2's own
        assert [m.name for m in records] == ["lf_sim.recording", "rosbag2"]
        assert records[0].metadata["end_reason"] == "stop"
        assert records[0].metadata["lost_messages"] == "0"
        assert "serialized_metadata" in records[1].metadata


# Every key rosbag2 Jazzy's metadata decoder reads (rosbag2_storage/yaml.hpp, version 9), and
# the layout of rosbag2's documented example (rosbag2 README, "metadata.yaml").
ROSBAG2_V9_KEYS = ["version", "storage_identifier", "duration", "starting_time", "message_count",
                   "topics_with_message_count", "compression_format", "compression_mode",
                   "relative_file_paths", "files", "custom_data", "ros_distro"]
TOPIC_KEYS = ["name", "type", "serialization_format", "offered_qos_profiles",
              "type_description_hash"]
QOS_KEYS = ["history", "depth", "reliability", "durability", "deadline", "lifespan",
            "liveliness", "liveliness_lease_duration", "avoid_ros_namespace_conventions"]


def test_metadata_yaml_has_every_field_rosbag2_jazzy_reads(ros_context, executor, pub_node,
                                                          tmp_path):
    bag = tmp_path / "bag"
    _record_stack_topics(ros_context, executor, pub_node, bag, 5)
    info = read_metadata(bag)
    assert list(info) == ROSBAG2_V9_KEYS
    assert info["version"] == 9
    assert info["storage_identifier"] == "mcap"
    assert info["ros_distro"] == "jazzy"
    assert info["relative_file_paths"] == ["bag_0.mcap"]
    assert isinstance(info["duration"]["nanoseconds"], int)
    assert isinstance(info["starting_time"]["nanoseconds_since_epoch"], int)
    assert info["files"][0]["path"] == "bag_0.mcap"
    assert info["files"][0]["message_count"] == info["message_count"]
    assert sum(t["message_count"] for t in info["topics_with_message_count"]) == \
        info["message_count"]
    for t in info["topics_with_message_count"]:
        md = t["topic_metadata"]
        assert list(md) == TOPIC_KEYS
        assert md["serialization_format"] == "cdr"
        assert md["type"].count("/msg/") == 1
        assert md["type_description_hash"].startswith("RIHS01_")
        # v9: a YAML list of profiles (v8 and older: one YAML string)
        assert isinstance(md["offered_qos_profiles"], list) and md["offered_qos_profiles"]
        for q in md["offered_qos_profiles"]:
            assert list(q) == QOS_KEYS
            assert q["reliability"] in ("reliable", "best_effort")
            assert q["durability"] in ("volatile", "transient_local")
            assert set(q["deadline"]) == {"sec", "nsec"}
    odom = next(t for t in info["topics_with_message_count"]
                if t["topic_metadata"]["name"] == "/robot_0/odom")
    assert odom["topic_metadata"]["type_description_hash"] == \
        "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0"


def test_records_topics_that_appear_later_and_matches_their_qos(ros_context, executor, pub_node,
                                                               tmp_path):
    rec = Recorder(str(tmp_path / "bag"), context=ros_context, discovery_period=0.1)
    executor.add_node(rec)
    executor.add_node(pub_node)
    executor.spin_once(timeout_sec=0.2)
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    best_effort = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
    late = pub_node.create_publisher(Header, "/late/tick_done", latched)
    late.publish(sample("tick_done", 7))  # before the recorder knows the topic: latched
    be = pub_node.create_publisher(Twist, "/late/cmd_vel", best_effort)
    assert spin_until(executor, lambda: rec.received.get("/late/tick_done", 0) == 1
                      and be.get_subscription_count() > 0, 15.0), rec.received
    executor.remove_node(rec)
    rec.close()
    with BagReader(tmp_path / "bag") as r:
        q = r.topics["/late/tick_done"].offered_qos_profiles[0]
        assert (q.reliability, q.durability) == ("reliable", "transient_local")
        q = r.topics["/late/cmd_vel"].offered_qos_profiles[0]
        assert q.reliability == "best_effort"
    rec.destroy_node()


def test_discovers_topics_with_use_sim_time_before_any_clock(ros_context, executor, pub_node,
                                                              tmp_path):
    from rclpy.parameter import Parameter
    rec = Recorder(str(tmp_path / "bag"), context=ros_context, discovery_period=0.1)
    rec.set_parameters([Parameter("use_sim_time", value=True)])
    executor.add_node(rec)
    executor.add_node(pub_node)
    executor.spin_once(timeout_sec=0.2)
    pub = pub_node.create_publisher(Odometry, "/robot_9/ground_truth", 10)
    assert spin_until(executor, lambda: pub.get_subscription_count() > 0, 15.0), \
        "discovery timer stood still on sim time"
    executor.remove_node(rec)
    rec.close()
    rec.destroy_node()


def test_zero_loss_under_the_stacks_load(ros_context, pub_node, tmp_path):
    """20 robots x (odom + ground_truth) at 50 Hz for 3 s: 6000 reliable messages, all kept."""
    robots, rate_hz, seconds = 20, 50.0, 3.0
    rec = Recorder(str(tmp_path / "bag"), context=ros_context, discovery_period=0.1)
    pubs = [pub_node.create_publisher(Odometry, f"/robot_{i}/{name}", 10)
            for i in range(robots) for name in ("odom", "ground_truth")]
    rec_exec = SingleThreadedExecutor(context=ros_context)
    rec_exec.add_node(rec)
    stop = threading.Event()
    spinner = threading.Thread(target=lambda: [rec_exec.spin_once(timeout_sec=0.05)
                                               for _ in iter(stop.is_set, True)])
    spinner.start()
    try:
        deadline = time.monotonic() + 20.0
        while not all(p.get_subscription_count() > 0 for p in pubs):
            assert time.monotonic() < deadline, "recorder did not subscribe in 20 s"
            time.sleep(0.05)
        steps = int(rate_hz * seconds)
        t0 = time.monotonic()
        for k in range(steps):
            msg = sample("odom", k)
            for p in pubs:
                p.publish(msg)
            delay = t0 + (k + 1) / rate_hz - time.monotonic()
            if delay > 0:
                time.sleep(delay)  # pacing the publisher at 50 Hz, not waiting for a result
        expected = {p.topic_name: steps for p in pubs}
        deadline = time.monotonic() + 20.0
        while {t: rec.received.get(t, 0) for t in expected} != expected:
            assert time.monotonic() < deadline, "lost messages: " + str(
                {t: rec.received.get(t, 0) for t in expected if rec.received.get(t, 0) != steps})
            time.sleep(0.05)
    finally:
        stop.set()
        spinner.join()
        rec_exec.shutdown()
    rec.close()
    with BagReader(tmp_path / "bag") as r:
        for topic in expected:
            assert r.topics[topic].message_count == steps
    rec.destroy_node()


def _start_recorder(ros_domain, out, *extra):
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain))
    return subprocess.Popen(["ros2", "run", "lf_sim", "recorder", "--out", str(out),
                             "--discovery-period", "0.1", "--flush-period", "0.2", *extra,
                             # as scripts/spawn_robots.sh runs it: sim time, no /clock yet
                             "--ros-args", "-p", "use_sim_time:=true"],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)


def _metadata_count(bag, topic):
    try:
        info = read_metadata(bag)
    except (BagError, OSError, TypeError):
        return -1
    for t in info.get("topics_with_message_count") or []:
        if t["topic_metadata"]["name"] == topic:
            return t["message_count"]
    return 0


def _publish_to_subprocess_recorder(ros_domain, ros_context, executor, pub_node, bag, n):
    proc = _start_recorder(ros_domain, bag)
    pub = pub_node.create_publisher(Odometry, "/robot_1/ground_truth", 10)
    executor.add_node(pub_node)
    try:
        assert spin_until(executor, lambda: pub.get_subscription_count() > 0, 30.0), \
            "recorder subprocess never subscribed"
        for k in range(n):
            pub.publish(sample("odom", k))
        # the recorder rewrites metadata.yaml every 0.2 s: wait until it shows all n
        assert spin_until(executor, lambda: _metadata_count(bag, "/robot_1/ground_truth") == n,
                          30.0), _metadata_count(bag, "/robot_1/ground_truth")
    except BaseException:
        proc.kill()
        raise
    return proc


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_signal_closes_the_bag_cleanly(sig, ros_domain, ros_context, executor, pub_node,
                                       tmp_path):
    bag = tmp_path / "bag"
    proc = _publish_to_subprocess_recorder(ros_domain, ros_context, executor, pub_node, bag, 40)
    proc.send_signal(sig)
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0, out
    assert "wrote" in out, out
    with BagReader(bag) as r:  # needs the MCAP summary: only written by a clean close
        assert r.topics["/robot_1/ground_truth"].message_count == 40
        xs = [m.pose.pose.position.x for _, m in r.decoded(["/robot_1/ground_truth"])]
    assert xs == pytest.approx([0.5 * k for k in range(40)])
    from rosbags.rosbag2 import Reader
    with Reader(bag) as reader:
        assert reader.message_count == read_metadata(bag)["message_count"]


def test_sigkill_leaves_a_bag_the_recover_command_repairs(ros_domain, ros_context, executor,
                                                          pub_node, tmp_path):
    bag = tmp_path / "bag"
    proc = _publish_to_subprocess_recorder(ros_domain, ros_context, executor, pub_node, bag, 25)
    proc.kill()
    proc.communicate(timeout=30)
    with pytest.raises(BagError, match="lf_sim.bag.recover"):
        BagReader(bag)
    res = subprocess.run([sys.executable, "-m", "lf_sim.bag.recover", str(bag)],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    assert (bag / "bag_0.mcap.torn").is_file()
    with BagReader(bag) as r:
        assert r.topics["/robot_1/ground_truth"].message_count == 25
    info = read_metadata(bag)
    assert info["message_count"] == sum(t["message_count"]
                                        for t in info["topics_with_message_count"])
    from rosbags.rosbag2 import Reader
    store = typestore_from_bag(bag)
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic == "/robot_1/ground_truth"]
        xs = [store.deserialize_cdr(d, c.msgtype).pose.pose.position.x
              for c, _, d in reader.messages(connections=conns)]
    assert xs == pytest.approx([0.5 * k for k in range(25)])


def test_recorder_refuses_a_bad_world_before_creating_the_bag(ros_context, tmp_path):
    from rclpy.parameter import Parameter
    from lf_nav.param_table import NodeConfigError
    with pytest.raises(NodeConfigError, match=r"(?s)parameter 'world_description'.*path: is "
                                              r"required"):
        Recorder(str(tmp_path / "bag"), context=ros_context, parameter_overrides=[
            Parameter("world_description", value="name: x\nparams: simulation\n")])
    assert not (tmp_path / "bag").exists()


def test_recorder_without_a_world_stores_none(ros_context, tmp_path):
    from lf_sim.bag.run_record import read_run_record
    rec = Recorder(str(tmp_path / "bag"), context=ros_context)
    rec.close()
    rec.destroy_node()
    assert read_run_record(tmp_path / "bag") == {}
    custom = read_metadata(tmp_path / "bag")["custom_data"]
    assert custom["recorded_by"] == "lf_sim recorder"
    assert not any(k.startswith("lf_sim.") and not k.startswith("lf_sim.recording.")
                   for k in custom), custom


def test_recorder_help_explains_usage():
    res = subprocess.run(["ros2", "run", "lf_sim", "recorder", "--help"], capture_output=True,
                         text=True, timeout=60)
    assert res.returncode == 0
    assert "--out" in res.stdout and "--topics" in res.stdout and "recover" in res.stdout
