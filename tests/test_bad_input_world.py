"""The bad-input corpus of world files (issue #14): each bad file is one clean refusal.

Every case writes a world file (the short corridor with one thing broken), runs
``experiment run --world FILE --out DIR`` in process and checks with `bad_input.assert_refused`:
exit status 2, no traceback, the message names the key and the rule, and DIR is not written.
Then the rules a world file shares with the nodes' ROS parameters are checked to be one rule set:
the sensor refuses ``n_rays:=2`` and the leader controller a one-point ``path`` as a world does.
"""

from __future__ import annotations

import subprocess

import pytest

from bad_input import REPO, assert_refused
from lf_sim import experiment
from lf_sim.model.world import WorldError, load_world, parse_world_yaml
from lf_sim.model.world_description import world_from_description

BASE = (REPO / "worlds" / "short_corridor.yaml").read_text()
ROBOTS = """robots:
  - {name: robot_1, x: -0.6, y: 0.1, yaw: 0.5}
  - {name: robot_2, x: -1.2, y: -0.1, yaw: -2.0}
  - {name: robot_3, x: 0.0, y: 0.0, yaw: 0.0}
"""
POLYGONS = """  polygons:
    - [[0.5, 0.3], [2.0, 0.3], [2.0, 0.8], [0.5, 0.8]]
    - [[0.5, -0.3], [2.0, -0.3], [2.0, -0.8], [0.5, -0.8]]
"""
assert ROBOTS in BASE and POLYGONS in BASE, "the corpus edits worlds/short_corridor.yaml"


def edit(old: str, new: str) -> str:
    """The base world with ``old`` replaced by ``new`` (``old`` must be in it)."""
    assert old in BASE, old
    return BASE.replace(old, new, 1)


def extra_polygon(points: str) -> str:
    return edit(POLYGONS, POLYGONS + f"    - {points}\n")


def circles(text: str) -> str:
    return edit("obstacles:\n", f"obstacles:\n  circles: {text}\n")


# (id, file text or bytes, words the message must name)
CASES: list[tuple[str, str | bytes, tuple[str, ...]]] = [
    # the YAML itself
    ("dup-top-key", edit("max_steps: 3000", "max_steps: 3000\nmax_steps: 10"),
     ("'max_steps'", "twice", "line 18", "line 19")),
    ("dup-nested-key", edit("finish: {arc_length: 2.6}", "finish:\n  arc_length: 2.6\n"
                            "  arc_length: 1.0"), ("'arc_length'", "twice")),
    ("dup-key-in-robot", edit("{name: robot_1, x: -0.6,", "{name: robot_1, x: -0.6, x: 3,"),
     ("'x'", "twice", "line 7")),
    ("dup-key-in-sensing", edit("sensing: {n_rays: 360,", "sensing: {n_rays: 360, n_rays: 8,"),
     ("'n_rays'", "twice")),
    ("dup-key-in-circle", circles("[{x: 5.0, y: 2.0, r: 0.2, r: 0.3}]"), ("'r'", "twice")),
    ("dup-obstacles", BASE + "obstacles: {}\n", ("'obstacles'", "twice")),
    ("binary-file", b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\xff\xfe", ("not a text file",
                                                                   "utf-8", "0x89")),
    ("latin1-file", ("# caf\xe9\n" + BASE).encode("latin-1"), ("not a text file", "0xe9")),
    ("nul-bytes", "name: a\x00b\n", ("not valid yaml",)),
    ("empty-file", "", ("must be a mapping", "empty")),
    ("comment-only", "# nothing here\n", ("must be a mapping", "empty")),
    ("top-level-list", "- name: a\n- name: b\n", ("must be a mapping", "list")),
    ("top-level-scalar", "just a string\n", ("must be a mapping", "str")),
    ("yaml-syntax", edit("path: [[0.0, 0.0], [8.0, 0.0]]", "path: [[0.0, 0.0], [8.0, 0.0]"),
     ("not valid yaml", "line")),
    ("yaml-tab-indent", edit("finish: {arc_length: 2.6}", "finish:\n\tarc_length: 2.6"),
     ("not valid yaml",)),
    # obstacles that contain or touch a robot
    ("circle-contains-robot", circles("[{x: 0.0, y: 0.0, r: 0.2}]"),
     ("robot_3", "inside obstacles.circles[0]")),
    ("circle-touches-robot", circles("[{x: -0.6, y: 0.2, r: 0.05}]"),
     ("robot_1", "obstacles.circles[0]", "closer than d_o")),
    ("circle-contains-all", circles("[{x: 0.0, y: 0.0, r: 50}]"),
     ("robot_1", "robot_2", "robot_3", "inside obstacles.circles[0]")),
    ("polygon-contains-robots", extra_polygon("[[-5, -5], [5, -5], [5, 5], [-5, 5]]"),
     ("robot_2", "inside obstacles.polygons[2]")),
    ("polygon-touches-robot", extra_polygon("[[-1.5, -0.15], [-0.9, -0.15], [-0.9, -0.5], "
                                            "[-1.5, -0.5]]"),
     ("robot_2", "obstacles.polygons[2]", "closer than d_o")),
    ("polygon-vertex-at-robot", extra_polygon("[[0.0, 0.0], [0.5, -0.2], [0.5, 0.2]]"),
     ("robot_3", "obstacles.polygons[2]")),
    # polygons
    ("polygon-bowtie", extra_polygon("[[5, 1], [7, 2], [7, 1], [5, 3]]"),
     ("obstacles.polygons[2]", "self-intersecting", "edge 0", "edge 2")),
    ("polygon-symmetric-bowtie", extra_polygon("[[5, 1], [6, 2], [6, 1], [5, 2]]"),
     ("obstacles.polygons[2]", "self-intersecting")),
    ("polygon-spike", extra_polygon("[[5, 1], [7, 1], [6, 1], [6, 2]]"),
     ("obstacles.polygons[2]", "self-intersecting")),
    ("polygon-figure-eight", extra_polygon("[[5, 1], [6, 1], [6, 2], [7, 2], [7, 3], [5.5, 3], "
                                           "[5.5, 0]]"),
     ("obstacles.polygons[2]", "self-intersecting")),
    ("polygon-two-points", extra_polygon("[[5, 1], [6, 1]]"),
     ("obstacles.polygons[2]", "at least 3 points")),
    ("polygon-collinear", extra_polygon("[[5, 1], [6, 1], [7, 1]]"),
     ("obstacles.polygons[2]", "zero area")),
    ("polygon-repeated-vertex", extra_polygon("[[5, 1], [6, 1], [6, 1], [6, 2]]"),
     ("obstacles.polygons[2]", "repeated vertex")),
    # the path (the leader controller's rules too)
    ("path-one-point", edit("path: [[0.0, 0.0], [8.0, 0.0]]", "path: [[0.0, 0.0]]"),
     ("path", "at least 2 points")),
    ("path-repeated-point", edit("path: [[0.0, 0.0], [8.0, 0.0]]",
                                 "path: [[0.0, 0.0], [8.0, 0.0], [8.0, 0.0]]"),
     ("path[2]", "zero-length")),
    ("path-nan", edit("path: [[0.0, 0.0], [8.0, 0.0]]", "path: [[0.0, 0.0], [.nan, 0.0]]"),
     ("path[1][0]", "finite")),
    ("path-string", edit("path: [[0.0, 0.0], [8.0, 0.0]]", "path: [[0.0, 0.0], [east, 0.0]]"),
     ("path[1][0]", "must be a number")),
    # sensing (the sensor node's rules too)
    ("n-rays-2", edit("n_rays: 360", "n_rays: 2"), ("sensing.n_rays", ">= 4")),
    ("n-rays-float", edit("n_rays: 360", "n_rays: 3.6e2"), ("sensing.n_rays", "integer")),
    ("n-rays-huge", edit("n_rays: 360", "n_rays: 2000000"), ("sensing.n_rays", "<= 1000000")),
    ("circles-not-bool", edit("circles: false", "circles: maybe"),
     ("sensing.circles", "true or false")),
    # numbers and required keys
    ("max-steps-0", edit("max_steps: 3000", "max_steps: 0"), ("max_steps", ">= 1")),
    ("max-steps-float", edit("max_steps: 3000", "max_steps: 3e3"), ("max_steps", "integer")),
    ("arc-length-negative", edit("arc_length: 2.6", "arc_length: -2.6e0"),
     ("finish.arc_length", "> 0")),
    ("arc-length-past-path", edit("arc_length: 2.6", "arc_length: 1e2"),
     ("finish.arc_length", "path length")),
    ("circle-radius-negative", circles("[{x: 5.0, y: 2.0, r: -1e-1}]"),
     ("obstacles.circles[0].r", "> 0")),
    ("yaw-string", edit("yaw: 0.5}", "yaw: north}"), ("robots[0].yaw", "must be a number")),
    ("yaw-inf", edit("yaw: 0.5}", "yaw: .inf}"), ("robots[0].yaw", "finite")),
    ("missing-path", edit("path: [[0.0, 0.0], [8.0, 0.0]]", ""), ("path", "is required")),
    ("unknown-key", BASE + "colour: blue\n", ("colour", "unknown key")),
    ("robots-duplicate-name", edit("{name: robot_2,", "{name: robot_1,"),
     ("robots[1].name", "duplicates")),
    ("robots-too-close", edit("x: -1.2, y: -0.1", "x: -0.6, y: 0.15"), ("closer than d_c",)),
    ("leader-unknown", edit("leader: robot_3", "leader: robot_9"), ("leader", "robot_9")),
    ("generate-count-0", edit(ROBOTS, "robots: {generate: {count: 0, seed: 1}}\n")
     .replace("leader: robot_3\n", ""), ("robots.generate.count", ">= 1")),
    ("params-unknown-preset", edit("params: simulation", "params: fastest"),
     ("params", "fastest")),
    ("param-override-unknown", edit("params: simulation", "params: simulation\n"
                                    "param_overrides: {warp: 1.0}"),
     ("param_overrides.warp", "unknown parameter symbol")),
    ("method-unknown", BASE + "method: fancy\n", ("method", "paper", "extended")),
    ("terms-without-extended", BASE + "extended_terms: [slide]\n",
     ("extended_terms", "needs method: extended")),
    ("regroup-not-bool", edit("finish: {arc_length: 2.6}",
                              "finish: {arc_length: 2.6, regroup: yes please}"),
     ("finish.regroup", "true or false")),
    # names: ASCII only (rcl refuses the rest at run time), the rule of lf_nav.rules
    ("robot-name-non-ascii", edit("{name: robot_1,", "{name: r\u00f6bot_\u00fc,")
     .replace("leader: robot_3", "leader: robot_3"), ("robots[0].name", "ascii only",
                                                     "[A-Za-z][A-Za-z0-9_]*")),
    ("robot-name-digit-first", edit("{name: robot_1,", "{name: 1robot,"),
     ("robots[0].name", "[A-Za-z][A-Za-z0-9_]*")),
    ("robot-name-underscore-first", edit("{name: robot_1,", "{name: _robot,"),
     ("robots[0].name", "[A-Za-z][A-Za-z0-9_]*")),
    # a YAML alias bomb (8 levels of 9 aliases: 43 million strings): the echo is capped
    ("name-alias-bomb", edit("name: short_corridor\n", "name: [" + ", ".join(
        f"&l{k} [{', '.join([f'*l{k - 1}' if k else 'lol'] * 9)}]" for k in range(8)) + "]\n"),
     ("name", "...")),
]


def _run(argv: list[str], capsys) -> subprocess.CompletedProcess:
    code = experiment.main(argv)
    out, err = capsys.readouterr()
    return subprocess.CompletedProcess(argv, code, out, err)


@pytest.mark.parametrize("text,names", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_world_is_refused(text, names, tmp_path, capsys):
    world = tmp_path / "w.yaml"
    (world.write_bytes if isinstance(text, bytes) else world.write_text)(text)
    out = tmp_path / "out"
    result = _run(["run", "--world", str(world), "--out", str(out), "--quiet"], capsys)
    assert_refused(result, ("experiment: error", str(world), *names), not_written=[out])


def test_the_base_world_is_accepted():
    """The corpus breaks one thing each: the unbroken world loads."""
    assert parse_world_yaml(BASE, "base")["name"] == "short_corridor"
    assert load_world(REPO / "worlds" / "short_corridor.yaml").name == "short_corridor"


@pytest.mark.parametrize("folder_or_missing", ["folder", "missing"])
def test_world_path_that_is_no_file(folder_or_missing, tmp_path, capsys):
    world = tmp_path / "w.yaml"
    if folder_or_missing == "folder":
        world.mkdir()
    result = _run(["run", "--world", str(world), "--out", str(tmp_path / "out")], capsys)
    assert_refused(result, ("--world", "folder" if folder_or_missing == "folder"
                            else "does not exist"), not_written=[tmp_path / "out"])
    with pytest.raises(WorldError, match="cannot read"):
        load_world(world)


@pytest.mark.parametrize("text,value", [
    ("5e-1", 0.5), ("1e3", 1000.0), (".5", 0.5), ("+1.0E-2", 0.01), ("-2.5e+1", -25.0),
    ("1.", 1.0), ("3", 3), ("1_000", 1000), ("0.25", 0.25),
])
def test_numbers_in_every_yaml_float_notation(text, value):
    got = parse_world_yaml(f"v: {text}\n", "t")["v"]
    assert got == value and type(got) is type(value), (text, got)


def test_float_notation_in_a_world_is_a_number(tmp_path):
    world = tmp_path / "w.yaml"
    world.write_text(edit("x: -0.6, y: 0.1, yaw: 0.5", "x: -6e-1, y: 1E-1, yaw: +.5")
                     .replace("arc_length: 2.6", "arc_length: 2.6e0"))
    w = load_world(world)
    assert (w.robots[0].x, w.robots[0].y, w.robots[0].yaw) == (-0.6, 0.1, 0.5)
    assert w.finish_arc_length == 2.6


def test_strings_that_look_almost_like_numbers_stay_strings():
    m = parse_world_yaml("a: 1e\nb: e3\nc: 1.2.3\nd: '5e-1'\n", "t")
    assert m == {"a": "1e", "b": "e3", "c": "1.2.3", "d": "5e-1"}


def test_world_description_refuses_a_duplicate_key_too():
    text = edit("max_steps: 3000", "max_steps: 3000\nmax_steps: 10")
    with pytest.raises(WorldError, match="'max_steps' is given twice"):
        world_from_description(text)


def test_a_merge_key_is_not_a_duplicate():
    m = parse_world_yaml("base: &b {x: 1, y: 2}\nother:\n  <<: *b\n  y: 3\n", "t")
    assert m["other"] == {"x": 1, "y": 3}


# ------------------------------------------------------------ one rule set: world and nodes

def test_sensor_n_rays_rule_is_the_world_rule():
    from lf_nav.param_table import spec_problem
    from lf_nav.rules import MIN_N_RAYS
    from lf_sim.config import SENSOR_PARAMETERS
    spec = next(s for s in SENSOR_PARAMETERS if s.name == "n_rays")
    for n in (MIN_N_RAYS - 2, MIN_N_RAYS - 1, MIN_N_RAYS, 360):
        node = spec_problem(spec, n)
        try:
            world_from_description(edit("n_rays: 360", f"n_rays: {n}"))
            world = None
        except WorldError as e:
            world = str(e)
        assert (node is None) == (world is None), (n, node, world)
        if node:
            assert node in world, (node, world)


@pytest.mark.parametrize("flat,where", [
    ([0.0, 0.0], ""), ([1.0, 2.0, 1.0, 2.0], "[1]"), ([0.0, 0.0, float("nan"), 1.0], "[1]"),
])
def test_leader_path_rule_is_the_world_rule(flat, where):
    from lf_nav.config import leader_path
    from lf_nav.rules import path_problems
    import numpy as np
    path, problem = leader_path(flat)
    assert path is None and f"parameter 'path'{where}" in problem
    rules = path_problems(np.asarray(flat).reshape(-1, 2))
    assert rules and rules[0][1] in problem
    points = ", ".join(f"[{x}, {y}]" for x, y in np.asarray(flat).reshape(-1, 2))
    text = edit("path: [[0.0, 0.0], [8.0, 0.0]]", f"path: [{points}]".replace("nan", ".nan"))
    with pytest.raises(WorldError) as e:
        world_from_description(text)
    assert "path" in str(e.value)


rclpy = pytest.importorskip("rclpy")


def test_sensor_node_refuses_n_rays_2_like_a_world(ros_context, tmp_path):
    from rclpy.parameter import Parameter
    from lf_nav.ros_toolkit import NodeConfigError
    from lf_sim.nodes.sensor import Sensor
    world = tmp_path / "w.yaml"
    world.write_text(BASE)
    with pytest.raises(NodeConfigError, match="n_rays"):
        Sensor(context=ros_context, parameter_overrides=[
            Parameter("world_file", value=str(world)), Parameter("n_rays", value=2)])


@pytest.mark.parametrize("path", [[0.0, 0.0], [0.0, 0.0, 0.0, 0.0]], ids=["one-point", "repeat"])
def test_controller_refuses_a_path_a_world_refuses(ros_context, path):
    from rclpy.parameter import Parameter
    from lf_nav.core.params import ParameterError
    from lf_nav.nodes.controller import Controller
    with pytest.raises(ParameterError, match="path"):
        Controller(context=ros_context, namespace="/robot_1", parameter_overrides=[
            Parameter("role", value="leader"), Parameter("path", value=path)])


def test_corpus_size():
    assert len(CASES) >= 45
    assert len({c[0] for c in CASES}) == len(CASES)
    assert all(isinstance(c[1], (str, bytes)) for c in CASES)


def test_every_echoed_value_is_capped():
    """`lf_nav.rules.echo`, the one writer of ``(got ...)``: repr up to 200 characters, then
    ``...``; a huge shared structure (an alias bomb) is never written whole."""
    from lf_nav.rules import ECHO_MAX, echo
    for value in ([1.0, 2.0], (1,), {"a": [1, (2,)]}, "robot_1", -3):
        assert echo(value) == repr(value)
    level = ["lol"] * 9
    for _ in range(8):
        level = [level] * 9
    for value, start in (("x" * 10**6, "'xxx"), (level, "[[[[[[[[['lol', "),
                         ({"k": level}, "{'k': [[[[")):
        text = echo(value)
        assert len(text) == ECHO_MAX and text.endswith("...") and text.startswith(start), text
