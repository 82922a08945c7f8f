"""ROS 2 parameters files (``{node: {ros__parameters: {...}}}``): read, write, core `Params`.

Pure (PyYAML, no rclpy). The one reader and writer of these files for the world files'
``params: FILE`` (`lf_sim.model.world`), the run folder's ``params.yaml`` that
`lf_sim.launch_tools` writes, the parameters a bag stores (`lf_sim.bag.run_record`) and the
analysis of older bags, which finds a run's world in ``params.yaml``.
"""

from __future__ import annotations

import os
from dataclasses import fields
from pathlib import Path
from typing import Any, Mapping

import yaml

from lf_nav.errors import InputError
from lf_nav.yaml_io import load_yaml
from lf_nav.core.params import Params, params_from_mapping

__all__ = ["ParamsFileError", "read_params_file", "params_file_text", "write_params_file",
           "core_params_of", "node_parameter"]


class ParamsFileError(InputError):
    """A parameters file that cannot be used; ``key`` is where (``""``: the whole file)."""

    def __init__(self, key: str, rule: str) -> None:
        super().__init__(f"{key}: {rule}" if key else rule)
        self.key, self.rule = key, rule


def read_params_file(path: str | os.PathLike) -> dict[str, dict[str, Any]]:
    """Return node name -> its ``ros__parameters`` mapping, in file order.

    Raises
    ------
    ParamsFileError
        Unreadable YAML, not a mapping of nodes, or a section without ``ros__parameters``.
    """
    p = Path(path)
    try:
        doc = load_yaml(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as e:
        raise ParamsFileError("", f"cannot read the parameters file {p}: {e}") from None
    if not isinstance(doc, Mapping):
        raise ParamsFileError("", f"{p} must map node names to {{ros__parameters: ...}}")
    out = {}
    for node, section in doc.items():
        if not isinstance(section, Mapping) or not isinstance(
                section.get("ros__parameters"), Mapping):
            raise ParamsFileError(str(node), "must be {ros__parameters: {symbol: value}}")
        out[str(node)] = dict(section["ros__parameters"])
    return out


class _Dumper(yaml.SafeDumper):
    """Texts of several lines as literal blocks (``|``); their section then in block style."""


def _text(dumper: yaml.SafeDumper, value: str) -> yaml.ScalarNode:
    return dumper.represent_scalar("tag:yaml.org,2002:str", value,
                                   style="|" if "\n" in value else None)


_Dumper.add_representer(str, _text)


def params_file_text(mapping: Mapping[str, Mapping[str, Any]]) -> str:
    """Node name -> parameters as the text of a ROS 2 parameters file (a section in flow
    style, one with a text of several lines, such as ``world_description``, in block style)."""
    doc = {node: {"ros__parameters": dict(values)} for node, values in mapping.items()}
    return yaml.dump(doc, Dumper=_Dumper, sort_keys=False, default_flow_style=None, width=99)


def write_params_file(mapping: Mapping[str, Mapping[str, Any]], path: str | os.PathLike) -> None:
    """Write node name -> parameters as a ROS 2 parameters file (`params_file_text`)."""
    Path(path).write_text(params_file_text(mapping), encoding="utf-8")


def core_params_of(sections: Mapping[str, Mapping[str, Any]]) -> Params:
    """The control law's `Params` of a file: every section's paper symbols, later sections
    overriding earlier ones, over the simulation preset (raises ValueError / TypeError as
    `params_from_mapping` does)."""
    known = {f.name for f in fields(Params)}
    merged = {k: v for values in sections.values() for k, v in values.items() if k in known}
    return params_from_mapping(merged)


def node_parameter(sections: Mapping[str, Mapping[str, Any]], node: str, name: str) -> Any:
    """One node's parameter of a file, or None."""
    return sections.get(node, {}).get(name)
