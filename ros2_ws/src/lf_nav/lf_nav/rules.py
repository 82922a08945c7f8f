"""The rules a run's inputs obey wherever they are given: world file, node parameter or flag.

Pure (numpy only). One place for each rule that two readers share, so that a world file and a
node's ROS parameters refuse the same values with the same words: the world loader
(`lf_sim.model.world`) prefixes a problem with its key (``path[2]: ...``), the nodes with
``parameter 'path' ...`` (`lf_nav.config`, the sensor's `Spec` range in `lf_sim.config`).
"""

from __future__ import annotations

import math
import re
from typing import Any, Iterable

import numpy as np
from numpy.typing import NDArray

__all__ = ["MIN_N_RAYS", "MAX_N_RAYS", "MIN_PATH_POINTS", "ZERO_LENGTH", "path_problems",
           "is_number", "number_problem", "ROBOT_PLACEHOLDER", "topic_name_problem",
           "robot_name_problem", "topic_template_problem", "robot_topic", "echo"]

#: Fewest rays of the emulated range sensor (9)-(10): four rays, 90 deg apart, is the coarsest
#: ring that sees an obstacle on every side.
MIN_N_RAYS = 4
#: Most rays (a bound on the sensor's work per robot and frame).
MAX_N_RAYS = 1_000_000
#: Fewest points of the leader's path: one segment.
MIN_PATH_POINTS = 2
#: A path segment or polygon edge this short [m] repeats its first point.
ZERO_LENGTH = 1e-9


def path_problems(points: NDArray[np.float64]) -> list[tuple[str, str]]:
    """Every broken rule of a leader path (K, 2) [m; world frame], as (where, rule) pairs.

    ``where`` is ``""`` for the whole path or ``"[i]"`` for point i; empty when the path is
    good: at least `MIN_PATH_POINTS` points, all finite, no point repeating the previous one.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(p) < MIN_PATH_POINTS:
        return [("", f"must have at least {MIN_PATH_POINTS} points [x, y] (one segment), "
                     f"got {len(p)}")]
    bad = np.flatnonzero(~np.isfinite(p).all(axis=1))
    if len(bad):
        return [(f"[{int(bad[0])}]", "must be finite")]
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    return [(f"[{int(i) + 1}]", "repeats the previous point (zero-length segment)")
            for i in np.flatnonzero(seg <= ZERO_LENGTH)[:1]]


def is_number(v: Any) -> bool:
    """True for an int or float that is not a bool."""
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def number_problem(v: Any, *, lo: float | None = None, hi: float | None = None,
                   lo_open: bool = False, integer: bool = False) -> str | None:
    """The rule ``v`` breaks as a number in [lo, hi] (``(lo, hi]`` when ``lo_open``), or None."""
    if integer and (isinstance(v, bool) or not isinstance(v, int)):
        return "must be an integer"
    if not is_number(v):
        return "must be a number"
    if not math.isfinite(float(v)):
        return "must be finite"
    if lo is not None and (v <= lo if lo_open else v < lo):
        return f"must be {'>' if lo_open else '>='} {lo:g}"
    if hi is not None and v > hi:
        return f"must be <= {hi:g}"
    return None


#: The placeholder of a per-robot topic template (the `pose_topic` parameter): the robot's name.
ROBOT_PLACEHOLDER = "{robot}"
#: One token of a ROS 2 name: a letter or underscore, then letters, digits, underscores.
_TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


#: A robot's name is one token that starts with a letter (its namespace ``/<name>``).
ROBOT_NAME_RULE = "must be a ROS-namespace-safe name ([A-Za-z][A-Za-z0-9_]*, ASCII only)"
#: The most characters of a value an error message echoes (`echo`) [characters].
ECHO_MAX = 200


def echo(value: Any) -> str:
    """``repr(value)`` for an error message, cut to `ECHO_MAX` characters with ``...``.

    A value that came from the user can be huge (a YAML alias bomb expands to hundreds of MB of
    text); every ``(got ...)`` of lf's messages goes through here. Lists, tuples and dicts are
    written only as far as the limit (the same text as ``repr`` up to there), never whole.
    """
    parts: list[str] = []
    room = [ECHO_MAX + 1]

    def emit(text: str) -> None:
        parts.append(text)
        room[0] -= len(text)

    def walk(v: Any) -> None:
        if isinstance(v, (list, tuple, dict)):
            items = list(v.items()) if isinstance(v, dict) else v
            opening, closing = ("{", "}") if isinstance(v, dict) else \
                ("[", "]") if isinstance(v, list) else ("(", ")")
            emit(opening)
            for i, item in enumerate(items):
                if room[0] <= 0:
                    return
                if i:
                    emit(", ")
                if isinstance(v, dict):
                    walk(item[0])
                    emit(": ")
                    walk(item[1])
                else:
                    walk(item)
            emit("," if isinstance(v, tuple) and len(v) == 1 else "")
            emit(closing)
        else:
            emit(repr(v)[:max(room[0], 0)])

    walk(value)
    text = "".join(parts)
    return text if len(text) <= ECHO_MAX else text[:ECHO_MAX - 3] + "..."


def robot_name_problem(name: Any) -> str | None:
    """`ROBOT_NAME_RULE` if ``name`` breaks it, else None (the same ASCII token as topics)."""
    if not isinstance(name, str) or not _TOKEN.match(name) or not name[0].isalpha():
        return ROBOT_NAME_RULE
    return None


def topic_name_problem(name: str, *, absolute: bool = False) -> str | None:
    """The ROS 2 topic-name rule ``name`` breaks, or None.

    The rules of rcl's topic-name validation without substitutions: tokens separated by single
    ``/``, each a letter or ``_`` then letters, digits or ``_``; no trailing ``/``; a relative
    name (no leading ``/``) resolves in the node's namespace, and ``absolute`` refuses it.
    """
    if not isinstance(name, str) or not name:
        return "must be a non-empty topic name"
    if absolute and not name.startswith("/"):
        return "must be an absolute topic name (starting with '/')"
    body = name[1:] if name.startswith("/") else name
    for token in body.split("/"):
        if not _TOKEN.match(token):
            what = "an empty token ('//' or a trailing '/')" if not token else repr(token)
            return (f"is not a valid ROS 2 topic name: {what} (each '/'-separated token is a "
                    f"letter or '_' followed by letters, digits or '_')")
    return None


def robot_topic(template: str, robot: str) -> str:
    """The topic of ``robot`` in a per-robot topic template (`ROBOT_PLACEHOLDER` replaced)."""
    return template.replace(ROBOT_PLACEHOLDER, robot)


def topic_template_problem(template: str, robots: Iterable[str]) -> str | None:
    """The rule a per-robot topic template breaks, or None.

    It must contain `ROBOT_PLACEHOLDER` and give, with each name of ``robots`` in its place, an
    absolute topic name (`topic_name_problem`): absolute, so that a node without a namespace
    (the sensor) and one in ``/<robot>`` (the leader's controller) resolve it to the same topic.
    """
    if not isinstance(template, str) or ROBOT_PLACEHOLDER not in template:
        return (f"must contain {ROBOT_PLACEHOLDER} (replaced by each robot's name), got "
                f"{template!r}")
    for robot in robots:
        topic = robot_topic(template, robot)
        problem = topic_name_problem(topic, absolute=True)
        if problem is not None:
            return f"gives {topic!r} for robot {robot!r}, which {problem} (got {echo(template)})"
    return None
