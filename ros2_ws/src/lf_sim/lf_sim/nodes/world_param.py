"""The lf_sim nodes' ``world_file`` parameter: declared from the table, loaded once."""

from __future__ import annotations

from rclpy.node import Node

from lf_nav.param_table import WORLD_FILE, NodeConfigError
from lf_nav.ros_toolkit import declare
from lf_sim.model.world import World, WorldError, load_world

__all__ = ["declare_world"]


def declare_world(node: Node) -> World:
    """Declare the required ``world_file`` parameter and return the loaded `World`."""
    path = declare(node, WORLD_FILE)
    if not path:
        raise NodeConfigError("parameter 'world_file' is required (got an empty string)")
    try:
        return load_world(path)
    except WorldError as e:
        raise NodeConfigError(f"parameter 'world_file': {e}") from None
