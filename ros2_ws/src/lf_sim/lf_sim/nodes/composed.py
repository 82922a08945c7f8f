"""``lf_sim composed``: several nodes of a run in one process and one executor.

``ros2 run lf_sim composed --robots FILE --params-file F [--params-file G ...]
[--controllers all|none|I:J] [--no-world] [--sim-args ...]``

By default: the simulator, mocap, sensor and every controller. ``--controllers I:J`` hosts only
the controllers of lines I..J-1 (0-based) of ``--robots``, ``none`` none; ``--no-world`` leaves
out the simulator, mocap and sensor. ``spawn_robots.sh --processes P`` spreads a run over P
processes with them (docs/ROS_STACK.md "Several robots per process").

The nodes are exactly those of the separate processes, built with the same command-line
arguments (params files, ``__ns:=/<robot>`` for each controller, the leader's ``role`` and
``path``), and spun by one executor (`lf_nav.ros_toolkit.spin_nodes`). Each controller is its own
node in its own namespace with its own state: the nodes of a process share nothing but the
executor (and the process's DDS participant). ``--robots`` is the ``name role [args]`` list that
``lf_sim.launch_tools prepare`` prints. With the world nodes, the simulator shuts the process
down at the end of the run (its exit status is the process's); without them, the process runs
until it is stopped (SIGINT/SIGTERM). See docs/ROS_STACK.md "Spawning a run".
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

__all__ = ["controller_arguments", "controller_slice", "main"]


def controller_arguments(robots_file: str, files: Sequence[str]) -> list[list[str]]:
    """The ``--ros-args`` of each robot's controller, from the ``name role [args]`` lines."""
    out = []
    with open(robots_file) as f:
        for line in f:
            if line.strip():
                name, _role, *extra = shlex.split(line)
                out.append(['--ros-args', '-r', f'__ns:=/{name}', *files, *extra])
    return out


def controller_slice(spec: str, n: int) -> slice:
    """The robots (lines of ``--robots``) whose controllers a process hosts: ``all``, ``none``
    or ``I:J`` (0 <= I < J <= n); ValueError naming the rule otherwise."""
    if spec == 'all':
        return slice(0, n)
    if spec == 'none':
        return slice(0, 0)
    try:
        i, j = (int(v) for v in spec.split(':'))
    except ValueError:
        raise ValueError(f"--controllers must be all, none or I:J (two integers), "
                         f"got '{spec}'") from None
    if not 0 <= i < j <= n:
        raise ValueError(f"--controllers {spec}: need 0 <= I < J <= {n} (the robots file has "
                         f"{n} robots)")
    return slice(i, j)


def main(argv: Sequence[str] | None = None) -> int:
    """Build every node of the run, spin them in one executor; the simulator's exit code."""
    ap = argparse.ArgumentParser(
        prog='ros2 run lf_sim composed',
        description='Several nodes of one run in one process and one executor (default: all).')
    ap.add_argument('--robots', required=True,
                    help="the run's robots file (name role [args] per line, from "
                         "lf_sim.launch_tools prepare)")
    ap.add_argument('--params-file', action='append', default=[],
                    help='a ROS params file for every node (repeatable, in order)')
    ap.add_argument('--controllers', default='all', metavar='all|none|I:J',
                    help='which controllers to host: all (default), none, or the robots of '
                         'lines I..J-1 (0-based) of --robots')
    ap.add_argument('--no-world', action='store_true',
                    help='leave out the simulator, mocap and sensor (a process of controllers '
                         'only; it runs until stopped)')
    ap.add_argument('--sim-args', nargs=argparse.REMAINDER, default=[],
                    help="extra --ros-args of the simulator (the rest of the command line)")
    args = ap.parse_args(list(sys.argv[1:] if argv is None else argv))
    files = [a for f in args.params_file for a in ('--params-file', f)]
    controllers = controller_arguments(args.robots, files)
    try:
        controllers = controllers[controller_slice(args.controllers, len(controllers))]
    except ValueError as e:
        ap.error(str(e))
    if args.no_world and not controllers:
        ap.error('--no-world with no controllers: nothing to host')
    stop = init_ros()
    nodes: list[Node] = []
    # No parameter services on hosted nodes: every parameter is read-only and in params.yaml,
    # and each node's six services would sit in the one executor's wait set, rebuilt at every
    # wake-up (docs/ROS_STACK.md "Several robots per process").
    lean = dict(start_parameter_services=False)
    try:
        if not args.no_world:
            nodes.append(Mocap(cli_args=['--ros-args', *files], **lean))
            nodes.append(Sensor(cli_args=['--ros-args', *files], **lean))
        for cli in controllers:
            nodes.append(Controller(cli_args=cli, **lean))
        if not args.no_world:
            nodes.append(Simulator(cli_args=['--ros-args', *files, *args.sim_args], **lean))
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
    return 0 if args.no_world else int(getattr(nodes[-1], 'exit_code', 0))


if __name__ == '__main__':
    raise SystemExit(main())
