"""ROS parameters of the control law, declared from `lf_nav.core.params.PARAMETER_TABLE`.

One table, one declaration path: every `Params` field becomes a read-only double parameter with
the paper's name, a description (with unit) and a `FloatingPointRange`. `load_params` declares
them, reads them back into a `Params`, runs the core `check` once and refuses to run on errors
(`ParameterError`, naming the parameter or the broken rule). The lf_sim nodes may use it too.

Parameters declared by `load_params` besides the table:

- ``preset`` (string, ``"simulation"``): which of `PRESETS` provides the defaults;
- ``outside_guarantees`` (bool, false): broken orderings / Theorem 1-2 conditions only warn;
- ``strict`` (bool, false): broken Theorem 3 conditions (52), (53) are errors.
"""

from __future__ import annotations

import math
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterUninitializedException)
from rclpy.node import Node

from lf_nav.core.params import (PARAMETER_TABLE, PRESETS, ParameterError, Params, check,
                                params_from_mapping)

__all__ = ["descriptor", "declare", "declare_core_parameters", "read_core_parameters",
           "load_params", "declare_path"]


def descriptor(description: str, unit: str = "", lo: float | None = None,
               hi: float | None = None, read_only: bool = True) -> ParameterDescriptor:
    """Return a ParameterDescriptor; a numeric range [lo, hi] (inf allowed) when given."""
    text = f"{description} [{unit}]" if unit else description
    desc = ParameterDescriptor(description=text, read_only=read_only)
    if lo is not None or hi is not None:
        desc.floating_point_range = [FloatingPointRange(
            from_value=-math.inf if lo is None else float(lo),
            to_value=math.inf if hi is None else float(hi), step=0.0)]
    return desc


def declare(node: Node, name: str, default: Any, desc: ParameterDescriptor) -> Any:
    """Declare one parameter and return its value.

    A `Parameter.Type` as `default` declares a required parameter of that type. rclpy's
    exceptions (out of range, wrong type, unset) become `ParameterError` naming `name`.
    """
    try:
        param = node.declare_parameter(name, default, desc)
        return param.value
    except InvalidParameterValueException as exc:
        raise ParameterError(f"parameter {name!r}: invalid value: {exc}") from None
    except InvalidParameterTypeException as exc:
        raise ParameterError(f"parameter {name!r}: wrong type ({exc}); write floats as 1.0, "
                             f"not 1") from None
    except ParameterUninitializedException:
        raise ParameterError(f"parameter {name!r} is required but not set") from None


def declare_core_parameters(node: Node, base: Params | None = None) -> None:
    """Declare every field of `Params` with its descriptor; defaults from `base`."""
    base = PRESETS["simulation"] if base is None else base
    for spec in PARAMETER_TABLE:
        declare(node, spec.name, float(getattr(base, spec.name)),
                descriptor(spec.description, spec.unit, spec.min, spec.max))


def read_core_parameters(node: Node) -> Params:
    """Read the declared table parameters back into a `Params` (not validated)."""
    values = {spec.name: node.get_parameter(spec.name).value for spec in PARAMETER_TABLE}
    return params_from_mapping(values)


def load_params(node: Node) -> Params:
    """Declare preset, outside_guarantees, strict and the table; read and check once.

    Returns
    -------
    Params
        Checked parameters; Theorem 3 warnings (when not strict) are logged.

    Raises
    ------
    ParameterError
        A value out of its range, of the wrong type, or a broken rule of `validate` that is an
        error under the chosen mode; the message names the parameter / rule and equation.
    """
    preset = declare(node, "preset", "simulation", descriptor(
        f"preset providing the defaults: {', '.join(sorted(PRESETS))}"))
    if preset not in PRESETS:
        raise ParameterError(f"parameter 'preset': unknown preset {preset!r}; known: "
                             f"{', '.join(sorted(PRESETS))}")
    outside = declare(node, "outside_guarantees", False, descriptor(
        "run even if orderings or Theorem 1-2 conditions are broken (warn only)"))
    strict = declare(node, "strict", False, descriptor(
        "treat broken Theorem 3 conditions (52), (53) as errors"))
    declare_core_parameters(node, PRESETS[preset])
    params = read_core_parameters(node)
    for warning in check(params, outside_guarantees=bool(outside), strict=bool(strict)):
        node.get_logger().warning(f"parameters outside the guarantees: {warning}")
    return params


def declare_path(node: Node, name: str = "path") -> list[float]:
    """Declare a flat [x0, y0, x1, y1, ...] array parameter (doubles or integers accepted).

    Returns the values as floats, or [] when the parameter is not set.
    """
    desc = descriptor("target path of the leader, [x0, y0, x1, y1, ...]", "m; world frame")
    desc.dynamic_typing = True
    value = node.declare_parameter(name, None, desc).value
    if value is None:
        return []
    if isinstance(value, (str, bytes, bool)) or not hasattr(value, "__len__"):
        raise ParameterError(f"parameter {name!r} must be an array of numbers, got {value!r}")
    try:
        return [float(x) for x in value]
    except (TypeError, ValueError):
        raise ParameterError(f"parameter {name!r} must be an array of numbers, got "
                             f"{value!r}") from None

