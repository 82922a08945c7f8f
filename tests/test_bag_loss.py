"""Loss is never silent: the recorder's counts of missed messages, and the end of the bag.

Pure tests of `lf_sim.bag.loss.SequenceGaps` on synthetic sequence numbers (several publishers,
reordering, restarts, late joiners), then two where loss really happens: in process, a burst
published while the Recorder (queue depth 5) is not spinning, and end to end, a burst into a
``ros2 run lf_sim recorder --depth 1`` process. Both check that the count printed and the count
stored in the bag equal published minus recorded.
"""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess

import pytest
from hypothesis import given, settings, strategies as st

from lf_sim.bag.loss import END_REASONS, RECORD, LossCounter, SequenceGaps, end_record


def feed(seqs, publishers=1):
    gaps = SequenceGaps()
    for s in seqs:
        gaps.add(s, publishers)
    return gaps


def test_one_publisher_without_gaps_loses_nothing():
    g = feed(range(1, 101))
    assert (g.lost, g.received, g.streams) == (0, 100, 1)


def test_one_publisher_gaps_are_counted():
    assert feed([1, 2, 5, 6, 10]).lost == 2 + 3


def test_messages_before_the_first_received_are_no_loss():
    """Sent before the recorder matched the publisher (or older than a latched history)."""
    assert feed([40, 41, 43]).lost == 1


def test_a_late_message_fills_its_gap():
    g = SequenceGaps()
    assert [g.add(s) for s in [1, 2, 4, 3, 5]] == [0, 0, 1, -1, 0]
    assert g.lost == 0 and g.streams == 1


def test_a_restarted_publisher_starts_a_new_stream():
    g = feed(list(range(1, 11)) + [1, 2, 5])
    assert g.lost == 2 and g.streams == 1          # the dead publisher's stream is forgotten


def test_a_publisher_joining_late_is_no_loss():
    g = SequenceGaps()
    for s in range(1, 11):
        g.add(s, 1)
    g.add(50, 2)        # a second publisher that sent 49 messages before the recorder saw it
    g.add(11, 2)
    g.add(53, 2)        # its 51 and 52 are lost
    assert g.lost == 2 and g.streams == 2


def test_messages_without_a_sequence_number_are_counted_apart():
    g = feed([None, 0, 1, 2])
    assert (g.lost, g.unnumbered, g.received) == (0, 2, 4)


def _drop(rng, first, last, p=0.3):
    """first..last with each number between dropped with probability p: (kept, dropped)."""
    kept = [first] + [s for s in range(first + 1, last) if rng.random() > p] + [last]
    return kept, last - first + 1 - len(kept)


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_one_publisher_is_exact_through_drops_reordering_and_restarts(seed):
    """Random drops (never the first or last message of a run), neighbours swapped at random
    (a late one fills its gap), the publisher restarted (numbers from 1 again)."""
    rng = random.Random(seed)
    order, dropped = [], 0
    for _ in range(rng.randint(1, 4)):                   # runs of one publisher: restarts
        kept, d = _drop(rng, rng.choice([1, rng.randint(1, 100)]) if not order else 1,
                        rng.randint(120, 200))
        dropped += d
        for k in range(1, len(kept) - 2):
            if rng.random() < 0.1:
                kept[k], kept[k + 1] = kept[k + 1], kept[k]
        order += kept
    g = feed(order, 1)
    assert g.lost == dropped and not g.estimated, (order, dropped)


@settings(max_examples=300, deadline=None)
@given(st.integers(2, 5), st.integers(0, 2**32 - 1))
def test_publishers_in_step_are_exact(n_publishers, seed):
    """Several publishers started together at one rate (the same numbers at about the same
    time), each with its own random drops: their total is exact (and flagged an estimate)."""
    rng = random.Random(seed)
    n = rng.randint(3, 80)
    runs = [_drop(rng, 1, n) for _ in range(n_publishers)]
    events = sorted((s, rng.random(), s) for kept, _ in runs for s in kept)
    g = feed([s for _, _, s in events], n_publishers)
    assert g.lost == sum(d for _, d in runs)
    assert g.estimated


def test_counter_reports_per_topic_and_what_is_new():
    c = LossCounter()
    for s in [1, 3, 4]:
        c.add("/a", s)
    for s in [1, 2]:
        c.add("/b", s)
    assert c.lost_by_topic() == {"/a": 1} and c.new_losses() == {"/a": 1}
    assert c.new_losses() == {}
    c.add("/b", 5)
    assert c.new_losses() == {"/b": 2} and c.lost == 3
    assert "lost 3 messages" in c.summary() and "/a 1, /b 2" in c.summary()
    record = end_record(c, 123, "SIGINT")
    assert record["lost_messages"] == "3" and json.loads(record["lost_by_topic"]) == {
        "/a": 1, "/b": 2}
    assert (record["end_time_ns"], record["end_reason"]) == ("123", "SIGINT")
    with pytest.raises(ValueError, match="end reason"):
        end_record(c, 1, "lunch")
    assert set(END_REASONS) >= {"SIGINT", "SIGTERM", "stop", "error"}


# --------------------------------------------------------------------------- real loss


rclpy = pytest.importorskip("rclpy")

from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from std_msgs.msg import Header  # noqa: E402

from ros_helpers import spin_until  # noqa: E402

from lf_sim.bag.reader import BagReader, read_metadata  # noqa: E402
from lf_sim.nodes.recorder import Recorder  # noqa: E402

TOPIC = "/burst"
QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5000,
                 reliability=ReliabilityPolicy.RELIABLE)


def stored_loss(bag):
    """(lost on TOPIC, total) from the MCAP record and from metadata.yaml's custom_data."""
    with BagReader(bag) as r:
        record = r.metadata_records()[RECORD]
        recorded = r.topics[TOPIC].message_count
    custom = read_metadata(bag)["custom_data"]
    mcap = json.loads(record["lost_by_topic"]).get(TOPIC, 0), int(record["lost_messages"])
    yaml_ = (json.loads(custom[RECORD + ".lost_by_topic"]).get(TOPIC, 0),
             int(custom[RECORD + ".lost_messages"]))
    return recorded, mcap, yaml_, record


def test_recorder_counts_what_a_full_queue_dropped(ros_context, executor, tmp_path):
    """Intra-process delivery puts a burst into the Recorder's depth-5 queue while it does not
    spin: all but the last few are dropped, and every one is counted."""
    node = rclpy.create_node("burst_source", context=ros_context)
    pub = node.create_publisher(Header, TOPIC, QOS)
    rec = Recorder(str(tmp_path / "bag"), [TOPIC], context=ros_context, depth=5,
                   discovery_period=0.05)
    executor.add_node(rec)
    executor.add_node(node)
    assert spin_until(executor, lambda: pub.get_subscription_count() > 0, 15.0)
    published = 0

    def publish_one_and_wait():
        nonlocal published
        before = rec.received[TOPIC]
        pub.publish(Header(frame_id=str(published)))
        published += 1
        assert spin_until(executor, lambda: rec.received[TOPIC] > before, 10.0)

    publish_one_and_wait()              # the first message: its number starts the stream
    for _ in range(300):                # the burst, nobody spinning
        pub.publish(Header(frame_id=str(published)))
        published += 1
    publish_one_and_wait()              # the last one is received: no loss hidden at the end
    executor.remove_node(rec)
    printed = rec.loss.summary()        # what `ros2 run lf_sim recorder` prints at the end
    rec.close()
    rec.destroy_node()
    node.destroy_node()
    recorded, mcap, yaml_, record = stored_loss(tmp_path / "bag")
    lost = published - recorded
    assert lost > 200, (published, recorded)
    assert mcap == yaml_ == (lost, lost)
    assert f"lost {lost} messages" in printed and f"{TOPIC} {lost}" in printed, printed
    assert record["end_reason"] == "stop" and int(record["end_time_ns"]) > 0


def test_recorder_process_prints_warns_and_stores_its_losses(ros_domain, ros_context,
                                                             executor, tmp_path):
    """End to end: a burst into a `recorder --depth 1` process, stopped with SIGINT."""
    bag = tmp_path / "bag"
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain))
    proc = subprocess.Popen(["ros2", "run", "lf_sim", "recorder", "--out", str(bag),
                             "--topics", TOPIC, "--depth", "1", "--discovery-period", "0.1",
                             "--flush-period", "0.1"], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    node = rclpy.create_node("burst_source", context=ros_context)
    pub = node.create_publisher(Header, TOPIC, QOS)
    executor.add_node(node)

    def recorded_so_far():
        try:
            info = read_metadata(bag)
        except Exception:   # noqa: BLE001 - not written yet, or being replaced
            return -1
        return sum(t["message_count"] for t in info["topics_with_message_count"])

    try:
        assert spin_until(executor, lambda: pub.get_subscription_count() > 0, 30.0)
        pub.publish(Header(frame_id="first"))
        assert spin_until(executor, lambda: recorded_so_far() == 1, 30.0)
        n = 20000
        for k in range(n):
            pub.publish(Header(frame_id=str(k)))
        pub.publish(Header(frame_id="last"))
        published = n + 2
        assert pub.wait_for_all_acked(rclpy.duration.Duration(seconds=30))
        # the recorder has taken the last message once its count stops growing over flushes
        counts: list[int] = []
        assert spin_until(executor, lambda: counts.append(recorded_so_far()) or (
            len(counts) > 10 and counts[-1] == counts[-11] > 1), 30.0)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
        node.destroy_node()
    assert proc.returncode == 0, err
    recorded, mcap, yaml_, record = stored_loss(bag)
    lost = published - recorded
    assert lost > 0, "no loss happened: the test did not test anything"
    assert mcap == yaml_ == (lost, lost)
    assert f"lost {lost} messages" in out and f"{TOPIC} {lost}" in out, out
    assert "ended by SIGINT" in out and record["end_reason"] == "SIGINT"
    assert "lost" in err and "since the last warning" in err, err


# --------------------------------------------------------------------- replay falling behind


def test_replay_that_cannot_keep_its_rate_says_so(ros_context, tmp_path, capfd):
    """Publishing made slow (each publish 0.1 s, messages due 10 ms apart): the messages
    beyond LATE_S are counted, warned about while playing and named in the final line."""
    import time
    from test_bag_replay import T0, write_bag
    from lf_sim.nodes.replay import LATE_S, Replay

    write_bag(tmp_path / "bag", [("/a", "std_msgs/msg/Header", T0 + k * 10**7, Header())
                                 for k in range(6)])
    node = Replay(str(tmp_path / "bag"), context=ros_context, clock_hz=0)
    published = []

    class SlowPublisher:
        def publish(self, data):
            time.sleep(0.1)                    # a busy machine, made reproducible
            published.append(data)

    node.publishers_by_topic["/a"] = SlowPublisher()
    stats = node.play()
    node.destroy_node()
    lags = sorted(stats.errors_s)
    assert len(published) == 6
    assert stats.late == sum(lag > LATE_S for lag in lags) >= 3, lags
    assert stats.max_lag_s == pytest.approx(lags[-1])
    line = stats.summary(1.0)
    assert f"{stats.late} messages" in line and "could not keep --rate 1" in line, line
    assert "behind schedule" in capfd.readouterr().err


def test_replay_that_keeps_its_rate_says_none_was_late():
    from lf_sim.nodes.replay import PlayStats
    stats = PlayStats(published=3, errors_s=[0.001, 0.002, 0.0])
    assert stats.summary(2.0).endswith("none more than 250 ms late")
