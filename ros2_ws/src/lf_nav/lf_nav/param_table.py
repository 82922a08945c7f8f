"""Parameter tables of the ROS nodes: one `Spec` per parameter, one frozen config per node.

Pure (no rclpy): the tables are read by `lf_nav.ros_toolkit.declare_all` in the nodes and by
the docs' table generator (``python -m lf_sim.param_docs``, checked by
``tests/test_param_docs.py``). In the spirit of generate_parameter_library: name,
type, default, range, description, unit, read-only flag.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass
from typing import Any, Iterable, Mapping, Sequence

from lf_nav.core.params import PARAMETER_TABLE, PRESETS, ParameterError, Params
from lf_nav.drive import KOBUKI
from lf_nav.rules import ROBOT_PLACEHOLDER, echo, number_problem, topic_template_problem

__all__ = ["NodeConfigError", "Spec", "REQUIRED", "config_class", "config_defaults", "core_specs",
           "require", "spec_problem", "markdown_table", "core_markdown_table", "LOCKSTEP",
           "WORLD_DESCRIPTION", "WORLD_FILE", "KOBUKI_SPECS", "update_docs", "doc_blocks",
           "POSE_TOPIC", "POSE_QOS", "POSE_QOS_CHOICES", "DEFAULT_POSE_TOPIC",
           "pose_input_problems"]


class NodeConfigError(ParameterError):
    """A parameter is missing or invalid; the message names it. The node refuses to start.

    The one error type of every lf node (a `lf_nav.core.params.ParameterError`, so a
    `ValueError`).
    """


class _Required:
    def __repr__(self) -> str:
        return "REQUIRED"


#: Default of a parameter that has none: the node refuses to start without it.
REQUIRED: Any = _Required()

_TYPES = {"double": float, "integer": int, "bool": bool, "string": str, "numbers": tuple}


@dataclass(frozen=True)
class Spec:
    """One ROS parameter.

    Attributes
    ----------
    name : str
        ROS parameter name (and field name of the node's config).
    type : str
        ``double``, ``integer``, ``bool``, ``string`` or ``numbers`` (an array of doubles or
        integers, unset allowed: default None).
    default : Any
        Default value, or `REQUIRED`.
    description : str
        One line (for the descriptor and the docs).
    unit : str
        Unit and frame or clock, e.g. ``"s; sim time"``; empty for none.
    min, max : float, optional
        Inclusive range of a number (inf allowed).
    doc_default : str
        What the docs show as the default when it is not the literal value (e.g. a world key).
    read_only : bool
        Declared read-only (every lf parameter is).
    """

    name: str
    type: str
    default: Any
    description: str
    unit: str = ""
    min: float | None = None
    max: float | None = None
    doc_default: str = ""
    read_only: bool = True

    def __post_init__(self) -> None:
        if self.type not in _TYPES:
            raise ValueError(f"{self.name}: unknown type {self.type!r}")
        if (self.min is not None or self.max is not None) and \
                self.type not in ("double", "integer"):
            raise ValueError(f"{self.name}: only numbers have a range")

    @property
    def text(self) -> str:
        """Description with the unit in brackets (the descriptor's description)."""
        return f"{self.description} [{self.unit}]" if self.unit else self.description

    def with_default(self, default: Any) -> "Spec":
        """This spec with another default."""
        return dataclasses.replace(self, default=default)


def config_class(name: str, table: Sequence[Spec], doc: str = "") -> type:
    """Return a frozen dataclass with one field per row of ``table`` (same names and order)."""
    cls = dataclasses.make_dataclass(
        name, [(s.name, _TYPES[s.type]) for s in table], frozen=True)
    cls.__doc__ = doc or f"Parameters of one node, one field per `Spec` ({name})."
    cls.TABLE = tuple(table)
    return cls


def config_defaults(cls: type, **values: Any) -> Any:
    """A config of ``cls`` (from `config_class`) with the table defaults and ``values``."""
    return cls(**{**{s.name: s.default for s in cls.TABLE}, **values})


def core_specs(base: Params) -> tuple[Spec, ...]:
    """The control law's parameters (`lf_nav.core.params.PARAMETER_TABLE`), defaults from
    ``base``."""
    return tuple(Spec(p.name, "double", float(getattr(base, p.name)), p.description, p.unit,
                      p.min, p.max) for p in PARAMETER_TABLE)


def spec_problem(spec: Spec, value: Any) -> str | None:
    """The rule of ``spec`` that ``value`` breaks, or None: an integer for ``integer``, a
    finite number for ``double``, within the range the node's descriptor enforces (for callers
    that check a value before a node is started, `lf_nav.rules.number_problem`)."""
    if spec.type not in ("double", "integer"):
        return None
    lo = None if spec.min is None or math.isinf(spec.min) else spec.min
    hi = None if spec.max is None or math.isinf(spec.max) else spec.max
    return number_problem(value, lo=lo, hi=hi, integer=spec.type == "integer")


def require(problems: Iterable[str]) -> None:
    """Raise `NodeConfigError` with every problem, if there is any."""
    problems = list(problems)
    if problems:
        raise NodeConfigError("; ".join(problems))


# ------------------------------------------------------------------ rows shared by nodes
#: The lockstep switch of the simulator, mocap, sensor and controllers (docs/ARCHITECTURE.md).
LOCKSTEP = Spec("lockstep", "bool", False,
                "the lockstep protocol of docs/ARCHITECTURE.md (deterministic runs)")
#: The run's world of the lf_sim nodes, as text (what the spawn script gives them).
WORLD_DESCRIPTION = Spec("world_description", "string", "",
                         "the run's world as YAML text, self-contained (docs/WORLD_FILE.md "
                         "\"The resolved world\"; spawn_robots.sh writes it); set this or "
                         "world_file")
#: The world file of the lf_sim nodes: the fallback of `WORLD_DESCRIPTION` for nodes started
#: by hand.
WORLD_FILE = Spec("world_file", "string", "",
                  "world file (YAML, docs/WORLD_FILE.md) shared with the batch simulator, read "
                  "by the node itself; set this or world_description")
#: The Kobuki limits (`lf_nav.drive.KOBUKI`): the simulated base and the controllers' plan.
KOBUKI_SPECS = (
    Spec("v_max", "double", KOBUKI.v_max, "forward speed limit (Kobuki)", "m/s", 1e-6,
         math.inf),
    Spec("w_max", "double", KOBUKI.w_max, "yaw rate limit (Kobuki)", "rad/s", 1e-6, math.inf),
    Spec("a_max", "double", KOBUKI.a_max, "linear acceleration limit (Kobuki velocity "
         "smoother)", "m/s^2", 1e-6, math.inf),
    Spec("alpha_max", "double", KOBUKI.alpha_max, "angular acceleration limit (Kobuki "
         "velocity smoother)", "rad/s^2", 1e-6, math.inf),
    Spec("cmd_vel_timeout", "double", KOBUKI.watchdog, "the base's cmd_vel watchdog t_w "
         "(Kobuki 0.6): a robot without a cmd_vel for this long gets v = w = 0 (then "
         "decelerates at a_max); the controller plans every speed so that a robot whose "
         "controller dies stops within its planned step; set the same value for both",
         "s; sim time", 0.0, 1e6),
)
#: The mocap pose topic of the architecture (`lf_sim mocap`); vrpn_mocap's is
#: ``/vrpn_mocap/{robot}/pose`` (docs/HARDWARE.md).
DEFAULT_POSE_TOPIC = f"/mocap/{ROBOT_PLACEHOLDER}/pose"
#: The QoS of the pose subscriptions: ``reliable`` (`lf_nav.ros_toolkit.DATA_QOS`, what lf's
#: mocap node offers) or ``sensor_data`` (rclpy's ``qos_profile_sensor_data``: best effort,
#: what vrpn_mocap offers by default; it also matches a reliable publisher).
POSE_QOS_CHOICES = ("reliable", "sensor_data")
#: The pose input of the sensor and the leader's controller (one row, two tables).
POSE_TOPIC = Spec("pose_topic", "string", DEFAULT_POSE_TOPIC,
                  f"each robot's mocap pose (geometry_msgs/PoseStamped, frame world): an "
                  f"absolute topic with {ROBOT_PLACEHOLDER} for the robot's name "
                  f"(vrpn_mocap: /vrpn_mocap/{ROBOT_PLACEHOLDER}/pose)")
POSE_QOS = Spec("pose_qos", "string", POSE_QOS_CHOICES[0],
                "QoS of the pose subscriptions: 'reliable' (lf's mocap) or 'sensor_data' "
                "(rclpy's qos_profile_sensor_data, best effort: vrpn_mocap's default; also "
                "takes a reliable publisher)")


def pose_input_problems(pose_topic: str, pose_qos: str, robots: Iterable[str]) -> list[str]:
    """The broken rules of the parameters ``pose_topic`` (`topic_template_problem` with each
    robot's name) and ``pose_qos`` (one of `POSE_QOS_CHOICES`)."""
    problems = []
    topic_problem = topic_template_problem(pose_topic, robots)
    if topic_problem is not None:
        problems.append(f"parameter 'pose_topic' {topic_problem}")
    if pose_qos not in POSE_QOS_CHOICES:
        problems.append(f"parameter 'pose_qos' must be one of {', '.join(POSE_QOS_CHOICES)}, "
                        f"got {echo(pose_qos)}")
    return problems


# ------------------------------------------------------------------ docs
def _fmt(value: Any) -> str:
    if value is REQUIRED:
        return "required"
    if value is None:
        return "(unset)"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f"`{value}`" if value else '""'
    if isinstance(value, float):
        if value == math.pi:
            return "pi"
        return "inf" if math.isinf(value) else f"{value:.6g}"
    return str(value)


def _range(spec: Spec) -> str:
    if spec.min is None and spec.max is None:
        return "-"
    lo = -math.inf if spec.min is None else spec.min
    hi = math.inf if spec.max is None else spec.max
    return f"[{_fmt(float(lo))}, {_fmt(float(hi))}]"


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def markdown_table(table: Sequence[Spec]) -> str:
    """The docs' table of a node: name, type, default, range, unit, description."""
    rows = ["| name | type | default | range | unit | description |",
            "|---|---|---|---|---|---|"]
    for s in table:
        default = s.doc_default or _fmt(s.default)
        rows.append(f"| `{s.name}` | {s.type} | {_cell(default)} | {_range(s)} | "
                    f"{_cell(s.unit or '-')} | {_cell(s.description)} |")
    return "\n".join(rows)


def core_markdown_table() -> str:
    """The docs' table of the control law's parameters, with both presets' defaults."""
    rows = ["| name | default (simulation) | experiment | range | unit | description |",
            "|---|---|---|---|---|---|"]
    sim, exp = PRESETS["simulation"], PRESETS["experiment"]
    for p in PARAMETER_TABLE:
        rows.append(f"| `{p.name}` | {_fmt(float(getattr(sim, p.name)))} | "
                    f"{_fmt(float(getattr(exp, p.name)))} | "
                    f"[{_fmt(float(p.min))}, {_fmt(float(p.max))}] | {p.unit or '-'} | "
                    f"{_cell(p.description)} |")
    return "\n".join(rows)


_BLOCK = re.compile(r"(<!-- params:(\w+) -->\n)((?:(?!<!-- ).)*?)(<!-- /params -->)", re.S)


def update_docs(text: str, tables: Mapping[str, str]) -> str:
    """Replace every ``<!-- params:KEY -->`` ... ``<!-- /params -->`` block by its table."""
    return _BLOCK.sub(lambda m: m.group(1) + tables[m.group(2)] + "\n" + m.group(4), text)


def doc_blocks(text: str) -> dict[str, str]:
    """The marked blocks of a document by key (their text without the markers)."""
    return {m.group(2): m.group(3).rstrip("\n") for m in _BLOCK.finditer(text)}
