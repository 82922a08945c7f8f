"""Composed mode (``ros2 run lf_sim composed``, `lf_sim.nodes.composed`): the same nodes in one
process give the same lockstep run as separate processes, and a refused parameter exits 2."""

import json
import os
import subprocess
import sys

import pytest

rclpy = pytest.importorskip('rclpy')

from lf_sim.nodes.composed import controller_arguments, controller_slice  # noqa: E402


def test_controller_arguments(tmp_path):
    robots = tmp_path / 'robots.txt'
    robots.write_text('robot_1 follower\n\nrobot_2 leader -p role:=leader -p "path:=[0.0, 1.0]"\n')
    args = controller_arguments(str(robots), ['--params-file', 'P'])
    assert args == [['--ros-args', '-r', '__ns:=/robot_1', '--params-file', 'P'],
                    ['--ros-args', '-r', '__ns:=/robot_2', '--params-file', 'P', '-p',
                     'role:=leader', '-p', 'path:=[0.0, 1.0]']]


def _spawn(repo_root, ros_domain, out, *extra):
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain))
    cmd = [os.path.join(repo_root, 'scripts', 'spawn_robots.sh'), '3', '--world',
           os.path.join(repo_root, 'worlds', 'short_corridor.yaml'), '--lockstep', '--no-bag',
           '--duration', '2', '--out', str(out), '--timeout', '60', *extra]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return json.loads((out / 'status.json').read_text())


def test_composed_run_equals_the_separate_processes(repo_root, ros_domain, tmp_path):
    """One process, two (world + 3 controllers) and three (world + 1 + 2 controllers) give the
    lockstep run of one process per node, to the byte."""
    sep = _spawn(repo_root, ros_domain, tmp_path / 'sep')
    for name, extra in (('comp', ['--composed']), ('p2', ['--processes', '2']),
                        ('p3', ['--processes', '3'])):
        comp = _spawn(repo_root, ros_domain, tmp_path / name, *extra)
        assert sep['outcome'] == comp['outcome'] == 'duration' and comp['steps'] == 20, name
        assert (tmp_path / 'sep' / 'ground_truth.csv').read_bytes() == \
            (tmp_path / name / 'ground_truth.csv').read_bytes(), f'{name}: lockstep differs'
        for key in ('min_robot_distance', 'min_obstacle_distance', 'arc_lengths', 'contacts'):
            assert sep[key] == comp[key], (name, key)
    logs = sorted(p.name for p in (tmp_path / 'p3').glob('controllers_*.log'))
    assert logs == ['controllers_1.log', 'controllers_2.log'], logs
    hosted = [(tmp_path / 'p3' / log).read_text().count('controller for robot_')
              for log in logs]
    assert hosted == [1, 2], hosted


def test_lockstep_mocap_at_the_period_boundaries_changes_nothing(repo_root, ros_domain,
                                                                 tmp_path):
    """The lockstep default mocap rate is 1/T (T = 0.5 s: 2 Hz, not 10): the run is the one
    with 10 Hz poses, to the byte, because a lockstep controller plans only from the boundary
    observation; the poses between boundaries were work for nothing."""
    sec6 = os.path.join(repo_root, 'worlds', 'sec6_l_corridor.yaml')
    runs = {}
    for name, extra in (('default', []), ('10hz', ['--mocap-rate', '10'])):
        env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain))
        out = tmp_path / name
        proc = subprocess.run([os.path.join(repo_root, 'scripts', 'spawn_robots.sh'), '7',
                               '--world', sec6, '--lockstep', '--composed', '--no-bag',
                               '--duration', '3', '--out', str(out), '--timeout', '90',
                               *extra], env=env, capture_output=True, text=True, timeout=150)
        assert proc.returncode == 0, proc.stdout + proc.stderr
        runs[name] = (out / 'ground_truth.csv').read_bytes()
        params = (out / 'params.yaml').read_text()
        assert f"rate: {'10.0' if extra else '2.0'}" in params, params
    assert runs['default'] == runs['10hz'] and runs['default'].count(b'\n') == 8


def test_controller_slice():
    assert controller_slice('all', 5) == slice(0, 5)
    assert controller_slice('none', 5) == slice(0, 0)
    assert controller_slice('1:3', 5) == slice(1, 3)
    for bad in ('3:3', '0:6', '-1:2', 'a:b', '2'):
        with pytest.raises(ValueError, match='--controllers'):
            controller_slice(bad, 5)


def test_composed_refuses_a_bad_parameter(repo_root, ros_domain, tmp_path):
    (tmp_path / 'robots.txt').write_text('robot_1 follower\n')
    world = os.path.join(repo_root, 'worlds', 'short_corridor.yaml')
    (tmp_path / 'p.yaml').write_text(
        f'mocap:\n  ros__parameters:\n    world_file: {world}\n    dropout: 2.0\n')
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain))
    proc = subprocess.run([sys.executable, '-m', 'lf_sim.nodes.composed', '--robots',
                           str(tmp_path / 'robots.txt'), '--params-file',
                           str(tmp_path / 'p.yaml')], env=env, capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert "[composed]: refusing to start: parameter 'dropout'" in proc.stderr
