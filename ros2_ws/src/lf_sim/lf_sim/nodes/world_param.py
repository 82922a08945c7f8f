"""The lf_sim nodes' world: ``world_description`` (the run's text) or ``world_file`` (by hand)."""

from __future__ import annotations

from rclpy.node import Node

from lf_nav.param_table import WORLD_DESCRIPTION, WORLD_FILE, NodeConfigError
from lf_nav.ros_toolkit import declare
from lf_sim.model.world import World, WorldError, load_world
from lf_sim.model.world_description import world_from_description

__all__ = ["declare_world"]


def declare_world(node: Node, *, required: bool = True) -> World | None:
    """Declare ``world_description`` and ``world_file``; return the world of the one set.

    Raises `NodeConfigError` naming the parameter when both are set, when neither is (and
    ``required``; otherwise None is returned) or when the world breaks a rule.
    """
    text, path = declare(node, WORLD_DESCRIPTION).strip(), declare(node, WORLD_FILE)
    if text and path:
        raise NodeConfigError("parameters 'world_description' and 'world_file' are both set: "
                              "set one of them (spawn_robots.sh sets world_description)")
    try:
        if text:
            return world_from_description(text)
        if path:
            return load_world(path)
    except WorldError as e:
        name = WORLD_DESCRIPTION.name if text else WORLD_FILE.name
        raise NodeConfigError(f"parameter {name!r}: {e}") from None
    if required:
        raise NodeConfigError("parameter 'world_description' or 'world_file' is required (both "
                              "are empty): the run's world, docs/WORLD_FILE.md")
    return None
