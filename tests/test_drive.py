"""lf_nav.drive: rotate-then-drive keeps every period's displacement a prefix of u_i.

The base is an independent tiny integrator (a unicycle behind Kobuki's acceleration limiter),
not the simulator's module, optionally with one tick of command latency.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lf_nav import drive

LIMITS = drive.DriveLimits()


class Unicycle:
    """x, y, yaw, v, w; commands pass Kobuki's limiter, then semi-implicit Euler."""

    def __init__(self, yaw: float, limits: drive.DriveLimits, delay_ticks: int) -> None:
        self.x = self.y = 0.0
        self.yaw, self.v, self.w = yaw, 0.0, 0.0
        self.limits = limits
        self.queue = [(0.0, 0.0)] * delay_ticks

    def tick(self, v_cmd: float, w_cmd: float, dt: float) -> None:
        self.queue.append((v_cmd, w_cmd))
        v_cmd, w_cmd = self.queue.pop(0)
        lim = self.limits
        v_cmd = float(np.clip(v_cmd, -lim.v_max, lim.v_max))
        w_cmd = float(np.clip(w_cmd, -lim.w_max, lim.w_max))
        self.v += float(np.clip(v_cmd - self.v, -lim.a_max * dt, lim.a_max * dt))
        self.w += float(np.clip(w_cmd - self.w, -lim.alpha_max * dt, lim.alpha_max * dt))
        yaw_mid = self.yaw + 0.5 * self.w * dt
        self.x += self.v * math.cos(yaw_mid) * dt
        self.y += self.v * math.sin(yaw_mid) * dt
        self.yaw = drive.wrap_angle(self.yaw + self.w * dt)


def run_period(u: np.ndarray, yaw0: float, period: float, dt: float, delay_ticks: int = 0,
               limits: drive.DriveLimits = LIMITS, latency: float = 0.0):
    """Track u (body frame at start) for one period; return the trajectory and commands."""
    base = Unicycle(yaw0, limits, delay_ticks)
    n_ticks = int(round(period / dt))
    state = drive.start(drive.plan_segment(np.zeros(2), yaw0, u, n_ticks * dt), limits)
    traj, cmds = [(0.0, 0.0)], []
    for k in range(n_ticks):
        state, cmd = drive.step(state, np.array([base.x, base.y]), base.yaw, base.v, base.w,
                                k * dt, dt, limits, latency)
        cmds.append(cmd)
        base.tick(cmd.v, cmd.w, dt)
        traj.append((base.x, base.y))
    return np.array(traj), cmds, base, state


def check_prefix(u: np.ndarray, yaw0: float, traj: np.ndarray, cmds, base: Unicycle,
                 tol: float = LIMITS.heading_tolerance) -> None:
    heading = yaw0 + math.atan2(u[1], u[0])
    length = float(np.hypot(*u))
    direction = np.array([math.cos(heading), math.sin(heading)])
    normal = np.array([-direction[1], direction[0]])
    along = traj @ direction
    lateral = np.abs(traj @ normal)
    dist = np.hypot(traj[:, 0], traj[:, 1])
    assert np.all(along <= length + 1e-9), f"along-track {along.max():.6g} > ||u|| {length:.6g}"
    assert np.all(dist <= length + 1e-9), f"travelled {dist.max():.6g} > ||u|| {length:.6g}"
    assert np.all(along >= -1e-9), "moved backwards"
    assert np.all(lateral <= dist * math.sin(tol) + 1e-3), \
        f"lateral {lateral.max():.6g} outside the heading-tolerance cone"
    assert abs(base.v) <= 1e-9 and abs(base.w) <= 1e-9, \
        f"not at rest at period end: v={base.v:.3g}, w={base.w:.3g}"
    # Pure rotation first, then pure forward motion: no command mixes both, and no rotation
    # command follows the first forward one.
    assert all(c.v == 0.0 or c.w == 0.0 for c in cmds), "mixed rotation and forward command"
    first_forward = next((k for k, c in enumerate(cmds) if c.v > 0.0), len(cmds))
    assert all(c.w == 0.0 for c in cmds[first_forward:]), "rotation after driving started"
    assert all(c.v >= 0.0 for c in cmds), "reverse command"


@pytest.mark.parametrize("delay_ticks", [0, 1])
@pytest.mark.parametrize("dt", [0.005, 0.01, 0.02])
def test_aligned_segment_is_driven_to_its_end(dt: float, delay_ticks: int) -> None:
    u = np.array([0.04, 0.0])
    traj, cmds, base, state = run_period(u, 0.3, 6.0, dt, delay_ticks)
    check_prefix(u, 0.3, traj, cmds, base)
    assert np.hypot(*traj[-1]) == pytest.approx(0.04, abs=1e-3)
    assert state.phase == drive.DONE and cmds[-1].done
    assert all(c.w == 0.0 for c in cmds), "rotated although already aligned"


def test_rotates_in_place_toward_u_then_drives() -> None:
    u = np.array([0.0, 0.03])  # 90 degrees to the left: positive yaw rate
    traj, cmds, base, _ = run_period(u, 0.0, 6.0, 0.01)
    check_prefix(u, 0.0, traj, cmds, base)
    rotating = [c for c in cmds if c.w != 0.0]
    assert rotating and all(c.w > 0.0 and c.v == 0.0 for c in rotating)
    first_forward = next(k for k, c in enumerate(cmds) if c.v > 0.0)
    assert np.allclose(traj[:first_forward + 1], 0.0, atol=1e-12), "moved while rotating"
    assert abs(drive.wrap_angle(base.yaw - math.pi / 2)) <= LIMITS.heading_tolerance
    assert np.hypot(*traj[-1]) == pytest.approx(0.03, abs=1e-3)


def test_right_turn_has_negative_rate() -> None:
    u = np.array([0.01, -0.02])
    _, cmds, _, _ = run_period(u, 1.0, 3.0, 0.01)
    assert any(c.w < 0.0 for c in cmds) and not any(c.w > 0.0 for c in cmds)


def test_short_period_gives_a_prefix_at_rest() -> None:
    """T = 0.1 s is far too short for a half turn: the robot rotates part way and stops."""
    u = np.array([-0.01, 0.001])
    traj, cmds, base, _ = run_period(u, 0.0, 0.1, 0.01)
    check_prefix(u, 0.0, traj, cmds, base)
    assert np.allclose(traj, 0.0) and abs(base.yaw) > 0.0


def test_tiny_segment_is_not_executed() -> None:
    _, cmds, base, state = run_period(np.array([1e-6, 0.0]), 0.0, 0.5, 0.01)
    assert state.phase == drive.DONE and all(c.v == 0.0 and c.w == 0.0 for c in cmds)


def test_brake_speed_solves_its_equation() -> None:
    v = drive.brake_speed(0.02, 0.24, 0.02)
    assert v * 0.02 + v * v / (2 * 0.24) == pytest.approx(0.02)
    assert drive.brake_speed(0.0, 0.24, 0.02) == 0.0


def test_limits_refuse_bad_values() -> None:
    with pytest.raises(ValueError, match="a_max"):
        drive.DriveLimits(a_max=0.0)
    with pytest.raises(ValueError, match="brake_fraction"):
        drive.DriveLimits(brake_fraction=1.5)


def test_drive_does_not_import_ros() -> None:
    import ast
    import inspect
    tree = ast.parse(inspect.getsource(drive))
    names = {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import)
             for a in n.names}
    names |= {n.module.split(".")[0] for n in ast.walk(tree)
              if isinstance(n, ast.ImportFrom) and n.module}
    assert names <= {"__future__", "math", "dataclasses", "numpy"}, names


@settings(max_examples=300, deadline=None)
@given(length=st.floats(0.0, 0.05), angle=st.floats(-math.pi, math.pi),
       yaw0=st.floats(-math.pi, math.pi), period=st.sampled_from([0.1, 0.25, 0.5, 1.0, 3.0]),
       dt=st.sampled_from([0.005, 0.01, 0.02]), delay_ticks=st.sampled_from([0, 1]),
       tol=st.sampled_from([0.01, 0.05, 0.2]))
def test_every_period_is_a_prefix_and_ends_at_rest(length, angle, yaw0, period, dt,
                                                   delay_ticks, tol) -> None:
    limits = drive.DriveLimits(heading_tolerance=tol)
    u = length * np.array([math.cos(angle), math.sin(angle)])
    traj, cmds, base, _ = run_period(u, yaw0, period, dt, delay_ticks, limits)
    check_prefix(u, yaw0, traj, cmds, base, tol)


@settings(max_examples=200, deadline=None)
@given(length=st.floats(0.0, 0.05), angle=st.floats(-math.pi, math.pi),
       period=st.sampled_from([0.5, 1.0, 3.0]), delay_ticks=st.sampled_from([2, 3, 5]))
def test_declared_latency_covers_late_commands(length, angle, period, delay_ticks) -> None:
    """A base applying commands `delay_ticks` late: prefix and rest hold with latency set."""
    dt = 0.02
    u = length * np.array([math.cos(angle), math.sin(angle)])
    traj, cmds, base, _ = run_period(u, 0.0, period, dt, delay_ticks,
                                     latency=delay_ticks * dt)
    check_prefix(u, 0.0, traj, cmds, base)


def run_period_zoh(u: np.ndarray, yaw0: float, period: float, dt: float, physics: float,
                   limits: drive.DriveLimits = LIMITS):
    """Lockstep with a slower exchange: each command is held for dt, the base ticks at physics."""
    base = Unicycle(yaw0, limits, 0)
    n_ticks, substeps = int(round(period / dt)), int(round(dt / physics))
    state = drive.start(drive.plan_segment(np.zeros(2), yaw0, u, n_ticks * dt), limits)
    traj, cmds = [(0.0, 0.0)], []
    for k in range(n_ticks):
        state, cmd = drive.step(state, np.array([base.x, base.y]), base.yaw, base.v, base.w,
                                k * dt, dt, limits, lag=drive.lockstep_lag(dt, physics))
        cmds.append(cmd)
        for _ in range(substeps):
            base.tick(cmd.v, cmd.w, physics)
            traj.append((base.x, base.y))
    return np.array(traj), cmds, base, state


def test_lockstep_lag_is_the_hold_with_margin_plus_one_physics_tick() -> None:
    assert drive.lockstep_lag(0.1, 0.02) == pytest.approx(0.145)
    assert drive.free_running_lag(0.02, 0.1) == pytest.approx(0.26)


@pytest.mark.parametrize("dt, physics", [(0.02, 0.02), (0.1, 0.02), (0.1, 0.01), (0.05, 0.01)])
def test_zero_order_hold_drives_most_of_an_aligned_segment(dt: float, physics: float) -> None:
    """At a 10 Hz exchange the lockstep lag keeps the per-period reach of the 50 Hz exchange
    (planned for a controller that never dies: watchdog 0)."""
    u = np.array([0.04, 0.0])
    limits = drive.DriveLimits(watchdog=0.0)
    traj, cmds, base, _ = run_period_zoh(u, 0.0, 0.5, dt, physics, limits)
    check_prefix(u, 0.0, traj, cmds, base)
    assert np.hypot(*traj[-1]) > 0.012, "the rest-to-rest reach in T = 0.5 s is ~0.014 m"


@settings(max_examples=400, deadline=None)
@given(length=st.floats(0.0, 0.05), angle=st.floats(-math.pi, math.pi),
       yaw0=st.floats(-math.pi, math.pi), period=st.sampled_from([0.1, 0.5, 1.0, 3.0]),
       rates=st.sampled_from([(0.02, 0.02), (0.1, 0.02), (0.1, 0.01), (0.05, 0.01),
                              (0.05, 0.025), (0.1, 0.05)]),
       tol=st.sampled_from([0.01, 0.05, 0.2]))
def test_zero_order_hold_periods_are_prefixes_at_rest(length, angle, yaw0, period, rates,
                                                      tol) -> None:
    """Lockstep exchange slower than physics: prefix, never longer, at rest at the period end."""
    dt, physics = rates
    limits = drive.DriveLimits(heading_tolerance=tol)
    u = length * np.array([math.cos(angle), math.sin(angle)])
    traj, cmds, base, _ = run_period_zoh(u, yaw0, period, dt, physics, limits)
    check_prefix(u, yaw0, traj, cmds, base, tol)


def run_period_catch_up(u: np.ndarray, yaw0: float, period: float, dt: float, gaps,
                        delay_ticks: int = 0, latency: float = 0.0,
                        limits: drive.DriveLimits = LIMITS):
    """Free-running with a simulator that catches up: odometry comes only at the end of each
    callback, ``gaps`` ticks apart (cycled; 1 = on time), the command in effect is held over
    the caught-up ticks and reaches the base ``delay_ticks`` late. The tracker is told the
    measured odometry interval, as the controller does."""
    base = Unicycle(yaw0, limits, delay_ticks)
    n_ticks = int(round(period / dt))
    state = drive.start(drive.plan_segment(np.zeros(2), yaw0, u, n_ticks * dt), limits)
    traj, cmds = [(0.0, 0.0)], []
    last, next_odom, cmd = None, 0, None
    for k in range(n_ticks):
        if k == next_odom:
            interval = (k - last) * dt if last is not None else dt
            state, cmd = drive.step(state, np.array([base.x, base.y]), base.yaw, base.v, base.w,
                                    k * dt, interval, limits, latency)
            cmds.append(cmd)
            last, next_odom = k, k + gaps[len(cmds) % len(gaps)]
        base.tick(cmd.v, cmd.w, dt)
        traj.append((base.x, base.y))
    return np.array(traj), cmds, base, state


def test_catch_up_without_latency_overruns_the_segment() -> None:
    """The negative control: catch-ups of 5 ticks at every other odometry, planned for no extra
    latency, overrun u_i (1.4 mm); planned for 5 ticks of latency, they do not. (Watchdog 0:
    the Kobuki's 0.6 s watchdog margin would also absorb these catch-ups.)"""
    u = np.array([0.04, 0.0])
    limits = drive.DriveLimits(watchdog=0.0)
    traj, *_ = run_period_catch_up(u, 0.0, 1.0, 0.02, [1, 5], limits=limits)
    assert traj[:, 0].max() > 0.04 + 1e-3
    traj, cmds, base, _ = run_period_catch_up(u, 0.0, 1.0, 0.02, [1, 5], latency=0.1,
                                              limits=limits)
    check_prefix(u, 0.0, traj, cmds, base)


@settings(max_examples=300, deadline=None)
@given(length=st.floats(0.0, 0.05), angle=st.floats(-math.pi, math.pi),
       yaw0=st.floats(-math.pi, math.pi), period=st.sampled_from([0.5, 1.0, 3.0]),
       delay_ticks=st.sampled_from([0, 1, 2]), max_gap=st.sampled_from([2, 3, 5]),
       gaps=st.lists(st.integers(1, 5), min_size=1, max_size=30),
       tol=st.sampled_from([0.01, 0.05]))
def test_catch_ups_within_the_declared_latency_keep_the_prefix(length, angle, yaw0, period,
                                                               delay_ticks, max_gap, gaps,
                                                               tol) -> None:
    """Free-running catch-ups of up to ``max_gap`` ticks (the simulator's max_catch_up) with
    commands ``delay_ticks`` late: prefix and rest hold when command_latency covers both,
    (delay_ticks + max_gap) dt, e.g. the defaults 0.1 s = 2 ticks + max_catch_up 0.06 s."""
    dt = 0.02
    limits = drive.DriveLimits(heading_tolerance=tol)
    u = length * np.array([math.cos(angle), math.sin(angle)])
    gaps = [min(g, max_gap) for g in gaps]
    traj, cmds, base, _ = run_period_catch_up(u, yaw0, period, dt, gaps, delay_ticks,
                                              (delay_ticks + max_gap) * dt, limits)
    check_prefix(u, yaw0, traj, cmds, base, tol)


def _leader_on_the_base(vertex_tolerance: float, steps: int = 900) -> float:
    """A lone Sec. VI leader on an L path whose steps are executed as the drive executes them:
    not at all below min_segment, else arriving arrive_tolerance short and off by the heading
    tolerance. Returns the leader's final arc length [m] (the path is 2 m long)."""
    from lf_nav.core.controller import compute_input
    from lf_nav.core.leader import arc_length_of, path_to_body
    from lf_nav.core.observation import LocalObservation
    from lf_nav.core.params import PRESETS

    p, lim = PRESETS["experiment"], drive.DriveLimits()
    path = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    x, yaw = np.array([0.013, 0.0]), 0.0
    for k in range(steps):
        u = compute_input(LocalObservation(), p, path_body=path_to_body(path, x, yaw),
                          vertex_tolerance=vertex_tolerance).u
        length = float(np.hypot(*u))
        if length < lim.min_segment:
            continue                                          # not executed
        heading = yaw + math.atan2(u[1], u[0]) + (lim.heading_tolerance if k % 2 else
                                                  -lim.heading_tolerance)
        travel = length - lim.arrive_tolerance
        x = x + travel * np.array([math.cos(heading), math.sin(heading)])
        yaw = heading
    return arc_length_of(x, path)


def test_leader_passes_a_corner_on_the_kobuki_drive():
    """With the drive's vertex tolerance the leader turns at the vertex and reaches the end;
    with model (1)'s 1e-9 m it would creep at the vertex for ever (the demo's stall)."""
    lim = drive.DriveLimits()
    tol = drive.vertex_tolerance(lim, 0.04 * 2 / 3)
    assert tol > lim.min_segment + lim.arrive_tolerance
    assert _leader_on_the_base(tol) > 1.95
    assert _leader_on_the_base(1e-9) < 1.0 + 1e-3


# ---------------------------------------------------------------- a controller that dies
def run_until_death(u: np.ndarray, yaw0: float, period: float, dt: float, death: float,
                    watchdog: float, delay_ticks: int = 0, latency: float = 0.0,
                    substeps: int = 1, limits: drive.DriveLimits = LIMITS,
                    lockstep: bool = False) -> np.ndarray:
    """Track u until the controller dies at sim time ``death`` (it sends nothing from then on),
    then let the base run on as a Kobuki does: it keeps its last received command until it
    has had none for ``watchdog`` seconds, then commands zero and brakes through its limiter;
    run until at rest. Commands sent before the death still arrive ``delay_ticks`` late.
    ``substeps`` > 1: each command is held over that many physics ticks (lockstep's
    zero-order hold, planned with `drive.lockstep_lag`). Returns the trajectory."""
    physics = dt / substeps
    base = Unicycle(yaw0, limits, 0)
    n_ticks = int(round(period / dt))
    state = drive.start(drive.plan_segment(np.zeros(2), yaw0, u, n_ticks * dt), limits)
    lag = drive.lockstep_lag(dt, physics) if lockstep else None
    sent: list[tuple[float, float, float]] = []        # (arrival time, v, w)
    traj = [(0.0, 0.0)]
    held, last_rx = (0.0, 0.0), -math.inf
    t, k = 0.0, 0
    tail = watchdog + limits.v_max / limits.a_max + limits.w_max / limits.alpha_max + 1.0
    while t < max(death, 0.0) + tail + delay_ticks * dt:
        if k % substeps == 0 and t < death - 1e-12 and k // substeps < n_ticks:
            state, cmd = drive.step(state, np.array([base.x, base.y]), base.yaw, base.v,
                                    base.w, t, dt, limits, latency, lag=lag)
            sent.append((t + delay_ticks * dt, cmd.v, cmd.w))
        while sent and sent[0][0] <= t + 1e-12:
            _, v, w = sent.pop(0)
            held, last_rx = (v, w), t
        cmd_v, cmd_w = held if t - last_rx <= watchdog + 1e-12 else (0.0, 0.0)
        base.tick(cmd_v, cmd_w, physics)
        traj.append((base.x, base.y))
        k += 1
        t = k * physics
    assert abs(base.v) < 1e-9, "the base did not come to rest"
    return np.array(traj)


def overshoot(u: np.ndarray, yaw0: float, traj: np.ndarray) -> float:
    """How far the trajectory left the segment [0, u] along it or from its start [m]."""
    heading = yaw0 + math.atan2(u[1], u[0])
    length = float(np.hypot(*u))
    along = traj @ np.array([math.cos(heading), math.sin(heading)])
    return float(max(along.max(), np.hypot(traj[:, 0], traj[:, 1]).max()) - length)


@settings(max_examples=300, deadline=None)
@given(length=st.floats(0.0, 0.05), angle=st.floats(-math.pi, math.pi),
       yaw0=st.floats(-math.pi, math.pi), period=st.sampled_from([0.5, 1.0, 3.0]),
       death=st.floats(0.0, 1.0), watchdog=st.sampled_from([0.0, 0.1, 0.3, 0.6, 1.0]),
       delay_ticks=st.sampled_from([0, 1, 2]))
def test_a_dead_controller_stops_its_robot_on_the_planned_segment(length, angle, yaw0, period,
                                                                  death, watchdog,
                                                                  delay_ticks) -> None:
    """Free-running: killed at any instant of a period (death as a fraction of it), the robot
    stays on its planned segment when the plan knows the base's watchdog."""
    dt = 0.02
    u = length * np.array([math.cos(angle), math.sin(angle)])
    limits = drive.DriveLimits(watchdog=watchdog)
    traj = run_until_death(u, yaw0, period, dt, death * period, watchdog, delay_ticks,
                           delay_ticks * dt, limits=limits)
    assert overshoot(u, yaw0, traj) <= 1e-9


@settings(max_examples=300, deadline=None)
@given(length=st.floats(0.0, 0.05), angle=st.floats(-math.pi, math.pi),
       period=st.sampled_from([0.5, 1.0, 3.0]), death=st.floats(0.0, 1.0),
       watchdog=st.sampled_from([0.0, 0.1, 0.6, 1.0]),
       rates=st.sampled_from([(0.1, 0.02), (0.05, 0.01), (0.02, 0.02)]))
def test_a_dead_controller_in_lockstep_stops_on_the_segment(length, angle, period, death,
                                                            watchdog, rates) -> None:
    """Lockstep (a command held over the exchange, physics ticks in between): the same."""
    dt, physics = rates
    u = length * np.array([math.cos(angle), math.sin(angle)])
    limits = drive.DriveLimits(watchdog=watchdog)
    traj = run_until_death(u, 0.0, period, dt, death * period, watchdog,
                           substeps=int(round(dt / physics)), limits=limits, lockstep=True)
    assert overshoot(u, 0.0, traj) <= 1e-9


def test_a_plan_that_ignores_the_watchdog_overshoots() -> None:
    """The negative control, the issue's measurement: planned for watchdog 0, a follower
    killed mid-drive on a 0.6 s watchdog base overruns its 10 mm step by millimetres."""
    u = np.array([0.01, 0.0])
    worst = max(overshoot(u, 0.0, run_until_death(u, 0.0, 0.5, 0.02, d, 0.6, 1, 0.02,
                                                  limits=drive.DriveLimits(watchdog=0.0)))
                for d in np.linspace(0.0, 0.5, 26))
    assert worst > 2e-3
    worst = max(overshoot(u, 0.0, run_until_death(u, 0.0, 0.5, 0.02, d, 0.6, 1, 0.02))
                for d in np.linspace(0.0, 0.5, 26))
    assert worst <= 1e-9


@pytest.mark.parametrize("watchdog", [0.1, 0.3, 0.6])
def test_the_watchdog_costs_reach_no_scheme_can_avoid(watchdog: float) -> None:
    """Any plan that keeps v t_w <= remaining at every instant has d(remaining)/dt >=
    -remaining / t_w, so one period of length T covers at most 1 - exp(-T / t_w) of the
    segment; the drive's plan stays within that bound and gets a stated part of it."""
    T, u = 0.5, np.array([0.01, 0.0])
    traj, cmds, base, _ = run_period_zoh(u, 0.0, T, 0.1, 0.02,
                                         drive.DriveLimits(watchdog=watchdog))
    check_prefix(u, 0.0, traj, cmds, base)
    reach = float(np.hypot(*traj[-1])) / 0.01
    bound = 1.0 - math.exp(-T / watchdog)
    assert reach <= bound
    assert reach >= 0.6 * bound
