"""``lf_sim composed``: simulator, mocap, sensor and every controller in one process.

``ros2 run lf_sim composed --robots FILE --params-file F [--params-file G ...] [--sim-args ...]``

The nodes are exactly those of the separate processes, built with the same command-line
arguments (params files, ``__ns:=/<robot>`` for each controller, the leader's ``role`` and
``path``), and spun by one executor (`lf_nav.ros_toolkit.spin_nodes`). ``--robots`` is the
``name role [args]`` list that ``lf_sim.launch_tools prepare`` prints. The simulator shuts the
process down at the end of the run. See docs/ROS_STACK.md "Spawning a run".
"""

from __future__ import annotations

import argparse
import shlex
import sys
from typing import Sequence

import rclpy
from rclpy.node import Node

from lf_nav.nodes.controller import Controller
from lf_nav.ros_toolkit import init_ros, refuse, spin_nodes
from lf_sim.nodes.mocap import Mocap
from lf_sim.nodes.sensor import Sensor
from lf_sim.nodes.simulator import Simulator

__all__ = ["controller_arguments", "main"]


def controller_arguments(robots_file: str, files: Sequence[str]) -> list[list[str]]:
    """The ``--ros-args`` of each robot's controller, from the ``name role [args]`` lines."""
    out = []
    with open(robots_file) as f:
        for line in f:
            if line.strip():
                name, _role, *extra = shlex.split(line)
                out.append(['--ros-args', '-r', f'__ns:=/{name}', *files, *extra])
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Build every node of the run, spin them in one executor; the simulator's exit code."""
    ap = argparse.ArgumentParser(prog='ros2 run lf_sim composed')
    ap.add_argument('--robots', required=True)
    ap.add_argument('--params-file', action='append', default=[])
    ap.add_argument('--sim-args', nargs=argparse.REMAINDER, default=[])
    args = ap.parse_args(list(sys.argv[1:] if argv is None else argv))
    files = [a for f in args.params_file for a in ('--params-file', f)]
    stop = init_ros()
    nodes: list[Node] = []
    try:
        nodes.append(Mocap(cli_args=['--ros-args', *files]))
        nodes.append(Sensor(cli_args=['--ros-args', *files]))
        for cli in controller_arguments(args.robots, files):
            nodes.append(Controller(cli_args=cli))
        nodes.append(Simulator(cli_args=['--ros-args', *files, *args.sim_args]))
    except ValueError as e:          # NodeConfigError, and any other refusal of a node
        for node in nodes:
            node.destroy_node()
        return refuse('composed', e)
    except KeyboardInterrupt:            # a second signal while starting
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
        return 0
    spin_nodes(nodes, stop)
    return int(getattr(nodes[-1], 'exit_code', 0))


if __name__ == '__main__':
    raise SystemExit(main())
