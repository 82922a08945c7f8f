"""Shared helpers of the lf_sim nodes: parameter declaration with descriptors, the Jazzy main().

Every parameter is declared with a `ParameterDescriptor` (description, and a
`FloatingPointRange` / `IntegerRange` where numeric). A value outside its range, or a required
parameter left unset, makes the node constructor raise `NodeConfigError` naming the parameter;
`run_node` logs it and exits with status 2 instead of spinning.
"""

from __future__ import annotations

import math
import sys
from typing import Any, Callable, Sequence

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterUninitializedException)
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException
from rclpy._rclpy_pybind11 import RCLError
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy, DurabilityPolicy, HistoryPolicy

#: Data topics: reliable, keep last 10 (the architecture's QoS).
DATA_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                      history=HistoryPolicy.KEEP_LAST)
#: /clock: rclpy's own clock subscription profile (TimeSource): best effort, depth 1.
CLOCK_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
#: Status topic: the last status is kept for late subscribers.
STATUS_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)


def make_publisher(node: Node, msg_type: Any, topic: str, qos: QoSProfile) -> Any:
    """Create a publisher without rclpy's default QoS-event handlers.

    Each default handler is a waitable that rclpy's executors rebuild into the wait set at every
    spin; with 2 N per-robot topics they dominated the simulator's tick time (docs/ROS_STACK.md).
    """
    return node.create_publisher(msg_type, topic, qos, event_callbacks=PublisherEventCallbacks(
        use_default_callbacks=False))


def make_subscription(node: Node, msg_type: Any, topic: str, callback: Callable[[Any], None],
                      qos: QoSProfile) -> Any:
    """Create a subscription without rclpy's default QoS-event handlers (see make_publisher)."""
    return node.create_subscription(msg_type, topic, callback, qos,
                                    event_callbacks=SubscriptionEventCallbacks(
                                        use_default_callbacks=False))


class NodeConfigError(ValueError):
    """A parameter is missing or invalid; the message names it. The node refuses to start."""


def declare(node: Node, name: str, default: Any, description: str, *,
            lo: float | None = None, hi: float | None = None, unit: str = '',
            read_only: bool = True) -> Any:
    """Declare one parameter with a descriptor and return its value.

    Parameters
    ----------
    node : Node
        The node.
    name : str
        Parameter name.
    default : Any
        Default value; a `Parameter.Type` declares a required parameter of that type (no
        default; the node refuses to start without it).
    description : str
        One line; the unit is appended in brackets when given.
    lo, hi : float, optional
        Inclusive range of a numeric parameter (inf allowed).
    """
    text = f'{description} [{unit}]' if unit else description
    desc = ParameterDescriptor(description=text, read_only=read_only)
    is_type = isinstance(default, Parameter.Type)
    numeric_default = None if is_type else default
    if lo is not None or hi is not None:
        lo_v = -math.inf if lo is None else lo
        hi_v = math.inf if hi is None else hi
        if isinstance(numeric_default, bool):
            raise TypeError(f'{name}: a bool parameter has no range')
        if isinstance(numeric_default, int) or default == Parameter.Type.INTEGER:
            big = 2 ** 62
            desc.integer_range = [IntegerRange(
                from_value=int(max(lo_v, -big)), to_value=int(min(hi_v, big)), step=1)]
        else:
            desc.floating_point_range = [FloatingPointRange(
                from_value=float(lo_v), to_value=float(hi_v), step=0.0)]
    try:
        node.declare_parameter(name, default, desc)
        value = node.get_parameter(name).value
    except ParameterUninitializedException:
        raise NodeConfigError(f'parameter {name!r} is required ({text})') from None
    except InvalidParameterValueException as e:
        raise NodeConfigError(f'parameter {name!r} is out of range: {e}') from None
    except InvalidParameterTypeException as e:
        raise NodeConfigError(f'parameter {name!r} has the wrong type: {e}') from None
    if value is None:
        raise NodeConfigError(f'parameter {name!r} is required ({text})')
    return value


def declare_core_params(node: Node, base: Any) -> Any:
    """Declare every row of ``lf_nav.core.params.PARAMETER_TABLE`` and return the `Params`.

    Defaults come from ``base`` (the world's parameters), so a params file can override any of
    them. The result is checked with ``lf_nav.core.params.check``; errors raise
    `NodeConfigError` with every broken rule, Theorem 3 warnings are logged.
    """
    from lf_nav.core.params import PARAMETER_TABLE, ParameterError, check, params_from_mapping
    values = {}
    for spec in PARAMETER_TABLE:
        values[spec.name] = declare(node, spec.name, float(getattr(base, spec.name)),
                                    spec.description, lo=spec.min, hi=spec.max, unit=spec.unit)
    try:
        params = params_from_mapping(values, base=base)
        for warning in check(params):
            node.get_logger().warning(str(warning))
    except ParameterError as e:
        raise NodeConfigError(str(e)) from None
    return params


def load_world_param(node: Node) -> Any:
    """Declare the required ``world_file`` parameter and return the loaded `World`."""
    from lf_sim.model.world import WorldError, load_world
    path = declare(node, 'world_file', Parameter.Type.STRING,
                   'world file (YAML, docs/WORLD_FILE.md) shared with the batch simulator')
    if not path:
        raise NodeConfigError("parameter 'world_file' is required (got an empty string)")
    try:
        return load_world(path)
    except WorldError as e:
        raise NodeConfigError(f"parameter 'world_file': {e}") from None


def init_cli(parser: Any, argv: Sequence[str] | None = None) -> tuple[Any, Any]:
    """Start a CLI node that finishes its work itself on SIGINT/SIGTERM (recorder, replay).

    Parses the node's own arguments (ROS arguments removed), initialises rclpy without its
    signal handlers, and returns ``(args, stop)``: ``stop`` is a ``threading.Event`` set by
    SIGINT or SIGTERM, so the caller can close its files cleanly instead of being interrupted.
    """
    import signal
    import threading
    from rclpy.signals import SignalHandlerOptions
    from rclpy.utilities import remove_ros_args
    argv = list(sys.argv if argv is None else argv)
    args = parser.parse_args(remove_ros_args(argv)[1:])
    stop = threading.Event()
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    return args, stop


def run_node(factory: Callable[..., Node], args: Sequence[str] | None = None) -> int:
    """Jazzy main(): init, build, spin until Ctrl-C or shutdown, destroy, shut down.

    A `NodeConfigError` from the constructor is logged as an error and gives exit status 2.
    """
    rclpy.init(args=args)
    try:
        node = factory()
    except NodeConfigError as e:
        name = getattr(factory, 'NODE_NAME', getattr(factory, '__name__', 'node'))
        print(f'[ERROR] [{name}]: refusing to start: {e}', file=sys.stderr, flush=True)
        rclpy.try_shutdown()
        return 2
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RCLError:
        if node.context.ok():
            raise
        # Shut down (Ctrl-C) while a callback was publishing: a normal end.
    finally:
        on_exit = getattr(node, 'on_exit', None)
        if on_exit is not None:
            on_exit()
        node.destroy_node()
        rclpy.try_shutdown()
    return int(getattr(node, 'exit_code', 0))


def run_composed(argv: Sequence[str] | None = None) -> int:
    """Composed mode: simulator, mocap, sensor and every controller in one process.

    ``python -m lf_sim.nodes._common --robots FILE --params-file F [--params-file G ...]
    [--sim-args ...]``

    The nodes are exactly those of the separate processes, built with the same command-line
    arguments (``cli_args``: params files, ``__ns:=/<robot>`` for each controller, the leader's
    ``role`` and ``path``), and spun by one executor. ``--robots`` is the ``name role [args]``
    list that ``lf_sim.launch_tools prepare`` prints. The simulator shuts the process down at
    the end of the run.
    """
    import argparse
    import shlex
    ap = argparse.ArgumentParser(prog='python -m lf_sim.nodes._common')
    ap.add_argument('--robots', required=True)
    ap.add_argument('--params-file', action='append', default=[])
    ap.add_argument('--sim-args', nargs=argparse.REMAINDER, default=[])
    args = ap.parse_args(list(sys.argv[1:] if argv is None else argv))
    from lf_nav.nodes.controller import Controller
    from lf_sim.nodes.mocap import Mocap
    from lf_sim.nodes.sensor import Sensor
    from lf_sim.nodes.simulator import Simulator
    files = [a for f in args.params_file for a in ('--params-file', f)]
    rclpy.init()
    nodes: list = []
    try:
        nodes.append(Mocap(cli_args=['--ros-args', *files]))
        nodes.append(Sensor(cli_args=['--ros-args', *files]))
        with open(args.robots) as f:
            for line in f:
                if not line.strip():
                    continue
                name, _role, *extra = shlex.split(line)
                nodes.append(Controller(cli_args=['--ros-args', '-r', f'__ns:=/{name}', *files,
                                                  *extra]))
        nodes.append(Simulator(cli_args=['--ros-args', *files, *args.sim_args]))
    except ValueError as e:          # NodeConfigError and the controller's ParameterError
        print(f'[ERROR] [composed]: refusing to start: {e}', file=sys.stderr, flush=True)
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
        return 2
    from rclpy.executors import SingleThreadedExecutor
    executor = SingleThreadedExecutor()
    for node in nodes:
        executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RCLError:
        if rclpy.ok():
            raise
    finally:
        for node in nodes:
            on_exit = getattr(node, 'on_exit', None)
            if on_exit is not None:
                on_exit()
            node.destroy_node()
        rclpy.try_shutdown()
    return int(getattr(nodes[-1], 'exit_code', 0))


if __name__ == '__main__':
    raise SystemExit(run_composed())
