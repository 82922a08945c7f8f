"""Parameter tables of the lf_sim nodes (simulator, mocap, sensor, recorder), configs, checks.

Pure (no rclpy). Each node declares its table with `lf_nav.ros_toolkit.declare_all` and the
control law's parameters with `declare_core` (defaults: the world's; the spawn script gives
every value); docs/ROS_STACK.md shows the tables (generated, ``python -m lf_sim.param_docs``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from lf_nav.param_table import (KOBUKI_SPECS, LOCKSTEP, POSE_QOS, POSE_TOPIC,
                                WORLD_DESCRIPTION, WORLD_FILE, NodeConfigError, Spec,
                                config_class, pose_input_problems)
from lf_nav.rules import MAX_N_RAYS, MIN_N_RAYS
from lf_sim.kinematics import KOBUKI_DIAMETER

__all__ = ["NS", "SIMULATOR_PARAMETERS", "SimulatorConfig", "MOCAP_PARAMETERS", "MocapConfig",
           "SENSOR_PARAMETERS", "SensorConfig", "RECORDER_PARAMETERS", "Timing", "timing",
           "validate_mocap", "validate_sensor"]

NS = 1_000_000_000

SIMULATOR_PARAMETERS = (
    WORLD_DESCRIPTION,
    WORLD_FILE,
    Spec("physics_rate", "double", 50.0, "physics tick rate; T must be a whole number of ticks",
         "Hz", 1.0, 10000.0),
    Spec("exchange_rate", "double", 0.0, "rate of the exchange with the controllers: /clock, "
         "odom, (lockstep) tick_done and the latching of cmd_vel; its period is a whole number "
         "of physics ticks and divides T, and the latched commands are held through the "
         "limiter in between; 0 = physics_rate (spawn_robots.sh uses 10 Hz in lockstep)",
         "Hz", 0.0, 10000.0),
    Spec("ground_truth_rate", "double", 0.0, "rate of /<robot>/ground_truth (what mocap "
         "needs); a whole number of exchanges that divides T; 0 = every exchange "
         "(spawn_robots.sh uses the mocap rate)", "Hz", 0.0, 10000.0),
    Spec("clock_rate", "double", 0.0, "rate of /clock; a whole number of exchanges; 0 = every "
         "exchange (no lf node reads ROS time, they use the stamps, so a slower /clock only "
         "coarsens log stamps)", "Hz", 0.0, 10000.0),
    Spec("real_time_factor", "double", 1.0, "free-running: sim seconds per wall second (kept "
         "by catching up)", "", 1e-3, 1e4),
    # 0.06 s: with the controllers' default command_latency of 0.1 s this leaves 0.04 s
    # for their own response (tests/test_drive.py, docs/ROS_STACK.md "Free-running").
    Spec("max_catch_up", "double", 0.06, "free-running: most sim time one timer callback "
         "integrates to catch up with the wall clock (at least one exchange); a longer backlog "
         "is dropped and counted. Each caught-up tick is a tick of command latency for the "
         "controllers", "s; sim time", 0.0, 10.0),
    LOCKSTEP,
    *KOBUKI_SPECS,
    Spec("contact_distance", "double", KOBUKI_DIAMETER, "robot-robot physical contact: centre "
         "distance below this (Kobuki diameter)", "m", 0.0, 100.0),
    Spec("robot_radius", "double", KOBUKI_DIAMETER / 2.0, "robot-obstacle contact: centre "
         "inside an obstacle or closer than this to its boundary", "m", 0.0, 100.0),
    Spec("max_duration", "double", 0.0, "end after this much sim time (outcome duration); "
         "0 = world max_steps * T (outcome stuck, reason max_steps)", "s; sim time", 0.0, 1e9),
    Spec("stuck_window", "integer", 0, "stuck rule window K (lf_sim.model.stuck) in control "
         "periods; 0 = StuckRule.for_params", "periods", 0, 10 ** 9),
    Spec("stuck_eps", "double", 0.0, "stuck rule progress threshold; 0 = "
         "StuckRule.for_params", "m", 0.0, 1e3),
    Spec("tick_done_warn", "double", 5.0, "lockstep: warn (naming the robots) when a tick "
         "waits this long for tick_done", "s; wall time", 0.01, 1e6),
    Spec("republish_period", "double", 2.0, "lockstep: re-send the current tick (same stamp) "
         "when nothing happened for this long; 0 = never", "s; wall time", 0.0, 1e6),
    Spec("wait_for_graph", "bool", True, "before t = 0, wait until every robot has a "
         "ground-truth subscriber (mocap), a mocap-pose subscriber (sensor), an observation "
         "publisher and subscriber, a cmd_vel publisher, and in lockstep a tick_done "
         "publisher"),
    Spec("startup_timeout", "double", 120.0, "give up waiting for the graph after this long "
         "(outcome startup_failed, exit 1); 0 = never", "s; wall time", 0.0, 1e6),
    Spec("startup_delay", "double", 0.5, "wait this long after the graph is complete, for "
         "endpoints to match", "s; wall time", 0.0, 1e3),
    Spec("wait_for_nodes", "string", "", "comma-separated node names that must also be on the "
         "graph before t = 0 (the spawn script passes the recorder)"),
    Spec("defer_advance", "bool", True, "lockstep: advance from a guard condition served after "
         "the ready cmd_vel messages (false for executors that serve messages in arrival "
         "order, e.g. rclpy EventsExecutor)"),
    Spec("exit_on_end", "bool", True, "shut down when the run is over"),
    Spec("status_file", "string", "", "write the final status JSON here"),
    Spec("trajectory_file", "string", "", "write ground truth every control period T to this "
         "CSV"),
)
SimulatorConfig = config_class("SimulatorConfig", SIMULATOR_PARAMETERS,
                               "The simulator node's parameters (`SIMULATOR_PARAMETERS`).")

MOCAP_PARAMETERS = (
    WORLD_DESCRIPTION,
    WORLD_FILE,
    Spec("rate", "double", 20.0, "publication rate: stamps that are multiples of 1 / rate",
         "Hz", 1e-3, 10000.0),
    Spec("noise_std_xy", "double", 0.0, "std of the Gaussian position noise per axis", "m",
         0.0, 10.0),
    Spec("noise_std_yaw", "double", 0.0, "std of the Gaussian yaw noise", "rad", 0.0, 10.0),
    Spec("seed", "integer", 0, "seed of the noise and dropout draws (robot i draws from "
         "numpy.random.default_rng([seed, i]))", "", 0, 2 ** 31 - 1),
    Spec("latency", "double", 0.0, "delivery delay; the stamp stays the measurement time",
         "s; sim time", 0.0, 10.0),
    Spec("dropout", "double", 0.0, "probability that a pose is dropped", "", 0.0, 1.0),
    LOCKSTEP.with_default(False),
)
MocapConfig = config_class("MocapConfig", MOCAP_PARAMETERS,
                           "The mocap node's parameters (`MOCAP_PARAMETERS`).")

SENSOR_PARAMETERS = (
    WORLD_DESCRIPTION,
    WORLD_FILE,
    Spec("n_rays", "integer", 360, "rays of the emulated range sensor over 360 deg, (9)-(10) "
         "(the world file's rule for `sensing.n_rays`)", "", MIN_N_RAYS, MAX_N_RAYS,
         doc_default="world `sensing.n_rays`"),
    Spec("circles", "bool", False, "Appendix D mode: also report the obstacle circles hit",
         doc_default="world `sensing.circles`"),
    LOCKSTEP,
    Spec("max_pose_age", "double", 0.5, "free-running: oldest last-known pose used in an "
         "incomplete frame", "s; sim time", 0.0, 1e3),
    Spec("frame_timeout", "double", 0.1, "free-running: publish an incomplete frame once a "
         "pose this much newer arrives", "s; sim time", 0.0, 1e3),
    POSE_TOPIC,
    POSE_QOS,
)
SensorConfig = config_class("SensorConfig", SENSOR_PARAMETERS,
                            "The sensor node's parameters (`SENSOR_PARAMETERS`).")


#: The recorder's ROS parameters beside its command line (`lf_sim.nodes.world_param`
#: declares them): the run's world, which it stores in the bag with the control law's
#: parameters (docs/BAGS.md); neither set: no world stored.
RECORDER_PARAMETERS = (WORLD_DESCRIPTION, WORLD_FILE)


def validate_mocap(cfg: "MocapConfig") -> list[str]:
    """Every broken rule of a mocap config: lockstep refuses latency and dropout."""
    problems = []
    if cfg.lockstep and cfg.latency > 0.0:
        problems.append("parameter 'latency' must be 0 in lockstep (a late pose would stall "
                        "the lockstep)")
    if cfg.lockstep and cfg.dropout > 0.0:
        problems.append("parameter 'dropout' must be 0 in lockstep (a dropped pose would stall "
                        "the lockstep)")
    return problems


def validate_sensor(cfg: "SensorConfig", robots: list[str]) -> list[str]:
    """Every broken rule of a sensor config for the world's ``robots``: the pose input
    (`lf_nav.param_table.pose_input_problems`)."""
    return pose_input_problems(cfg.pose_topic, cfg.pose_qos, robots)


@dataclass(frozen=True)
class Timing:
    """The simulator's periods, all in integer nanoseconds of sim time.

    Attributes
    ----------
    dt_ns : int
        Physics tick.
    T_ns : int
        Control period T.
    exchange_ns, gt_ns, clock_ns : int
        Exchange, ground-truth and /clock periods (whole numbers of ticks / exchanges).
    max_ticks : int
        Ticks after which the run ends (``max_duration`` rounded up to whole exchanges, else
        the world's ``max_steps`` periods).
    duration_given : bool
        Whether ``max_duration`` set ``max_ticks``.
    max_catch_exchanges : int
        Most exchanges one free-running callback integrates (>= 1).
    """

    dt_ns: int
    T_ns: int
    exchange_ns: int
    gt_ns: int
    clock_ns: int
    max_ticks: int
    duration_given: bool
    max_catch_exchanges: int

    @property
    def ticks_per_T(self) -> int:
        """Physics ticks per control period."""
        return self.T_ns // self.dt_ns

    @property
    def substeps(self) -> int:
        """Physics ticks per exchange."""
        return self.exchange_ns // self.dt_ns


def _period_ns(name: str, rate: float, default_ns: int, unit_ns: int, unit: str,
               divides_ns: int | None = None) -> int:
    """Period [ns] of a rate parameter (0 = ``default_ns``), a multiple of ``unit_ns`` that
    divides ``divides_ns`` (T) when given; `NodeConfigError` naming the parameter otherwise."""
    period = int(round(NS / rate)) if rate > 0 else default_ns
    if period % unit_ns or (divides_ns is not None and divides_ns % period):
        raise NodeConfigError(
            f"parameter {name!r} = {rate:g} Hz: its period must be a whole number of {unit} "
            f'({unit_ns / NS:g} s)'
            + (f' and divide T = {divides_ns / NS:g} s' if divides_ns is not None else ''))
    return period


def timing(cfg: "SimulatorConfig", T: float, max_steps: int) -> Timing:
    """The periods of a simulator config for the control period ``T`` [s]; raises
    `NodeConfigError` naming the rate that does not fit."""
    dt_ns = int(round(NS / cfg.physics_rate))
    T_ns = int(round(NS * T))
    if T_ns % dt_ns:
        raise NodeConfigError(
            f"parameter 'physics_rate' = {cfg.physics_rate:g} Hz: the control period "
            f'T = {T:g} s must be a whole number of physics ticks')
    exchange_ns = _period_ns('exchange_rate', cfg.exchange_rate, dt_ns, dt_ns, 'physics ticks',
                             T_ns)
    gt_ns = _period_ns('ground_truth_rate', cfg.ground_truth_rate, exchange_ns, exchange_ns,
                       'exchanges', T_ns)
    clock_ns = _period_ns('clock_rate', cfg.clock_rate, exchange_ns, exchange_ns, 'exchanges')
    if cfg.max_duration > 0.0:
        # Rounded up to a whole number of exchanges: the run ends on an exchange.
        exchanges = int(math.ceil(cfg.max_duration * NS / exchange_ns - 1e-9))
        max_ticks, given = exchanges * (exchange_ns // dt_ns), True
    else:
        max_ticks, given = max_steps * (T_ns // dt_ns), False
    return Timing(dt_ns=dt_ns, T_ns=T_ns, exchange_ns=exchange_ns, gt_ns=gt_ns,
                  clock_ns=clock_ns, max_ticks=max_ticks, duration_given=given,
                  max_catch_exchanges=max(1, int(cfg.max_catch_up * NS / exchange_ns + 1e-9)))
