"""What the simulator's exchange costs to publish: odometry, ground truth and /tf (a benchmark,
not a test).

    python benchmarks/bench_tf.py [--n 7 20 50] [--exchanges 3000] [--subscribers 1]

Per exchange with ground truth, the simulator (`lf_sim.nodes.simulator.Simulator._publish`)
refills and publishes N odometry and N ground-truth messages, in their serialized form
(`conv.SerializedOdometry`, since issue 16), and one TFMessage with N transforms, also
serialized (`conv.SerializedTF`, since issue 15). This times both parts, and for comparison
the same messages published as message objects (`fill_odometry`, `fill_tf_message`; each
message is then published twice), on the simulator's own publishers and messages
(``--subscribers`` plain subscriptions in a second node of the same process, never spun, so
every publication is serialized and written to a matched reader as in a run; on a leased ROS
domain, localhost-only discovery as scripts/env.sh sets it), and prints the median and the
90th percentile per exchange [us] with the load average beside them.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
try:                          # the built workspace (scripts/env.sh)
    import lf_nav.conversions  # noqa: F401
except ImportError:
    sys.exit("source scripts/env.sh first (the ROS messages come from the built workspace)")

import rclpy  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from tf2_msgs.msg import TFMessage  # noqa: E402

from lf_nav import conversions as conv  # noqa: E402
from lf_nav.ros_toolkit import DATA_QOS, TF_QOS, make_publisher  # noqa: E402
from lf_sim.kinematics import UnicycleState, world_to_odom  # noqa: E402
from lf_sim.launch_tools import leased_domain  # noqa: E402


def _percentiles(samples: list[float]) -> tuple[float, float]:
    s = sorted(samples)
    return statistics.median(s) * 1e6, s[int(0.9 * (len(s) - 1))] * 1e6


def bench(n: int, exchanges: int, subscribers: int) -> dict[str, tuple[float, float]]:
    """Median and p90 [us per exchange] of the odometry + ground truth and of the TF part,
    serialized and as message objects."""
    with leased_domain() as domain:
        return _bench(n, exchanges, subscribers, domain)


def _bench(n: int, exchanges: int, subscribers: int,
           domain: int) -> dict[str, tuple[float, float]]:
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    try:
        node = rclpy.create_node("bench_tf_sim", context=context)
        peer = rclpy.create_node("bench_tf_peer", context=context)
        names = [f"robot_{i + 1}" for i in range(n)]
        odom_pubs = [make_publisher(node, Odometry, f"/{r}/odom", DATA_QOS) for r in names]
        gt_pubs = [make_publisher(node, Odometry, f"/{r}/ground_truth", DATA_QOS)
                   for r in names]
        tf_pub = make_publisher(node, TFMessage, "/tf", TF_QOS)
        for _ in range(subscribers):
            for r in names:
                peer.create_subscription(Odometry, f"/{r}/odom", lambda m: None, DATA_QOS)
                peer.create_subscription(Odometry, f"/{r}/ground_truth", lambda m: None,
                                         DATA_QOS)
            peer.create_subscription(TFMessage, "/tf", lambda m: None, TF_QOS)
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline and subscribers and (
                tf_pub.get_subscription_count() < subscribers
                or gt_pubs[-1].get_subscription_count() < subscribers):
            time.sleep(0.05)
        odom_msgs = [conv.odometry_msg(0, f"{r}/odom", f"{r}/base_link", 0, 0, 0, 0, 0)
                     for r in names]
        gt_msgs = [conv.odometry_msg(0, "world", f"{r}/base_link", 0, 0, 0, 0, 0)
                   for r in names]
        odom_cdr = conv.SerializedOdometry([f"{r}/odom" for r in names],
                                           [f"{r}/base_link" for r in names])
        gt_cdr = conv.SerializedOdometry([conv.WORLD_FRAME] * n,
                                         [f"{r}/base_link" for r in names])
        zeros = [0.0] * n
        frames = ([f"{r}/odom" for r in names], [f"{r}/base_link" for r in names])
        tf_msg = conv.tf_message(*frames, 0, zeros, zeros, zeros)
        tf_cdr = conv.SerializedTF(*frames, 0, zeros, zeros, zeros)
        rng = np.random.default_rng(0)
        origin = np.column_stack([rng.uniform(-5, 5, (n, 2)), rng.uniform(-3, 3, n)])
        odom_t, odom_obj_t, tf_t, obj_t = [], [], [], []
        for k in range(exchanges):
            s = UnicycleState(x=origin[:, 0] + rng.normal(0, 1, n),
                              y=origin[:, 1] + rng.normal(0, 1, n), yaw=rng.uniform(-3, 3, n),
                              v=rng.uniform(0, 0.5, n), w=rng.uniform(-1, 1, n))
            stamp = conv.time_from_ns(k * 100_000_000)
            t0 = time.perf_counter()
            ox, oy, oyaw = world_to_odom(s, origin)          # what the simulator does
            odom_cdr.fill(k * 100_000_000, ox, oy, oyaw, s.v, s.w)
            for i, pub in enumerate(odom_pubs):
                pub.publish(odom_cdr.serialized(i))
            gt_cdr.fill(k * 100_000_000, s.x, s.y, s.yaw, s.v, s.w)
            for i, pub in enumerate(gt_pubs):
                pub.publish(gt_cdr.serialized(i))
            t01 = time.perf_counter()
            ox, oy, oyaw = world_to_odom(s, origin)          # message objects instead
            for i, msg in enumerate(odom_msgs):
                conv.fill_odometry(msg, stamp, ox[i], oy[i], oyaw[i], s.v[i], s.w[i])
                odom_pubs[i].publish(msg)
            for i, msg in enumerate(gt_msgs):
                conv.fill_odometry(msg, stamp, s.x[i], s.y[i], s.yaw[i], s.v[i], s.w[i])
                gt_pubs[i].publish(msg)
            t1 = time.perf_counter()
            tf_cdr.fill(k * 100_000_000, ox, oy, oyaw)       # what the simulator does
            tf_pub.publish(tf_cdr.data)
            t2 = time.perf_counter()
            conv.fill_tf_message(tf_msg, stamp, ox, oy, oyaw)   # the message object instead
            tf_pub.publish(tf_msg)
            t3 = time.perf_counter()
            odom_t.append(t01 - t0)
            odom_obj_t.append(t1 - t01)
            tf_t.append(t2 - t1)
            obj_t.append(t3 - t2)
        peer.destroy_node()
        node.destroy_node()
        return {"odom + ground truth": _percentiles(odom_t),
                "odom + gt as objects": _percentiles(odom_obj_t), "tf": _percentiles(tf_t),
                "tf as message object": _percentiles(obj_t)}
    finally:
        rclpy.try_shutdown(context=context)


def main() -> None:
    """Run the benchmark for each ``--n`` and print one line per part."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, nargs="+", default=[7, 20, 50])
    ap.add_argument("--exchanges", type=int, default=3000)
    ap.add_argument("--subscribers", type=int, default=1)
    args = ap.parse_args()
    for n in args.n:
        load = os.getloadavg()[0]
        res = bench(n, args.exchanges, args.subscribers)
        for part, (p50, p90) in res.items():
            print(f"N = {n:3d}  {part:22s} p50 {p50:8.1f} us  p90 {p90:8.1f} us per exchange"
                  f"  (load {load:.1f})", flush=True)
        speedup = res["odom + gt as objects"][0] / res["odom + ground truth"][0]
        ratio = res["tf"][0] / res["odom + ground truth"][0]
        print(f"N = {n:3d}  odom + ground truth: objects / serialized = {speedup:.2f} (p50);"
              f"  tf / (odom + ground truth) = {ratio:.3f}", flush=True)


if __name__ == "__main__":
    main()
