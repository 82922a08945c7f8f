"""The live view (`lf_sim.nodes.foxglove_bridge`, `lf_sim.live`) through a real WebSocket client.

The bridge and the publishers spin on the test's private context (their own thread); the
client is the ``websockets`` package speaking the Foxglove WebSocket protocol (subprotocol
``foxglove.sdk.v1``, the one foxglove-sdk 0.30 accepts): it waits for the channels to be
advertised, checks their encodings and schemas (the bags' definitions), subscribes, receives the
binary message frames and decodes the CDR payloads with rclpy. Latched topics reach a bridge
and a client that came after their publication; a replayed bag comes through with its sim time
as the log time. The command line is tested as a process: refusals in one line with exit 2, a
clean stop on SIGINT.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import struct
import subprocess
import threading
import time
from contextlib import contextmanager
from typing import Any, Callable, Iterator

import pytest

rclpy = pytest.importorskip("rclpy")
websockets_sync = pytest.importorskip("websockets.sync.client")

from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rclpy.serialization import deserialize_message  # noqa: E402

from builtin_interfaces.msg import Time  # noqa: E402
from lf_msgs.msg import LocalObservation  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from std_msgs.msg import String  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402

from lf_sim.bag.msgdefs import MessageDefinitions  # noqa: E402
from lf_sim.bag.writer import QosProfileSpec  # noqa: E402
from lf_sim.live import LiveView  # noqa: E402
from lf_sim.nodes.foxglove_bridge import FoxgloveBridge  # noqa: E402
from lf_sim.nodes.replay import Replay  # noqa: E402

SUBPROTOCOL = "foxglove.sdk.v1"
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
N = 5
TIMEOUT_S = 20.0


def _stamp(k: int) -> Time:
    return Time(sec=100 + k, nanosec=250_000_000)


def odometry(k: int) -> Odometry:
    m = Odometry()
    m.header.stamp, m.header.frame_id = _stamp(k), "robot_1/odom"
    m.child_frame_id = "robot_1/base_link"
    m.pose.pose.position.x, m.pose.pose.position.y = 0.5 * k, -0.25 * k
    m.pose.pose.orientation.w = 1.0
    m.twist.twist.angular.z = 0.1 * k
    return m


def observation(k: int) -> LocalObservation:
    m = LocalObservation()
    m.header.stamp, m.header.frame_id = _stamp(k), "robot_1/base_link"
    m.robot_x, m.robot_y = [1.0 + k, 2.0], [0.5, -0.5]
    m.obstacle_x, m.obstacle_y = [3.0], [float(k)]
    return m


def markers(k: int, frame: str = "robot_1/base_link") -> MarkerArray:
    mk = Marker()
    mk.header.stamp, mk.header.frame_id = _stamp(k), frame
    mk.ns, mk.id, mk.type = "links", k, Marker.LINE_LIST
    mk.pose.position.x = float(k)
    mk.scale.x = 0.01
    return MarkerArray(markers=[mk])


def status(k: int) -> String:
    return String(data=json.dumps({"outcome": "running", "steps": k, "min_robot_distance": 0.5}))


# ---------------------------------------------------------------------------- helpers


@contextmanager
def spinning(executor: SingleThreadedExecutor) -> Iterator[None]:
    """Spin ``executor`` in a thread while the test talks to the server from its own."""
    stop = threading.Event()

    def loop() -> None:
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.02)

    thread = threading.Thread(target=loop, daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join(5.0)


def wait_for(predicate: Callable[[], bool], timeout_s: float = TIMEOUT_S) -> bool:
    """Poll ``predicate`` (state another thread changes) until true or ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.02)
    return predicate()


class Client:
    """A minimal Foxglove WebSocket client: advertisements, subscriptions, message frames."""

    def __init__(self, port: int) -> None:
        self._connection = websockets_sync.connect(f"ws://127.0.0.1:{port}",
                                                   subprotocols=[SUBPROTOCOL], open_timeout=10)
        self.ws = self._connection.__enter__()
        assert self.ws.subprotocol == SUBPROTOCOL
        self.channels: dict[str, dict[str, Any]] = {}
        self.server_info: dict[str, Any] = {}
        self.subscriptions: dict[int, str] = {}
        self.messages: dict[str, list[tuple[int, bytes]]] = {}
        self.times: list[int] = []

    def close(self) -> None:
        self._connection.__exit__(None, None, None)

    def _receive(self, deadline: float) -> None:
        frame = self.ws.recv(timeout=max(0.01, deadline - time.monotonic()))
        if isinstance(frame, str):
            msg = json.loads(frame)
            if msg["op"] == "serverInfo":
                self.server_info = msg
            elif msg["op"] == "advertise":
                self.channels.update({c["topic"]: c for c in msg["channels"]})
            return
        opcode = frame[0]
        if opcode == 0x01:                      # MessageData: sub id u32, log time u64, data
            sub_id, log_time = struct.unpack_from("<IQ", frame, 1)
            self.messages.setdefault(self.subscriptions[sub_id], []).append(
                (log_time, bytes(frame[13:])))
        elif opcode == 0x02:                    # Time: u64
            self.times.append(struct.unpack_from("<Q", frame, 1)[0])

    def receive_until(self, done: Callable[[], bool], timeout_s: float = TIMEOUT_S) -> bool:
        deadline = time.monotonic() + timeout_s
        while not done():
            if time.monotonic() >= deadline:
                return False
            try:
                self._receive(deadline)
            except TimeoutError:
                return done()
        return True

    def subscribe(self, topics: list[str]) -> None:
        subs = []
        for topic in topics:
            sub_id = len(self.subscriptions) + 1
            self.subscriptions[sub_id] = topic
            subs.append({"id": sub_id, "channelId": self.channels[topic]["id"]})
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    def subscribe_and_wait(self, view: LiveView, topics: list[str], tries: int = 3) -> None:
        """Subscribe, and wait until the server has every subscription.

        A subscription sent right after the advertisement of a channel created on another
        thread is now and then refused as "unknown channel" (foxglove-sdk 0.30.3: the
        advertisement goes out before the channel is registered; reproduced without lf, about
        1 in 20). Such a subscription is sent again, as a user would re-enable the topic.
        """
        missing = list(topics)
        for _ in range(tries):
            self.subscribe(missing)
            wait_for(lambda: all(view.has_subscribers(t) for t in missing), 2.0)
            missing = [t for t in missing if not view.has_subscribers(t)]
            if not missing:
                return
        pytest.fail(f"the server did not take the subscriptions of {missing}")

    def decoded(self, topic: str, cls: Any) -> list[Any]:
        return [deserialize_message(data, cls) for _, data in self.messages.get(topic, [])]


@pytest.fixture
def pub_node(ros_context):
    node = rclpy.create_node("foxglove_test_publisher", context=ros_context)
    yield node
    node.destroy_node()


@pytest.fixture
def view():
    v = LiveView("127.0.0.1", 0)
    yield v
    v.stop()


@pytest.fixture
def bridge(ros_context, executor, view):
    node = FoxgloveBridge(view, context=ros_context, discovery_period=0.1)
    executor.add_node(node)
    yield node
    executor.remove_node(node)
    node.destroy_node()


# ---------------------------------------------------------------------------- live


LIVE = {"/robot_1/odom": (Odometry, odometry), "/robot_1/observation":
        (LocalObservation, observation), "/robot_1/markers": (MarkerArray, markers)}


def test_serves_odometry_observation_and_markers_with_the_bags_schemas(
        ros_context, executor, pub_node, view):
    world = pub_node.create_publisher(MarkerArray, "/world/markers", LATCHED)
    sim_status = pub_node.create_publisher(String, "/sim/status", LATCHED)
    world.publish(markers(0, "world"))      # before the bridge exists: it must still get them
    sim_status.publish(status(3))
    clock = pub_node.create_publisher(Clock, "/clock", 10)
    pubs = {t: pub_node.create_publisher(cls, t, 10) for t, (cls, _) in LIVE.items()}
    node = FoxgloveBridge(view, context=ros_context, discovery_period=0.1)
    executor.add_node(pub_node)
    executor.add_node(node)
    topics = [*LIVE, "/world/markers", "/sim/status", "/clock"]
    client = Client(view.port)
    try:
        with spinning(executor):
            assert client.receive_until(lambda: set(topics) <= set(client.channels)), \
                f"advertised only {sorted(client.channels)}"
            assert "time" in client.server_info["capabilities"]
            defs = MessageDefinitions()
            for topic in topics:
                ch = client.channels[topic]
                msgtype = {"/world/markers": "visualization_msgs/msg/MarkerArray",
                           "/sim/status": "std_msgs/msg/String",
                           "/clock": "rosgraph_msgs/msg/Clock"}.get(topic)
                msgtype = msgtype or {Odometry: "nav_msgs/msg/Odometry",
                                      LocalObservation: "lf_msgs/msg/LocalObservation",
                                      MarkerArray: "visualization_msgs/msg/MarkerArray"}[
                    LIVE[topic][0]]
                assert (ch["encoding"], ch["schemaEncoding"], ch["schemaName"]) == (
                    "cdr", "ros2msg", msgtype), ch
                assert ch["schema"] == defs.get(msgtype)[0], f"{topic}: not the bags' schema"
            client.subscribe_and_wait(view, topics)
            clock.publish(Clock(clock=Time(sec=200)))
            assert wait_for(lambda: node.get_clock().now().nanoseconds == 200 * 10**9), \
                "the bridge runs on sim time"
            for k in range(N):
                for topic, (_, make) in LIVE.items():
                    pubs[topic].publish(make(k))
            assert client.receive_until(lambda: all(len(client.messages.get(t, [])) >= N
                                                    for t in LIVE)
                                        and "/world/markers" in client.messages
                                        and "/sim/status" in client.messages), \
                {t: len(m) for t, m in client.messages.items()}
        for topic, (cls, make) in LIVE.items():
            got = client.decoded(topic, cls)
            assert got == [make(k) for k in range(N)], topic
            log_times = [t for t, _ in client.messages[topic]]
            assert all(t == 200 * 10**9 for t in log_times), \
                f"{topic}: log time is the bridge's sim time at receive, got {log_times}"
        assert client.decoded("/world/markers", MarkerArray)[0] == markers(0, "world")
        assert client.decoded("/sim/status", String)[0] == status(3)
        assert node.view is view and node.received["/robot_1/odom"] == N
        assert 200 * 10**9 in client.times, "the sim time is broadcast on /clock"

        # a client that connects later gets the latched messages too (and only those)
        late = Client(view.port)
        try:
            with spinning(executor):
                assert late.receive_until(lambda: "/world/markers" in late.channels)
                late.subscribe(["/world/markers", "/sim/status"])
                assert late.receive_until(lambda: "/world/markers" in late.messages
                                          and "/sim/status" in late.messages)
            assert late.decoded("/world/markers", MarkerArray) == [markers(0, "world")]
            assert late.decoded("/sim/status", String) == [status(3)]
        finally:
            late.close()
    finally:
        client.close()
        executor.remove_node(node)
        node.destroy_node()


def test_topics_that_appear_later_are_served(ros_context, executor, pub_node, bridge, view):
    executor.add_node(pub_node)
    client = Client(view.port)
    try:
        with spinning(executor):
            pub = pub_node.create_publisher(Odometry, "/robot_7/ground_truth", 10)
            assert client.receive_until(lambda: "/robot_7/ground_truth" in client.channels)
            client.subscribe_and_wait(view, ["/robot_7/ground_truth"])
            pub.publish(odometry(4))
            assert client.receive_until(lambda: "/robot_7/ground_truth" in client.messages)
        assert client.decoded("/robot_7/ground_truth", Odometry) == [odometry(4)]
    finally:
        client.close()


def test_a_replayed_bag_comes_through_with_its_sim_time(ros_context, executor, bridge, view,
                                                        tmp_path):
    from test_bag_replay import write_bag
    t0 = 1_700_000_000 * 10**9
    msgs = []
    for k in range(N):
        t = t0 + k * 50_000_000
        msgs.append(("/clock", "rosgraph_msgs/msg/Clock", t, Clock(clock=_stamp(k))))
        msgs.append(("/robot_1/odom", "nav_msgs/msg/Odometry", t + 1_000_000, odometry(k)))
    write_bag(tmp_path / "bag", msgs)
    replay = Replay(str(tmp_path / "bag"), context=ros_context)
    executor.add_node(replay)
    client = None
    try:
        with spinning(executor):
            assert wait_for(lambda: {"/clock", "/robot_1/odom"} <= set(view.channels))
            client = Client(view.port)
            assert client.receive_until(lambda: {"/clock", "/robot_1/odom"}
                                        <= set(client.channels))
            client.subscribe_and_wait(view, ["/clock", "/robot_1/odom"])
            assert wait_for(lambda: replay.publishers_by_topic["/robot_1/odom"]
                            .get_subscription_count() > 0)
            stats = replay.play()
            assert stats.published == 2 * N
            assert client.receive_until(lambda: len(client.messages.get("/robot_1/odom", []))
                                        == N)
        assert client.decoded("/robot_1/odom", Odometry) == [odometry(k) for k in range(N)]
        sim = [t for t, _ in client.messages["/robot_1/odom"]]
        # the bridge's clock follows the replayed /clock: each odometry is logged at the sim
        # time of the /clock before it (or, when the two raced, the one before that)
        stamps = [(100 + k) * 10**9 + 250_000_000 for k in range(N)]
        assert all(s in (stamps[k], stamps[k - 1] if k else 0) for k, s in enumerate(sim)), sim
    finally:
        if client is not None:
            client.close()
        executor.remove_node(replay)
        replay.destroy_node()


# ---------------------------------------------------------------------------- the command


def _bridge_process(domain: int, *args: str) -> subprocess.Popen:
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain)}
    return subprocess.Popen(["ros2", "run", "lf_sim", "foxglove", *args], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def test_a_port_in_use_is_a_one_line_refusal(ros_domain):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        proc = _bridge_process(ros_domain, "--port", str(s.getsockname()[1]))
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == 2, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("foxglove: error: --host 127.0.0.1 --port"), err
    assert "cannot listen there" in err and "Traceback" not in err


@pytest.mark.parametrize("args,words", [
    (("--port", "70000"), ("--port", "[0, 65535]", "70000")),
    (("--port", "http"), ("--port", "'http'")),
    (("--host", "no-such-host.invalid"), ("--host no-such-host.invalid", "cannot listen")),
    (("--discovery-period", "0"), ("--discovery-period", "> 0")),
    (("--topics", "robot_1/odom"), ("--topics", "not an absolute topic name")),
], ids=["port-range", "port-text", "host-unknown", "discovery-0", "topic-relative"])
def test_bad_input_is_refused(ros_domain, args, words):
    proc = _bridge_process(ros_domain, *args)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 2, (out, err)
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    for w in words:
        assert w in err, (w, err)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_the_command_serves_and_stops_cleanly(ros_domain, sig):
    proc = _bridge_process(ros_domain, "--port", "0")
    try:
        line = proc.stdout.readline()           # blocks until the server is up (or it died)
        assert line.startswith("foxglove: serving on ws://127.0.0.1:"), (line, proc.poll())
        port = int(line.split("ws://127.0.0.1:")[1].split()[0])
        client = Client(port)                   # the server answers the protocol
        client.close()
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 0, (out, err)
    assert "foxglove: served" in out and "Traceback" not in err, (out, err)


# ---------------------------------------------------------------------------- the layout


LAYOUT = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "docs",
                      "foxglove", "lf.json")
README = os.path.join(os.path.dirname(LAYOUT), "..", "..", "README.md")
#: REP-105 TF of issue #15 (item 1): the simulator's, in the README's topic table once merged.
TF_TOPICS = {"/tf": "tf2_msgs/msg/TFMessage", "/tf_static": "tf2_msgs/msg/TFMessage"}


def stack_topics(robots: list[str]) -> dict[str, str]:
    """Topic -> type of the stack, from README's topic table, for these robot names."""
    import re
    topics: dict[str, str] = {}
    for line in open(README, encoding="utf-8"):
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) < 2 or not cells[0].startswith("`/"):
            continue
        names = re.findall(r"`([^`]+)`", cells[0])
        types = [t.split(" (")[0].strip() for t in cells[1].split(",")]
        types = types if len(types) == len(names) else types[:1] * len(names)
        for name, msgtype in zip(names, types):
            pkg, typ = msgtype.split("/")
            for r in robots if "<robot>" in name else [None]:
                topics[name.replace("<robot>", r) if r else name] = f"{pkg}/msg/{typ}"
    for name, msgtype in TF_TOPICS.items():
        topics.setdefault(name, msgtype)
    return topics


def message_fields(msgtype: str) -> set[str]:
    """The top-level field names of a message type, from its definition."""
    text = MessageDefinitions().get(msgtype)[0].split("=" * 80)[0]
    fields = set()
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if line and "=" not in line.split()[1]:
            fields.add(line.split()[1])
    return fields


def panel_ids(node: Any) -> list[str]:
    return [node] if isinstance(node, str) else panel_ids(node["first"]) + \
        panel_ids(node["second"])


def status_keys() -> set[str]:
    """The keys of the simulator's /sim/status (its engine, as the node publishes it)."""
    from lf_nav.param_table import config_defaults
    from lf_sim.config import SimulatorConfig
    from lf_sim.engine import SimEngine, Status
    from lf_sim.model.world import world_from_mapping
    world = world_from_mapping({
        'name': 'e', 'params': 'simulation', 'leader': 'robot_1',
        'robots': [{'name': 'robot_1', 'x': 0.0, 'y': 0.0, 'yaw': 0.0},
                   {'name': 'robot_2', 'x': -0.5, 'y': 0.0, 'yaw': 0.0}],
        'path': [[0.0, 0.0], [5.0, 0.0]], 'finish': {'arc_length': 4.0}, 'max_steps': 100})
    eng = SimEngine(world, world.params, config_defaults(SimulatorConfig, world_file='-'))
    return set(next(e.status for e in eng.start() if isinstance(e, Status)))


def test_layout_references_only_topics_frames_and_fields_that_exist(repo_root):
    import re
    from lf_sim.model.world import load_world
    layout = json.load(open(LAYOUT, encoding="utf-8"))
    configs = layout["configById"]
    assert sorted(panel_ids(layout["layout"])) == sorted(configs), "every panel placed once"
    robots = load_world(os.path.join(repo_root, "worlds", "sec6_l_corridor.yaml")).names
    topics = stack_topics(robots)

    # the user script: reads /sim/status keys the simulator publishes, outputs what is plotted
    (script,) = layout["userNodes"].values()
    src = script["sourceCode"]
    assert re.search(r'inputs = \["/sim/status"\]', src)
    output = re.search(r'output = "(/studio_script/[\w/]+)"', src).group(1)
    out_fields = set(re.findall(r"^  (\w+): number;$", src, re.M))
    read = set(re.findall(r"num\(status\.(\w+)\)", src))
    assert read and read == out_fields, (read, out_fields)
    assert read <= status_keys(), f"not in /sim/status: {read - status_keys()}"

    three_d = [c for k, c in configs.items() if k.startswith("3D!")]
    plots = [c for k, c in configs.items() if k.startswith("Plot!")]
    assert len(three_d) == 1 and len(plots) >= 3
    (scene,) = three_d
    assert scene["followTf"] == "world"
    assert {"/tf", "/tf_static", "/world/markers"} <= set(scene["topics"])
    assert {f"/{r}/markers" for r in robots} <= set(scene["topics"])
    assert set(scene["topics"]) <= set(topics), set(scene["topics"]) - set(topics)
    frames = {"world"} | {f"{r}/{f}" for r in robots for f in ("odom", "base_link")}
    assert {k.removeprefix("frame:") for k in scene["transforms"]} <= frames

    plotted = [p["value"] for c in plots for p in c["paths"]]
    assert any(v.endswith(".fiedler") for v in plotted)
    assert any(v.endswith(".min_robot_distance") for v in plotted)
    assert any("/control_state." in v for v in plotted)
    for value in plotted:
        topic, field = value.rsplit(".", 1)
        if topic == output:
            assert field in out_fields, value
        else:
            assert topic in topics, value
            assert field in message_fields(topics[topic]), value
