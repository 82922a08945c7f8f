"""The resolved world (lf_sim.model.world_description): a self-contained text of a world that
reads back as the same world; and the errors of a bad description."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import yaml

from lf_sim.model.world import WorldError, load_world, world_from_mapping
from lf_sim.model.world_description import (describe_world, resolved_mapping,
                                            world_from_description)

ROOT = Path(__file__).resolve().parents[1]


def assert_same_world(a, b):
    assert a.name == b.name and a.names == b.names and a.leader == b.leader
    assert a.params == b.params
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.yaws, b.yaws)
    np.testing.assert_array_equal(a.path, b.path)
    np.testing.assert_array_equal(a.circles, b.circles)
    assert len(a.polygons) == len(b.polygons)
    for p, q in zip(a.polygons, b.polygons):
        np.testing.assert_array_equal(p, q)
    for key in ("spacing", "finish_arc_length", "max_steps", "n_rays", "circles_mode",
                "warnings"):
        assert getattr(a, key) == getattr(b, key), key


@pytest.mark.parametrize("name", ["short_corridor.yaml", "sec6_l_corridor.yaml"])
def test_a_world_file_reads_back_from_its_description(name):
    world = load_world(ROOT / "worlds" / name)
    text = describe_world(world)
    again = world_from_description(text)
    assert_same_world(world, again)
    mapping = yaml.safe_load(text)
    assert mapping["params"] == world.params_source
    assert set(mapping["param_overrides"]) == {f.name for f in dataclasses.fields(world.params)}
    assert all(type(v) is float for v in mapping["param_overrides"].values())
    assert again.source == "<world_description>"


def test_a_params_file_and_a_generated_group_are_resolved(tmp_path):
    (tmp_path / "cfg").mkdir()
    (tmp_path / "cfg" / "p.yaml").write_text("/**:\n  ros__parameters:\n    d_c: 0.35\n")
    w = world_from_mapping({"name": "g", "params": "cfg/p.yaml", "robots": {
        "generate": {"count": 4, "seed": 3}}, "path": [[0.0, 0.0], [10.0, 0.0]],
        "finish": {"arc_length": 9.0}, "max_steps": 50}, base_dir=str(tmp_path))
    mapping = resolved_mapping(w)
    assert mapping["params"] == "simulation" and mapping["param_overrides"]["d_c"] == 0.35
    assert [r["name"] for r in mapping["robots"]] == w.names and mapping["leader"] == "robot_4"
    assert list(mapping) == ["name", "params", "param_overrides", "robots", "leader", "path",
                             "finish", "max_steps"]
    again = world_from_description(describe_world(w))
    assert_same_world(w, again)
    assert again.generate is None


def test_the_run_parameters_replace_the_world_ones():
    world = load_world(ROOT / "worlds" / "short_corridor.yaml")
    run = dataclasses.replace(world.params, T=0.5)
    again = world_from_description(describe_world(world, run))
    assert again.params == run and again.params != world.params


@pytest.mark.parametrize("text, match", [
    ("name: [unclosed", "not valid YAML"),
    ("just a string", "must be a mapping"),
    ("name: x\nparams: cfg/p.yaml\n", r"params: must be a preset name .* absolute path"),
])
def test_bad_descriptions_name_the_rule(text, match):
    with pytest.raises(WorldError, match=match) as e:
        world_from_description(text)
    assert "<world_description>" in str(e.value)


def test_a_broken_field_of_a_description_names_its_key():
    world = load_world(ROOT / "worlds" / "short_corridor.yaml")
    mapping = resolved_mapping(world)
    mapping["param_overrides"]["d_c"] = "wide"
    with pytest.raises(WorldError, match=r"param_overrides\.d_c: must be a number"):
        world_from_description(yaml.safe_dump(mapping))
