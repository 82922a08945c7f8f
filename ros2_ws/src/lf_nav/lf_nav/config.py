"""The controller node's parameter table, its frozen config and its one `validate`.

Pure (no rclpy). The control law's own parameters are `lf_nav.core.params.PARAMETER_TABLE`,
declared beside these with defaults from ``preset``; docs/CONTROLLER.md shows both tables.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import NDArray

from lf_nav import drive
from lf_nav.core.extended import DEFAULT_TERMS, TERMS, method_flags
from lf_nav.core.params import PRESETS
from lf_nav.param_table import (KOBUKI_SPECS, LOCKSTEP, POSE_QOS, POSE_TOPIC, Spec,
                                config_class, pose_input_problems)
from lf_nav.rules import MIN_PATH_POINTS, echo, path_problems

__all__ = ["ROLES", "DEFAULT_DT", "CONTROLLER_PARAMETERS", "ControllerConfig", "validate",
           "leader_path", "drive_limits"]

ROLES = ("leader", "follower")
#: Odometry interval assumed until two odometry messages have been seen, unless the parameter
#: ``odom_interval`` gives it [s].
DEFAULT_DT = 0.05

CONTROLLER_PARAMETERS = (
    Spec("preset", "string", "simulation",
         f"preset providing the control law's defaults: {', '.join(sorted(PRESETS))}"),
    Spec("outside_guarantees", "bool", False,
         "run even if orderings or Theorem 1-2 conditions are broken (warn only; ranges always "
         "refuse)"),
    Spec("strict", "bool", False, "treat broken Theorem 3 conditions (52), (53) as errors"),
    Spec("role", "string", "follower", "'leader' or 'follower'; the leader follows `path`, "
         "followers cannot tell who the leader is"),
    Spec("path", "numbers", None, "leader's target path [x0, y0, x1, y1, ...] (doubles or "
         "integers), at least two points, finite, no point repeating the previous one "
         "(the world file's rules)", "m; world frame"),
    dataclasses.replace(POSE_TOPIC, description="leader only (its own pose): "
                        + POSE_TOPIC.description + "; a remap of the relative name mocap_pose "
                        "wins"),
    dataclasses.replace(POSE_QOS, description="leader only: " + POSE_QOS.description),
    Spec("twist_stamped", "bool", False, "publish cmd_vel as geometry_msgs/TwistStamped (frame "
         "<robot>/base_link, stamp = the odometry's) instead of Twist, for bases driven by "
         "diff_drive_controller; the simulator takes Twist"),
    Spec("deactivation", "bool", True,
         "link deactivation (24); false keeps every E_n link (Fig. 7 comparison)"),
    Spec("use_circles", "bool", False,
         "u_bar_obs from the observation's circles, Appendix D (104)-(108)"),
    Spec("method", "string", "paper",
         "control law: 'paper' (Sec. IV exactly) or 'extended' (docs/BEYOND.md: another "
         "direction v_i, the same bounds (36)-(50))"),
    Spec("extended_terms", "string", "",
         f"method 'extended' only: comma-separated terms for ablations ({', '.join(TERMS)}); "
         f"empty = the default set ({', '.join(DEFAULT_TERMS)})"),
    LOCKSTEP.with_default(False),
    Spec("observation_timeout", "double", 1.0, "an observation (or the leader's mocap pose) "
         "older than this stops the robot", "s; sim time", 1e-3, math.inf),
    Spec("max_stamp_skew", "double", 0.3, "an observation or mocap pose stamped more than "
         "this ahead of the robot's newest odometry is rejected and the robot stops (covers "
         "the order in which odometry and observations of one instant arrive: keep it >= 2 "
         "odometry intervals)", "s; sim time", 0.0, math.inf),
    Spec("lockstep_wait_timeout", "double", 10.0, "lockstep: give up waiting for the boundary "
         "observation after this, stop and publish tick_done", "s; wall time", 0.1, math.inf),
    Spec("command_latency", "double", 0.1, "free-running only: extra delay with which the base "
         "may apply a cmd_vel; the braking plan allows for it (lockstep uses 0)",
         "s; sim time", 0.0, math.inf),
    Spec("real_time_factor", "double", 1.0, "free-running: sim seconds per wall second of the "
         "run (the simulator's real_time_factor; 1 on hardware); converts the measured "
         "response [wall] to sim time for the latency budget", "-", 1e-3, 1e4),
    Spec("enforce_response_budget", "bool", True, "free-running: a command whose odometry or "
         "observation was published more than the budget dt + command_latency (sim time; dt "
         "the odometry interval) before it is not driven: the robot holds still for the rest "
         "of the period, and it is counted "
         "(control_state held_periods / late_commands; docs/CONTROLLER.md \"The latency "
         "budget\"); false: only counted"),
    Spec("physics_tick", "double", 0.02, "lockstep: the simulator's physics tick "
         "(1 / physics_rate); with the odometry interval dt the braking plan allows for a "
         "command lag of 1.25 dt + physics_tick (lf_nav.drive.lockstep_lag)", "s; sim time",
         1e-6, math.inf),
    Spec("odom_interval", "double", 0.0, "the odometry interval (the simulator's exchange "
         "period) assumed until two odometry messages have been seen; 0 = "
         f"{DEFAULT_DT:g} s", "s; sim time", 0.0, math.inf),
    Spec("heading_tolerance", "double", 0.01, "largest heading error when the straight drive "
         "starts", "rad", 1e-4, 1.5),
    Spec("kp_heading", "double", 10.0, "cap on the rotation rate, w <= kp_heading |heading "
         "error|", "1/s", 1e-3, math.inf),
    Spec("brake_fraction", "double", 0.8, "fraction of a_max / alpha_max the braking plan "
         "uses (margin for the base's limiter)", "-", 0.05, 1.0),
    *KOBUKI_SPECS,
)

ControllerConfig = config_class("ControllerConfig", CONTROLLER_PARAMETERS,
                                "The controller node's parameters (`CONTROLLER_PARAMETERS`).")


def leader_path(flat: object) -> tuple[NDArray[np.float64] | None, str]:
    """The leader's path (K, 2) [m; world frame] of a flat array parameter, or a problem
    (the world file's rules, `lf_nav.rules.path_problems`)."""
    bad = (None, f"parameter 'path' must be a finite [x0, y0, x1, y1, ...] array with at "
                 f"least {MIN_PATH_POINTS} points for role 'leader', got {echo(flat)}")
    if flat is None or isinstance(flat, (str, bytes, bool)) or not hasattr(flat, "__len__"):
        return bad
    try:
        values = np.asarray([float(x) for x in flat], dtype=np.float64)
    except (TypeError, ValueError):
        return bad
    if len(values) % 2:
        return bad
    problems = path_problems(values.reshape(-1, 2))
    if problems:
        where, rule = problems[0]
        return None, f"parameter 'path'{where} {rule} (role 'leader', got {echo(flat)})"
    return values.reshape(-1, 2), ""


def drive_limits(cfg: "ControllerConfig") -> drive.DriveLimits:
    """The tracker's limits of a config (raises ValueError as `drive.DriveLimits` does)."""
    return drive.DriveLimits(v_max=cfg.v_max, w_max=cfg.w_max, a_max=cfg.a_max,
                             alpha_max=cfg.alpha_max, heading_tolerance=cfg.heading_tolerance,
                             kp_heading=cfg.kp_heading, brake_fraction=cfg.brake_fraction,
                             # the simulator applies a command through the tick at t_w
                             watchdog=cfg.cmd_vel_timeout + cfg.physics_tick)


def validate(cfg: "ControllerConfig") -> list[str]:
    """Every broken rule of a controller config (empty when it can run)."""
    problems = []
    if cfg.preset not in PRESETS:
        problems.append(f"parameter 'preset': unknown preset {cfg.preset!r}; known: "
                        f"{', '.join(sorted(PRESETS))}")
    if cfg.path is not None and (isinstance(cfg.path, (str, bytes, bool))
                                 or not hasattr(cfg.path, "__len__")):
        problems.append(f"parameter 'path' must be an array of numbers, got {echo(cfg.path)}")
    if cfg.role not in ROLES:
        problems.append(f"parameter 'role' must be one of {ROLES}, got {echo(cfg.role)}")
    elif cfg.role == "leader":
        problems.extend(p for p in leader_path(cfg.path)[1:] if p)
    # The namespace gives the robot's name; any valid name checks the template.
    problems.extend(pose_input_problems(cfg.pose_topic, cfg.pose_qos, ["robot"]))
    try:
        method_of(cfg)
    except ValueError as exc:
        problems.append(f"parameter 'method' / 'extended_terms': {exc}")
    try:
        drive_limits(cfg)
    except ValueError as exc:
        problems.append(str(exc))
    return problems


def method_of(cfg: "ControllerConfig") -> int:
    """The core's ``ext`` flags of the parameters ``method`` and ``extended_terms``
    (`lf_nav.core.extended.method_flags`); ValueError naming the choices."""
    terms = [t.strip() for t in cfg.extended_terms.split(",") if t.strip()]
    return method_flags(cfg.method, terms or None)
