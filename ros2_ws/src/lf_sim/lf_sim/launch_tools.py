"""Pure helpers of scripts/spawn_robots.sh: resolve the world, write the run's ROS params file.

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
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import sys
from fractions import Fraction
from pathlib import Path
from typing import Any, Sequence

__all__ = ["resolve_world", "mocap_rate_for", "exchange_rate_for", "ground_truth_rate_for",
           "node_parameters", "leader_arguments",
           "write_params", "main"]


def resolve_world(world_file: str, count: int | None, run_dir: str) -> tuple[str, Any]:
    """Load the world; for ``robots: {generate: ...}`` write the drawn group to ``run_dir``.

    Parameters
    ----------
    world_file : str
        The world file.
    count : int or None
        Number of robots requested; must equal the world's (or replaces ``generate.count``).
    run_dir : str
        The run folder (gets ``world.yaml``, the resolved world, when the group is generated).

    Returns
    -------
    (path, World)
        The world file of the run (``world_file`` or the one written), and the loaded world.

    Raises
    ------
    ValueError
        When ``count`` does not match a world with listed robots.
    """
    from lf_sim.model.world import load_world, world_from_mapping
    from lf_sim.model.world_description import describe_world
    world = load_world(world_file)
    if world.generate is None:
        if count is not None and count != len(world.robots):
            raise ValueError(f"{world_file} lists {len(world.robots)} robots, {count} requested "
                             "(use a world with robots: {generate: {count, seed}} for any N)")
        return str(Path(world_file).resolve()), world
    if count is not None and count != world.generate["count"]:
        raw = {**world.raw, "robots": {"generate": {**world.generate, "count": int(count)}}}
        world = world_from_mapping(raw, base_dir=world.base_dir, source=world.source)
    out = Path(run_dir) / "world.yaml"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(describe_world(world))
    return str(out.resolve()), load_world(out)


def mocap_rate_for(physics_rate: float, T: float, max_rate: float = 20.0) -> float:
    """Return the fastest mocap rate <= max_rate [Hz] whose period is a whole number of physics
    ticks and divides the control period T (so every boundary k T has a pose).
    """
    dt = Fraction(1, 1) / Fraction(physics_rate).limit_denominator(10 ** 6)
    t = Fraction(T).limit_denominator(10 ** 6)
    n_ticks = t / dt
    if n_ticks.denominator != 1:
        raise ValueError(f"T = {T} s is not a whole number of physics ticks at {physics_rate} Hz")
    ticks = int(n_ticks)
    for k in range(1, ticks + 1):
        if ticks % k == 0 and 1.0 / float(k * dt) <= max_rate + 1e-9:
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
                    max_duration: float = 0.0, exchange_rate: float | None = None
                    ) -> dict[str, dict]:
    """Return the params-file mapping {node: {"ros__parameters": {...}}} for one run.

    The simulator, mocap, sensor and recorder get the world as ``world_description``
    (`lf_sim.model.world_description`); the simulator, sensor, recorder and every controller
    get every parameter of the control law as a number. ``exchange_rate`` None picks
    `exchange_rate_for`; the simulator's ground truth and /clock go out at the mocap rate
    (`ground_truth_rate_for`), and each controller is told the exchange period and the physics
    tick (its lockstep braking plan, ``lf_nav.drive.lockstep_lag``).
    """
    from lf_nav.core.params import PRESETS
    from lf_sim.model.world_description import describe_world
    core = _core_values(world.params)
    described = {"world_description": describe_world(world)}
    rate = mocap_rate or mocap_rate_for(physics_rate, world.params.T)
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
                  "physics_tick": 1.0 / float(physics_rate), "odom_interval": 1.0 / exchange,
                  "use_circles": bool(world.circles_mode), "method": world.method,
                  "extended_terms": ",".join(world.raw.get("extended_terms") or []), **core}
    if world.params_source in PRESETS:
        controller["preset"] = world.params_source
    recorder = {"use_sim_time": True, **described, **core}
    return {"simulator": {"ros__parameters": sim}, "mocap": {"ros__parameters": mocap},
            "sensor": {"ros__parameters": sensor},
            "/**/controller": {"ros__parameters": controller},
            "recorder": {"ros__parameters": recorder}}


def leader_arguments(world: Any) -> list[str]:
    """Return the ``-p`` arguments that make a controller the world's leader."""
    flat = ",".join(repr(float(v)) for p in world.path for v in p)
    return ["-p", "role:=leader", "-p", f"path:=[{flat}]"]


def write_params(mapping: dict, path: str) -> None:
    """Write a params mapping ({node: {"ros__parameters": ...}}) as a ROS 2 params file."""
    from lf_nav.params_file import write_params_file
    write_params_file({node: section["ros__parameters"] for node, section in mapping.items()},
                      path)


def main(argv: Sequence[str] | None = None) -> int:
    """CLI: ``prepare --world F --out DIR [--n N] ...`` (prints ``name role`` per robot)."""
    from lf_nav.core.extended import METHODS
    ap = argparse.ArgumentParser(prog="python -m lf_sim.launch_tools")
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("prepare", help="resolve the world and write DIR/params.yaml")
    p.add_argument("--world", required=True)
    p.add_argument("--out", required=True, help="run folder")
    p.add_argument("--n", type=int)
    p.add_argument("--lockstep", action="store_true")
    p.add_argument("--rtf", type=float, default=1.0)
    p.add_argument("--physics-rate", type=float, default=50.0)
    p.add_argument("--mocap-rate", type=float)
    p.add_argument("--exchange-rate", type=float)
    p.add_argument("--duration", type=float, default=0.0)
    p.add_argument("--method", choices=METHODS,
                   help="override the world's method (docs/BEYOND.md)")
    s = sub.add_parser("summary", help="one-line outcome from DIR/status.json")
    s.add_argument("status")
    s.add_argument("--bag", default="")
    args = ap.parse_args(argv)
    if args.cmd == "summary":
        return _summary(args.status, args.bag)
    from lf_sim.model.world import WorldError
    os.makedirs(args.out, exist_ok=True)
    try:
        _, world = resolve_world(args.world, args.n, args.out)
        if args.method:
            world = world.with_method(args.method)
        mapping = node_parameters(world, lockstep=args.lockstep,
                                  physics_rate=args.physics_rate, real_time_factor=args.rtf,
                                  mocap_rate=args.mocap_rate, run_dir=args.out,
                                  max_duration=args.duration,
                                  exchange_rate=args.exchange_rate)
    except (ValueError, WorldError) as e:
        print(f"spawn_robots: {e}", file=sys.stderr)
        return 2
    write_params(mapping, str(Path(args.out) / "params.yaml"))
    for i, name in enumerate(world.names):
        extra = " ".join(leader_arguments(world)) if i == world.leader else ""
        print(name, "leader" if i == world.leader else "follower", extra)
    return 0


def _summary(status_path: str, bag: str) -> int:
    import json
    try:
        with open(status_path) as f:
            st = json.load(f)
    except (OSError, ValueError) as e:
        print(f"outcome=unknown (no status: {e}) bag={bag or '-'}")
        return 1

    def fmt(v: Any) -> str:
        return "-" if v is None else (f"{v:.3f}" if isinstance(v, float) and math.isfinite(v)
                                      else str(v))
    print(f"outcome={st['outcome']} steps={st['steps']} sim_time={fmt(st['sim_time'])}s "
          f"rtf={fmt(st.get('rtf'))} contacts={st['contacts']} violations={st['violations']} "
          f"gn_disconnected_steps={st['gn_disconnected_steps']} "
          f"min_distance={fmt(st['min_robot_distance'])} "
          f"min_obstacle_distance={fmt(st['min_obstacle_distance'])} bag={bag or '-'}")
    return 0 if st["outcome"] in ("success", "duration") else 1


if __name__ == "__main__":
    raise SystemExit(main())
