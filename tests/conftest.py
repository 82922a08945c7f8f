"""Shared pytest fixtures.

Every ROS test gets a private ``rclpy.Context`` on its own ROS domain (leased with a file lock,
see ros_helpers.leased_domain), and discovery is localhost-only, so tests never cross-talk with
each other or with anything else on the machine.
"""

import os
import sys

import pytest

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('MPLBACKEND', 'Agg')
sys.path.insert(0, os.path.dirname(__file__))

from ros_helpers import leased_domain  # noqa: E402

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture
def repo_root() -> str:
    return REPO_ROOT


@pytest.fixture
def ros_domain():
    """A ROS domain id that no other test on this machine is using while this test runs."""
    with leased_domain() as domain:
        yield domain


@pytest.fixture
def ros_context(ros_domain):
    """A private, initialised rclpy context on the test's own domain; shut down afterwards."""
    rclpy = pytest.importorskip('rclpy')
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=ros_domain)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)


@pytest.fixture
def executor(ros_context):
    """A single-threaded executor bound to the test's context."""
    from rclpy.executors import SingleThreadedExecutor
    ex = SingleThreadedExecutor(context=ros_context)
    try:
        yield ex
    finally:
        ex.shutdown()


@pytest.fixture
def destroy_nodes(executor):
    """Destroy the test's nodes before its context goes (rosout keeps one entry per name);
    a module takes it with ``pytestmark = pytest.mark.usefixtures("destroy_nodes")``."""
    yield
    for node in list(executor.get_nodes()):
        executor.remove_node(node)
        node.destroy_node()
