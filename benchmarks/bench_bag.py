"""Benchmark of the bag tools (a benchmark, not a test).

    python benchmarks/bench_bag.py [--robots 20] [--seconds 3] [--rates 50 100 200 400 800]

Reports

* recorder throughput: ``ros2 run lf_sim recorder`` (its own process) records 2 x ``--robots``
  nav_msgs/Odometry topics (``/robot_i/odom`` and ``/robot_i/ground_truth``, the stack's
  heaviest streams) published reliably (KEEP_LAST 10, the stack's QoS) from this process at
  each per-topic rate of ``--rates`` for ``--seconds``; published vs recorded counts from the
  bag, and the receive lag (log time - source time of each message). The zero-loss
  throughput is the highest offered rate [msg/s] with nothing lost and a lag below 0.5 s
  (the recorder keeps up rather than filling its 1000-deep queues);
* replay timing error: a bag of the same 40 topics at 50 Hz (2000 msg/s) is replayed by the
  Replay node (this process) into a recorder process; the error of a message is its publish
  time (replay side) or its arrival time at the recorder (end to end, less the median latency)
  minus its due time; median, 95th, 99th percentile and max.
"""

from __future__ import annotations

import argparse
import os
import platform
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

import rclpy  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402

from ros_helpers import leased_domain  # noqa: E402

from lf_sim.bag.msgdefs import MessageDefinitions  # noqa: E402
from lf_sim.bag.reader import BagReader, read_metadata  # noqa: E402
from lf_sim.bag.writer import BagWriter, QosProfileSpec, TopicSpec  # noqa: E402


def topics_for(robots: int) -> list[str]:
    return [f"/robot_{i}/{name}" for i in range(robots) for name in ("odom", "ground_truth")]


def start_recorder(domain: int, out: Path, topics: list[str]) -> subprocess.Popen:
    return subprocess.Popen(["ros2", "run", "lf_sim", "recorder", "--out", str(out),
                             "--discovery-period", "0.1", "--flush-period", "0.25",
                             "--topics", *topics],
                            env=dict(os.environ, ROS_DOMAIN_ID=str(domain)),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def counts_of(bag: Path) -> dict[str, int]:
    try:
        info = read_metadata(bag)
    except Exception:  # noqa: BLE001 - not written yet
        return {}
    return {t["topic_metadata"]["name"]: t["message_count"]
            for t in info.get("topics_with_message_count") or []}


def wait_for(predicate, timeout_s: float, step_s: float = 0.05) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(step_s)
    return predicate()


def stop(proc: subprocess.Popen) -> None:
    proc.send_signal(signal.SIGINT)
    try:
        proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()


def bench_recorder(context, domain: int, robots: int, rate: float, seconds: float,
                   tmp: Path) -> dict:
    topics = topics_for(robots)
    node = rclpy.create_node(f"bench_pub_{int(rate)}", context=context)
    pubs = [node.create_publisher(Odometry, t, 10) for t in topics]
    bag = tmp / f"rec_{int(rate)}"
    proc = start_recorder(domain, bag, topics)
    try:
        if not wait_for(lambda: all(p.get_subscription_count() for p in pubs), 60.0):
            raise RuntimeError("recorder did not subscribe")
        steps = int(rate * seconds)
        msg = Odometry()
        msg.header.frame_id = "world"
        t0 = time.monotonic()
        for k in range(steps):
            msg.pose.pose.position.x = float(k)
            for p in pubs:
                p.publish(msg)
            delay = t0 + (k + 1) / rate - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        wall = time.monotonic() - t0
        published = steps * len(pubs)
        wait_for(lambda: sum(counts_of(bag).get(t, 0) for t in topics) >= published, 10.0)
    finally:
        stop(proc)
        node.destroy_node()
    with BagReader(bag) as r:
        recorded = sum(r.topics[t].message_count for t in topics if t in r.topics)
        # receive time - source time: bounded when the recorder keeps up, growing when it queues
        lag = np.array([m.log_time_ns - m.publish_time_ns for m in r.messages(topics)]) / 1e9
    return {"rate_hz": rate, "offered_msg_s": published / wall, "target_msg_s": rate *
            len(topics), "published": published, "recorded": recorded,
            "lost": published - recorded,
            "lag_p50": float(np.median(lag)) if len(lag) else float("nan"),
            "lag_max": float(lag.max()) if len(lag) else float("nan")}


def write_replay_bag(path: Path, robots: int, rate: float, seconds: float) -> None:
    defs = MessageDefinitions()
    text, h = defs.get("nav_msgs/msg/Odometry")
    t0 = 1_700_000_000 * 10**9
    with BagWriter(path) as w:
        for t in topics_for(robots):
            w.add_topic(TopicSpec(t, "nav_msgs/msg/Odometry", h, [QosProfileSpec()]), text)
        msg = Odometry()
        for k in range(int(rate * seconds)):
            msg.pose.pose.position.x = float(k)
            data = serialize_message(msg)
            for j, t in enumerate(topics_for(robots)):
                w.write(t, data, t0 + int(k / rate * 1e9) + j * 1000)


def bench_replay(context, domain: int, robots: int, seconds: float, tmp: Path) -> dict:
    from lf_sim.nodes.replay import Replay
    src = tmp / "replay_src"
    write_replay_bag(src, robots, 50.0, seconds)
    topics = topics_for(robots)
    replay = Replay(str(src), context=context, clock_hz=0.0)
    again = tmp / "replay_again"
    proc = start_recorder(domain, again, topics)
    try:
        if not wait_for(lambda: all(p.get_subscription_count()
                                    for p in replay.publishers_by_topic.values()), 60.0):
            raise RuntimeError("recorder did not subscribe")
        stats = replay.play()
        with BagReader(src) as r:
            want = r.message_count
        wait_for(lambda: sum(counts_of(again).values()) >= want, 30.0)
    finally:
        stop(proc)
        replay.destroy_node()
    with BagReader(src) as a, BagReader(again) as b:
        due = {t: [m.log_time_ns for m in a.messages([t])] for t in topics}
        got = {t: [m.log_time_ns for m in b.messages([t])] for t in topics}
    lags = np.concatenate([(np.array(got[t][:len(due[t])], dtype=np.int64)
                            - np.array(due[t][:len(got[t])], dtype=np.int64)) / 1e9
                           for t in topics])
    arrival = np.abs(lags - np.median(lags))
    sent = np.abs(np.array(stats.errors_s))
    return {"messages": stats.published, "received": sum(len(v) for v in got.values()),
            "publish": sent, "arrival": arrival}


def _pct(a: np.ndarray) -> str:
    return (f"median {np.median(a) * 1e3:.2f} ms, p95 {np.percentile(a, 95) * 1e3:.2f} ms, "
            f"p99 {np.percentile(a, 99) * 1e3:.2f} ms, max {a.max() * 1e3:.2f} ms")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=20)
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--rates", type=float, nargs="+", default=[50, 100, 200, 400, 800])
    args = ap.parse_args(argv)
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
          f"load average {os.getloadavg()[0]:.1f}; python {platform.python_version()}; "
          f"RMW {os.environ.get('RMW_IMPLEMENTATION', 'default')}")
    with leased_domain() as domain, tempfile.TemporaryDirectory() as tmp:
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=domain)
        try:
            print(f"\nrecorder: {2 * args.robots} Odometry topics, reliable, {args.seconds} s "
                  "per rate")
            print("| per-topic rate [Hz] | offered [msg/s] | published | recorded | lost | "
                  "receive lag median / max [ms] |")
            print("|---|---|---|---|---|---|")
            best = 0.0
            for rate in args.rates:
                r = bench_recorder(context, domain, args.robots, rate, args.seconds, Path(tmp))
                print(f"| {rate:.0f} | {r['offered_msg_s']:.0f} (target "
                      f"{r['target_msg_s']:.0f}) | {r['published']} | {r['recorded']} | "
                      f"{r['lost']} | {r['lag_p50'] * 1e3:.1f} / {r['lag_max'] * 1e3:.0f} |",
                      flush=True)
                if r["lost"] == 0 and r["lag_max"] < 0.5:
                    best = max(best, r["offered_msg_s"])
            print(f"\nzero-loss recorder throughput: >= {best:.0f} msg/s (the highest offered "
                  "rate with nothing lost and a receive lag below 0.5 s: it keeps up)")
            rep = bench_replay(context, domain, args.robots, args.seconds, Path(tmp))
            print(f"\nreplay: {rep['messages']} messages ({2 * args.robots} topics x 50 Hz), "
                  f"{rep['received']} received by the recorder process")
            print(f"  publish time - due time:               {_pct(rep['publish'])}")
            print(f"  arrival - due time, less median lag:   {_pct(rep['arrival'])}")
        finally:
            rclpy.try_shutdown(context=context)
    return 0


if __name__ == "__main__":
    sys.exit(main())
