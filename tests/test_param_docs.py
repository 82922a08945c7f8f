"""The parameter tables: docs agree with them, nodes declare exactly them, the toolkit's rules."""

import math
from pathlib import Path

import pytest

from lf_nav.config import CONTROLLER_PARAMETERS, ControllerConfig, validate
from lf_nav.core.params import PARAMETER_TABLE, ParameterError
from lf_nav.param_table import (REQUIRED, NodeConfigError, Spec, config_class, doc_blocks,
                                markdown_table, update_docs)
from lf_sim.config import (MOCAP_PARAMETERS, RECORDER_PARAMETERS, SENSOR_PARAMETERS,
                           SIMULATOR_PARAMETERS, MocapConfig, SensorConfig, SimulatorConfig,
                           validate_mocap)
from lf_sim.param_docs import doc_tables

ROOT = Path(__file__).resolve().parents[1]
DOCS = {"core": "CONTROLLER.md", "controller": "CONTROLLER.md", "simulator": "ROS_STACK.md",
        "mocap": "ROS_STACK.md", "sensor": "ROS_STACK.md", "recorder": "BAGS.md"}


@pytest.mark.parametrize("key", sorted(DOCS))
def test_doc_table_is_the_generated_one(key):
    blocks = doc_blocks((ROOT / "docs" / DOCS[key]).read_text())
    assert key in blocks, f"docs/{DOCS[key]} has no <!-- params:{key} --> block"
    assert blocks[key] == doc_tables()[key], (
        f"docs/{DOCS[key]} table {key!r} disagrees with the code: run "
        f"python -m lf_sim.param_docs docs/{DOCS[key]}")


def test_update_docs_replaces_only_the_blocks():
    text = "a\n<!-- params:x -->\nold\n<!-- /params -->\nb\n<!-- params:y -->\n<!-- /params -->\n"
    out = update_docs(text, {"x": "X", "y": "Y"})
    assert out == "a\n<!-- params:x -->\nX\n<!-- /params -->\nb\n<!-- params:y -->\nY\n" \
                  "<!-- /params -->\n"
    assert doc_blocks(out) == {"x": "X", "y": "Y"}


@pytest.mark.parametrize("cls, table", [(ControllerConfig, CONTROLLER_PARAMETERS),
                                        (SimulatorConfig, SIMULATOR_PARAMETERS),
                                        (MocapConfig, MOCAP_PARAMETERS),
                                        (SensorConfig, SENSOR_PARAMETERS)])
def test_config_fields_are_the_table(cls, table):
    names = [s.name for s in table]
    assert len(set(names)) == len(names), "a parameter twice in one table"
    assert [f for f in cls.__dataclass_fields__] == names
    assert not set(names) & {p.name for p in PARAMETER_TABLE}, "core names are declared apart"
    with pytest.raises(AttributeError):
        cls(**{s.name: s.default for s in table}).lockstep = True      # frozen
    for s in table:
        assert s.description and s.read_only, s.name
        if s.min is not None and s.default is not REQUIRED:
            assert s.min <= s.default <= s.max, f"{s.name}: default outside its range"


def test_shared_rows_are_one_definition():
    from lf_nav.drive import KOBUKI
    for name in ("v_max", "w_max", "a_max", "alpha_max"):
        rows = {(s.default, s.min, s.max) for t in (CONTROLLER_PARAMETERS, SIMULATOR_PARAMETERS)
                for s in t if s.name == name}
        assert rows == {(getattr(KOBUKI, name), 1e-6, math.inf)}, name
    assert all(any(s.name == "lockstep" for s in t) for t in (
        CONTROLLER_PARAMETERS, SIMULATOR_PARAMETERS, MOCAP_PARAMETERS, SENSOR_PARAMETERS))


def test_markdown_table_formats():
    table = (Spec("a", "double", math.pi, "x | y", "m", 0.0, math.inf),
             Spec("b", "string", REQUIRED, "req"), Spec("c", "numbers", None, "list"),
             Spec("d", "integer", 3, "n", "", 1, 10, doc_default="world `k`"))
    lines = markdown_table(table).splitlines()
    assert lines[2] == "| `a` | double | pi | [0, inf] | m | x \\| y |"
    assert lines[3] == "| `b` | string | required | - | - | req |"
    assert lines[4] == "| `c` | numbers | (unset) | - | - | list |"
    assert lines[5] == "| `d` | integer | world `k` | [1, 10] | - | n |"


def test_spec_rejects_a_range_on_a_string():
    with pytest.raises(ValueError, match="range"):
        Spec("s", "string", "", "text", min=0.0)
    with pytest.raises(ValueError, match="type"):
        Spec("s", "float", 0.0, "text")


def test_controller_validate_names_every_problem():
    base = {s.name: s.default for s in CONTROLLER_PARAMETERS}
    assert validate(ControllerConfig(**base)) == []
    bad = validate(ControllerConfig(**{**base, "role": "boss", "preset": "x"}))
    assert len(bad) == 2 and "'role'" in bad[1] and "'preset'" in bad[0]
    leader = validate(ControllerConfig(**{**base, "role": "leader", "path": (0.0, 1.0, 2.0)}))
    assert len(leader) == 1 and "'path'" in leader[0]
    assert validate(ControllerConfig(**{**base, "role": "leader", "path": (0, 1, 2.5, 3)})) == []
    assert validate(ControllerConfig(**{**base, "role": "leader",
                                        "path": (0.0, math.nan)}))


def test_mocap_validate():
    base = {s.name: s.default for s in MOCAP_PARAMETERS}
    assert validate_mocap(MocapConfig(**{**base, "lockstep": True})) == []
    bad = validate_mocap(MocapConfig(**{**base, "lockstep": True, "latency": 0.1,
                                        "dropout": 0.2}))
    assert len(bad) == 2 and "'latency'" in bad[0] and "'dropout'" in bad[1]


def test_node_config_error_is_the_core_error():
    assert issubclass(NodeConfigError, ParameterError) and issubclass(NodeConfigError,
                                                                       ValueError)


# ------------------------------------------------------------------ the ROS side
rclpy = pytest.importorskip("rclpy")
from rclpy.parameter import Parameter  # noqa: E402

from lf_nav.ros_toolkit import declare_all, declare_core  # noqa: E402

TOY = (Spec("need", "string", REQUIRED, "required text"),
       Spec("rate", "double", 2.0, "a rate", "Hz", 1.0, 5.0),
       Spec("count", "integer", 3, "a count", "", 0, 10),
       Spec("flag", "bool", False, "a switch"),
       Spec("points", "numbers", None, "numbers", "m"))
Toy = config_class("Toy", TOY)


def _node(ctx, **overrides):
    return rclpy.create_node("toy", context=ctx, parameter_overrides=[
        Parameter(k, value=v) for k, v in overrides.items()])


def test_declare_all_reads_the_table_into_its_config(ros_context):
    node = _node(ros_context, need="x", points=[1, 2])
    try:
        cfg = declare_all(node, Toy, defaults={"count": 7})
        assert cfg == Toy(need="x", rate=2.0, count=7, flag=False, points=(1, 2))
        desc = node.describe_parameter("rate")
        assert desc.read_only and desc.description == "a rate [Hz]"
        r = desc.floating_point_range[0]
        assert (r.from_value, r.to_value) == (1.0, 5.0)
        r = node.describe_parameter("count").integer_range[0]
        assert (r.from_value, r.to_value) == (0, 10)
        assert node.describe_parameter("points").dynamic_typing
        assert declare_all(node, Toy) == cfg, "declared parameters are read, not redeclared"
    finally:
        node.destroy_node()


@pytest.mark.parametrize("overrides, match", [({}, "'need' is required"),
                                              ({"need": "x", "rate": 9.0}, "'rate'.*range"),
                                              ({"need": "x", "count": 11}, "'count'.*range"),
                                              ({"need": "x", "rate": 2}, "'rate'.*type")])
def test_declare_all_refuses(ros_context, overrides, match):
    node = _node(ros_context, **overrides)
    try:
        with pytest.raises(NodeConfigError, match=match):
            declare_all(node, Toy)
    finally:
        node.destroy_node()


def test_declare_core_checks_once(ros_context):
    from lf_nav.core.params import PRESETS
    node = _node(ros_context, d_c=5.0)
    try:
        with pytest.raises(NodeConfigError, match="d_c"):
            declare_core(node, PRESETS["experiment"])
    finally:
        node.destroy_node()
    node = _node(ros_context, u_max=0.03)
    try:
        p = declare_core(node, PRESETS["experiment"])
        assert p.u_max == 0.03 and p.d_c == PRESETS["experiment"].d_c
        assert set(node._parameters) >= {s.name for s in PARAMETER_TABLE}
    finally:
        node.destroy_node()


def test_each_node_declares_its_table_and_the_core(ros_context, tmp_path):
    from lf_nav.nodes.controller import Controller
    from lf_sim.model.world import dump_world, load_world
    from lf_sim.model.world_description import describe_world
    from lf_sim.nodes.mocap import Mocap
    from lf_sim.nodes.recorder import Recorder
    from lf_sim.nodes.sensor import Sensor
    from lf_sim.nodes.simulator import Simulator
    world = tmp_path / "w.yaml"
    dump_world({"name": "t", "params": "simulation",
                "robots": [{"name": "robot_1", "x": 0.0, "y": 0.0, "yaw": 0.0}],
                "leader": "robot_1",
                "path": [[0.0, 0.0], [5.0, 0.0]], "finish": {"arc_length": 4.0},
                "max_steps": 10}, world)
    core = {s.name for s in PARAMETER_TABLE}
    own = {"use_sim_time", "start_type_description_service"}
    text = describe_world(load_world(world))
    for cls, table, has_core in ((Simulator, SIMULATOR_PARAMETERS, True),
                                 (Mocap, MOCAP_PARAMETERS, False),
                                 (Sensor, SENSOR_PARAMETERS, True),
                                 (Controller, CONTROLLER_PARAMETERS, True),
                                 (Recorder, RECORDER_PARAMETERS, True)):
        kwargs = {"namespace": "robot_1"} if cls is Controller else {}
        args = (str(tmp_path / "bag"),) if cls is Recorder else ()
        node = cls(*args, context=ros_context, parameter_overrides=[
            Parameter("world_description", value=text)] if cls is not Controller else [],
            **kwargs)
        try:
            want = {s.name for s in table} | (core if has_core else set()) | own
            assert set(node._parameters) == want, cls.__name__
            for s in table:
                assert node.describe_parameter(s.name).read_only, (cls.__name__, s.name)
        finally:
            node.destroy_node()


def test_the_run_params_file_fits_the_tables(tmp_path):
    """Every value the spawn script writes for a node is a row of that node's table (or of the
    control law's), of the row's type: the run's one params file and the nodes cannot drift."""
    from lf_sim.launch_tools import leader_arguments, node_parameters, resolve_world
    _, world = resolve_world(str(ROOT / "worlds" / "sec6_l_corridor.yaml"), None, str(tmp_path))
    mapping = node_parameters(world, lockstep=True, physics_rate=50.0,
                              real_time_factor=1.0, mocap_rate=None, run_dir=str(tmp_path))
    core = {s.name for s in PARAMETER_TABLE}
    kinds = {"double": float, "integer": int, "bool": bool, "string": str}
    for node, table in (("simulator", SIMULATOR_PARAMETERS), ("mocap", MOCAP_PARAMETERS),
                        ("sensor", SENSOR_PARAMETERS), ("/**/controller", CONTROLLER_PARAMETERS),
                        ("recorder", RECORDER_PARAMETERS)):
        rows = {s.name: s for s in table}
        values = mapping[node]["ros__parameters"]
        if node != "mocap":
            assert core <= set(values), f"{node}: every core parameter given, none defaulted"
        for name, value in values.items():
            if name in core:
                assert type(value) is float, (node, name)
            elif name != "use_sim_time":
                assert name in rows, f"{node}: {name!r} is not in its table"
                if rows[name].type in kinds:
                    assert type(value) is kinds[rows[name].type], (node, name, value)
    names = {s.name for s in CONTROLLER_PARAMETERS}
    args = leader_arguments(world)
    assert {a.split(":=")[0] for a in args[1::2]} <= names
