"""Kobuki-style rotate-then-drive execution of one control period (pure; no ROS imports).

Sec. VI of the paper (Sakai, Fukushima, Matsuno): "Since the robots were not omnidirectional,
their orientation was controlled in the direction of the control input u_i before moving
forward." Each period the robot rotates in place until its heading is within
`DriveLimits.heading_tolerance` of u_i, then drives straight with a speed profile that is at
rest by the end of the segment and of the period: the displacement is a prefix of the segment
L(x_i(k), x_i(k) + u_i(k)) of model (1), on which (49) keeps Theorems 1-3. The braking plan's
command lag (`free_running_lag`, `lockstep_lag`) and the argument: docs/CONTROLLER.md.

All poses are in the odometry frame [m, rad]; times are sim time [s].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "KOBUKI", "BaseLimits", "DriveLimits", "Segment", "DriveCommand", "TrackerState", "ROTATE",
    "DRIVE", "DONE", "plan_segment", "start", "step", "brake_speed", "wrap_angle",
    "free_running_lag", "lockstep_lag", "vertex_tolerance",
]


@dataclass(frozen=True)
class BaseLimits:
    """Speed and acceleration limits of a differential-drive base."""

    v_max: float      #: linear speed [m/s]
    w_max: float      #: yaw rate [rad/s]
    a_max: float      #: linear acceleration of the base's velocity smoother [m/s^2]
    alpha_max: float  #: angular acceleration of the base's velocity smoother [rad/s^2]
    watchdog: float   #: cmd_vel watchdog t_w: without a command for this long, v = w = 0 [s]


#: The Kobuki's limits (its velocity smoother's defaults): the one definition behind the drive's
#: `DriveLimits`, the simulator's base model (`lf_sim.kinematics.KobukiLimits`) and both nodes'
#: parameter defaults.
KOBUKI = BaseLimits(v_max=0.7, w_max=math.pi, a_max=0.3, alpha_max=3.5, watchdog=0.6)

#: Tracker phases: rotating in place, driving straight, finished (at rest).
ROTATE, DRIVE, DONE = "rotate", "drive", "done"


@dataclass(frozen=True)
class DriveLimits:
    """Velocity and acceleration limits of the base and the tracker's tolerances.

    Attributes
    ----------
    v_max : float
        Maximum forward speed [m/s] (Kobuki 0.7).
    w_max : float
        Maximum angular rate [rad/s] (Kobuki pi).
    a_max : float
        Linear acceleration limit of the base's limiter [m/s^2] (Kobuki 0.3).
    alpha_max : float
        Angular acceleration limit of the base's limiter [rad/s^2] (Kobuki 3.5).
    watchdog : float
        The base's cmd_vel watchdog t_w [s] (Kobuki 0.6): a base that receives no command for
        t_w stops (v = w = 0, then it brakes at a_max). The straight drive plans every speed v
        so that v (lag + t_w) + v^2 / (2 brake_fraction a_max) fits in what is left of the
        segment: if the controller dies right after a command, the base holds it for t_w,
        brakes, and still stops on the segment (docs/CONTROLLER.md). 0 plans for a controller
        that never dies.
    heading_tolerance : float
        Largest heading error with which the straight drive may start [rad].
    kp_heading : float
        Proportional cap on the rotation rate, w <= kp_heading * |heading error| [1/s].
    brake_fraction : float
        Fraction of a_max / alpha_max the plan assumes for braking, in (0, 1] [-].
    min_segment : float
        Segments shorter than this are not executed (the robot stays at rest) [m].
    arrive_tolerance : float
        Remaining length below which the straight drive stops commanding speed [m].
    rest_speed : float
        |v| below which the robot counts as at rest [m/s].
    rest_rate : float
        |w| below which the robot counts as at rest [rad/s].
    """

    v_max: float = KOBUKI.v_max
    w_max: float = KOBUKI.w_max
    a_max: float = KOBUKI.a_max
    alpha_max: float = KOBUKI.alpha_max
    watchdog: float = KOBUKI.watchdog
    heading_tolerance: float = 0.01
    kp_heading: float = 10.0
    brake_fraction: float = 0.8
    min_segment: float = 1e-4
    arrive_tolerance: float = 1e-4
    rest_speed: float = 1e-3
    rest_rate: float = 1e-2

    def __post_init__(self) -> None:
        """Refuse non-positive limits and a brake fraction outside (0, 1]."""
        for name in ("v_max", "w_max", "a_max", "alpha_max", "heading_tolerance", "kp_heading",
                     "rest_speed", "rest_rate"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"DriveLimits.{name} must be finite and > 0, got {value!r}")
        if not 0.0 < self.brake_fraction <= 1.0:
            raise ValueError(f"DriveLimits.brake_fraction must be in (0, 1], got "
                             f"{self.brake_fraction!r}")
        if self.heading_tolerance >= math.pi / 2.0:
            raise ValueError(f"DriveLimits.heading_tolerance must be < pi/2 rad, got "
                             f"{self.heading_tolerance!r}")
        for name in ("min_segment", "arrive_tolerance", "watchdog"):
            if not (getattr(self, name) >= 0.0 and math.isfinite(getattr(self, name))):
                raise ValueError(f"DriveLimits.{name} must be finite and >= 0, got "
                                 f"{getattr(self, name)!r}")


@dataclass(frozen=True)
class Segment:
    """The planned segment x_i(k) -> x_i(k) + u_i of one period.

    Attributes
    ----------
    start : NDArray[np.float64], shape (2,)
        x_i(k), the position at plan time [m; odom frame].
    heading : float
        Direction of u_i [rad; odom frame].
    length : float
        ||u_i|| [m].
    t_end : float
        End of the period, the next boundary [s; sim time].
    """

    start: NDArray[np.float64]
    heading: float
    length: float
    t_end: float


@dataclass(frozen=True)
class DriveCommand:
    """One velocity command.

    Attributes
    ----------
    v : float
        Forward speed [m/s; body frame].
    w : float
        Angular rate [rad/s].
    done : bool
        True when the period's motion is finished and the robot is at rest.
    phase : str
        `ROTATE`, `DRIVE` or `DONE`.
    """

    v: float
    w: float
    done: bool
    phase: str


@dataclass(frozen=True)
class TrackerState:
    """The tracker's memory between odometry ticks: the segment and the phase."""

    segment: Segment
    phase: str


def vertex_tolerance(limits: DriveLimits, u_max_leader: float) -> float:
    """The leader's vertex tolerance on this base [m] (`lf_nav.core.leader.leader_direction`).

    The drive does not execute a segment shorter than ``min_segment`` and ends a straight drive
    within ``arrive_tolerance`` of its target, off its line by at most the heading tolerance
    times the step: a leader left closer than that to a path vertex could not reach it, and
    would creep at it for ever. Twice the sum, so that where a step towards the vertex ends
    counts as reached.
    """
    return 2.0 * (limits.min_segment + limits.arrive_tolerance
                  + math.sin(limits.heading_tolerance) * u_max_leader)


def wrap_angle(angle: float) -> float:
    """Return `angle` wrapped to [-pi, pi) [rad]."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def brake_speed(remaining: float, decel: float, lag: float) -> float:
    """Largest speed from which the base stops within `remaining`.

    Solves v * lag + v^2 / (2 decel) = remaining for v >= 0: the command may act `lag` seconds
    late, then the base brakes at `decel`.

    Parameters
    ----------
    remaining : float
        Distance (or angle) left [m or rad].
    decel : float
        Assumed braking deceleration [m/s^2 or rad/s^2], > 0.
    lag : float
        Command latency [s], >= 0.

    Returns
    -------
    float
        The speed [m/s or rad/s]; 0 if `remaining` <= 0.
    """
    if remaining <= 0.0:
        return 0.0
    return decel * (math.sqrt(lag * lag + 2.0 * remaining / decel) - lag)


def free_running_lag(dt: float, latency: float = 0.0) -> float:
    """Command lag [s] to plan for when odometry and commands travel freely: 3 dt + 2 latency.

    One odometry tick of latency, one tick of discretisation, one tick of the limiter's
    staircase, and twice the known extra latency (which also covers the larger commands still
    in flight while braking; tests/test_drive.py, up to 5 ticks late).
    """
    return 3.0 * max(dt, 0.0) + 2.0 * max(latency, 0.0)


def lockstep_lag(dt: float, physics_tick: float) -> float:
    """Command lag [s] to plan for in lockstep with a zero-order hold: 1.25 dt + physics_tick.

    In lockstep the odometry stamped t_k is the exact state at t_k and the command published
    for it acts from t_k, held (zero-order hold) until the next exchange t_k + dt, while the
    base's limiter moves the velocity in steps of one physics tick. Compared with
    `free_running_lag`, the tick of odometry latency is gone, the tick of discretisation is the
    hold dt, and the limiter's staircase is one physics tick. The hold alone (dt +
    physics_tick) is not enough: the base's speed lags behind a falling command, and the
    segment was overrun by up to 0.3 mm in tests; a quarter of dt more gives no overrun on
    the property tests of tests/test_drive.py (a zero-order-hold base integrating at the
    physics tick: prefix, never longer, at rest at the period end). This is an empirical
    margin, not a proof.

    Parameters
    ----------
    dt : float
        Exchange (odometry) interval [s].
    physics_tick : float
        The base's integration tick [s], <= dt.
    """
    return 1.25 * max(dt, 0.0) + max(physics_tick, 0.0)


def plan_segment(start_xy: NDArray[np.float64], yaw: float, u_body: NDArray[np.float64],
                 t_end: float) -> Segment:
    """Turn u_i into the segment to track in the odometry frame.

    Parameters
    ----------
    start_xy : NDArray[np.float64], shape (2,)
        Position at plan time [m; odom frame].
    yaw : float
        Heading at plan time [rad; odom frame].
    u_body : NDArray[np.float64], shape (2,)
        u_i [m; body frame at plan time].
    t_end : float
        End of the period [s; sim time].

    Returns
    -------
    Segment
    """
    u = np.asarray(u_body, dtype=np.float64)
    return Segment(start=np.array(start_xy, dtype=np.float64).reshape(2),
                   heading=wrap_angle(yaw + math.atan2(float(u[1]), float(u[0]))),
                   length=float(math.hypot(float(u[0]), float(u[1]))), t_end=float(t_end))


def start(segment: Segment, limits: DriveLimits) -> TrackerState:
    """Return the initial tracker state (`DONE` at once for a segment shorter than min)."""
    return TrackerState(segment, ROTATE if segment.length >= limits.min_segment else DONE)


def _rotate(state: TrackerState, yaw: float, v: float, w: float, t: float, lag: float,
            limits: DriveLimits) -> tuple[TrackerState, DriveCommand] | None:
    """Rotation phase; None when it hands over to the straight drive this tick."""
    seg = state.segment
    error = wrap_angle(seg.heading - yaw)
    at_rest = abs(v) <= limits.rest_speed and abs(w) <= limits.rest_rate
    if at_rest and abs(error) <= limits.heading_tolerance:
        return None
    t_left = seg.t_end - t
    if abs(v) > limits.rest_speed or abs(error) <= 0.5 * limits.heading_tolerance:
        # Not at rest (never rotate while rolling: that would bend the path), or close enough:
        # settle first.
        return state, DriveCommand(0.0, 0.0, False, ROTATE)
    alpha = limits.brake_fraction * limits.alpha_max
    rate = min(limits.w_max, limits.kp_heading * abs(error), brake_speed(abs(error), alpha, lag),
               max(0.0, alpha * (t_left - lag)))
    if rate <= 0.0 and at_rest:
        return replace(state, phase=DONE), DriveCommand(0.0, 0.0, True, DONE)
    return state, DriveCommand(0.0, math.copysign(rate, error), False, ROTATE)


def _drive(state: TrackerState, xy: NDArray[np.float64], v: float, t: float, lag: float,
           limits: DriveLimits) -> tuple[TrackerState, DriveCommand]:
    """Straight-drive phase: zero angular rate, speed that stops by segment and period end.

    The speed also stops within the segment if it is the last command the base ever gets
    (held for the watchdog t_w, then braked): v (lag + t_w) + v^2 / (2 decel) <= remaining.
    """
    seg = state.segment
    travelled = float(np.hypot(*(np.asarray(xy, dtype=np.float64) - seg.start)))
    remaining = seg.length - travelled
    accel = limits.brake_fraction * limits.a_max
    speed = 0.0
    if remaining > limits.arrive_tolerance:
        speed = max(0.0, min(limits.v_max,
                             brake_speed(remaining, accel, lag + limits.watchdog),
                             accel * (seg.t_end - t - lag)))
    if speed <= 0.0 and abs(v) <= limits.rest_speed:
        return replace(state, phase=DONE), DriveCommand(0.0, 0.0, True, DONE)
    return state, DriveCommand(speed, 0.0, False, DRIVE)


def step(state: TrackerState, xy: NDArray[np.float64], yaw: float, v: float, w: float, t: float,
         dt: float, limits: DriveLimits, latency: float = 0.0, *,
         lag: float | None = None) -> tuple[TrackerState, DriveCommand]:
    """Advance the tracker by one odometry tick.

    Parameters
    ----------
    state : TrackerState
        From `start` or the previous call.
    xy : NDArray[np.float64], shape (2,)
        Current position [m; odom frame].
    yaw : float
        Current heading [rad; odom frame].
    v, w : float
        Current forward speed [m/s] and angular rate [rad/s] (odometry twist).
    t : float
        Current time [s; sim time].
    dt : float
        Odometry tick interval [s] (the exchange period); by default the plan allows for a
        lag of 3 dt + 2 `latency` (`free_running_lag`).
    limits : DriveLimits
        Limits and tolerances.
    latency : float
        Extra command latency to plan for [s; sim time], >= 0 (0 in lockstep).
    lag : float, optional
        The command lag to plan for [s], replacing the default (e.g. `lockstep_lag`).

    Returns
    -------
    tuple of (TrackerState, DriveCommand)
        The next state and the command to publish for [t, t + dt).
    """
    if lag is None:
        lag = free_running_lag(dt, latency)
    if state.phase == ROTATE:
        out = _rotate(state, yaw, v, w, t, lag, limits)
        if out is not None:
            return out
        state = replace(state, phase=DRIVE)
    if state.phase == DRIVE:
        return _drive(state, xy, v, t, lag, limits)
    return state, DriveCommand(0.0, 0.0, True, DONE)
