"""Helpers for tests that use rclpy: isolated ROS domains, private contexts, spinning until."""

from __future__ import annotations

import contextlib
import fcntl
import os
import random
import time
from typing import Callable, Iterator

LOCK_DIR = os.path.join('/tmp', 'lf-ros-domain-locks')
# Fast DDS accepts domain ids 0..232; keep clear of 0 (the default every shell uses).
DOMAIN_RANGE = range(100, 233)


@contextlib.contextmanager
def leased_domain() -> Iterator[int]:
    """Lease a ROS domain id no other test on this machine holds (an flock per id).

    The lock is held until the context exits, so concurrent test runs (this one, CI, another
    developer's) never share a domain and never see each other's topics.
    """
    os.makedirs(LOCK_DIR, exist_ok=True)
    candidates = list(DOMAIN_RANGE)
    random.shuffle(candidates)
    for domain in candidates:
        fd = os.open(os.path.join(LOCK_DIR, f'{domain}.lock'), os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            continue
        try:
            yield domain
        finally:
            fcntl.flock(fd, fcntl.LOCK_UN)
            os.close(fd)
        return
    raise RuntimeError(f'no free ROS domain in {DOMAIN_RANGE}')


def spin_until(executor, predicate: Callable[[], bool], timeout_s: float,
               step_s: float = 0.02) -> bool:
    """Spin ``executor`` until ``predicate()`` is true or ``timeout_s`` wall seconds pass."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        executor.spin_once(timeout_sec=step_s)
    return predicate()
