"""Helpers for tests that use rclpy: isolated ROS domains, private contexts, spinning until."""

from __future__ import annotations

import time
from typing import Callable

# The one lease of ROS domains, shared with the chaos benchmark (spawn_robots.sh uses the same
# lock files from bash).
from lf_sim.launch_tools import DOMAIN_RANGE, LOCK_DIR, leased_domain  # noqa: E402,F401


def spin_until(executor, predicate: Callable[[], bool], timeout_s: float,
               step_s: float = 0.02) -> bool:
    """Spin ``executor`` until ``predicate()`` is true or ``timeout_s`` wall seconds pass."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        executor.spin_once(timeout_sec=step_s)
    return predicate()
