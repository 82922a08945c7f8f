"""Replay: the schedule (pure), timing within tolerance, one /clock only, and the
record -> replay -> record round trip.

Timing tolerance (stated in docs/BAGS.md): a message's arrival minus its due time, less the
median of that over the replay (a constant latency), has a median below 5 ms, a 95th percentile
below 25 ms and a maximum below 150 ms (in-process: replay, DDS and the probe share one
interpreter, on a shared 2-CPU CI machine).
"""

from __future__ import annotations

import statistics
import threading
import time

import pytest

rclpy = pytest.importorskip("rclpy")

from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402

from ros_helpers import spin_until  # noqa: E402

from geometry_msgs.msg import Twist  # noqa: E402
from lf_msgs.msg import ControlState  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from std_msgs.msg import Header  # noqa: E402

from lf_sim.bag import replay as schedule  # noqa: E402
from lf_sim.bag.msgdefs import MessageDefinitions  # noqa: E402
from lf_sim.bag.reader import BagReader, RawMessage, in_publish_order  # noqa: E402
from lf_sim.bag.writer import BagWriter, QosProfileSpec, TopicSpec  # noqa: E402
from lf_sim.nodes.recorder import Recorder  # noqa: E402
from lf_sim.nodes.replay import Replay  # noqa: E402

MEDIAN_ERROR_S = 0.005
P95_ERROR_S = 0.025
MAX_ERROR_S = 0.150
N_TIMING = 100
T0 = 1_700_000_000 * 10**9


def write_bag(path, messages, qos=None):
    """A bag from (topic, type, log_time_ns, ros message) tuples, via the project's writer."""
    defs = MessageDefinitions()
    with BagWriter(path) as w:
        for topic, msgtype, t_ns, msg in messages:
            if not w.has_topic(topic):
                text, h = defs.get(msgtype)
                w.add_topic(TopicSpec(topic, msgtype, h, [qos or QosProfileSpec(
                    history="keep_last", depth=10)]), text)
            w.write(topic, serialize_message(msg), t_ns)


# ---------------------------------------------------------------------------- pure schedule


def _raw(topic, t_ns):
    return RawMessage(t_ns, t_ns, topic, "std_msgs/msg/Header", b"")


def test_schedule_scales_by_rate_and_skips_start():
    msgs = [_raw("/a", T0 + k * 100_000_000) for k in range(10)]  # every 0.1 s
    got = [s.offset_s for s in schedule.message_schedule(msgs, T0, rate=2.0, start_s=0.3)]
    # from bag second 0.3 on, at twice the speed
    assert got == pytest.approx([0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3])


def test_synthesized_clock_carries_bag_time():
    ticks = list(schedule.clock_schedule(T0, T0 + 50_000_000, clock_hz=100.0))
    assert [t.offset_s for t in ticks] == pytest.approx([0.0, 0.01, 0.02, 0.03, 0.04, 0.05])
    clock = deserialize_message(ticks[3].data, Clock)
    assert (clock.clock.sec, clock.clock.nanosec) == (1_700_000_000, 30_000_000)
    assert ticks[3].data == serialize_message(Clock(clock=clock.clock))


@pytest.mark.parametrize("bag_has_clock", [True, False])
def test_plan_never_makes_a_second_clock(tmp_path, bag_has_clock):
    msgs = [("/a/tick_done", "std_msgs/msg/Header", T0 + k * 10_000_000, Header(frame_id="a"))
            for k in range(20)]
    if bag_has_clock:
        msgs += [("/clock", "rosgraph_msgs/msg/Clock", T0 + k * 50_000_000, Clock())
                 for k in range(4)]
        msgs.sort(key=lambda m: m[2])
    write_bag(tmp_path / "bag", msgs)
    with BagReader(tmp_path / "bag") as r:
        items = list(schedule.plan(r, clock_hz=100.0))
    clocks = [i for i in items if i.topic == "/clock"]
    assert len(clocks) == (4 if bag_has_clock else 20)  # 0.19 s of bag at 100 Hz
    assert [i.offset_s for i in items] == sorted(i.offset_s for i in items)


def test_publish_order_undoes_a_late_burst():
    # sent every 10 ms; the recorder took the last three only at 50 ms, /b before /a
    sent = [("/a", 0), ("/b", 10), ("/a", 20), ("/b", 30), ("/a", 40)]
    log = [0, 10, 50, 50, 50]
    order = [0, 1, 3, 2, 4]
    msgs = [RawMessage(T0 + log[i] * 10**6, T0 + sent[i][1] * 10**6, sent[i][0], "t",
                       bytes([i])) for i in order]
    out = list(in_publish_order(msgs, window_ns=100 * 10**6))
    assert [m.data[0] for m in out] == [0, 1, 2, 3, 4]


def test_plan_replays_by_publish_time_by_default(tmp_path):
    with BagWriter(tmp_path / "bag") as w:
        text, h = MessageDefinitions().get("std_msgs/msg/Header")
        w.add_topic(TopicSpec("/a", "std_msgs/msg/Header", h), text)
        w.add_topic(TopicSpec("/b", "std_msgs/msg/Header", h), text)
        # received together at 50 ms, sent at 0, 10, 20 ms
        for topic, sent in (("/b", 10), ("/a", 0), ("/a", 20)):
            w.write(topic, serialize_message(Header(frame_id=str(sent))), T0 + 50 * 10**6,
                    T0 + sent * 10**6)
    with BagReader(tmp_path / "bag") as r:
        by_publish = [(i.topic, i.offset_s) for i in schedule.plan(r, clock_hz=0)]
        by_log = [(i.topic, i.offset_s) for i in schedule.plan(r, clock_hz=0, timing="log")]
    assert by_publish == [("/a", 0.0), ("/b", pytest.approx(0.01)), ("/a", pytest.approx(0.02))]
    assert [t for t, _ in by_log] == ["/b", "/a", "/a"] and {o for _, o in by_log} == {0.0}


@pytest.mark.parametrize("timing", ["publish", "log"])
def test_plan_with_start_first_sends_the_latched_topics(tmp_path, timing):
    """--start skips the head of the bag, but not the last state of a transient-local topic
    (/tf_static, /world/markers): it goes out at once, the volatile ones are skipped."""
    latched = QosProfileSpec(history="keep_last", depth=1, durability="transient_local")
    defs = MessageDefinitions()
    with BagWriter(tmp_path / "bag") as w:
        text, h = defs.get("std_msgs/msg/Header")
        w.add_topic(TopicSpec("/tf_static", "std_msgs/msg/Header", h, [latched]), text)
        w.add_topic(TopicSpec("/status", "std_msgs/msg/Header", h, [latched]), text)
        w.add_topic(TopicSpec("/a", "std_msgs/msg/Header", h, [QosProfileSpec()]), text)
        w.write("/tf_static", serialize_message(Header(frame_id="static")), T0)
        for k in range(10):                                   # every 0.1 s
            t = T0 + k * 100_000_000
            w.write("/a", serialize_message(Header(frame_id=f"a{k}")), t)
            if k in (2, 4, 7):
                w.write("/status", serialize_message(Header(frame_id=f"s{k}")), t)
    with BagReader(tmp_path / "bag") as r:
        assert schedule.latched_topics(r) == ["/tf_static", "/status"]
        items = list(schedule.plan(r, start_s=0.5, clock_hz=0, timing=timing))
        everything = list(schedule.plan(r, clock_hz=0, timing=timing))
    got = [(i.topic, deserialize_message(i.data, Header).frame_id, round(i.offset_s, 6))
           for i in items]
    assert got == [("/tf_static", "static", 0.0), ("/status", "s4", 0.0), ("/a", "a5", 0.0),
                   ("/a", "a6", 0.1), ("/a", "a7", 0.2), ("/status", "s7", 0.2),
                   ("/a", "a8", 0.3), ("/a", "a9", 0.4)]
    assert len(everything) == 14, "without --start nothing is sent twice"


def test_plan_refuses_bad_options(tmp_path):
    write_bag(tmp_path / "bag", [("/a", "std_msgs/msg/Header", T0, Header())])
    with BagReader(tmp_path / "bag") as r, pytest.raises(ValueError, match="--rate"):
        list(schedule.plan(r, rate=0.0))


# ---------------------------------------------------------------------------- ROS replay


def _play_in_thread(node, **kw):
    result = {}
    thread = threading.Thread(target=lambda: result.setdefault("stats", node.play(**kw)))
    thread.start()
    return thread, result


@pytest.mark.parametrize("rate", [1.0, 2.0])
def test_replay_timing_within_tolerance(ros_context, executor, tmp_path, rate):
    # N messages at irregular intervals (5..30 ms) over ~1.7 s of bag time
    gaps = [0.005 + 0.025 * ((k * 7) % 11) / 10 for k in range(N_TIMING)]
    times = [T0 + int(sum(gaps[:k]) * 1e9) for k in range(N_TIMING)]
    write_bag(tmp_path / "bag", [("/robot_0/tick_done", "std_msgs/msg/Header", t,
                                  Header(frame_id=str(k))) for k, t in enumerate(times)])
    node = Replay(str(tmp_path / "bag"), rate=rate, clock_hz=0.0, context=ros_context)
    sub_node = rclpy.create_node("timing_probe", context=ros_context)
    arrivals = []
    sub_node.create_subscription(Header, "/robot_0/tick_done",
                                 lambda m: arrivals.append((int(m.frame_id), time.monotonic())),
                                 100)
    executor.add_node(sub_node)
    pub = node.publishers_by_topic["/robot_0/tick_done"]
    assert spin_until(executor, lambda: pub.get_subscription_count() > 0, 15.0)
    thread, result = _play_in_thread(node)
    assert spin_until(executor, lambda: len(arrivals) == N_TIMING and not thread.is_alive(),
                      30.0), len(arrivals)
    thread.join()
    assert [k for k, _ in arrivals] == list(range(N_TIMING))
    expected = [(t - times[0]) / 1e9 / rate for t in times]
    # arrival minus due time, aligned by its median (a constant latency is not an error)
    lag = [a - e for (_, a), e in zip(arrivals, expected)]
    errors = [abs(v - statistics.median(lag)) for v in lag]
    report = (f"timing error median {statistics.median(errors) * 1e3:.1f} ms, p95 "
              f"{sorted(errors)[int(0.95 * len(errors))] * 1e3:.1f} ms, max "
              f"{max(errors) * 1e3:.1f} ms")
    assert statistics.median(errors) < MEDIAN_ERROR_S, report
    assert sorted(errors)[int(0.95 * len(errors))] < P95_ERROR_S, report
    assert max(errors) < MAX_ERROR_S, report
    assert result["stats"].published == N_TIMING
    sub_node.destroy_node()
    node.destroy_node()


@pytest.mark.parametrize("bag_has_clock", [True, False])
def test_replay_publishes_exactly_one_clock(ros_context, executor, tmp_path, bag_has_clock):
    msgs = [("/robot_0/cmd_vel", "geometry_msgs/msg/Twist", T0 + k * 20_000_000, Twist())
            for k in range(10)]
    if bag_has_clock:
        msgs += [("/clock", "rosgraph_msgs/msg/Clock", T0 + k * 20_000_000 + 1,
                  Clock(clock=rclpy.time.Time(seconds=k * 0.1).to_msg())) for k in range(10)]
        msgs.sort(key=lambda m: m[2])
    write_bag(tmp_path / "bag", msgs)
    node = Replay(str(tmp_path / "bag"), clock_hz=100.0, context=ros_context)
    probe = rclpy.create_node("clock_probe", context=ros_context)
    clocks = []
    probe.create_subscription(Clock, "/clock", lambda m: clocks.append(m.clock), 100)
    executor.add_node(probe)
    pub = node.publishers_by_topic["/clock"]
    assert spin_until(executor, lambda: pub.get_subscription_count() > 0, 15.0)
    thread, _ = _play_in_thread(node)
    spin_until(executor, lambda: not thread.is_alive(), 30.0)
    want = 10 if bag_has_clock else 19  # recorded ones only, or 0.18 s of bag at 100 Hz
    assert spin_until(executor, lambda: len(clocks) >= want, 5.0)
    spin_until(executor, lambda: False, 0.3)  # nothing more may come
    assert len(clocks) == want
    if bag_has_clock:
        assert [c.sec * 10 + c.nanosec // 100_000_000 for c in clocks] == list(range(10))
    else:
        assert clocks[0].sec == T0 // 10**9
    probe.destroy_node()
    node.destroy_node()


ROUND_TRIP_TOPICS = [("/clock", Clock), ("/robot_0/cmd_vel", Twist),
                     ("/robot_0/control_state", ControlState), ("/robot_0/tick_done", Header)]


def _record_until(executor, rec, counts, timeout_s=30.0):
    return spin_until(executor, lambda: all(rec.received.get(t, 0) >= n
                                            for t, n in counts.items()), timeout_s)


def test_record_replay_record_round_trip(ros_context, executor, tmp_path):
    topics = [t for t, _ in ROUND_TRIP_TOPICS]
    pub_node = rclpy.create_node("round_trip_source", context=ros_context)
    pubs = {t: pub_node.create_publisher(cls, t, 10) for t, cls in ROUND_TRIP_TOPICS}
    rec_a = Recorder(str(tmp_path / "a"), topics, context=ros_context, discovery_period=0.1)
    executor.add_node(rec_a)
    executor.add_node(pub_node)
    assert spin_until(executor, lambda: all(p.get_subscription_count() for p in pubs.values()),
                      15.0)
    n = 0
    for k in range(25):  # 4 topics interleaved, 8 ms apart: an unambiguous global order
        for topic, cls in ROUND_TRIP_TOPICS:
            msg = cls()
            if cls is Clock:
                msg.clock.sec = k
            elif cls is Twist:
                msg.linear.x = float(k)
            elif cls is ControlState:
                msg.neighbor_x = [float(k)] * (k % 4)
            else:
                msg.frame_id = f"tick {k}"
            pubs[topic].publish(msg)
            n += 1
            spin_until(executor, lambda: False, 0.008)  # pacing while the recorder spins
    assert _record_until(executor, rec_a, {t: 25 for t in topics}), rec_a.received
    executor.remove_node(rec_a)
    rec_a.close()
    rec_a.destroy_node()
    pub_node.destroy_node()

    replay = Replay(str(tmp_path / "a"), context=ros_context)
    rec_b = Recorder(str(tmp_path / "b"), topics, context=ros_context, discovery_period=0.1)
    executor.add_node(rec_b)
    assert spin_until(executor, lambda: all(p.get_subscription_count()
                                            for p in replay.publishers_by_topic.values()), 15.0)
    thread, _ = _play_in_thread(replay)
    assert _record_until(executor, rec_b, {t: 25 for t in topics}), rec_b.received
    thread.join()
    executor.remove_node(rec_b)
    rec_b.close()
    rec_b.destroy_node()
    replay.destroy_node()

    def content(bag):
        # in send order: the replay sends in the original's send order, and the second
        # recording stores the replay's send times as publish times
        with BagReader(bag) as r:
            return [(m.topic, m.data) for m in in_publish_order(r.messages(topics))]

    a, b = content(tmp_path / "a"), content(tmp_path / "b")
    assert len(a) == n
    assert [t for t, _ in b] == [t for t, _ in a]
    assert b == a
    with BagReader(tmp_path / "a") as ra, BagReader(tmp_path / "b") as rb:
        for t in topics:
            assert rb.topics[t].type == ra.topics[t].type
            assert rb.topics[t].type_description_hash == ra.topics[t].type_description_hash
