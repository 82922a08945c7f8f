"""End to end: scripts/spawn_robots.sh with 3 robots on the short corridor, lockstep, recorded.

Checks, from the recorded bag (ground truth; the simulator's ground_truth.csv when no bag):
no collision, G_n (11) connected at every control period, the leader advanced; and, on the live
ROS graph, that every controller subscribes only to topics of its own namespace (plus /clock,
and the leader's own /mocap/<robot>/pose).
"""

import json
import os
import subprocess
import time

import numpy as np
import pytest
import yaml

rclpy = pytest.importorskip('rclpy')

from lf_nav.core.graph import is_connected  # noqa: E402
from lf_nav.core.leader import arc_length_of  # noqa: E402
from lf_nav.core.sensing import (neighbor_graph, point_obstacle_distance,  # noqa: E402
                                 sensing_graph)
from lf_sim.kinematics import KOBUKI_DIAMETER, pairwise_distances  # noqa: E402
from lf_sim.model.world import load_world  # noqa: E402
from ros_helpers import spin_until  # noqa: E402

SIM_SECONDS = 20.0
# T = 0.5 s instead of the Sec. V 0.1 s: under the Kobuki limiter (0.3 m/s^2) a robot covers
# at most a T^2 / 4 = 0.00075 m in a 0.1 s period, far below u_max = 0.01 m.
PARAMS = '/**:\n  ros__parameters:\n    T: 0.5\n'


def positions_from_bag(bag, names, period=0.5):
    from lf_sim.bag.analysis import ground_truth_tracks
    tracks = ground_truth_tracks(bag)
    t_end = min(tr.t[-1] for tr in tracks.values())
    grid = np.arange(0.0, t_end + 1e-9, period)
    out = []
    for n in names:
        tr = tracks[n]
        idx = np.searchsorted(tr.t, grid - 1e-9)
        assert np.allclose(tr.t[idx], grid), f'{n}: ground truth at every period'
        out.append(tr.xy[idx])
    return np.stack(out, axis=1)


def positions_from_csv(path, n):
    a = np.loadtxt(path, delimiter=',', skiprows=1)
    return a[:, 1:].reshape(len(a), n, 3)[:, :, :2]


def test_spawn_short_corridor_lockstep(repo_root, ros_domain, ros_context, executor, tmp_path):
    world = load_world(os.path.join(repo_root, 'worlds', 'short_corridor.yaml'))
    names = world.names
    (tmp_path / 'params.yaml').write_text(PARAMS)
    run, bag = tmp_path / 'run', tmp_path / 'bag'
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain))
    cmd = [os.path.join(repo_root, 'scripts', 'spawn_robots.sh'), str(len(names)),
           '--world', os.path.join(repo_root, 'worlds', 'short_corridor.yaml'), '--lockstep',
           '--bag', str(bag), '--out', str(run), '--duration', str(SIM_SECONDS),
           '--params', str(tmp_path / 'params.yaml'), '--timeout', '75']
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, start_new_session=True)
    node = rclpy.create_node('e2e_probe', context=ros_context)
    executor.add_node(node)
    subscriptions = {}
    try:
        def controllers_up():
            present = set(node.get_node_names_and_namespaces())
            for n in names:
                if ('controller', f'/{n}') in present and n not in subscriptions:
                    subs = node.get_subscriber_names_and_types_by_node('controller', f'/{n}')
                    seen = {t for t, _ in subs}
                    # Discovery delivers a node's endpoints one by one: wait for the whole set
                    # the controller creates in its constructor before judging it.
                    if {f'/{n}/observation', f'/{n}/odom'} <= seen:
                        subscriptions[n] = sorted(seen)
            return len(subscriptions) == len(names) or proc.poll() is not None
        assert spin_until(executor, controllers_up, 60.0), 'controllers never appeared'
        out, _ = proc.communicate(timeout=90)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, 2)
            proc.wait(timeout=30)
    print(out)
    assert proc.returncode == 0, out
    assert 'outcome=duration' in out and f'bag={bag}' in out
    assert 'held_periods=0 late_commands=0' in out, 'lockstep: nothing held for latency'

    leader = names[world.leader]
    assert set(subscriptions) == set(names)
    for n, topics in subscriptions.items():
        allowed = {'/clock'} | ({f'/mocap/{n}/pose'} if n == leader else set())
        foreign = [t for t in topics if not t.startswith(f'/{n}/') and t not in allowed]
        assert not foreign, f'{n}/controller subscribes outside its namespace: {foreign}'
        assert f'/{n}/observation' in topics and f'/{n}/odom' in topics

    status = json.loads((run / 'status.json').read_text())
    assert status['contacts'] == 0 and status['violations'] == 0, status
    try:
        x = positions_from_bag(str(bag), names)
    except ImportError:
        x = positions_from_csv(run / 'ground_truth.csv', len(names))
    assert len(x) >= SIM_SECONDS / 0.5, 'a sample every period'
    obstacles = world.obstacles
    p = world.params
    for k, xk in enumerate(x):
        assert pairwise_distances(xk).min() >= KOBUKI_DIAMETER, f'robot contact at step {k}'
        assert pairwise_distances(xk).min() >= p.d_c, f'(2) violated at step {k}'
        assert point_obstacle_distance(xk, obstacles).min() >= p.d_o, f'(3) violated at {k}'
        e_n = neighbor_graph(xk, sensing_graph(xk, obstacles, p), p)
        assert is_connected(e_n), f'G_n disconnected at step {k}'
    i = world.leader
    advanced = arc_length_of(x[-1, i], world.path) - arc_length_of(x[0, i], world.path)
    assert advanced > 0.1, f'the leader advanced only {advanced:.3f} m'
    assert time.monotonic() > 0


def test_launch_tools_mocap_rate_and_params(repo_root, tmp_path):
    from lf_sim.launch_tools import (leader_arguments, mocap_rate_for, node_parameters,
                                     resolve_world)
    from lf_sim.model.world_description import describe_world
    assert mocap_rate_for(50.0, 0.1) == pytest.approx(10.0)
    assert mocap_rate_for(50.0, 0.5) == pytest.approx(10.0)
    assert mocap_rate_for(100.0, 0.1) == pytest.approx(20.0)
    # Lockstep: the period boundaries only (a lockstep controller plans from nothing else),
    # at most 0.5 s apart.
    assert mocap_rate_for(50.0, 0.5, lockstep=True) == pytest.approx(2.0)
    assert mocap_rate_for(50.0, 0.1, lockstep=True) == pytest.approx(10.0)
    assert mocap_rate_for(50.0, 2.0, lockstep=True) == pytest.approx(2.0)
    assert mocap_rate_for(50.0, 0.7, lockstep=True) == pytest.approx(1 / 0.14)   # 7 ticks
    with pytest.raises(ValueError, match='whole number'):
        mocap_rate_for(30.0, 0.05)
    world_file = os.path.join(repo_root, 'worlds', 'short_corridor.yaml')
    with pytest.raises(ValueError, match='3 robots, 5 requested'):
        resolve_world(world_file, 5, str(tmp_path))
    path, world = resolve_world(world_file, 3, str(tmp_path))
    assert path == world_file and not (tmp_path / 'world.yaml').exists()
    mapping = node_parameters(world, lockstep=True, physics_rate=50.0,
                              real_time_factor=1.0, mocap_rate=None, run_dir=str(tmp_path))
    assert 'use_sim_time' not in mapping['simulator']['ros__parameters']
    ctl = mapping['/**/controller']['ros__parameters']
    assert ctl['use_sim_time'] and ctl['lockstep'] and ctl['d_s'] == world.params.d_s
    # The world once, resolved, as text; no node of the run reads a world file.
    text = describe_world(world)
    for node in ('simulator', 'mocap', 'sensor', 'recorder'):
        section = mapping[node]['ros__parameters']
        assert section['world_description'] == text and 'world_file' not in section, node
    assert 'world_description' not in ctl
    assert ctl['method'] == 'paper' and ctl['extended_terms'] == ''
    ext = world.with_method('extended')
    ctl = node_parameters(ext, lockstep=True, physics_rate=50.0, real_time_factor=1.0,
                          mocap_rate=None, run_dir=str(tmp_path))['/**/controller']
    assert ctl['ros__parameters']['method'] == 'extended'
    assert 'method: extended' in describe_world(ext)      # the method travels with the bag
    flat = ','.join(repr(float(v)) for v in world.path.reshape(-1))
    assert leader_arguments(world) == ['-p', 'role:=leader', '-p', f'path:=[{flat}]']
    # The watchdog t_w: one value for the simulator and every controller, or both default.
    assert 'cmd_vel_timeout' not in mapping['simulator']['ros__parameters']
    tw = node_parameters(world, lockstep=True, physics_rate=50.0, real_time_factor=1.0,
                         mocap_rate=None, run_dir=str(tmp_path), cmd_vel_timeout=0.2)
    assert tw['simulator']['ros__parameters']['cmd_vel_timeout'] == 0.2
    assert tw['/**/controller']['ros__parameters']['cmd_vel_timeout'] == 0.2


def test_launch_tools_generated_world(tmp_path):
    from lf_sim.launch_tools import resolve_world
    from lf_sim.model.world import dump_world
    src = tmp_path / 'gen.yaml'
    dump_world({'name': 'g', 'params': 'experiment', 'robots': {'generate': {'count': 3,
                                                                            'seed': 2}},
                'path': [[0.0, 0.0], [10.0, 0.0]], 'finish': {'arc_length': 9.0},
                'max_steps': 100}, src)
    path, world = resolve_world(str(src), 6, str(tmp_path / 'run'))
    assert path.endswith('run/world.yaml') and len(world.robots) == 6
    assert world.generate is None and world.names[world.leader] == 'robot_6'
    written = yaml.safe_load((tmp_path / 'run' / 'world.yaml').read_text())
    assert len(written['robots']) == 6 and written['param_overrides']['T'] == world.params.T


def test_spawn_ctrl_c_stops_everything(repo_root, ros_domain, tmp_path):
    import signal
    run = tmp_path / 'run'
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain))
    proc = subprocess.Popen([os.path.join(repo_root, 'scripts', 'spawn_robots.sh'), '3',
                             '--world', os.path.join(repo_root, 'worlds', 'short_corridor.yaml'),
                             '--lockstep', '--no-bag', '--out', str(run)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True,
                            # As from a terminal: a test runner started as a background job of
                            # a non-interactive shell inherits SIGINT *ignored*, and bash cannot
                            # trap a signal ignored on entry, so restore the default first.
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        log = run / 'simulator.log'
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None and not (
                log.is_file() and 'starting at t = 0' in log.read_text()):
            time.sleep(0.2)
        assert proc.poll() is None, proc.communicate()[0]
        pids = [int(line.split()[1]) for line in (run / 'pids.txt').read_text().splitlines()]
        assert len(pids) == 6, 'mocap, sensor, 3 controllers, simulator'
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=40)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            # The nodes run in process groups of their own (setsid): kill those too, so a
            # failing test leaves no orphans behind.
            pid_file = run / 'pids.txt'
            for line in (pid_file.read_text().splitlines() if pid_file.is_file() else []):
                try:
                    os.killpg(int(line.split()[1]), signal.SIGKILL)
                except (ProcessLookupError, PermissionError, ValueError, IndexError):
                    pass
    assert proc.returncode == 130, out
    assert 'outcome=interrupted' in out
    assert not [p for p in pids if os.path.exists(f'/proc/{p}')], 'orphans left'
    assert json.loads((run / 'status.json').read_text())['outcome'] == 'interrupted'


def test_the_outcome_line_names_a_node_that_failed(tmp_path, capsys):
    """A node that exited early: the outcome line says so and names it, whatever the simulator
    recorded when it was stopped."""
    import json
    from lf_sim.launch_tools import main
    status = tmp_path / 'status.json'
    status.write_text(json.dumps({
        'outcome': 'interrupted', 'steps': 3, 'sim_time': 1.5, 'rtf': 1.0, 'contacts': 0,
        'violations': 0, 'gn_disconnected_steps': 0, 'min_robot_distance': 0.5,
        'min_obstacle_distance': 0.3}))
    assert main(['summary', str(status), '--failed', 'robot_2']) == 1
    assert capsys.readouterr().out.startswith('outcome=node_failed node=robot_2 steps=3')
    assert main(['summary', str(tmp_path / 'none.json'), '--failed', 'sensor']) == 1
    assert capsys.readouterr().out.startswith('outcome=node_failed node=sensor (before')


def test_a_large_group_runs_in_several_processes_by_default(repo_root, tmp_path):
    """One process per node at N = 40 would be 44 DDS participants, more than localhost
    discovery reaches (32): the script picks --processes itself and says so; an explicit P
    beyond the limit is refused."""
    world = tmp_path / 'w.yaml'
    world.write_text('name: g\nparams: simulation\nrobots: {generate: {count: 40, seed: 1}}\n'
                     'path: [[0, 0], [5, 0]]\nfinish: {arc_length: 1.0}\nmax_steps: 100\n')
    spawn = [os.path.join(repo_root, 'scripts', 'spawn_robots.sh'), '40', '--world', str(world),
             '--lockstep', '--check']
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    proc = subprocess.run(spawn, capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert 'running with --processes 3' in proc.stdout, proc.stdout
    proc = subprocess.run(spawn + ['--processes', '30'], capture_output=True, text=True,
                          timeout=120, env=env)
    assert proc.returncode == 2 and '--processes 30' in proc.stderr, proc.stderr
    proc = subprocess.run(spawn + ['--processes', '2'], capture_output=True, text=True,
                          timeout=120, env=env)
    assert proc.returncode == 0 and 'running with' not in proc.stdout, proc.stdout
