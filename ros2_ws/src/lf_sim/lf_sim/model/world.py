"""World files: one YAML format for the batch simulator and the ROS stack; load and validate.

``load_world(path)`` reads and validates a file (docs/WORLD_FILE.md) and returns a `World`;
every problem is reported at once in one `WorldError` naming the key path, the rule and the
value. The parts live beside what they use: ``params: FILE`` is read by
`lf_nav.params_file`, obstacles are built by `lf_sim.model.obstacles`, random groups are drawn
by `lf_sim.model.envgen.generate_group` and the initial state is checked by
`lf_sim.model.initial_state`.
"""

from __future__ import annotations

import math
import os
from functools import cached_property
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import yaml
from numpy.typing import NDArray

from lf_nav.errors import InputError
from lf_nav.yaml_io import DuplicateKeyError, load_yaml
from lf_nav.core import params as core_params
from lf_nav.params_file import ParamsFileError, core_params_of, read_params_file
from lf_nav.core.sensing import Obstacles
from lf_nav.rules import (MAX_N_RAYS, MIN_N_RAYS, MIN_PATH_POINTS, ZERO_LENGTH, echo,
                           path_problems, robot_name_problem)
from lf_sim.model.envgen import generate_group
from lf_sim.model.initial_state import initial_state_problems
from lf_sim.model.obstacles import (make_obstacles, path_length, sample_polygon_boundary,
                                    self_intersection)

TOP_LEVEL_KEYS = (
    "name", "params", "param_overrides", "robots", "leader", "path", "obstacles", "finish",
    "max_steps", "sensing", "method", "extended_terms",
)
REQUIRED_KEYS = ("name", "params", "robots", "path", "finish", "max_steps")
DEFAULT_SPACING = 0.05
"""Default spacing [m] of the sampled polygon boundary points (plots/exports only)."""
DEFAULT_N_RAYS = 360


class WorldError(InputError):
    """A world file broke one or more rules; ``problems`` lists every one of them."""

    def __init__(self, source: str, problems: Sequence[str]) -> None:
        self.source = source
        self.problems = list(problems)
        lines = "\n".join(f"  - {p}" for p in self.problems)
        super().__init__(f"invalid world {source}: {len(self.problems)} problem(s)\n{lines}")


@dataclass(frozen=True)
class RobotPose:
    """Initial pose of one robot: position [m; world frame] and yaw [rad; world frame]."""

    name: str
    x: float
    y: float
    yaw: float


@dataclass(frozen=True)
class World:
    """A validated world.

    Attributes
    ----------
    name : str
        World name.
    params : lf_nav.core.params.Params
        Parameters after the preset/file and ``param_overrides``.
    params_source : str
        The ``params`` value as written (preset name or path).
    robots : tuple of RobotPose
        Initial poses, index i is robot i of the arrays below.
    leader : int
        Index of the leader in ``robots``.
    path : (K, 2) float64
        The leader's target path [m; world frame].
    circles : (C, 3) float64
        Circular obstacles ``[x, y, r]`` [m; world frame].
    polygons : tuple of (V, 2) float64
        Polygonal obstacles (closed implicitly) [m; world frame].
    spacing : float
        Spacing of ``boundary_points`` [m].
    finish_arc_length : float
        Success when every robot projects onto the path at arc length >= this [m].
    max_steps : int
        Step budget of a run.
    n_rays : int
        Rays of the emulated range sensor, (9)-(10).
    circles_mode : bool
        Appendix D mode: the controller sees the obstacle circles themselves.
    generate : dict or None
        ``{"count", "seed"}`` when the group was drawn at random.
    method : str
        ``paper`` (the default) or ``extended`` (docs/BEYOND.md).
    ext : int
        The core's flags of ``method`` and ``extended_terms`` (`lf_nav.core.extended`).
    regroup : bool
        ``finish.regroup``: a batch run goes on after success until the group has regrouped
        (``lf_sim.model.metrics``, "Regrouping"), at most the stuck rule's window of steps.
    warnings : tuple of str
        Non-fatal findings (Theorem 3 conditions not met).
    """

    name: str
    params: Any
    params_source: str
    robots: tuple[RobotPose, ...]
    leader: int
    path: NDArray[np.float64]
    circles: NDArray[np.float64]
    polygons: tuple[NDArray[np.float64], ...]
    spacing: float
    finish_arc_length: float
    max_steps: int
    n_rays: int = DEFAULT_N_RAYS
    circles_mode: bool = False
    generate: dict | None = None
    method: str = "paper"
    ext: int = 0
    regroup: bool = False
    warnings: tuple[str, ...] = ()
    source: str = "<mapping>"
    raw: dict = field(default_factory=dict, repr=False, compare=False)
    base_dir: str | None = field(default=None, repr=False, compare=False)

    @property
    def names(self) -> list[str]:
        """Robot names, index order."""
        return [r.name for r in self.robots]

    @property
    def positions(self) -> NDArray[np.float64]:
        """Initial positions (N, 2) [m; world frame]."""
        return np.array([[r.x, r.y] for r in self.robots], dtype=np.float64).reshape(-1, 2)

    @property
    def yaws(self) -> NDArray[np.float64]:
        """Initial yaws (N,) [rad; world frame]."""
        return np.array([r.yaw for r in self.robots], dtype=np.float64)

    @cached_property
    def obstacles(self) -> Obstacles:
        """The core's obstacle set: circles and the exact polygon edges as segments."""
        return make_obstacles(self.circles, self.polygons)

    @cached_property
    def boundary_points(self) -> NDArray[np.float64]:
        """Polygon boundaries sampled every ``spacing`` metres (P, 2) [m; world frame]."""
        pts = [sample_polygon_boundary(p, self.spacing) for p in self.polygons]
        return np.concatenate(pts) if pts else np.zeros((0, 2))

    def with_method(self, method: str) -> "World":
        """The same world run with ``method`` (paper | extended); ``extended_terms`` are kept
        only for extended. A generated group is drawn again from the same count and seed."""
        if method == self.method:
            return self
        raw = {k: v for k, v in self.raw.items()
               if k != "extended_terms" or method == "extended"}
        raw["method"] = method
        if self.generate is not None:
            raw["robots"] = {"generate": dict(self.generate)}
        return world_from_mapping(raw, base_dir=self.base_dir, source=self.source)

    def with_seed(self, seed: int) -> "World":
        """The same world with ``robots.generate.seed`` replaced (error if not generated)."""
        if self.generate is None:
            raise WorldError(self.source, ["robots: --seed needs 'robots: {generate: ...}'"])
        raw = dict(self.raw)
        raw["robots"] = {"generate": {**self.generate, "seed": int(seed)}}
        return world_from_mapping(raw, base_dir=self.base_dir, source=self.source)


def load_world(path: str | os.PathLike) -> World:
    """Read, validate and build a world file.

    Raises
    ------
    WorldError
        Listing every problem found (file unreadable or not text, YAML syntax, a key given
        twice, each bad field).
    """
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as e:
        raise WorldError(str(p), [f"cannot read the file: {e.strerror}"]) from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise WorldError(str(p), [f"not a text file: byte 0x{data[e.start]:02x} at offset "
                                  f"{e.start} is not UTF-8 (a world file is YAML text)"]) from None
    mapping = parse_world_yaml(text, str(p))
    return world_from_mapping(mapping, base_dir=str(p.resolve().parent), source=str(p))


def parse_world_yaml(text: str, source: str) -> Any:
    """The mapping of a world file's (or description's) YAML text (`lf_nav.yaml_io`: duplicate
    keys refused, YAML 1.2 floats).

    Raises
    ------
    WorldError
        Not valid YAML, or a key given twice.
    """
    try:
        return load_yaml(text)
    except DuplicateKeyError as e:
        raise WorldError(source, [str(e)]) from None
    except yaml.YAMLError as e:
        raise WorldError(source, [f"not valid YAML: {e}"]) from None


def world_text(mapping: Mapping[str, Any]) -> str:
    """A world mapping as the YAML text `dump_world` writes."""
    return yaml.safe_dump(_plain(mapping), sort_keys=False, default_flow_style=None, width=99)


def dump_world(mapping: Mapping[str, Any], path: str | os.PathLike) -> None:
    """Write a world mapping (as produced by ``lf_sim.model.envgen``) to a YAML file."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(world_text(mapping))


def _plain(x: Any) -> Any:
    if isinstance(x, Mapping):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple, np.ndarray)):
        return [_plain(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return float(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    return x


# --------------------------------------------------------------------------------------------
# validation helpers: each returns the parsed value or None and appends its problems


class _Problems(list):
    def add(self, key: str, rule: str, value: Any = ...) -> None:
        self.append(f"{key}: {rule}" + ("" if value is ... else f" (got {echo(value)})"))


def _number(v: Any, key: str, probs: _Problems, *, positive: bool = False,
            nonneg: bool = False) -> float | None:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        probs.add(key, "must be a number", v)
        return None
    f = float(v)
    if not math.isfinite(f):
        probs.add(key, "must be finite", v)
        return None
    if positive and f <= 0:
        probs.add(key, "must be > 0", v)
        return None
    if nonneg and f < 0:
        probs.add(key, "must be >= 0", v)
        return None
    return f


def _integer(v: Any, key: str, probs: _Problems, *, minimum: int,
             maximum: int | None = None) -> int | None:
    if isinstance(v, bool) or not isinstance(v, int):
        probs.add(key, "must be an integer", v)
        return None
    if v < minimum:
        probs.add(key, f"must be >= {minimum}", v)
        return None
    if maximum is not None and v > maximum:
        probs.add(key, f"must be <= {maximum}", v)
        return None
    return int(v)


def _mapping(v: Any, key: str, probs: _Problems, allowed: Sequence[str],
             required: Sequence[str] = ()) -> dict | None:
    if not isinstance(v, Mapping):
        probs.add(key, "must be a mapping", v)
        return None
    for k in v:
        if k not in allowed:
            probs.add(f"{key}.{k}" if key else str(k),
                      f"unknown key (allowed: {', '.join(allowed)})")
    for k in required:
        if k not in v:
            probs.add(f"{key}.{k}" if key else str(k), "is required")
    return {k: v[k] for k in v if k in allowed}


def _point(v: Any, key: str, probs: _Problems) -> tuple[float, float] | None:
    if not isinstance(v, (list, tuple)) or len(v) != 2:
        probs.add(key, "must be a point [x, y]", v)
        return None
    x = _number(v[0], f"{key}[0]", probs)
    y = _number(v[1], f"{key}[1]", probs)
    return None if x is None or y is None else (x, y)


def _points(v: Any, key: str, probs: _Problems, min_len: int,
            what: str) -> NDArray[np.float64] | None:
    if not isinstance(v, (list, tuple)) or len(v) < min_len:
        probs.add(key, f"must be a list of at least {min_len} points [x, y] ({what})",
                  v if not isinstance(v, (list, tuple)) else f"{len(v)} point(s)")
        return None
    pts = [_point(p, f"{key}[{i}]", probs) for i, p in enumerate(v)]
    if any(p is None for p in pts):
        return None
    arr = np.array(pts, dtype=np.float64)
    return arr


def _params(v: Any, overrides: Any, base_dir: str | None, probs: _Problems) -> Any:
    """Resolve ``params`` (preset or ROS params file) and apply ``param_overrides``."""
    base = None
    if not isinstance(v, str) or not v:
        probs.add("params", f"must be a preset name ({' or '.join(core_params.PRESETS)}) "
                  "or a path to a ROS parameters YAML", v)
    elif v in core_params.PRESETS:
        base = core_params.PRESETS[v]
    else:
        base = _params_file(v, base_dir, probs)
    if base is None:
        return None
    if overrides is None:
        return base
    if not isinstance(overrides, Mapping):
        probs.add("param_overrides", "must be a mapping symbol -> value", overrides)
        return None
    good = {}
    known = {f.name for f in fields(base)}
    for k, val in overrides.items():
        if k not in known:
            probs.add(f"param_overrides.{k}", "unknown parameter symbol")
        elif _number(val, f"param_overrides.{k}", probs) is not None:
            good[k] = val
    if len(good) != len(overrides):
        return None
    try:
        return core_params.params_from_mapping(good, base=base)
    except (ValueError, TypeError) as e:
        probs.add("param_overrides", str(e))
        return None


def _params_file(v: str, base_dir: str | None, probs: _Problems) -> Any:
    p = Path(v)
    if not p.is_absolute() and base_dir is not None:
        p = Path(base_dir) / p
    if not p.is_file():
        probs.add("params", f"neither a preset ({', '.join(core_params.PRESETS)}) "
                  f"nor an existing file (looked for {p})", v)
        return None
    try:
        return core_params_of(read_params_file(p))
    except ParamsFileError as e:
        probs.add(f"params[{p.name}].{e.key}" if e.key else "params", e.rule)
    except (ValueError, TypeError) as e:
        probs.add(f"params[{p.name}]", str(e))
    return None


def _robots_list(v: list, probs: _Problems) -> list[RobotPose] | None:
    if not v:
        probs.add("robots", "must list at least one robot")
        return None
    out: list[RobotPose] | None = []
    for i, r in enumerate(v):
        key = f"robots[{i}]"
        m = _mapping(r, key, probs, ("name", "x", "y", "yaw"), ("x", "y", "yaw"))
        if m is None:
            out = None
            continue
        name = m.get("name", f"robot_{i + 1}")
        problem = robot_name_problem(name)
        if problem:
            probs.add(f"{key}.name", problem, name)
            out = None
        vals = [_number(m.get(k), f"{key}.{k}", probs) if k in m else None
                for k in ("x", "y", "yaw")]
        if any(x is None for x in vals) or out is None:
            out = None
            continue
        out.append(RobotPose(name, *vals))  # type: ignore[arg-type]
    if out is not None:
        seen: dict[str, int] = {}
        for i, r in enumerate(out):
            if r.name in seen:
                probs.add(f"robots[{i}].name", f"duplicates robots[{seen[r.name]}].name", r.name)
                out = None
                break
            seen[r.name] = i
    return out


def world_from_mapping(mapping: Any, *, base_dir: str | None = None,
                       source: str = "<mapping>") -> World:
    """Validate a parsed world mapping and build the :class:`World`. See :func:`load_world`."""
    probs = _Problems()
    if not isinstance(mapping, Mapping):
        got = "it is empty" if mapping is None else f"got a {type(mapping).__name__}"
        raise WorldError(source, [f"a world must be a mapping of the keys "
                                  f"{', '.join(TOP_LEVEL_KEYS)} ({got}; docs/WORLD_FILE.md)"])
    top = _mapping(mapping, "", probs, TOP_LEVEL_KEYS, REQUIRED_KEYS)
    if top is None:
        raise WorldError(source, probs)

    name = top.get("name")
    if "name" in top and (not isinstance(name, str) or not name.strip()):
        probs.add("name", "must be a non-empty string", name)

    params = None
    if "params" in top:
        params = _params(top["params"], top.get("param_overrides"), base_dir, probs)
    if params is not None:
        for viol in core_params.validate(params):
            if viol.severity == "error":
                probs.add("params", f"{viol.rule} ({viol.equation}): {viol.message}")

    path = None
    if "path" in top:
        path = _points(top["path"], "path", probs, MIN_PATH_POINTS, "the leader's polyline")
        if path is not None:
            for where, rule in path_problems(path):
                probs.add(f"path{where}", rule)
                path = None

    circles = np.zeros((0, 3))
    polygons: list[NDArray[np.float64]] = []
    spacing = DEFAULT_SPACING
    obs = top.get("obstacles", {}) or {}
    obs = _mapping(obs, "obstacles", probs, ("circles", "polygons", "spacing"))
    if obs is not None:
        circles, polygons, spacing = _obstacles(obs, probs)

    finish, regroup = None, False
    if "finish" in top:
        fin = _mapping(top["finish"], "finish", probs, ("arc_length", "regroup"),
                       ("arc_length",))
        if fin is not None and "regroup" in fin:
            if not isinstance(fin["regroup"], bool):
                probs.add("finish.regroup", "must be true or false", fin["regroup"])
            else:
                regroup = fin["regroup"]
        if fin is not None and "arc_length" in fin:
            finish = _number(fin["arc_length"], "finish.arc_length", probs, positive=True)
            if finish is not None and path is not None and finish > path_length(path) + 1e-9:
                probs.add("finish.arc_length", f"must be <= the path length "
                          f"{path_length(path):.6g} m", finish)
                finish = None

    max_steps = None
    if "max_steps" in top:
        max_steps = _integer(top["max_steps"], "max_steps", probs, minimum=1)

    n_rays, circles_mode = DEFAULT_N_RAYS, False
    if "sensing" in top:
        sen = _mapping(top["sensing"], "sensing", probs, ("n_rays", "circles"))
        if sen is not None:
            if "n_rays" in sen:
                n_rays = _integer(sen["n_rays"], "sensing.n_rays", probs, minimum=MIN_N_RAYS,
                                  maximum=MAX_N_RAYS) or n_rays
            if "circles" in sen:
                if not isinstance(sen["circles"], bool):
                    probs.add("sensing.circles", "must be true or false", sen["circles"])
                else:
                    circles_mode = sen["circles"]

    method, ext = _method(top, probs)

    robots: list[RobotPose] | None = None
    leader = None
    generate = None
    rv = top.get("robots")
    if "robots" in top:
        if isinstance(rv, Mapping):
            g = _mapping(rv, "robots", probs, ("generate",), ("generate",))
            gen = None if g is None or "generate" not in g else _mapping(
                g["generate"], "robots.generate", probs, ("count", "seed"), ("count", "seed"))
            if gen is not None and "count" in gen and "seed" in gen:
                count = _integer(gen["count"], "robots.generate.count", probs, minimum=1)
                seed = _integer(gen["seed"], "robots.generate.seed", probs, minimum=0)
                if count is not None and seed is not None:
                    generate = {"count": count, "seed": seed}
                    lname = f"robot_{count}"
                    if "leader" in top and top["leader"] != lname:
                        probs.add("leader", f"with robots.generate the leader is {lname}",
                                  top["leader"])
        elif isinstance(rv, list):
            robots = _robots_list(rv, probs)
            if "leader" not in top:
                probs.add("leader", "is required when robots are listed")
            elif robots is not None:
                names = [r.name for r in robots]
                if top["leader"] not in names:
                    probs.add("leader", f"must name one of the robots ({', '.join(names)})",
                              top["leader"])
                else:
                    leader = names.index(top["leader"])
        else:
            probs.add("robots", "must be a list of {name, x, y, yaw} or {generate: "
                      "{count, seed}}", rv)

    if probs:
        raise WorldError(source, probs)

    obstacles = make_obstacles(circles, polygons)
    if generate is not None:
        try:
            robots = [RobotPose(*r) for r in generate_group(
                generate["count"], generate["seed"], path, obstacles, params)]
        except ValueError as e:
            raise WorldError(source, [f"robots.generate: {e}"]) from None
        leader = generate["count"] - 1
    assert robots is not None and leader is not None and path is not None
    for problem in initial_state_problems([r.name for r in robots],
                                          np.array([[r.x, r.y] for r in robots], dtype=np.float64),
                                          obstacles, params, polygons=polygons):
        probs.add("robots", problem)
    if probs:
        raise WorldError(source, probs)

    warnings = tuple(f"{v.rule} ({v.equation}): {v.message}"
                     for v in core_params.validate(params) if v.severity != "error")
    fan = core_params.fan_size(params)
    if len(robots) > fan:
        warnings += (f"theorem1.fan (Remark 2, Lemma 2): {len(robots)} robots can hold a fan of "
                     f"{fan} T-bar triangles round one robot, which Remark 2's tolerances let "
                     f"close (Theorem 1 is then not guaranteed; at most {fan} robots keep it "
                     f"out of reach, docs/CONTROL_LAW.md 'Open problems' 1)",)
    return World(
        name=name, params=params, params_source=str(top["params"]), robots=tuple(robots),
        leader=leader, path=path, circles=circles, polygons=tuple(polygons), spacing=spacing,
        finish_arc_length=float(finish), max_steps=int(max_steps), n_rays=n_rays,
        circles_mode=circles_mode, generate=generate, method=method, ext=ext, regroup=regroup,
        warnings=warnings, source=source,
        raw=dict(top), base_dir=base_dir)


def _method(top: dict, probs: _Problems) -> tuple[str, int]:
    """``method`` (paper | extended) and ``extended_terms`` -> (method, core flags)."""
    from lf_nav.core.extended import METHODS, TERMS, method_flags
    method = top.get("method", "paper")
    terms = top.get("extended_terms")
    if method not in METHODS:
        probs.add("method", f"must be one of {', '.join(METHODS)}", method)
        return "paper", 0
    if terms is not None:
        if not isinstance(terms, list) or not terms or \
                any(not isinstance(t, str) or t not in TERMS for t in terms):
            probs.add("extended_terms", f"must be a non-empty list of {', '.join(TERMS)}",
                      terms)
            return method, 0
        if method != "extended":
            probs.add("extended_terms", "needs method: extended", terms)
            return method, 0
    return method, method_flags(method, terms)


def _obstacles(obs: dict, probs: _Problems):
    circles = np.zeros((0, 3))
    polygons: list[NDArray[np.float64]] = []
    spacing = DEFAULT_SPACING
    cv = obs.get("circles", []) or []
    if not isinstance(cv, list):
        probs.add("obstacles.circles", "must be a list of {x, y, r}", cv)
    else:
        rows = []
        for i, c in enumerate(cv):
            key = f"obstacles.circles[{i}]"
            m = _mapping(c, key, probs, ("x", "y", "r"), ("x", "y", "r"))
            if m is None or not all(k in m for k in ("x", "y", "r")):
                continue
            x = _number(m["x"], f"{key}.x", probs)
            y = _number(m["y"], f"{key}.y", probs)
            r = _number(m["r"], f"{key}.r", probs, positive=True)
            if None in (x, y, r):
                continue
            rows.append((x, y, r))
        circles = np.array(rows, dtype=np.float64).reshape(-1, 3)
    pv = obs.get("polygons", []) or []
    if not isinstance(pv, list):
        probs.add("obstacles.polygons", "must be a list of polygons [[x, y], ...]", pv)
    else:
        for i, poly in enumerate(pv):
            key = f"obstacles.polygons[{i}]"
            arr = _points(poly, key, probs, 3, "one polygon")
            if arr is None:
                continue
            area = 0.5 * abs(np.sum(arr[:, 0] * np.roll(arr[:, 1], -1)
                                    - np.roll(arr[:, 0], -1) * arr[:, 1]))
            edges = np.linalg.norm(arr - np.roll(arr, -1, axis=0), axis=1)
            crossing = self_intersection(arr)
            on_one_line = np.linalg.matrix_rank(arr - arr[0], tol=1e-9) < 2
            if np.any(edges <= ZERO_LENGTH):
                probs.add(key, "has a repeated vertex (zero-length edge)")
            elif on_one_line or (area <= 1e-12 and crossing is None):
                probs.add(key, "has zero area (all vertices on one line)")
            elif crossing is not None:
                i, j = crossing
                probs.add(key, f"is self-intersecting: edge {i} (vertex {i} to "
                          f"{(i + 1) % len(arr)}) meets edge {j} (vertex {j} to "
                          f"{(j + 1) % len(arr)});"
                          " a polygon's edges may meet only at shared vertices")
            else:
                polygons.append(arr)
    if "spacing" in obs:
        s = _number(obs["spacing"], "obstacles.spacing", probs, positive=True)
        spacing = s if s is not None else spacing
    return circles, polygons, spacing


__all__ = ["World", "RobotPose", "WorldError", "load_world", "world_from_mapping", "dump_world",
           "world_text"]
