"""World files (lf_sim.model.world): loading, every validation rule, the random group."""

import copy
import math

import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose

from lf_sim.model.envgen import GENERATE_MARGIN
from lf_sim.model.obstacles import sample_polygon_boundary
from lf_sim.model.world import WorldError, load_world, world_from_mapping
from lf_nav.core.sensing import point_obstacle_distance, segment_obstacle_distance

GOOD = {
    "name": "tiny",
    "params": "simulation",
    "robots": [
        {"name": "a", "x": 0.0, "y": 0.0, "yaw": 0.0},
        {"name": "b", "x": -0.6, "y": 0.0, "yaw": 1.0},
        {"x": -1.2, "y": 0.1, "yaw": -1.0},
    ],
    "leader": "a",
    "path": [[0, 0], [3, 0]],
    "obstacles": {"circles": [{"x": 1.5, "y": 1.0, "r": 0.3}],
                  "polygons": [[[1, -1], [2, -1], [2, -0.5], [1, -0.5]]], "spacing": 0.1},
    "finish": {"arc_length": 2.5},
    "max_steps": 100,
    "sensing": {"n_rays": 90, "circles": False},
}


def mutate(path, value):
    """GOOD with the key at ``path`` (tuple) set to value, or deleted when value is DELETE."""
    m = copy.deepcopy(GOOD)
    node = m
    for k in path[:-1]:
        node = node[k]
    if value is DELETE:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return m


DELETE = object()


def test_good_world():
    w = world_from_mapping(copy.deepcopy(GOOD))
    assert w.names == ["a", "b", "robot_3"]
    assert w.leader == 0 and w.max_steps == 100 and w.n_rays == 90
    assert w.obstacles.segments.shape == (4, 2, 2)
    assert_allclose(w.obstacles.circles, [[1.5, 1.0, 0.3]])
    assert_allclose(w.positions[2], [-1.2, 0.1])


BAD = [
    (("name",), "", "name: must be a non-empty string"),
    (("name",), DELETE, "name: is required"),
    (("params",), "nonexistent_preset", "params: neither a preset"),
    (("params",), 3, "params: must be a preset name"),
    (("param_overrides",), {"d_q": 1.0}, "param_overrides.d_q: unknown parameter symbol"),
    (("param_overrides",), {"d_n": "far"}, "param_overrides.d_n: must be a number"),
    (("param_overrides",), [1, 2], "param_overrides: must be a mapping"),
    (("param_overrides",), {"d_del": 0.29}, "(20)"),
    (("robots",), [], "robots: must list at least one robot"),
    (("robots",), "three", "robots: must be a list"),
    (("robots", 0, "x"), "zero", "robots[0].x: must be a number"),
    (("robots", 1, "yaw"), float("nan"), "robots[1].yaw: must be finite"),
    (("robots", 1, "y"), DELETE, "robots[1].y: is required"),
    (("robots", 1, "z"), 1.0, "robots[1].z: unknown key"),
    (("robots", 1, "name"), "a", "robots[1].name: duplicates robots[0].name"),
    (("robots", 1, "name"), "1bad-name", "robots[1].name: must be a ROS-namespace-safe name"),
    (("robots", 1), [0, 0, 0], "robots[1]: must be a mapping"),
    (("robots",), {"generate": {"count": 0, "seed": 1}}, "robots.generate.count: must be >= 1"),
    (("robots",), {"generate": {"count": 3, "seed": -1}}, "robots.generate.seed: must be >= 0"),
    (("robots",), {"generate": {"count": 3}}, "robots.generate.seed: is required"),
    (("robots",), {"generate": {"count": 3, "seed": 1, "x": 1}}, "robots.generate.x: unknown"),
    (("robots",), {"spawn": {}}, "robots.spawn: unknown key"),
    (("leader",), "zed", "leader: must name one of the robots"),
    (("leader",), DELETE, "leader: is required when robots are listed"),
    (("path",), [[0, 0]], "path: must be a list of at least 2 points"),
    (("path",), [[0, 0], [1]], "path[1]: must be a point [x, y]"),
    (("path",), [[0, 0], [1, "y"]], "path[1][1]: must be a number"),
    (("path",), [[0, 0], [0, 0], [1, 0]], "path[1]: repeats the previous point"),
    (("obstacles",), [1], "obstacles: must be a mapping"),
    (("obstacles", "boxes"), [], "obstacles.boxes: unknown key"),
    (("obstacles", "circles", 0, "r"), 0.0, "obstacles.circles[0].r: must be > 0"),
    (("obstacles", "circles", 0, "x"), DELETE, "obstacles.circles[0].x: is required"),
    (("obstacles", "circles"), {"x": 1}, "obstacles.circles: must be a list"),
    (("obstacles", "polygons", 0), [[0, 0], [1, 0]], "obstacles.polygons[0]: must be a list of "
                                                     "at least 3"),
    (("obstacles", "polygons", 0), [[5, 5], [6, 6], [7, 7]], "obstacles.polygons[0]: has zero"),
    (("obstacles", "polygons", 0), [[5, 5], [5, 5], [6, 7]], "obstacles.polygons[0]: has a "
                                                             "repeated vertex"),
    (("obstacles", "spacing"), -0.1, "obstacles.spacing: must be > 0"),
    (("finish",), 2.0, "finish: must be a mapping"),
    (("finish", "arc_length"), 0, "finish.arc_length: must be > 0"),
    (("finish", "arc_length"), 10.0, "finish.arc_length: must be <= the path length 3"),
    (("finish",), {}, "finish.arc_length: is required"),
    (("max_steps",), 0, "max_steps: must be >= 1"),
    (("max_steps",), 10.5, "max_steps: must be an integer"),
    (("max_steps",), True, "max_steps: must be an integer"),
    (("sensing", "n_rays"), 2, "sensing.n_rays: must be >= 4"),
    (("sensing", "circles"), "yes", "sensing.circles: must be true or false"),
    (("sensing", "range"), 2, "sensing.range: unknown key"),
    (("colour",), "red", "colour: unknown key"),
    # semantic checks of the initial state, the paper's assumptions at k = 0
    (("robots", 1, "x"), -0.2, "closer than d_c"),
    (("robots", 2, "x"), -3.0, "initial G_n (11) is not connected"),
    (("obstacles", "circles", 0), {"x": 0.0, "y": 0.35, "r": 0.3}, "a starts 0.05 m from "
                                                                   "obstacles.circles[0], closer "
                                                                   "than d_o"),
]


@pytest.mark.parametrize("path,value,expected", BAD, ids=[e for _, _, e in BAD])
def test_each_bad_field_has_its_own_error(path, value, expected):
    with pytest.raises(WorldError) as ei:
        world_from_mapping(mutate(path, value), source="t.yaml")
    msg = str(ei.value)
    assert expected in msg, msg
    assert isinstance(ei.value, ValueError)
    assert "t.yaml" in msg


def test_all_problems_reported_at_once():
    m = mutate(("max_steps",), -1)
    m["name"] = ""
    m["path"] = [[0, 0]]
    m["sensing"]["circles"] = 3
    with pytest.raises(WorldError) as ei:
        world_from_mapping(m)
    keys = [p.split(":")[0] for p in ei.value.problems]
    assert keys == ["name", "path", "max_steps", "sensing.circles"], ei.value.problems


def test_not_a_mapping_and_bad_yaml(tmp_path):
    f = tmp_path / "w.yaml"
    f.write_text("- 1\n- 2\n")
    with pytest.raises(WorldError, match="must be a mapping"):
        load_world(f)
    f.write_text("name: [unclosed\n")
    with pytest.raises(WorldError, match="not valid YAML"):
        load_world(f)
    with pytest.raises(WorldError, match="cannot read"):
        load_world(tmp_path / "missing.yaml")


def test_params_file_relative_to_world(tmp_path):
    (tmp_path / "cfg").mkdir()
    (tmp_path / "cfg" / "p.yaml").write_text(yaml.safe_dump(
        {"/**": {"ros__parameters": {"d_s": 2.5, "use_sim_time": True}},
         "controller": {"ros__parameters": {"c4": 4.0}}}))
    m = copy.deepcopy(GOOD)
    m["params"] = "cfg/p.yaml"
    m["param_overrides"] = {"c1": 0.4}
    (tmp_path / "w.yaml").write_text(yaml.safe_dump(m))
    w = load_world(tmp_path / "w.yaml")
    assert (w.params.d_s, w.params.c4, w.params.c1) == (2.5, 4.0, 0.4)
    assert w.params.d_n == 1.0  # the rest from the defaults (simulation preset)


def test_params_file_bad_section(tmp_path):
    (tmp_path / "p.yaml").write_text(yaml.safe_dump({"node": {"parameters": {}}}))
    m = copy.deepcopy(GOOD)
    m["params"] = "p.yaml"
    (tmp_path / "w.yaml").write_text(yaml.safe_dump(m))
    with pytest.raises(WorldError, match=r"params\[p.yaml\].node: must be \{ros__parameters"):
        load_world(tmp_path / "w.yaml")


def test_experiment_preset_and_overrides():
    m = mutate(("params",), "experiment")
    m["robots"] = [{"name": "a", "x": 0, "y": -0.3, "yaw": 0}, {"name": "b", "x": -0.6, "y": -0.3,
                                                                   "yaw": 0}]
    m["param_overrides"] = {"c4": 2}
    w = world_from_mapping(m)
    assert w.params.d_o == 0.3 and w.params.c4 == 2.0


def test_boundary_sampling():
    sq = np.array([[0, 0], [1, 0], [1, 0.5], [0, 0.5]], dtype=float)
    pts = sample_polygon_boundary(sq, 0.3)
    # edges of 1 m -> 4 parts, 0.5 m -> 2 parts
    assert len(pts) == 4 + 2 + 4 + 2
    assert_allclose(pts[:4], [[0, 0], [0.25, 0], [0.5, 0], [0.75, 0]])


GEN = {
    "name": "gen", "params": "simulation",
    "robots": {"generate": {"count": 10, "seed": 7}},
    "path": [[0, 0], [5, 0]],
    "obstacles": {"circles": [{"x": 1.5, "y": 0.7, "r": 0.5}, {"x": 1.5, "y": -0.7, "r": 0.5},
                              {"x": -1.0, "y": 1.2, "r": 0.3}]},
    "finish": {"arc_length": 4.0}, "max_steps": 10,
}


@pytest.mark.parametrize("seed", range(6))
def test_generate_group_rules(seed):
    m = copy.deepcopy(GEN)
    m["robots"]["generate"]["seed"] = seed
    w = world_from_mapping(m)
    p, x = w.params, w.positions
    assert w.names[-1] == "robot_10" and w.leader == 9
    assert_allclose(x[9], [0, 0])
    assert w.yaws[9] == 0.0
    assert np.all(x[:9, 0] <= 1e-12), "followers behind the start"
    radius = p.d_n * math.sqrt(5)
    assert np.all(np.linalg.norm(x, axis=1) <= radius + 1e-12)
    d = np.linalg.norm(x[:, None] - x[None], axis=-1) + np.eye(10) * 99
    assert d.min() >= p.d_c + GENERATE_MARGIN
    assert point_obstacle_distance(x, w.obstacles).min() >= p.d_o + GENERATE_MARGIN
    # each follower k has an earlier-placed robot (leader or robot_<j<k>) within reach with LOS
    placed = [9]
    for k in range(9):
        assert any(d[k, j] <= p.d_n - GENERATE_MARGIN and segment_obstacle_distance(
            x[k], x[j], w.obstacles) >= p.d_l + GENERATE_MARGIN for j in placed), k
        placed.append(k)
    assert np.all((w.yaws >= -math.pi) & (w.yaws < math.pi))


def test_generate_reproducible_and_seed_override():
    w1 = world_from_mapping(copy.deepcopy(GEN))
    w2 = world_from_mapping(copy.deepcopy(GEN))
    assert_allclose(w1.positions, w2.positions)
    assert_allclose(w1.yaws, w2.yaws)
    w3 = w1.with_seed(8)
    assert w3.generate == {"count": 10, "seed": 8}
    assert not np.allclose(w1.positions, w3.positions)


def test_generate_leader_name_rule():
    m = copy.deepcopy(GEN)
    m["leader"] = "robot_1"
    with pytest.raises(WorldError, match="leader: with robots.generate the leader is robot_10"):
        world_from_mapping(m)


def test_with_seed_needs_generate():
    w = world_from_mapping(copy.deepcopy(GOOD))
    with pytest.raises(WorldError, match="--seed needs"):
        w.with_seed(3)


def test_initial_state_problems_name_each_broken_assumption():
    from lf_nav.core.params import PRESETS
    from lf_sim.model.initial_state import initial_state_problems
    from lf_sim.model.obstacles import make_obstacles
    p = PRESETS["simulation"]
    obstacles = make_obstacles(np.array([[0.0, 0.5, 0.45]]), [])
    x = np.array([[0.0, 0.0], [0.1, 0.0], [5.0, 0.0]])
    problems = initial_state_problems(["a", "b", "c"], x, obstacles, p)
    assert any("a and b start 0.1 m apart" in s and "(2)" in s for s in problems), problems
    assert any(s.startswith("a starts") and "(3)" in s for s in problems), problems
    assert any("G_n (11) is not connected" in s for s in problems), problems
    assert initial_state_problems(["a", "b"], np.array([[0.0, -1.0], [0.6, -1.0]]), obstacles,
                                  p) == []
