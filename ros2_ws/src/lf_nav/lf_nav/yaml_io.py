"""The one YAML reader of lf's input files (world files, world descriptions, ROS params files).

PyYAML's safe loader with two rules: a key given twice in one mapping, at any level, is an error
naming it and both lines (PyYAML keeps the last one silently), and numbers in any YAML 1.2 float
notation are numbers (``5e-1``, ``1e3``, ``.5``, ``+1.0E-2``; PyYAML's YAML 1.1 resolver reads
``5e-1`` as a string).
"""

from __future__ import annotations

import re
from typing import Any

import yaml

__all__ = ["StrictLoader", "DuplicateKeyError", "load_yaml"]


class DuplicateKeyError(yaml.YAMLError):
    """A key given twice in one mapping; the message names it and both lines."""

    def __init__(self, key: Any, first: int, again: int) -> None:
        super().__init__(f"key {key!r} is given twice (line {first} and line {again}); "
                         "give each key once")


class StrictLoader(yaml.SafeLoader):
    """`yaml.SafeLoader` with the two rules of the module docstring."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        seen: dict[Any, int] = {}
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue
            key = self.construct_object(key_node, deep=True)
            line = key_node.start_mark.line + 1
            try:
                if key in seen:
                    raise DuplicateKeyError(key, seen[key], line)
                seen[key] = line
            except TypeError:                 # an unhashable key: the constructor says so
                continue
        return super().construct_mapping(node, deep=deep)


StrictLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?$"),
    list("-+0123456789."))


def load_yaml(text: str) -> Any:
    """Parse ``text`` with `StrictLoader` (raises `yaml.YAMLError`, `DuplicateKeyError`)."""
    return yaml.load(text, Loader=StrictLoader)  # noqa: S506 - a SafeLoader subclass
