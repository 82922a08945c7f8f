"""lf_nav.params_file: the one reader and writer of ROS 2 parameters files (pure)."""

import pytest

from lf_nav.core.params import PRESETS
from lf_nav.params_file import (ParamsFileError, core_params_of, node_parameter,
                                read_params_file, write_params_file)


def test_round_trip_and_core_params(tmp_path):
    path = tmp_path / "p.yaml"
    write_params_file({"simulator": {"world_file": "/w.yaml", "d_c": 0.35, "physics_rate": 50.0},
                       "/**/controller": {"d_c": 0.32, "role": "follower"}}, path)
    assert path.read_text().startswith("simulator:\n  ros__parameters: {world_file: /w.yaml")
    sections = read_params_file(path)
    assert list(sections) == ["simulator", "/**/controller"]
    assert node_parameter(sections, "simulator", "world_file") == "/w.yaml"
    assert node_parameter(sections, "mocap", "rate") is None
    p = core_params_of(sections)
    assert p.d_c == 0.32, "a later section overrides an earlier one"
    assert p.d_s == PRESETS["simulation"].d_s, "unset symbols keep the simulation preset"


@pytest.mark.parametrize("text, key, rule", [
    ("[1, 2]", "", "must map node names"),
    ("a: {b: 1}", "a", "ros__parameters"),
    ("a: [", "", "cannot read"),
])
def test_bad_files_name_the_place(tmp_path, text, key, rule):
    path = tmp_path / "p.yaml"
    path.write_text(text)
    with pytest.raises(ParamsFileError, match=rule) as err:
        read_params_file(path)
    assert err.value.key == key


def test_core_params_refuse_a_bad_value(tmp_path):
    with pytest.raises((ValueError, TypeError), match="d_s"):
        core_params_of({"n": {"d_s": "far"}})


def test_params_files_follow_the_world_files_yaml_rules(tmp_path):
    """One YAML reader for every input file (lf_nav.yaml_io): a duplicate key is refused with
    both lines, and 5e-1 is a number."""
    from lf_nav.params_file import ParamsFileError, read_params_file
    p = tmp_path / "p.yaml"
    p.write_text("/**:\n  ros__parameters:\n    T: 5e-1\n")
    assert read_params_file(p)["/**"]["T"] == 0.5
    p.write_text("/**:\n  ros__parameters:\n    T: 0.5\n    T: 1.0\n")
    with pytest.raises(ParamsFileError, match="given twice"):
        read_params_file(p)
