"""The foundation: the workspace builds, the interfaces work over DDS, ros2 run finds nodes."""

import os
import subprocess
import sys

from ros_helpers import spin_until


def test_local_observation_round_trip_over_dds(ros_context, executor):
    """A LocalObservation published on one node arrives intact on another (real DDS)."""
    import rclpy.node
    from lf_msgs.msg import LocalObservation
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    talker = rclpy.node.Node('talker', namespace='robot_1', context=ros_context)
    listener = rclpy.node.Node('listener', namespace='robot_1', context=ros_context)
    executor.add_node(talker)
    executor.add_node(listener)
    received = []
    listener.create_subscription(LocalObservation, 'observation', received.append, qos)
    pub = talker.create_publisher(LocalObservation, 'observation', qos)

    msg = LocalObservation()
    msg.header.frame_id = 'robot_1/base_link'
    msg.robot_x, msg.robot_y = [0.5, -1.25], [0.0, 0.75]
    msg.obstacle_x, msg.obstacle_y = [0.3], [0.1]

    def sent_and_received() -> bool:
        if not received:
            pub.publish(msg)
        return bool(received)

    assert spin_until(executor, sent_and_received, timeout_s=10.0), 'no message within 10 s'
    got = received[0]
    assert got.header.frame_id == 'robot_1/base_link'
    assert list(got.robot_x) == [0.5, -1.25] and list(got.robot_y) == [0.0, 0.75]
    assert list(got.obstacle_x) == [0.3] and list(got.circle_r) == []
    assert pub.topic_name == '/robot_1/observation'


def test_contexts_are_isolated_by_domain(ros_context, ros_domain):
    """The fixture's context runs on the leased domain, not the default one."""
    assert ros_context.get_domain_id() == ros_domain
    assert ros_domain != 0


def test_ros2_standin_run_finds_executables(tmp_path):
    """``ros2 run lf_sim experiment --help`` and ``ros2 pkg executables`` work in the env."""
    out = subprocess.run(['ros2', 'pkg', 'executables', 'lf_nav'], capture_output=True,
                         text=True, check=True).stdout
    assert 'lf_nav controller' in out
    bad = subprocess.run(['ros2', 'run', 'lf_nav', 'no_such_exe'], capture_output=True,
                         text=True)
    assert bad.returncode != 0 and 'No executable found' in bad.stderr


def test_ros2_run_passes_arguments_through(tmp_path):
    """Arguments after the executable, --ros-args included, reach it unchanged."""
    prefix = subprocess.run(['ros2', 'pkg', 'prefix', 'lf_nav'], capture_output=True, text=True,
                            check=True).stdout.strip()
    assert os.path.isdir(os.path.join(prefix, 'lib', 'lf_nav'))
    probe = tmp_path / 'lib' / 'lf_probe'
    probe.mkdir(parents=True)
    (tmp_path / 'share' / 'ament_index' / 'resource_index' / 'packages').mkdir(parents=True)
    (tmp_path / 'share' / 'ament_index' / 'resource_index' / 'packages' / 'lf_probe').touch()
    exe = probe / 'echo_args'
    exe.write_text(f'#!{sys.executable}\nimport sys\nprint(repr(sys.argv[1:]))\n')
    exe.chmod(0o755)
    env = dict(os.environ, AMENT_PREFIX_PATH=f"{tmp_path}:{os.environ['AMENT_PREFIX_PATH']}")
    out = subprocess.run(['ros2', 'run', 'lf_probe', 'echo_args', '--flag', '--ros-args', '-p',
                          'x:=1'], capture_output=True, text=True, check=True, env=env).stdout
    assert out.strip() == repr(['--flag', '--ros-args', '-p', 'x:=1'])
