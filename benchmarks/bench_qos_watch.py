#!/usr/bin/env python3
"""Cost per executor wake-up of watching subscriptions for incompatible QoS (not a test).

    python benchmarks/bench_qos_watch.py [--subscriptions 40] [--spins 4000] [--reps 3]

One node with ``--subscriptions`` subscriptions and an always-ready timer (one wake-up per
``spin_once``) in a SingleThreadedExecutor, three ways: no QoS-event handler; lf's
`lf_nav.ros_toolkit.make_subscription` (the node's `QosWatch`: one timer); and rclpy's
``SubscriptionEventCallbacks(incompatible_qos=...)``, one waitable per subscription. Prints
the mean time of one ``spin_once`` for each (docs/ROS_STACK.md, "Deviations").
"""

from __future__ import annotations

import argparse
import time

import rclpy
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import SingleThreadedExecutor
from std_msgs.msg import Header

from lf_nav.ros_toolkit import DATA_QOS, make_subscription
from lf_sim.launch_tools import leased_domain


def spin_cost(mode: str, n: int, spins: int, domain: int) -> float:
    """Mean seconds per ``spin_once`` with ``n`` subscriptions watched the ``mode`` way."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = rclpy.create_node("bench_qos_watch", context=ctx)
    for i in range(n):
        if mode == "watch":
            make_subscription(node, Header, f"/bench_{i}", lambda m: None)
        else:
            events = SubscriptionEventCallbacks(
                incompatible_qos=(lambda e: None) if mode == "events" else None,
                use_default_callbacks=False)
            node.create_subscription(Header, f"/bench_{i}", lambda m: None, DATA_QOS,
                                     event_callbacks=events)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    node.create_timer(0.0, lambda: None)
    t0 = time.perf_counter()
    for _ in range(spins):
        executor.spin_once(timeout_sec=0.0)
    cost = (time.perf_counter() - t0) / spins
    executor.shutdown()
    node.destroy_node()
    rclpy.shutdown(context=ctx)
    return cost


def main() -> None:
    """Print the three costs ``--reps`` times."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--subscriptions", type=int, default=40)
    ap.add_argument("--spins", type=int, default=4000)
    ap.add_argument("--reps", type=int, default=3)
    args = ap.parse_args()
    with leased_domain() as domain:
        for _ in range(args.reps):
            print(f"{args.subscriptions} subscriptions, per spin_once: " + "  ".join(
                f"{mode} {spin_cost(mode, args.subscriptions, args.spins, domain) * 1e6:.0f} us"
                for mode in ("none", "watch", "events")))


if __name__ == "__main__":
    main()
