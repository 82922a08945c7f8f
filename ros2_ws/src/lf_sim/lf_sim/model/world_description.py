"""The run's world as one self-contained YAML text: the ``world_description`` parameter.

Like ``robot_description``: ``lf_sim.launch_tools prepare`` resolves the world file once and
writes the text into the run's params file for the simulator, mocap, sensor and recorder; the
recorder stores it in the bag. Nothing is left to resolve in it: the robots are listed, the
control law's parameters are numbers (``param_overrides`` over the preset), and no path refers
to another file. docs/WORLD_FILE.md "The resolved world".
"""

from __future__ import annotations

import os
from dataclasses import fields
from typing import Any, Mapping

from lf_nav.core.params import PRESETS, Params
from lf_nav.rules import echo
from lf_sim.model.world import (TOP_LEVEL_KEYS, World, WorldError, parse_world_yaml,
                                world_from_mapping, world_text)

__all__ = ["DESCRIPTION_SOURCE", "resolved_mapping", "describe_world", "world_from_description"]

#: How a world read from a description names itself in its errors.
DESCRIPTION_SOURCE = "<world_description>"


def resolved_mapping(world: World, params: Params | None = None) -> dict[str, Any]:
    """The world-file mapping of ``world`` with its robots listed and its parameters inlined.

    Parameters
    ----------
    world : World
        A loaded world (a generated group is listed as drawn).
    params : Params, optional
        The control law's parameters to inline instead of the world's (a run's own values).
    """
    params = world.params if params is None else params
    out = dict(world.raw)
    out["params"] = world.params_source if world.params_source in PRESETS else "simulation"
    out["param_overrides"] = {f.name: float(getattr(params, f.name)) for f in fields(params)}
    out["robots"] = [{"name": r.name, "x": float(r.x), "y": float(r.y), "yaw": float(r.yaw)}
                     for r in world.robots]
    out["leader"] = world.names[world.leader]
    return {k: out[k] for k in TOP_LEVEL_KEYS if k in out}


def describe_world(world: World, params: Params | None = None) -> str:
    """The ``world_description`` text of ``world`` (YAML of `resolved_mapping`)."""
    return world_text(resolved_mapping(world, params))


def world_from_description(text: str, source: str = DESCRIPTION_SOURCE) -> World:
    """Parse and validate a world description (the format of a world file, self-contained).

    Raises
    ------
    WorldError
        Not YAML (or a key given twice), a ``params`` file given by a relative path (a text
        has no folder to resolve it against), or any rule of the world file broken.
    """
    mapping = parse_world_yaml(text, source)
    if isinstance(mapping, Mapping):
        src = mapping.get("params")
        if isinstance(src, str) and src not in PRESETS and not os.path.isabs(src):
            raise WorldError(source, [
                f"params: must be a preset name ({', '.join(PRESETS)}) or an absolute path in "
                f"a description, which has no folder to resolve a relative path against "
                f"(got {echo(src)})"])
    return world_from_mapping(mapping, base_dir=None, source=source)
