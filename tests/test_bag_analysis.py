"""Analysis of a small recorded bag against hand-computed numbers.

Three robots (simulation preset: d_n = 1.0 m, T = 0.1 s) and one circle obstacle of radius
0.3 m at (0.6, 1.5). Ground truth at 50 Hz; at the control periods t = 10.0 + 0.1 k:

    k = 0: x = (0, 0), (0.6, 0), (1.2, 0)   path graph 1-2-3 (|x1 - x3| = 1.2 > d_n)
    k = 1: x = (0, 0), (0.6, 0), (2.5, 0)   robot 3 is 1.9 m > d_n away: disconnected
    k = 2: x = (0, 0), (0.55, 0), (1.1, 0)  path graph again, closest pair 0.55 m
    k = 3: as k = 0

and linear motion in between. By hand: the Laplacian of the path graph P3 has eigenvalues
0, 1, 3, so the Fiedler value is 1 at k = 0, 2, 3 and 0 at k = 1; min inter-robot distance
0.55 m (k = 2); min robot-obstacle distance 1.5 - 0.3 = 1.2 m (robot 2 straight below the
centre); the preserved links lie on y = 0 and pass through (0.6, 0): min LOS clearance 1.2 m;
one d_n violation: the link 2-3 kept at k = 0 is 1.9 m > d_n long at x(1) (the metrics check
E_sigma(k-1) at x(k), Theorem 2); 3 steps, and ``stuck`` (nobody reached the finish).
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess

import numpy as np
import pytest
import yaml

rclpy = pytest.importorskip("rclpy")

from ros_helpers import spin_until  # noqa: E402

from nav_msgs.msg import Odometry  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from std_msgs.msg import Header  # noqa: E402

from lf_sim.bag.analysis import (AnalysisError, Track, analyze_bag, find_world,  # noqa: E402
                                 ground_truth_tracks, resample)
from lf_sim.bag.reader import read_metadata  # noqa: E402
from lf_sim.model.metrics import METRIC_KEYS  # noqa: E402
from lf_sim.nodes.recorder import Recorder  # noqa: E402

WORLD = """\
name: three_in_a_row
params: simulation
robots:
  - {name: robot_1, x: 0.0, y: 0.0, yaw: 0.0}
  - {name: robot_2, x: 0.6, y: 0.0, yaw: 0.0}
  - {name: robot_3, x: 1.2, y: 0.0, yaw: 0.0}
leader: robot_3
path: [[0.0, 0.0], [4.0, 0.0]]
obstacles:
  circles: [{x: 0.6, y: 1.5, r: 0.3}]
finish: {arc_length: 3.9}
max_steps: 100
"""
CONFIGS = np.array([[[0, 0], [0.6, 0], [1.2, 0]],
                    [[0, 0], [0.6, 0], [2.5, 0]],
                    [[0, 0], [0.55, 0], [1.1, 0]],
                    [[0, 0], [0.6, 0], [1.2, 0]]], dtype=float)
T_START = 10.0


def position_at(t: float, i: int) -> np.ndarray:
    """Robot i at time t: linear between the configurations of the control periods."""
    s = (t - T_START) / 0.1
    k = min(int(math.floor(s + 1e-9)), len(CONFIGS) - 2)
    a = s - k
    return (1 - a) * CONFIGS[k, i] + a * CONFIGS[k + 1, i]


def ground_truth_messages():
    """(topic, Odometry) at 50 Hz; robot_1 is stamped 10 ms off the others (free-running)."""
    out = []
    for j in range(-1, 17):
        for i in range(3):
            t = T_START + 0.02 * j + (0.01 if i == 0 else 0.0)
            if not (T_START - 0.02 <= t <= T_START + 0.32 + 1e-9):
                continue
            m = Odometry()
            ns = int(round(t * 1e9))
            m.header.stamp.sec, m.header.stamp.nanosec = ns // 10**9, ns % 10**9
            m.header.frame_id = "world"
            m.pose.pose.position.x, m.pose.pose.position.y = position_at(min(
                max(t, T_START), T_START + 0.3), i)
            yaw = 0.3 * i
            m.pose.pose.orientation.z, m.pose.pose.orientation.w = math.sin(yaw / 2), \
                math.cos(yaw / 2)
            out.append((f"/robot_{i + 1}/ground_truth", m))
    return out


#: (topic, held_periods, late_commands) of the control_state messages, in order: the totals.
CONTROL_STATES = [("/robot_1/control_state", 0, 0), ("/robot_2/control_state", 1, 0),
                  ("/robot_1/control_state", 2, 1)]
LATENCY = {"held_periods": 3, "late_commands": 1,
           "by_robot": {"robot_1": {"held_periods": 2, "late_commands": 1},
                        "robot_2": {"held_periods": 1, "late_commands": 0}}}


def record(ros_context, executor, bag, parameters=()):
    """The ground truth above (and CONTROL_STATES), published over ROS and recorded by the
    Recorder (with the ROS ``parameters``)."""
    from lf_msgs.msg import ControlState
    node = rclpy.create_node("gt_source", context=ros_context)
    pubs = {f"/robot_{i}/ground_truth": node.create_publisher(Odometry,
                                                              f"/robot_{i}/ground_truth", 10)
            for i in (1, 2, 3)}
    pubs.update({t: node.create_publisher(ControlState, t, 10)
                 for t in {t for t, _, _ in CONTROL_STATES}})
    clock = node.create_publisher(Clock, "/clock", 10)
    rec = Recorder(str(bag), context=ros_context, discovery_period=0.1,
                   parameter_overrides=list(parameters))
    executor.add_node(rec)
    executor.add_node(node)
    assert spin_until(executor, lambda: all(p.get_subscription_count() for p in pubs.values())
                      and clock.get_subscription_count(), 15.0)
    msgs = ground_truth_messages()
    for topic, m in msgs:
        pubs[topic].publish(m)
        clock.publish(Clock(clock=m.header.stamp))
    for topic, held, late in CONTROL_STATES:
        pubs[topic].publish(ControlState(held_periods=held, late_commands=late))
        msgs.append((topic, None))
    counts = {t: sum(1 for tt, _ in msgs if tt == t) for t in pubs}
    assert spin_until(executor, lambda: all(rec.received.get(t) == n for t, n in counts.items()),
                      15.0), rec.received
    executor.remove_node(rec)
    rec.close()
    rec.destroy_node()
    node.destroy_node()
    return bag


@pytest.fixture
def recorded_bag(ros_context, executor, tmp_path):
    """An old-style bag: no world in it, the world beside it where spawn_robots.sh put it."""
    bag = record(ros_context, executor, tmp_path / "run" / "bag")
    (tmp_path / "run" / "world.yaml").write_text(WORLD)
    return bag


@pytest.fixture
def bag_with_world(ros_context, executor, tmp_path):
    """A bag whose recorder was given the world as spawn_robots.sh gives it (and d_l)."""
    from rclpy.parameter import Parameter
    from lf_sim.model.world_description import describe_world, world_from_description
    text = describe_world(world_from_description(WORLD))
    return record(ros_context, executor, tmp_path / "run" / "bag", [
        Parameter("world_description", value=text), Parameter("d_l", value=0.06)])


def test_resample_to_the_control_period():
    t = np.array([9.99, 10.01, 10.03, 10.05, 10.07, 10.09, 10.11, 10.13, 10.15, 10.17, 10.19,
                  10.21])
    tracks = {"a": Track("a", t, np.column_stack([t * 2.0, -t]), np.full_like(t, 3.1)),
              "b": Track("b", t[1:] - 0.01, np.column_stack([t[1:], t[1:]]),
                         np.linspace(3.0, 3.3, len(t) - 1))}
    traj = resample(tracks, ["b", "a"], period=0.1)
    np.testing.assert_allclose(traj.t, [10.0, 10.1, 10.2])
    np.testing.assert_allclose(traj.positions[:, 1], np.column_stack([traj.t * 2, -traj.t]))
    np.testing.assert_allclose(traj.positions[:, 0], np.column_stack([traj.t + 0.01] * 2))
    assert np.all(np.abs(traj.yaws) <= np.pi)  # unwrapped through +-pi, wrapped back
    with pytest.raises(AnalysisError, match="no ground truth"):
        resample(tracks, ["a", "c"], period=0.1)


def test_recorded_bag_gives_the_hand_computed_metrics(recorded_bag, tmp_path):
    tracks = ground_truth_tracks(recorded_bag)
    assert sorted(tracks) == ["robot_1", "robot_2", "robot_3"]
    np.testing.assert_allclose(tracks["robot_2"].yaw, 0.3)
    out = tmp_path / "analysis"
    metrics = analyze_bag(recorded_bag, out)  # no world stored: at <bag>/../world.yaml
    assert list(metrics) == [*METRIC_KEYS, "method"]
    assert json.loads((out / "metrics.json").read_text()) == metrics
    assert metrics["method"] == "paper"                   # the world's, as in batch runs
    assert metrics["steps"] == 3
    assert metrics["outcome"] == "stuck"
    assert metrics["min_fiedler"] == pytest.approx(0.0, abs=1e-9)
    assert metrics["min_robot_distance"] == pytest.approx(0.55)
    assert metrics["min_obstacle_distance"] == pytest.approx(1.2)
    assert metrics["min_los_clearance"] == pytest.approx(1.2)
    assert metrics["violations"] == {"d_c": 0, "d_o": 0, "d_n": 1, "los": 0}
    info = json.loads((out / "analysis.json").read_text())
    assert info["t_start"] == pytest.approx(10.0) and info["t_end"] == pytest.approx(10.3)
    assert info["latency"] == LATENCY
    for png in ("trajectories.png", "time_series.png", "snapshots.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", png


def test_a_bag_copied_alone_analyses_with_its_stored_world(bag_with_world, tmp_path):
    from lf_sim.bag.run_record import read_run_record
    alone = tmp_path / "elsewhere" / "copy"
    shutil.copytree(bag_with_world, alone)
    assert [p.name for p in alone.parent.iterdir()] == ["copy"]
    with pytest.raises(AnalysisError, match="no world file"):
        find_world(alone)                           # nothing beside it: today's lookup fails
    out = tmp_path / "analysis"
    metrics = analyze_bag(alone, out)
    assert metrics["steps"] == 3 and metrics["outcome"] == "stuck"
    assert metrics["min_robot_distance"] == pytest.approx(0.55)
    assert metrics["min_obstacle_distance"] == pytest.approx(1.2)
    assert metrics["min_los_clearance"] == pytest.approx(1.2)
    assert metrics["violations"] == {"d_c": 0, "d_o": 0, "d_n": 1, "los": 0}
    info = json.loads((out / "analysis.json").read_text())
    assert info["world"] == f"{alone} (stored world)"
    # the run's parameters, the recorder's own (d_l given beside the world), are stored
    record = read_run_record(alone)
    stored = yaml.safe_load(record["parameters"])["/**"]["ros__parameters"]
    assert stored["d_l"] == 0.06 and stored["d_n"] == 1.0
    assert yaml.safe_load(record["world_description"])["param_overrides"] == stored
    meta = read_metadata(alone)["custom_data"]
    assert meta["lf_sim.world_description"] == record["world_description"]
    assert meta["lf_sim.parameters"] == record["parameters"]


def test_world_overrides_the_stored_world(bag_with_world, tmp_path):
    other = tmp_path / "other.yaml"
    other.write_text(WORLD.replace("{x: 0.6, y: 1.5, r: 0.3}", "{x: 0.6, y: 1.0, r: 0.3}"))
    out = tmp_path / "analysis"
    metrics = analyze_bag(bag_with_world, out, world=other)
    assert metrics["min_obstacle_distance"] == pytest.approx(0.7)   # --world's circle
    assert json.loads((out / "analysis.json").read_text())["world"] == str(other)


def test_time_series_by_hand(recorded_bag):
    from lf_sim.bag.analysis import analyze_arrays
    from lf_sim.model.world import load_world
    world = load_world(find_world(recorded_bag))
    traj = resample(ground_truth_tracks(recorded_bag), world.names, period=world.params.T)
    _, sigma, series = analyze_arrays(traj, world)
    np.testing.assert_allclose(series["fiedler"], [1.0, 0.0, 1.0, 1.0], atol=1e-9)
    # entry k: the minimum over the step k -> k+1 (robot_2 at 0.55 m ends step 1, starts 2)
    np.testing.assert_allclose(series["min_robot_distance"], [0.6, 0.55, 0.55, 0.6])
    path_graph = np.array([[0, 1, 0], [1, 0, 1], [0, 1, 0]], dtype=bool)
    assert (sigma[0] == path_graph).all() and (sigma[2] == path_graph).all()
    assert not sigma[1][2].any()


def test_cli_writes_metrics_and_figures(recorded_bag, tmp_path):
    out = tmp_path / "cli"
    res = subprocess.run(["ros2", "run", "lf_sim", "analyze", str(recorded_bag), "--out",
                          str(out), "--world", str(recorded_bag.parent / "world.yaml"),
                          "--no-progress"], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["min_robot_distance"] == pytest.approx(0.55)
    assert sorted(p.name for p in out.glob("*.png")) == ["snapshots.png", "time_series.png",
                                                         "trajectories.png"]


def test_refuses_a_bag_without_ground_truth(ros_context, executor, tmp_path):
    node = rclpy.create_node("no_gt", context=ros_context)
    pub = node.create_publisher(Header, "/robot_1/tick_done", 10)
    rec = Recorder(str(tmp_path / "bag"), ["/robot_1/tick_done"], context=ros_context,
                   discovery_period=0.1)
    executor.add_node(rec)
    executor.add_node(node)
    assert spin_until(executor, lambda: pub.get_subscription_count() > 0, 15.0)
    pub.publish(Header())
    assert spin_until(executor, lambda: rec.received.get("/robot_1/tick_done") == 1, 15.0)
    executor.remove_node(rec)
    rec.close()
    (tmp_path / "world.yaml").write_text(WORLD)
    res = subprocess.run(["ros2", "run", "lf_sim", "analyze", str(tmp_path / "bag"), "--out",
                          str(tmp_path / "out")], capture_output=True, text=True, timeout=120)
    assert res.returncode == 2
    assert "no ground truth" in res.stderr and "/robot_1/tick_done" in res.stderr
    assert not (tmp_path / "out" / "metrics.json").exists()
    rec.destroy_node()
    node.destroy_node()


@pytest.mark.parametrize("simulator,expected", [("duration", "duration"), ("stuck", "stuck"),
                                                ("running", "stuck"), (None, "stuck")])
def test_outcome_of_a_run_the_simulator_ended_by_duration(simulator, expected, tmp_path):
    """The ground truth alone says stuck; a bag whose last /sim/status says the run ended by
    --duration is reported as ``duration`` (a run cut short is no verdict on the formation)."""
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String
    from test_bad_input_bags import write_good_bag

    from lf_sim.bag.analysis import SIM_STATUS_TOPIC, run_outcome, simulator_outcome
    from lf_sim.bag.msgdefs import MessageDefinitions
    from lf_sim.bag.writer import QosProfileSpec, TopicSpec
    w = write_good_bag(tmp_path / "bag", close=False)
    if simulator is not None:
        text, h = MessageDefinitions().get("std_msgs/msg/String")
        w.add_topic(TopicSpec(SIM_STATUS_TOPIC, "std_msgs/msg/String", h,
                              [QosProfileSpec(history="keep_last", depth=1)]), text)
        for k, outcome in enumerate(("running", simulator)):
            data = serialize_message(String(data=json.dumps({"outcome": outcome})))
            w.write(SIM_STATUS_TOPIC, data, 10**9 * (k + 1), 10**9 * (k + 1))
    w.close()
    assert simulator_outcome(tmp_path / "bag") == simulator
    metrics = analyze_bag(tmp_path / "bag", tmp_path / "out")
    assert metrics["outcome"] == expected
    assert json.loads((tmp_path / "out" / "metrics.json").read_text())["outcome"] == expected
    assert run_outcome("success", "duration") == "success"
