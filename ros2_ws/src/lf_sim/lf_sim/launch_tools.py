"""Pure helpers of scripts/spawn_robots.sh and scripts/run_hardware.sh: resolve the world,
write the run's ROS params file.

No rclpy. ``python -m lf_sim.launch_tools prepare ...`` is what the script calls: it reads the
world file (the only reader of it in a run; a generated group is written to the run folder as
an explicit world), checks the robot count, writes ``params.yaml`` for every node and prints one
``name role`` line per robot.

The params file has one section per node (``simulator``, ``mocap``, ``sensor``, ``recorder`` and
``/**/controller``). The world goes to the lf_sim nodes and the recorder as the text
``world_description`` (`lf_sim.model.world_description`), and the paper's parameters (the
world's, ``lf_nav.core.params``) as numbers to the simulator, the sensor, the recorder and every
controller, so all of them use the same values. The leader gets ``role:=leader`` and its path as
a flat ``[x0, y0, x1, y1, ...]`` array on its command line.

``prepare --hardware`` (scripts/run_hardware.sh, docs/HARDWARE.md) writes the sections of the
sensor, the controllers and the recorder only (`hardware_parameters`): wall-clock time
(``use_sim_time`` false), the pose input of the sensor and the leader (``pose_topic``,
``pose_qos``) and the controllers' ``twist_stamped``; no simulator, no mocap.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import fcntl
import math
import os
import random
from fractions import Fraction
from pathlib import Path
from typing import Any, Iterator, Sequence

__all__ = ["resolve_world", "mocap_rate_for", "exchange_rate_for", "ground_truth_rate_for",
           "node_parameters", "hardware_parameters", "leader_arguments", "write_params",
           "flag_specs", "flag_value", "prepare", "main", "leased_domain", "LOCK_DIR",
           "DOMAIN_RANGE", "KOBUKI_WATCHDOG_CHECK", "HARDWARE_ODOM_RATE", "hardware_summary"]


#: The lock files of ROS domain leases (`leased_domain`; spawn_robots.sh takes the same ones).
LOCK_DIR = os.path.join('/tmp', 'lf-ros-domain-locks')
# Fast DDS accepts domain ids 0..232; keep clear of 0 (the default every shell uses).
DOMAIN_RANGE = range(100, 233)


@contextlib.contextmanager
def leased_domain() -> Iterator[int]:
    """Lease a ROS domain id no other lf run or test on this machine holds (an flock per id).

    The lock is held until the context exits, so concurrent test runs (this one, CI, another
    developer's) never share a domain and never see each other's topics.
    """
    os.makedirs(LOCK_DIR, exist_ok=True)
    candidates = list(DOMAIN_RANGE)
    random.shuffle(candidates)
    for domain in candidates:
        fd = os.open(os.path.join(LOCK_DIR, f'{domain}.lock'), os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            continue
        try:
            yield domain
        finally:
            fcntl.flock(fd, fcntl.LOCK_UN)
            os.close(fd)
        return
    raise RuntimeError(f'no free ROS domain in {DOMAIN_RANGE}')


def resolve_world(world_file: str, count: int | None, run_dir: str,
                  write: bool = True) -> tuple[str, Any]:
    """Load the world; for ``robots: {generate: ...}`` write the drawn group to ``run_dir``.

    Parameters
    ----------
    world_file : str
        The world file.
    count : int or None
        Number of robots requested; must equal the world's (or replaces ``generate.count``).
    run_dir : str
        The run folder (gets ``world.yaml``, the resolved world, when the group is generated).
    write : bool
        False: check only, write no ``world.yaml``.

    Returns
    -------
    (path, World)
        The world file of the run (``world_file`` or the one written), and the loaded world.

    Raises
    ------
    WorldError
        A bad world file, or ``count`` does not match a world with listed robots.
    """
    from lf_sim.model.world import WorldError, load_world, world_from_mapping
    from lf_sim.model.world_description import describe_world
    world = load_world(world_file)
    if world.generate is None:
        if count is not None and count != len(world.robots):
            raise WorldError(world_file, [
                f"robots: the world lists {len(world.robots)} robots, {count} requested (N must "
                "match the world; a world with robots: {generate: {count, seed}} takes any N)"])
        return str(Path(world_file).resolve()), world
    if count is not None and count != world.generate["count"]:
        raw = {**world.raw, "robots": {"generate": {**world.generate, "count": int(count)}}}
        world = world_from_mapping(raw, base_dir=world.base_dir, source=world.source)
    if not write:
        return str(Path(run_dir) / "world.yaml"), world
    out = Path(run_dir) / "world.yaml"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(describe_world(world))
    return str(out.resolve()), load_world(out)


def mocap_rate_for(physics_rate: float, T: float, max_rate: float = 20.0, *,
                   lockstep: bool = False, lockstep_max_period: float = 0.5) -> float:
    """Return the default mocap rate [Hz]: a period that is a whole number of physics ticks and
    divides the control period T (so every boundary k T has a pose).

    Free-running: the fastest such rate <= ``max_rate`` (a controller plans from the first
    observation after the boundary, so it wants them soon). Lockstep: the slowest one whose
    period is at most ``lockstep_max_period`` (1/T for T <= 0.5 s): a lockstep controller plans
    only from the observation stamped at the boundary, so poses in between only cost work; the
    cap keeps the newest observation well inside the controllers' observation_timeout (1 s).
    """
    dt = Fraction(1, 1) / Fraction(physics_rate).limit_denominator(10 ** 6)
    t = Fraction(T).limit_denominator(10 ** 6)
    n_ticks = t / dt
    if n_ticks.denominator != 1:
        raise ValueError(f"T = {T} s is not a whole number of physics ticks at {physics_rate} Hz")
    ticks = int(n_ticks)
    divisors = [k for k in range(1, ticks + 1) if ticks % k == 0]
    if lockstep:
        fit = [k for k in divisors if float(k * dt) <= lockstep_max_period + 1e-9]
        return float(1 / (max(fit) * dt)) if fit else float(1 / dt)
    for k in divisors:
        if 1.0 / float(k * dt) <= max_rate + 1e-9:
            return float(1 / (k * dt))
    return 1.0 / T


def exchange_rate_for(physics_rate: float, T: float, *, lockstep: bool,
                      max_period: float = 0.1, min_per_period: int = 5) -> float:
    """Return the default exchange rate [Hz] of the simulator with the controllers.

    Free-running: the physics rate (the controller's free-running braking plan allows for three
    odometry intervals of lag, so it wants them short). Lockstep: the slowest rate whose period
    is a whole number of physics ticks, divides T, is at most ``max_period`` (real Kobuki drivers
    take cmd_vel at 10-20 Hz) and leaves at least ``min_per_period`` exchanges per period T:
    10 Hz for 50 Hz physics and T = 0.5 s, the physics rate for T = 0.1 s.
    """
    if not lockstep:
        return float(physics_rate)
    dt = Fraction(1, 1) / Fraction(physics_rate).limit_denominator(10 ** 6)
    n_ticks = Fraction(T).limit_denominator(10 ** 6) / dt
    if n_ticks.denominator != 1:
        raise ValueError(f"T = {T} s is not a whole number of physics ticks at {physics_rate} Hz")
    ticks = int(n_ticks)
    best = 1
    for k in range(1, ticks + 1):
        if ticks % k == 0 and float(k * dt) <= max_period + 1e-12 \
                and ticks // k >= min_per_period:
            best = k
    return float(1 / (best * dt))


def ground_truth_rate_for(exchange_rate: float, mocap_rate: float) -> float:
    """Return the simulator's ``ground_truth_rate``: the mocap rate when its period is a whole
    number of exchanges, else 0 (every exchange)."""
    ratio = Fraction(exchange_rate).limit_denominator(10 ** 6) / \
        Fraction(mocap_rate).limit_denominator(10 ** 6)
    return float(mocap_rate) if ratio.denominator == 1 else 0.0


def _core_values(params: Any) -> dict[str, float]:
    return {f.name: float(getattr(params, f.name)) for f in dataclasses.fields(params)}


def node_parameters(world: Any, *, lockstep: bool, physics_rate: float,
                    real_time_factor: float, mocap_rate: float | None, run_dir: str,
                    max_duration: float = 0.0, exchange_rate: float | None = None,
                    cmd_vel_timeout: float | None = None) -> dict[str, dict]:
    """Return the params-file mapping {node: {"ros__parameters": {...}}} for one run.

    The simulator, mocap, sensor and recorder get the world as ``world_description``
    (`lf_sim.model.world_description`); the simulator, sensor, recorder and every controller
    get every parameter of the control law as a number. ``exchange_rate`` None picks
    `exchange_rate_for`; the simulator's ground truth and /clock go out at the mocap rate
    (`ground_truth_rate_for`), and each controller is told the exchange period and the physics
    tick (its lockstep braking plan, ``lf_nav.drive.lockstep_lag``). ``cmd_vel_timeout``
    (the base's watchdog t_w) goes to the simulator and every controller alike; None leaves
    both at their common default (`lf_nav.drive.KOBUKI`).
    """
    from lf_nav.core.params import PRESETS
    from lf_sim.model.world_description import describe_world
    core = _core_values(world.params)
    described = {"world_description": describe_world(world)}
    rate = mocap_rate or mocap_rate_for(physics_rate, world.params.T, lockstep=lockstep)
    exchange = exchange_rate or exchange_rate_for(physics_rate, world.params.T,
                                                  lockstep=lockstep)
    sim = {**described, "physics_rate": float(physics_rate),
           "exchange_rate": float(exchange),
           "ground_truth_rate": ground_truth_rate_for(exchange, rate),
           # /clock with the ground truth: no lf node reads ROS time (they use the stamps).
           "clock_rate": ground_truth_rate_for(exchange, rate),
           "real_time_factor": float(real_time_factor), "lockstep": bool(lockstep),
           "max_duration": float(max_duration),
           "status_file": str(Path(run_dir) / "status.json"),
           "trajectory_file": str(Path(run_dir) / "ground_truth.csv"), **core}
    mocap = {"use_sim_time": True, **described, "rate": float(rate),
             "lockstep": bool(lockstep)}
    sensor = {"use_sim_time": True, **described, "lockstep": bool(lockstep),
              "n_rays": int(world.n_rays), "circles": bool(world.circles_mode), **core}
    controller = {"use_sim_time": True, "lockstep": bool(lockstep), "role": "follower",
                  "real_time_factor": float(real_time_factor),
                  "physics_tick": 1.0 / float(physics_rate), "odom_interval": 1.0 / exchange,
                  "use_circles": bool(world.circles_mode), "method": world.method,
                  "extended_terms": ",".join(world.raw.get("extended_terms") or []), **core}
    if world.params_source in PRESETS:
        controller["preset"] = world.params_source
    if cmd_vel_timeout is not None:
        sim["cmd_vel_timeout"] = controller["cmd_vel_timeout"] = float(cmd_vel_timeout)
    recorder = {"use_sim_time": True, **described, **core}
    return {"simulator": {"ros__parameters": sim}, "mocap": {"ros__parameters": mocap},
            "sensor": {"ros__parameters": sensor},
            "/**/controller": {"ros__parameters": controller},
            "recorder": {"ros__parameters": recorder}}


#: kobuki_node checks its cmd_vel watchdog on a 10 Hz timer, so a command can act up to
#: ``cmd_vel_timeout`` + 0.1 s [s]: the controllers' ``physics_tick`` on hardware (they plan
#: for a watchdog of cmd_vel_timeout + physics_tick, `lf_nav.config.drive_limits`).
KOBUKI_WATCHDOG_CHECK = 0.1
#: kobuki_node publishes odometry with every sensor packet, 50 Hz [Hz].
HARDWARE_ODOM_RATE = 50.0


def hardware_parameters(world: Any, *, pose_topic: str, pose_qos: str, twist_stamped: bool,
                        run_dir: str, cmd_vel_timeout: float | None = None) -> dict[str, dict]:
    """Return the params-file mapping of a run on real robots (scripts/run_hardware.sh).

    The sections of `node_parameters` for the sensor, the controllers and the recorder (the
    world, the control law's parameters), with wall-clock time (``use_sim_time`` false: the
    nodes use the stamps of kobuki_node's odometry and of the mocap), the pose input
    ``pose_topic`` / ``pose_qos`` for the sensor and the leader, ``twist_stamped`` for the
    controllers, the Kobuki's odometry interval and its watchdog check
    (`KOBUKI_WATCHDOG_CHECK`, as ``physics_tick``). No simulator, no mocap section.
    """
    sim = node_parameters(world, lockstep=False, physics_rate=HARDWARE_ODOM_RATE,
                          real_time_factor=1.0, mocap_rate=None, run_dir=run_dir,
                          cmd_vel_timeout=cmd_vel_timeout)
    pose = {"pose_topic": pose_topic, "pose_qos": pose_qos}
    out = {name: sim[name] for name in ("sensor", "/**/controller", "recorder")}
    for section in out.values():
        section["ros__parameters"]["use_sim_time"] = False
    out["sensor"]["ros__parameters"].update(pose)
    out["/**/controller"]["ros__parameters"].update(
        pose, twist_stamped=bool(twist_stamped), physics_tick=KOBUKI_WATCHDOG_CHECK)
    return out


def leader_arguments(world: Any) -> list[str]:
    """Return the ``-p`` arguments that make a controller the world's leader."""
    flat = ",".join(repr(float(v)) for p in world.path for v in p)
    return ["-p", "role:=leader", "-p", f"path:=[{flat}]"]


def write_params(mapping: dict, path: str) -> None:
    """Write a params mapping ({node: {"ros__parameters": ...}}) as a ROS 2 params file."""
    from lf_nav.params_file import write_params_file
    write_params_file({node: section["ros__parameters"] for node, section in mapping.items()},
                      path)


def flag_specs() -> dict[str, Any]:
    """The numeric flags of spawn_robots.sh, each with the node parameter (`Spec`) whose rule
    it follows: the script refuses what the node would refuse, with the same numbers."""
    from lf_nav.param_table import Spec
    from lf_sim.config import MOCAP_PARAMETERS, SIMULATOR_PARAMETERS
    sim = {s.name: s for s in SIMULATOR_PARAMETERS}     # cmd_vel_timeout: the controllers' too
    return {"--duration": sim["max_duration"], "--rtf": sim["real_time_factor"],
            "--physics-rate": sim["physics_rate"], "--exchange-rate": sim["exchange_rate"],
            "--mocap-rate": next(s for s in MOCAP_PARAMETERS if s.name == "rate"),
            "--cmd-vel-timeout": sim["cmd_vel_timeout"],
            "--timeout": Spec("timeout", "double", 0.0, "wall-clock limit of a run; 0 = none",
                              "s; wall time", 0.0, 1e9)}


def flag_value(flag: str, text: str | None) -> float | None:
    """The number of a spawn_robots.sh flag (None when not given), checked by `flag_specs`.

    Raises
    ------
    lf_nav.errors.InputError
        Naming the flag, the rule, the value and the node parameter it becomes.
    """
    from lf_nav.errors import InputError
    from lf_nav.param_table import spec_problem
    from lf_nav.rules import echo
    if text is None:
        return None
    spec = flag_specs()[flag]
    try:
        value = float(text)
    except ValueError:
        value = None
    problem = "must be a number" if value is None else spec_problem(spec, value)
    if problem:
        unit = f" [{spec.unit}]" if spec.unit else ""
        node = "" if flag == "--timeout" else f"; the nodes' parameter {spec.name!r}"
        raise InputError(f"{flag} {problem}{unit} (got {echo(text)}{node})")
    return value


def prepare(args: argparse.Namespace, *, write: bool) -> list[str]:
    """Check every input of a run, then (``write``) write its files; the ``name role`` lines.

    In order: the output folders (``--out``, ``--bag``), the numbers of the flags
    (`flag_value`), the user's params file, the method, the world file and the robot count,
    then the simulator's own timing rules
    (`lf_sim.config.timing`) on the parameters it will get. Nothing is written before every
    check passed; with ``write`` False nothing is written at all (``prepare --check``).
    """
    from lf_nav.core.extended import METHODS
    from lf_nav.errors import InputError, check_input_file, check_output_dir
    from lf_nav.rules import echo
    check_output_dir(args.out, "--out")
    if args.bag is not None:                 # given: "" is refused, not taken for "no bag"
        if args.bag and Path(args.bag).exists():
            raise InputError(f"--bag {args.bag!r} exists already (a bag is never overwritten)")
        check_output_dir(args.bag, "--bag")
    numbers = {flag: flag_value(flag, getattr(args, flag[2:].replace("-", "_")))
               for flag in flag_specs()}
    T_override = None
    if args.params is not None:
        from lf_nav.params_file import read_params_file
        sections = read_params_file(check_input_file(args.params, "--params"))
        for name in ("/**", "simulator"):
            T_override = sections.get(name, {}).get("T", T_override)
        if T_override is not None:
            from lf_nav.rules import number_problem
            problem = number_problem(T_override, lo=0.0, lo_open=True)
            if problem:
                raise InputError(f"--params {args.params!r}: T {problem} [s] "
                                 f"(got {T_override!r})")
    if args.method is not None and args.method not in METHODS:
        raise InputError(f"--method must be one of {', '.join(METHODS)} (got {echo(args.method)})")
    check_input_file(args.world, "--world")
    _, world = resolve_world(args.world, args.n, args.out, write=False)
    if args.method:
        world = world.with_method(args.method)
    if args.hardware:
        mapping = _hardware_mapping(args, world, numbers)
    else:
        mapping = _simulation_mapping(args, world, numbers, T_override)
    if write:
        from lf_sim.model.world_description import describe_world
        Path(args.out).mkdir(parents=True, exist_ok=True)
        if world.generate is not None:      # the drawn group, as an explicit world
            (Path(args.out) / "world.yaml").write_text(describe_world(world))
        write_params(mapping, str(Path(args.out) / "params.yaml"))
    return [" ".join([name, "leader" if i == world.leader else "follower",
                      " ".join(leader_arguments(world)) if i == world.leader else ""]).rstrip()
            for i, name in enumerate(world.names)]


def _hardware_mapping(args: argparse.Namespace, world: Any,
                      numbers: dict[str, float | None]) -> dict[str, dict]:
    """The checks of run_hardware.sh's own flags, then `hardware_parameters`."""
    from lf_nav.errors import InputError
    from lf_nav.param_table import POSE_QOS_CHOICES
    from lf_nav.rules import echo, topic_name_problem, topic_template_problem
    problem = topic_template_problem(args.pose_topic, world.names)
    if problem is not None:
        raise InputError(f"--pose-topic {problem}")
    if args.pose_qos not in POSE_QOS_CHOICES:
        raise InputError(f"--pose-qos must be one of {', '.join(POSE_QOS_CHOICES)} (got "
                         f"{args.pose_qos!r})")
    if args.cmd_vel_topic is not None:
        problem = topic_name_problem(args.cmd_vel_topic)
        if problem is not None:
            raise InputError(f"--cmd-vel-topic {problem} (got {echo(args.cmd_vel_topic)}; "
                             f"relative names resolve in /<robot>)")
    return hardware_parameters(world, pose_topic=args.pose_topic, pose_qos=args.pose_qos,
                               twist_stamped=args.twist_stamped, run_dir=args.out,
                               cmd_vel_timeout=numbers["--cmd-vel-timeout"])


def _simulation_mapping(args: argparse.Namespace, world: Any,
                        numbers: dict[str, float | None],
                        T_override: float | None) -> dict[str, dict]:
    """`node_parameters` of a simulated run, checked against the simulator's timing rules."""
    from lf_nav.errors import InputError
    from lf_nav.param_table import config_defaults
    from lf_sim.config import SimulatorConfig, timing
    physics = numbers["--physics-rate"] or 50.0
    try:
        mapping = node_parameters(world, lockstep=args.lockstep, physics_rate=physics,
                                  real_time_factor=numbers["--rtf"] or 1.0,
                                  mocap_rate=numbers["--mocap-rate"], run_dir=args.out,
                                  max_duration=numbers["--duration"] or 0.0,
                                  exchange_rate=numbers["--exchange-rate"],
                                  cmd_vel_timeout=numbers["--cmd-vel-timeout"])
        sim = mapping["simulator"]["ros__parameters"]
        fields = {s.name for s in SimulatorConfig.TABLE}
        cfg = config_defaults(SimulatorConfig, **{k: v for k, v in sim.items() if k in fields})
        timing(cfg, float(world.params.T if T_override is None else T_override),
               world.max_steps)
    except InputError:
        raise
    except ValueError as e:                 # NodeConfigError, or a rate that does not fit T
        raise InputError(f"--physics-rate {physics:g} / --exchange-rate / --mocap-rate: "
                         f"{e}") from None
    return mapping


def main(argv: Sequence[str] | None = None) -> int:
    """CLI: ``prepare --world F --out DIR [--n N] [--check] ...`` (prints ``name role`` per
    robot; ``--check``: only check, write nothing) and ``summary STATUS [--bag B]
    [--signal NAME]``."""
    from lf_nav.core.extended import METHODS
    from lf_nav.errors import cli_main
    ap = argparse.ArgumentParser(prog="python -m lf_sim.launch_tools")
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("prepare", help="resolve the world and write DIR/params.yaml")
    p.add_argument("--world", required=True)
    p.add_argument("--out", required=True, help="run folder")
    p.add_argument("--n", type=int)
    p.add_argument("--lockstep", action="store_true")
    for flag in flag_specs():
        p.add_argument(flag, metavar="X", help="checked as the node parameter it becomes")
    p.add_argument("--params", help="the user's params file (checked, and its T used)")
    p.add_argument("--bag", help="the bag folder (checked: must not exist)")
    p.add_argument("--method", help=f"override the world's method: one of "
                   f"{', '.join(METHODS)} (docs/BEYOND.md)")
    p.add_argument("--check", action="store_true", help="check every input, write nothing")
    from lf_nav.param_table import DEFAULT_POSE_TOPIC, POSE_QOS_CHOICES
    p.add_argument("--hardware", action="store_true",
                   help="real robots (run_hardware.sh): sensor, controllers, recorder only")
    p.add_argument("--pose-topic", default=DEFAULT_POSE_TOPIC, help="--hardware: the pose "
                   "topic template ({robot}: each robot's name)")
    p.add_argument("--pose-qos", default=POSE_QOS_CHOICES[0],
                   help=f"--hardware: one of {', '.join(POSE_QOS_CHOICES)}")
    p.add_argument("--cmd-vel-topic", help="--hardware: the bases' velocity topic (checked)")
    p.add_argument("--twist-stamped", action="store_true",
                   help="--hardware: the controllers publish TwistStamped")
    s = sub.add_parser("summary", help="one-line outcome from DIR/status.json")
    s.add_argument("status", nargs="?", default="", help="DIR/status.json (not --hardware)")
    s.add_argument("--bag", default="")
    s.add_argument("--signal", default="", help="the run was interrupted by this signal")
    s.add_argument("--failed", default="", help="this node exited early and ended the run")
    s.add_argument("--hardware", action="store_true", help="a run_hardware.sh run (no "
                   "simulator, no status): the outcome from --signal / --failed and --wall")
    s.add_argument("--wall", type=float, default=0.0, help="--hardware: the run's wall time [s]")
    args = ap.parse_args(argv)
    if args.cmd == "summary":
        if args.hardware:
            return hardware_summary(args.bag, args.signal, args.failed, args.wall)
        return _summary(args.status, args.bag, args.signal, args.failed)

    def body() -> int:
        lines = prepare(args, write=not args.check)
        if not args.check:
            print("\n".join(lines))
        return 0
    return cli_main("run_hardware" if args.hardware else "spawn_robots", body)


def hardware_summary(bag: str, signal: str = "", failed: str = "", wall: float = 0.0) -> int:
    """Print the one outcome line of a run_hardware.sh run: ``outcome=interrupted
    signal=SIGINT`` (the normal end: Ctrl-C), or ``outcome=node_failed node=NAME`` (a node
    exited early); then its wall time and bag. Returns 0 for an interrupted run, else 1."""
    if failed:
        outcome = f"outcome=node_failed node={failed}" + (f" signal={signal}" if signal else "")
    else:
        outcome = f"outcome=interrupted signal={signal or '-'}"
    print(f"{outcome} wall_time={wall:.1f}s bag={bag or '-'}")
    return 1 if failed else 0


def _summary(status_path: str, bag: str, signal: str = "", failed: str = "") -> int:
    """Print the run's one outcome line; ``signal``: the run was interrupted by it (the line
    says so even when the simulator wrote no status); ``failed``: the node whose early exit
    ended the run (``outcome=node_failed node=NAME``, whatever the simulator recorded)."""
    import json
    sig = f" signal={signal}" if signal else ""
    if failed:
        sig += f" node={failed}"
    try:
        with open(status_path) as f:
            st = json.load(f)
    except (OSError, ValueError) as e:
        if signal or failed:
            print(f"outcome={'node_failed' if failed else 'interrupted'}{sig} (before the "
                  f"simulator reported a status) "
                  f"bag={bag or '-'}")
        else:
            print(f"outcome=unknown (no status: {e}) bag={bag or '-'}")
        return 1

    def fmt(v: Any) -> str:
        return "-" if v is None else (f"{v:.3f}" if isinstance(v, float) and math.isfinite(v)
                                      else str(v))
    outcome = "node_failed" if failed else st["outcome"]
    print(f"outcome={outcome}{sig} steps={st['steps']} sim_time={fmt(st['sim_time'])}s "
          f"rtf={fmt(st.get('rtf'))} startup_time={fmt(st.get('startup_time'))}s "
          f"contacts={st['contacts']} violations={st['violations']} "
          f"gn_disconnected_steps={st['gn_disconnected_steps']} "
          f"min_distance={fmt(st['min_robot_distance'])} "
          f"min_obstacle_distance={fmt(st['min_obstacle_distance'])} "
          f"held_periods={st.get('held_periods', '-')} "
          f"late_commands={st.get('late_commands', '-')} bag={bag or '-'}")
    return 0 if st["outcome"] in ("success", "duration") else 1


if __name__ == "__main__":
    raise SystemExit(main())
