"""The simulator's engine: pacing, exchange schedule, lockstep gate, physics, run bookkeeping.

Pure (no rclpy): the ``simulator`` node (`lf_sim.nodes.simulator`) only turns ROS input into
`SimEngine.command` / `SimEngine.tick_done` calls and the events that `SimEngine.start`,
`SimEngine.step` and `SimEngine.republish` return into messages. One `step()` integrates one
exchange (``substeps`` physics ticks of `lf_sim.kinematics.step` with the latched commands),
checks every tick's motion with `lf_sim.model.metrics` (`check_step`, `violated`: the batch
simulator's and the bag analysis's definition) and, every control period, decides success and
stuck with `lf_sim.model.stuck.RunEnd` (the batch simulator's and the analysis's decision).
The protocol and the status keys: docs/ARCHITECTURE.md, docs/ROS_STACK.md.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from typing import Callable, NamedTuple

import numpy as np
from numpy.typing import NDArray

from lf_nav.core.graph import fiedler_value, is_connected, sigma_graph
from lf_nav.core.leader import arc_length_of
from lf_nav.core.params import Params
from lf_nav.core.sensing import neighbor_graph, point_obstacle_distance, sensing_graph
from lf_sim.config import NS, SimulatorConfig, Timing, timing
from lf_sim.kinematics import (KobukiLimits, UnicycleState, commands_in_effect,
                               points_inside_obstacles, step)
from lf_sim.model.metrics import below, check_step, pair_indices, violated
from lf_sim.model.stuck import SUCCESS, RunEnd, StuckRule
from lf_sim.model.world import World

__all__ = ["Publish", "Status", "Finished", "Log", "catch_up_plan", "required_endpoints",
           "StartupGate", "ExchangeSchedule", "LockstepGate", "LockstepWatch", "FreeRunPacer",
           "SimEngine"]


# ------------------------------------------------------------------ events for the node
class Publish(NamedTuple):
    """Publish the state at ``t_ns``: /clock stamped ``clock_ns`` unless None, every robot's
    odometry when ``odom``, every robot's ground truth when ``ground_truth``."""

    t_ns: int
    state: UnicycleState
    clock_ns: int | None
    odom: bool
    ground_truth: bool


class Status(NamedTuple):
    """Publish a ``running`` status on /sim/status."""

    status: dict


class Finished(NamedTuple):
    """The run is over: ``status`` is final (written to ``status_file`` already); publish it
    when ``publish``."""

    status: dict
    publish: bool


class Log(NamedTuple):
    """A line for the node's logger: ``level`` is ``info``, ``warning`` or ``error``."""

    level: str
    text: str


# ------------------------------------------------------------------ pacing and schedule
def catch_up_plan(elapsed: float, rtf: float, exchange_ns: int, done: int,
                  max_exchanges: int) -> tuple[int, int]:
    """How many exchanges a free-running timer callback integrates, and how many it drops.

    Parameters
    ----------
    elapsed : float
        Wall time since t = 0 (shifted by the time dropped so far) [s].
    rtf : float
        Sim seconds per wall second.
    exchange_ns : int
        Exchange period [ns; sim time].
    done : int
        Exchanges integrated so far.
    max_exchanges : int
        Most exchanges one callback integrates (>= 1).

    Returns
    -------
    tuple of (int, int)
        (to integrate now, to drop): the due exchanges are floor(elapsed rtf / exchange), with a
        tolerance of 1e-6 exchange for a timer that fires on the due instant; the backlog beyond
        ``max_exchanges`` is dropped.
    """
    due = int(math.floor(elapsed * rtf * NS / exchange_ns + 1e-6))
    backlog = max(0, due - done)
    return min(backlog, max_exchanges), max(0, backlog - max_exchanges)


def required_endpoints(names: list[str], lockstep: bool) -> list[tuple[str, str]]:
    """The (topic, ``sub`` | ``pub``) endpoints every robot needs before t = 0: a ground-truth
    subscriber (mocap), a mocap-pose subscriber (sensor), an observation publisher and
    subscriber, a cmd_vel publisher and, in lockstep, a tick_done publisher."""
    need = []
    for r in names:
        need += [(f'/{r}/ground_truth', 'sub'), (f'/mocap/{r}/pose', 'sub'),
                 (f'/{r}/observation', 'sub'), (f'/{r}/observation', 'pub'),
                 (f'/{r}/cmd_vel', 'pub')]
        if lockstep:
            need.append((f'/{r}/tick_done', 'pub'))
    return need


@dataclass
class StartupGate:
    """Before t = 0: wait until nothing is missing on the ROS graph, then ``startup_delay``
    more (for endpoint matching); give up after ``startup_timeout`` (0 = never). Wall time [s].
    """

    gated: bool
    startup_delay: float
    startup_timeout: float
    since: float
    ready_at: float | None = None
    last_progress: float = 0.0
    took: float | None = None        # wall time from the gate's start to t = 0 [s]

    def update(self, now: float, missing: list[str], total: int = 0) -> tuple[str, list]:
        """``("wait" | "start" | "failed", log events)`` at wall time ``now`` with the
        endpoints and nodes still ``missing`` (empty when ungated) out of ``total``; progress
        is logged every 5 s, and the time start-up took when it is over."""
        waited = now - self.since
        if missing:
            self.ready_at = None
            if self.startup_timeout > 0 and waited > self.startup_timeout:
                return 'failed', [Log('error', f'startup: gave up after {waited:.1f} s '
                                      f'(startup_timeout) waiting for {len(missing)} of '
                                      f'{total or len(missing)}: ' + ', '.join(missing))]
            if now - (self.last_progress or self.since) >= 5.0:
                self.last_progress = now
                ready = f'{total - len(missing)}/{total} ready, ' if total else ''
                return 'wait', [Log('info', f'startup: {ready}waiting {waited:.0f} s for '
                                            f'{len(missing)} endpoint(s), e.g. {missing[0]}')]
            return 'wait', []
        if self.ready_at is None:
            self.ready_at = now
        if now - self.ready_at < (self.startup_delay if self.gated else 0.0):
            return 'wait', []
        self.took = waited
        return 'start', [Log('info', f'startup: the graph was complete after '
                                     f'{self.ready_at - self.since:.1f} s ({total} endpoints '
                                     f'and nodes); t = 0 after {waited:.1f} s')] if self.gated \
            else []


@dataclass
class LockstepWatch:
    """Lockstep safety net on the wall clock [s]: warn when a tick waits ``warn_after`` for
    tick_done, re-send it after ``republish_after`` without progress (0 = never)."""

    warn_after: float
    republish_after: float
    wait_since: float = 0.0
    last_republish: float = 0.0
    last_warn: float = 0.0

    def published(self, now: float) -> None:
        """A state went out at ``now``: the wait starts again."""
        self.wait_since = self.last_republish = now

    def check(self, now: float) -> tuple[float | None, bool]:
        """(seconds waited when a warning is due, else None; whether to re-send the tick)."""
        waited = now - self.wait_since
        warn = None
        if waited > self.warn_after and now - self.last_warn > self.warn_after:
            warn, self.last_warn = waited, now
        resend = (self.republish_after > 0 and now - self.last_republish > self.republish_after
                  and waited > self.republish_after)
        return warn, resend


@dataclass
class ExchangeSchedule:
    """Which topics a state goes out on: /clock every ``clock_ns`` (sent with the next exchange
    when due between two), ground truth every ``gt_ns``."""

    timing: Timing
    clock_due_ns: int | None = None      # newest /clock stamp not yet published

    def publish(self, t_ns: int, state: UnicycleState, exchange: bool = True,
                ground_truth: bool = True) -> Publish:
        """The publication of the state at ``t_ns``; odometry and a due /clock only at an
        ``exchange``."""
        if t_ns % self.timing.clock_ns == 0:
            self.clock_due_ns = t_ns
        clock = None
        if exchange and self.clock_due_ns is not None:
            clock, self.clock_due_ns = self.clock_due_ns, None
        return Publish(t_ns, state, clock, exchange,
                       ground_truth and t_ns % self.timing.gt_ns == 0)


@dataclass
class LockstepGate:
    """Lockstep: the next exchange waits for every robot's tick_done stamped with this one."""

    n: int
    done: NDArray[np.bool_] = field(init=False)
    gone: NDArray[np.bool_] = field(init=False)     # controllers that left: not waited for

    def __post_init__(self) -> None:
        self.done = np.zeros(self.n, dtype=bool)
        self.gone = np.zeros(self.n, dtype=bool)

    def mark(self, i: int, stamp_ns: int, t_ns: int) -> bool:
        """Robot i's tick_done; True when it completes the gate (a stale stamp or a repeat is
        ignored)."""
        if stamp_ns != t_ns or self.done[i]:
            return False
        self.done[i], self.gone[i] = True, False       # a controller that came back is waited for
        return self.open()

    def drop(self, i: int) -> bool:
        """Robot i's controller is gone (its tick_done publisher left the graph): the gate no
        longer waits for it (its commands time out after ``cmd_vel_timeout``); True when the
        gate is now complete."""
        self.gone[i] = True
        return self.open()

    def open(self) -> bool:
        """Every robot still there has reported the current tick."""
        return bool((self.done | self.gone).all())

    def reset(self) -> None:
        """A new exchange: nobody has reported it."""
        self.done[:] = False

    def missing(self, names: list[str]) -> list[str]:
        """The robots the gate waits for."""
        return [r for r, ok, g in zip(names, self.done, self.gone) if not (ok or g)]


@dataclass
class FreeRunPacer:
    """Free-running: sim time keeps with the wall clock, catching up at most ``max_exchanges``
    exchanges per callback and dropping (counting) a longer backlog."""

    rtf: float
    exchange_ns: int
    max_exchanges: int
    wall0: float = 0.0                 # wall clock at t = 0 (shifted by dropped time) [s]
    done: int = 0                      # exchanges integrated since t = 0
    catch: dict = field(default_factory=lambda: {
        'catch_ups': 0, 'caught_up_ticks': 0, 'longest_catch_up': 0.0, 'drops': 0,
        'dropped_time': 0.0})

    def plan(self, wall: float) -> tuple[int, int]:
        """(exchanges to integrate now, exchanges to drop) at wall time ``wall`` [s]."""
        return catch_up_plan(wall - self.wall0, self.rtf, self.exchange_ns, self.done,
                             self.max_exchanges)

    def drop(self, exchanges: int) -> float:
        """Give up a backlog: shift the wall origin, count; the sim time lost [s]."""
        lost = exchanges * self.exchange_ns / NS
        self.wall0 += lost / self.rtf
        self.catch['drops'] += 1
        self.catch['dropped_time'] += lost
        return lost

    def caught_up(self, exchanges: int, substeps: int, dt_ns: int) -> None:
        """Count a callback that integrated ``exchanges`` > 1."""
        ticks = (exchanges - 1) * substeps
        self.catch['catch_ups'] += 1
        self.catch['caught_up_ticks'] += ticks
        self.catch['longest_catch_up'] = max(self.catch['longest_catch_up'],
                                             ticks * dt_ns / NS)


# ------------------------------------------------------------------ the engine
_KINDS = ('robot_contacts', 'obstacle_contacts', 'd_c_violations', 'd_o_violations')


class SimEngine:
    """N Kobuki-like unicycles of a world, their clock and their run (module docstring).

    Parameters
    ----------
    world : World
        Robots, obstacles, path, finish and step budget.
    params : Params
        The control law's parameters (d_c, d_o, d_n, d_l and T are used).
    cfg : SimulatorConfig
        The simulator node's parameters.
    wall_clock : callable
        [s] for the status's wall time and the lockstep watch (``time.monotonic``).
    """

    def __init__(self, world: World, params: Params, cfg: SimulatorConfig, *,
                 wall_clock: Callable[[], float] = time.monotonic) -> None:
        self.world, self.params, self.cfg = world, params, cfg
        self.wall_clock = wall_clock
        self.timing = timing(cfg, params.T, world.max_steps)
        self.limits = KobukiLimits(v_max=cfg.v_max, w_max=cfg.w_max, a_max=cfg.a_max,
                                   alpha_max=cfg.alpha_max)
        self.cmd_timeout_ns = int(round(NS * cfg.cmd_vel_timeout))
        base = StuckRule.for_params(params)
        self.stuck_rule = StuckRule(window=int(cfg.stuck_window) or base.window,
                                    eps=float(cfg.stuck_eps) or base.eps)
        self.names = world.names
        self.n = len(self.names)
        self.origin = np.column_stack([world.positions, world.yaws])
        self.state = UnicycleState.at_rest(self.origin)
        self.obstacles = world.obstacles
        self.has_obstacles = not self.obstacles.empty
        self.cmd = np.zeros((self.n, 2))
        self.cmd_ns = np.full(self.n, -1, dtype=np.int64)   # sim time of the last cmd_vel
        self.rejected_cmd_vel = np.zeros(self.n, dtype=np.int64)   # non-finite ones, per robot
        # The controllers' latency budget (their control_state, free-running), per robot.
        self.held_periods = np.zeros(self.n, dtype=np.int64)
        self.late_commands = np.zeros(self.n, dtype=np.int64)
        self.max_response = 0.0          # [s; sim time]
        self.startup_time: float | None = None     # wall time before t = 0 [s]
        self.k = 0                       # physics tick index; sim time t = k dt
        self.started = False
        self.finished = False
        self.final_status: dict | None = None
        self.wall_start = 0.0
        self.schedule = ExchangeSchedule(self.timing)
        self.gate = LockstepGate(self.n)
        self.pacer = FreeRunPacer(cfg.real_time_factor, self.timing.exchange_ns,
                                  self.timing.max_catch_exchanges)
        self.counts = {'robot_contacts': 0, 'obstacle_contacts': 0,
                       'd_c_violations': 0, 'd_o_violations': 0, 'gn_disconnected_steps': 0,
                       'd_c_violation_steps': 0, 'd_o_violation_steps': 0}
        # Per control period, as the batch metrics count their steps: the pairs (2) and robots
        # (3) with a violation somewhere in the period, summed over the periods.
        self.step_violations = {'d_c': 0, 'd_o': 0}
        self.pairs = pair_indices(self.n)
        self.period_d_c = np.zeros(len(self.pairs[0]), dtype=bool)
        self.period_d_o = np.zeros(self.n, dtype=bool)
        self.prev_x: NDArray[np.float64] | None = None    # positions at the previous tick
        self.prev_inside = np.zeros(self.n, dtype=bool)
        self.in_contact: set = set()
        self.minima = {'min_robot_distance': math.inf, 'min_obstacle_distance': math.inf,
                       'min_fiedler': math.inf}
        self.fiedler = math.nan         # lambda_2 of G_sigma at the last control period
        self.end = RunEnd(world.finish_arc_length, self.stuck_rule)
        self.arcs = np.array([arc_length_of(p, world.path) for p in world.positions])
        self.traj = open(cfg.trajectory_file, 'w') if cfg.trajectory_file else None
        if self.traj:
            cols = ','.join(f'{r}_x,{r}_y,{r}_yaw' for r in self.names)
            self.traj.write(f't,{cols}\n')
        # Warm up the compiled core (numba loads or compiles on first call) before t = 0.
        x0 = self.state.positions
        neighbor_graph(x0, sensing_graph(x0, self.obstacles, params), params)
        if self.n > 1:
            sigma_graph(x0, self.state.yaw, self.obstacles, params, world.n_rays)
        if self.has_obstacles:
            point_obstacle_distance(x0, self.obstacles)
        check_step(x0, None, self.obstacles, x0)

    @property
    def t_ns(self) -> int:
        """Sim time of the current tick [ns]."""
        return self.k * self.timing.dt_ns

    # -------------------------------------------------------------- input
    def command(self, i: int, v: float, w: float) -> bool:
        """Robot i's cmd_vel (v [m/s], w [rad/s]; body frame), latched at the current tick.

        A non-finite command is latched as v = w = 0 and counted (``rejected_cmd_vel``);
        returns False for it."""
        good = math.isfinite(v) and math.isfinite(w)
        self.cmd[i] = (v, w) if good else (0.0, 0.0)
        self.cmd_ns[i] = self.t_ns
        if not good:
            self.rejected_cmd_vel[i] += 1
        return good

    def controller_report(self, i: int, held_periods: int, late_commands: int,
                          response: float) -> None:
        """Robot i's latency record from its control_state (totals so far; one plan's
        response [s; sim time]); counted in the status."""
        self.held_periods[i] = max(int(self.held_periods[i]), int(held_periods))
        self.late_commands[i] = max(int(self.late_commands[i]), int(late_commands))
        if math.isfinite(response):
            self.max_response = max(self.max_response, float(response))

    def tick_done(self, i: int, stamp_ns: int) -> bool:
        """Robot i's tick_done stamped ``stamp_ns``; True when the next exchange may go."""
        if not self.started or self.finished:
            return False
        return self.gate.mark(i, stamp_ns, self.t_ns)

    # -------------------------------------------------------------- the run
    def start(self) -> list:
        """t = 0: check and evaluate the initial state, publish it."""
        self.started = True
        self.wall_start = self.wall_clock()
        events: list = [Log('info', 'starting at t = 0')]
        self.check_tick(events)           # the initial state counts too
        self.evaluate_period(events)
        events.append(self.schedule.publish(self.t_ns, self.state))
        return events

    def step(self, last: bool = True) -> list:
        """Integrate one exchange [t, t + exchange) with the latched commands; its events.

        The exchange is ``substeps`` physics ticks; the commands latched at t are held for all
        of them (each through the acceleration limiter), and every tick's motion is checked.
        ``last`` False (inside a free-running catch-up) publishes only the ground truth of that
        exchange; odometry and a /clock stamp due here go out with the newest exchange.
        """
        tm = self.timing
        dt = tm.dt_ns / NS
        events: list = []
        for _ in range(tm.substeps):
            cmd = commands_in_effect(self.cmd, self.cmd_ns, self.t_ns, self.cmd_timeout_ns)
            self.state = step(self.state, cmd[:, 0], cmd[:, 1], dt, self.limits)
            self.k += 1
            self.check_tick(events)
        self.gate.reset()
        # The state at the exchange goes out first, so the last state of a run (the one that
        # ends it) is in the recorded ground truth too.
        final = last or self.k >= tm.max_ticks
        events.append(self.schedule.publish(self.t_ns, self.state, exchange=final))
        if self.k % tm.ticks_per_T == 0:
            self.evaluate_period(events)
            if self.finished and not final:      # a catch-up ended the run: its state too
                events.append(self.schedule.publish(self.t_ns, self.state, exchange=True,
                                                    ground_truth=False))
        if not self.finished and self.k >= tm.max_ticks:
            given = tm.duration_given
            events.append(self.finish('duration' if given else 'stuck',
                                      reason='max_duration' if given else 'max_steps'))
        return events

    def republish(self) -> Publish:
        """Lockstep: send the current tick again (same stamp)."""
        return self.schedule.publish(self.t_ns, self.state)

    def check_tick(self, events: list) -> None:
        """Check the tick's motion (previous -> current positions; at t = 0 the state alone)."""
        x = self.state.positions
        t = self.t_ns / NS
        inside = (points_inside_obstacles(x, self.world.circles, self.world.polygons)
                  if self.has_obstacles else np.zeros(self.n, dtype=bool))
        check = check_step(x if self.prev_x is None else self.prev_x, None, self.obstacles,
                           None if self.prev_x is None else x, inside=inside | self.prev_inside)
        self.prev_x, self.prev_inside = x.copy(), inside
        viol = violated(check, self.params)
        self.period_d_c |= viol['d_c']
        self.period_d_o |= viol['d_o']
        found = set()
        if self.n > 1:
            d = check.robot_distance
            self.minima['min_robot_distance'] = min(self.minima['min_robot_distance'],
                                                    float(d.min()))
            for kind, hit in (('robot_contacts', below(d, self.cfg.contact_distance)),
                              ('d_c_violations', viol['d_c'])):
                for p in np.flatnonzero(hit):
                    found.add((kind, int(self.pairs[0][p]), int(self.pairs[1][p]),
                               float(d[p])))
        if self.has_obstacles:
            # the step's distance to the boundaries; negative (the depth) when inside now
            od = check.obstacle_distance
            if inside.any():
                od = np.where(inside, -point_obstacle_distance(x, self.obstacles), od)
            self.minima['min_obstacle_distance'] = min(self.minima['min_obstacle_distance'],
                                                       float(od.min()))
            for kind, hit in (('obstacle_contacts',
                               below(check.obstacle_distance, self.cfg.robot_radius)
                               | check.inside),
                              ('d_o_violations', viol['d_o'])):
                for i in np.flatnonzero(hit):
                    found.add((kind, int(i), -1, float(od[i])))
        for kind, i, j, dist in sorted(found):
            if (kind, i, j) in self.in_contact:
                continue
            self.counts[kind] += 1
            events.append(Log('error' if kind.endswith('contacts') else 'warning',
                              f't = {t:.2f} s: {self._describe(kind, i, j, dist)}'))
        self.in_contact = {(kind, i, j) for kind, i, j, _ in found}

    def _describe(self, kind: str, i: int, j: int, dist: float) -> str:
        who = self.names[i] + (f' and {self.names[j]}' if j >= 0 else '')
        return {'robot_contacts': f'CONTACT between robots {who}: centre distance '
                                  f'{dist:.3f} m < {self.cfg.contact_distance:g} m',
                'obstacle_contacts': f'CONTACT of {who} with an obstacle: distance '
                                     f'{dist:.3f} m < radius {self.cfg.robot_radius:g} m',
                'd_c_violations': f'violation of (2): {who} {dist:.3f} m apart < d_c = '
                                  f'{self.params.d_c:g} m',
                'd_o_violations': f'violation of (3): {who} {dist:.3f} m from an obstacle '
                                  f'< d_o = {self.params.d_o:g} m'}[kind]

    def evaluate_period(self, events: list) -> None:
        """At t = k T: trajectory row, per-period counts, G_n connectivity, success / stuck."""
        s = self.state
        x = s.positions
        step_k = self.k // self.timing.ticks_per_T
        if self.traj:
            row = ','.join(f'{a:.6f},{b:.6f},{c:.6f}' for a, b, c in zip(s.x, s.y, s.yaw))
            self.traj.write(f'{self.t_ns / NS:.6f},{row}\n')
            self.traj.flush()
        # Per control period, as the bag analysis and the batch metrics count their steps:
        # every tick since the last period checked along its motion (check_tick).
        self.counts['d_c_violation_steps'] += int(self.period_d_c.any())
        self.counts['d_o_violation_steps'] += int(self.period_d_o.any())
        self.step_violations['d_c'] += int(np.count_nonzero(self.period_d_c))
        self.step_violations['d_o'] += int(np.count_nonzero(self.period_d_o))
        self.period_d_c[:] = False
        self.period_d_o[:] = False
        if self.n > 1:
            # lambda_2 of G_sigma (54), as the bag analysis computes it from the ground truth
            sigma = sigma_graph(x, s.yaw, self.obstacles, self.params, self.world.n_rays)
            self.fiedler = float(fiedler_value(sigma.astype(np.float64)))
            self.minima['min_fiedler'] = min(self.minima['min_fiedler'], self.fiedler)
            e_n = neighbor_graph(x, sensing_graph(x, self.obstacles, self.params), self.params)
            if not is_connected(e_n):
                self.counts['gn_disconnected_steps'] += 1
                if self.counts['gn_disconnected_steps'] == 1:
                    events.append(Log('warning', f't = {self.t_ns / NS:.2f} s: G_n (11) is '
                                                 'disconnected'))
        self.arcs = np.array([arc_length_of(p, self.world.path) for p in x])
        verdict = self.end.update(step_k, self.arcs)
        if verdict == SUCCESS:
            events.append(self.finish(SUCCESS))
        elif verdict is not None:
            events.append(self.finish('stuck', reason=verdict))
        else:
            events.append(Status(self.status('running')))

    # -------------------------------------------------------------- the end
    def status(self, outcome: str, reason: str = '') -> dict:
        """Return the status dictionary published on /sim/status."""
        wall = self.wall_clock() - self.wall_start if self.started else 0.0
        sim = self.t_ns / NS

        def num(v: float) -> float | None:
            return None if not math.isfinite(v) else round(float(v), 6)

        return {
            'outcome': outcome, 'reason': reason, 'sim_time': sim, 'ticks': self.k,
            'steps': self.k // self.timing.ticks_per_T, 'wall_time': round(wall, 3),
            'rtf': round(sim / wall, 3) if wall > 0 else None, 'lockstep': self.cfg.lockstep,
            'robots': self.names, 'leader': self.names[self.world.leader],
            **self.counts, **{k: round(v, 6) if isinstance(v, float) else v
                              for k, v in self.pacer.catch.items()},
            'violations': self.counts['d_c_violations']
            + self.counts['d_o_violations'],
            'step_violations': dict(self.step_violations), 'along_step': True,
            'contacts': self.counts['robot_contacts'] + self.counts['obstacle_contacts'],
            'rejected_cmd_vel': int(self.rejected_cmd_vel.sum()),
            'held_periods': int(self.held_periods.sum()),
            'late_commands': int(self.late_commands.sum()),
            'held_periods_by_robot': [int(h) for h in self.held_periods],
            'max_response': round(self.max_response, 6),
            'startup_time': None if self.startup_time is None else round(self.startup_time, 3),
            **{k: num(v) for k, v in self.minima.items()}, 'fiedler': num(self.fiedler),
            'arc_lengths': [round(float(a), 4) for a in self.arcs],
            'leader_arc_length': round(float(self.arcs[self.world.leader]), 4),
            'finish_arc_length': self.world.finish_arc_length,
        }

    def finish(self, outcome: str, reason: str = '', publish: bool = True) -> Finished:
        """End the run: the final status, written to ``status_file``; the trajectory closed."""
        self.finished = True
        status = self.final_status = self.status(outcome, reason)
        if self.cfg.status_file:
            with open(self.cfg.status_file, 'w') as f:
                json.dump(status, f, indent=1)
        if self.traj:
            self.traj.close()
            self.traj = None
        return Finished(status, publish)

    def summary(self) -> str:
        """The one-line outcome of a finished run."""
        st = self.final_status or {}
        reason = st.get('reason', '')
        return (f"outcome={st.get('outcome')}{' (' + reason + ')' if reason else ''} sim_time="
                f"{st['sim_time']:.2f}s steps={st['steps']} rtf={st['rtf']} "
                f"contacts={st['contacts']} violations={st['violations']} "
                f"min_distance={st['min_robot_distance']}")

