"""Full message definitions (``ros2msg`` schema text) and RIHS01 type hashes, from the install.

rosbag2 embeds, per type, the type's ``.msg`` file followed by every type it depends on, each
after a separator line of 80 ``=`` and a ``MSG: pkg/Type`` line (the format mcap_ros2 and
rosbags parse). The ``.msg`` files are found in ``<prefix>/share/<pkg>/msg/<Type>.msg`` for
every prefix of ``AMENT_PREFIX_PATH`` (the ament index layout), the hash in the generated
``<Type>.json`` next to it. Types without a ``.msg`` file fall back to rosbags' built-in Jazzy
type store.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Sequence

SEPARATOR = "=" * 80
PRIMITIVES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
    "uint32", "int64", "uint64", "string", "wstring", "time", "duration"})
_ARRAY = re.compile(r"\[[^\]]*\]$")
_BOUND = re.compile(r"<=\d+$")


class UnknownTypeError(LookupError):
    """No definition of a message type could be found."""


def split_type(msgtype: str) -> tuple[str, str]:
    """``pkg/msg/Type`` or ``pkg/Type`` -> (``pkg``, ``Type``)."""
    parts = msgtype.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise ValueError(f"not a message type name: {msgtype!r} (want pkg/msg/Type)")


def dependencies_of(msg_text: str, package: str) -> list[str]:
    """Non-primitive field types of a ``.msg`` text as ``pkg/Type``, in order of appearance."""
    deps: list[str] = []
    for line in msg_text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        # "TYPE NAME", "TYPE NAME DEFAULT" or a constant "TYPE NAME=VALUE" (always primitive)
        ftype = _BOUND.sub("", _ARRAY.sub("", line.split()[0]))
        if ftype in PRIMITIVES:
            continue
        full = ftype if "/" in ftype else f"{package}/{ftype}"
        if full not in deps:
            deps.append(full)
    return deps


class MessageDefinitions:
    """Resolves and caches ``(msgdef_text, rihs01)`` per type name ``pkg/msg/Type``.

    Parameters
    ----------
    prefixes : sequence of str, optional
        Install prefixes to search; default ``AMENT_PREFIX_PATH``.
    """

    def __init__(self, prefixes: Sequence[str] | None = None) -> None:
        if prefixes is None:
            prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)
                        if p]
        self.prefixes = list(prefixes)
        self._cache: dict[str, tuple[str, str]] = {}
        self._store = None

    def _msg_file(self, package: str, name: str) -> Path | None:
        for prefix in self.prefixes:
            path = Path(prefix) / "share" / package / "msg" / f"{name}.msg"
            if path.is_file():
                return path
        return None

    def _msg_text(self, dep: str) -> str | None:
        package, name = split_type(dep)
        path = self._msg_file(package, name)
        return path.read_text(encoding="utf-8") if path else None

    def _hash_from_json(self, package: str, name: str) -> str:
        path = self._msg_file(package, name)
        if path is None:
            return ""
        jpath = path.with_suffix(".json")
        try:
            data = json.loads(jpath.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return ""
        for entry in data.get("type_hashes", []):
            if entry.get("type_name") == f"{package}/msg/{name}":
                return str(entry.get("hash_string", ""))
        return ""

    def _builtin_store(self):
        if self._store is None:
            from rosbags.typesys import Stores, get_typestore
            self._store = get_typestore(Stores.ROS2_JAZZY)
        return self._store

    def get(self, msgtype: str) -> tuple[str, str]:
        """The full definition and the RIHS01 hash ("" if unknown) of ``msgtype``.

        Raises
        ------
        UnknownTypeError
            Neither the install nor rosbags' Jazzy store defines the type (or a dependency).
        """
        package, name = split_type(msgtype)
        key = f"{package}/msg/{name}"
        if key in self._cache:
            return self._cache[key]
        top = self._msg_text(key)
        if top is None:
            result = self._from_builtin(key)
        else:
            parts = [top.rstrip("\n")]
            seen = {f"{package}/{name}"}
            queue = dependencies_of(top, package)
            while queue:
                dep = queue.pop(0)
                if dep in seen:
                    continue
                seen.add(dep)
                text = self._msg_text(dep)
                if text is None:
                    return self._remember(key, self._from_builtin(key))
                parts.append(f"{SEPARATOR}\nMSG: {dep}\n{text.rstrip(chr(10))}")
                queue.extend(d for d in dependencies_of(text, split_type(dep)[0])
                             if d not in seen)
            msgdef = "\n".join(parts) + "\n"
            result = (msgdef, self._hash_from_json(package, name))
            if not result[1]:
                result = (msgdef, self._hash_builtin(key))
        return self._remember(key, result)

    def _remember(self, key: str, value: tuple[str, str]) -> tuple[str, str]:
        self._cache[key] = value
        return value

    def _hash_builtin(self, key: str) -> str:
        try:
            return str(self._builtin_store().hash_rihs01(key))
        except Exception:  # noqa: BLE001 - a missing hash is allowed (rosbag2 writes "")
            return ""

    def _from_builtin(self, key: str) -> tuple[str, str]:
        store = self._builtin_store()
        if key not in store.fielddefs:
            raise UnknownTypeError(f"no .msg file for {key} under {self.prefixes} and not in "
                                   "rosbags' Jazzy type store")
        msgdef, _ = store.generate_msgdef(key, ros_version=2)
        return msgdef, self._hash_builtin(key)
