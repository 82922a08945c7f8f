"""End to end on this machine: scripts/run_hardware.sh against fake lab hardware.

The fakes (`lf_sim.fakes`, one process): a vrpn_mocap that publishes best-effort PoseStamped on
``/vrpn_mocap/<robot>/pose`` (frame world, wall-clock stamps) and Kobukis that take Twist on
``/<robot>/commands/velocity`` with the 0.6 s watchdog and publish ``/<robot>/odom``, all from
the simulator's kinematics with the Kobuki limits. Then

    scripts/run_hardware.sh 3 --world worlds/short_corridor.yaml \
        --pose-topic '/vrpn_mocap/{robot}/pose' --pose-qos sensor_data \
        --cmd-vel-topic commands/velocity

(T = 0.5 s through --params, as tests/test_e2e_spawn.py). Checked: every robot moves (the
leader advances, each follower's ground truth changes), no contact between robots, the
recorder wrote a complete bag, and Ctrl-C (SIGINT to the script's process group) stops the run
with exit status 130 and leaves no process.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from nav_msgs.msg import Odometry  # noqa: E402

from lf_nav import conversions as conv  # noqa: E402
from lf_nav.ros_toolkit import DATA_QOS  # noqa: E402
from lf_sim.kinematics import KOBUKI_DIAMETER, pairwise_distances  # noqa: E402
from lf_sim.model.world import load_world  # noqa: E402
from ros_helpers import spin_until  # noqa: E402

WORLD = "worlds/short_corridor.yaml"
PARAMS = "/**:\n  ros__parameters:\n    T: 0.5\n"
#: A follower has moved once its pose changed by this much [m] or [rad] (the first periods
#: are mostly rotation in place); the leader once it advanced LEADER_MOVE [m].
POSITION_MOVE, YAW_MOVE, LEADER_MOVE = 0.002, 0.05, 0.01


def _default_sigint() -> None:
    """As from a terminal: a background child of a non-interactive shell starts with SIGINT
    ignored, and bash can then not trap it (docs/ROS_STACK.md)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _popen(cmd: list[str], env: dict, cwd: str) -> subprocess.Popen:
    return subprocess.Popen(cmd, env=env, cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True,
                            preexec_fn=_default_sigint)


def _pids(run) -> list[int]:
    f = run / "pids.txt"
    return [int(line.split()[1]) for line in f.read_text().splitlines()] if f.is_file() else []


def _gone(pids: list[int]) -> bool:
    return not [p for p in pids if os.path.exists(f"/proc/{p}")]


def _kill(proc: subprocess.Popen, pids: list[int]) -> None:
    """Never leave a process behind, even when the test failed."""
    for pid in [proc.pid, *pids]:
        try:
            os.killpg(pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass


def test_run_hardware_against_fake_vrpn_and_kobukis(repo_root, ros_domain, ros_context,
                                                    executor, tmp_path):
    world = load_world(os.path.join(repo_root, WORLD))
    names, leader = world.names, world.names[world.leader]
    (tmp_path / "T.yaml").write_text(PARAMS)
    run, bag = tmp_path / "run", tmp_path / "bag"
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    fake = _popen([sys.executable, "-m", "lf_sim.fakes", "--world", WORLD], env, repo_root)
    hw = _popen(["scripts/run_hardware.sh", "3", "--world", WORLD,
                 "--pose-topic", "/vrpn_mocap/{robot}/pose", "--pose-qos", "sensor_data",
                 "--cmd-vel-topic", "commands/velocity", "--params", str(tmp_path / "T.yaml"),
                 "--bag", str(bag), "--out", str(run)], env, repo_root)
    probe = rclpy.create_node("hw_probe", context=ros_context)
    executor.add_node(probe)
    first: dict[str, conv.Pose2D] = {}
    last: dict[str, conv.Pose2D] = {}

    def on_truth(name: str, msg: Odometry) -> None:
        pose = conv.pose_from_odometry(msg)
        first.setdefault(name, pose)
        last[name] = pose
    for n in names:
        probe.create_subscription(Odometry, f"/{n}/ground_truth",
                                  lambda m, n=n: on_truth(n, m), DATA_QOS)

    def moved(n: str) -> bool:
        if n not in last:
            return False
        step = float(np.hypot(*(last[n].xy - first[n].xy)))
        if n == leader:
            return step >= LEADER_MOVE
        turn = abs(conv.yaw_from_quaternion(conv.yaw_to_quaternion(last[n].yaw - first[n].yaw)))
        return step >= POSITION_MOVE or turn >= YAW_MOVE

    pids: list[int] = []
    fake_out = out = ""
    try:
        assert spin_until(executor, lambda: all(moved(n) for n in names)
                          or hw.poll() is not None or fake.poll() is not None, 50.0), \
            f"not every robot moved: {sorted(n for n in names if not moved(n))}"
        assert hw.poll() is None and fake.poll() is None, "a process ended early"
        pids = _pids(run)
        assert len(pids) == 5, "recorder, sensor and 3 controllers; no simulator, no mocap"
        os.killpg(hw.pid, signal.SIGINT)           # Ctrl-C, as a terminal sends it
        out, _ = hw.communicate(timeout=40)
        os.killpg(fake.pid, signal.SIGINT)
        fake_out, _ = fake.communicate(timeout=20)
    finally:
        _kill(hw, pids or _pids(run))
        _kill(fake, [])
    print(out, fake_out)
    assert hw.returncode == 130, out
    assert "outcome=interrupted signal=SIGINT" in out and f"run_hardware: bag in {bag}" in out
    assert (run / "outcome.txt").read_text().startswith("outcome=interrupted signal=SIGINT")
    assert "Traceback" not in out + fake_out
    deadline = time.monotonic() + 10.0
    while not _gone(pids) and time.monotonic() < deadline:
        spin_until(executor, lambda: _gone(pids), 0.5)
    assert _gone(pids), "processes left behind"
    assert "contacts=0" in fake_out, fake_out

    params = (run / "params.yaml").read_text()
    assert "simulator" not in params and "mocap:" not in params
    assert "use_sim_time: false" in params or "use_sim_time: False" in params
    from lf_sim.bag.analysis import ground_truth_tracks
    from lf_sim.bag.reader import BagReader
    assert (bag / "metadata.yaml").is_file(), "the recorder finalized the bag"
    with BagReader(bag) as reader:
        counts = {t: spec.message_count for t, spec in reader.topics.items()}
    for n in names:
        for topic in (f"/vrpn_mocap/{n}/pose", f"/{n}/commands/velocity", f"/{n}/odom",
                      f"/{n}/observation"):
            assert counts.get(topic, 0) > 0, f"nothing recorded on {topic}: {counts}"
        assert counts.get(f"/{n}/cmd_vel", 0) == 0, "cmd_vel is remapped"
    tracks = ground_truth_tracks(bag)
    stamps = sorted(set.intersection(*(set(tracks[n].t) for n in names)))
    assert len(stamps) > 100, "the fake mocap stamps every body of a frame alike"
    xy = np.stack([tracks[n].xy[np.searchsorted(tracks[n].t, stamps)] for n in names], axis=1)
    closest = min(pairwise_distances(x).min() for x in xy)
    assert closest >= KOBUKI_DIAMETER, f"robots in contact: {closest:.3f} m"
    for i, n in enumerate(names):
        tr = tracks[n]
        change = max(np.hypot(*(tr.xy[-1] - tr.xy[0])), abs(tr.yaw[-1] - tr.yaw[0]))
        assert change > 0.0, f"{n}'s ground truth never changed"


def test_hardware_params_fit_the_tables(repo_root, tmp_path):
    """Every value `hardware_parameters` writes is a row of its node's table (or the control
    law's), and the run has no simulator or mocap section."""
    from lf_nav.config import CONTROLLER_PARAMETERS
    from lf_nav.core.params import PARAMETER_TABLE
    from lf_sim.config import RECORDER_PARAMETERS, SENSOR_PARAMETERS
    from lf_sim.launch_tools import hardware_parameters, resolve_world
    _, world = resolve_world(os.path.join(repo_root, WORLD), None, str(tmp_path))
    mapping = hardware_parameters(world, pose_topic="/vrpn_mocap/{robot}/pose",
                                  pose_qos="sensor_data", twist_stamped=True,
                                  run_dir=str(tmp_path))
    assert set(mapping) == {"sensor", "/**/controller", "recorder"}
    core = {s.name for s in PARAMETER_TABLE}
    for node, table in (("sensor", SENSOR_PARAMETERS), ("/**/controller", CONTROLLER_PARAMETERS),
                        ("recorder", RECORDER_PARAMETERS)):
        values = mapping[node]["ros__parameters"]
        assert values["use_sim_time"] is False, node
        rows = {s.name for s in table}
        assert set(values) - core - {"use_sim_time"} <= rows, node
    controller = mapping["/**/controller"]["ros__parameters"]
    assert controller["twist_stamped"] is True and controller["pose_qos"] == "sensor_data"
    assert mapping["sensor"]["ros__parameters"]["pose_topic"] == "/vrpn_mocap/{robot}/pose"


@pytest.mark.parametrize("args, flag", [
    (["--pose-topic", "/vrpn_mocap/pose"], "--pose-topic"),
    (["--pose-topic", "vrpn_mocap/{robot}/pose"], "--pose-topic"),
    (["--pose-qos", "best_effort"], "--pose-qos"),
    (["--cmd-vel-topic", "commands//velocity"], "--cmd-vel-topic"),
    (["--cmd-vel-timeout", "-1"], "--cmd-vel-timeout"),
    (["--pose-topic"], "--pose-topic"),
    (["--bogus"], "--bogus"),
])
def test_run_hardware_refuses_bad_input_and_writes_nothing(repo_root, tmp_path, args, flag):
    out = tmp_path / "run"
    result = subprocess.run(["scripts/run_hardware.sh", "3", "--world", WORLD, "--out",
                             str(out), *args], cwd=repo_root, capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 2, result.stdout + result.stderr
    assert result.stderr.startswith("run_hardware: error:") and flag in result.stderr, \
        result.stderr
    assert "Traceback" not in result.stderr and not out.exists()


def test_run_hardware_help_explains(repo_root):
    out = subprocess.run(["scripts/run_hardware.sh", "--help"], cwd=repo_root,
                         capture_output=True, text=True, timeout=30).stdout
    for text in ("--pose-topic", "sensor_data", "commands/velocity", "--twist-stamped",
                 "use_sim_time false", "SUBNET", "LOCALHOST", "ROS_DOMAIN_ID", "130", "143",
                 "docs/HARDWARE.md"):
        assert text in out, text
