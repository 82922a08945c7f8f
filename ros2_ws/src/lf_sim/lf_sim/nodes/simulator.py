"""``lf_sim simulator``: N Kobuki-like unicycles, the owner of sim time (/clock).

Reads the world file (``lf_sim.model.world.load_world``), integrates each robot's
``/<robot>/cmd_vel`` with ``lf_sim.kinematics.step`` at ``physics_rate`` Hz and, every exchange
(``exchange_rate`` Hz, a whole number of physics ticks; default: every tick), publishes
``/<robot>/odom`` (frame ``<robot>/odom``, origin = initial pose), at ``clock_rate`` ``/clock``
and at ``ground_truth_rate`` ``/<robot>/ground_truth`` (frame ``world``). Between two exchanges the
commands latched at the exchange are held (zero-order hold) through the acceleration limiter,
tick by tick. Lockstep and free-running modes follow the lockstep protocol of
docs/ARCHITECTURE.md, with the exchange period as its step.

Free-running, sim time keeps with the wall clock: each timer callback integrates every exchange
that is due, (wall - wall at t = 0) * ``real_time_factor``, not just one, so a simulator that
waited for a CPU catches up (each tick at the fixed physics dt, with the commands in effect).
One callback integrates at most ``max_catch_up`` of sim time; a longer backlog is dropped
(counted and warned about), so an overloaded machine runs slower instead of jumping. Odometry and
/clock go out for the newest exchange only, ground truth for every exchange its rate schedules.

Every tick it checks the motion of that tick, every robot along the straight segment from its
previous position (``lf_sim.model.metrics.check_step``, the batch simulator's and the bag
analysis's definition and tolerance): physical contacts (robot-robot centre distance below
``contact_distance``; robot-obstacle: centre inside an obstacle or closer than ``robot_radius``
to its boundary) and the paper's constraint violations (2) d_c and (3) d_o; each new one is
logged (contacts as ERROR) and counted. Every control period T it counts the periods and the
pairs / robots with a violation somewhere in them, evaluates the world's finish and the stuck
rule (``lf_sim.model.stuck``) on ground truth, and the connectivity of G_n (11). It publishes a
JSON status on ``/sim/status`` and, at the end (success, stuck, duration), writes it to
``status_file`` and shuts down.
"""

from __future__ import annotations

import json
import math
import time
from typing import Any, Callable

import numpy as np
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Header, String

from lf_nav.core.graph import is_connected
from lf_nav.core.leader import arc_length_of
from lf_nav.core.sensing import neighbor_graph, point_obstacle_distance, sensing_graph
from lf_nav import conversions as conv
from lf_sim.kinematics import (KobukiLimits, UnicycleState,
                               points_inside_obstacles, step, world_to_odom)
from lf_sim.model.metrics import below, check_step, pair_indices, violated
from lf_sim.model.stuck import StuckDetector, StuckRule
from lf_nav.ros_toolkit import (CLOCK_QOS, DATA_QOS, STATUS_QOS, NodeConfigError, declare_all,
                                declare_core, make_publisher, make_subscription, run_node)
from lf_sim.config import SimulatorConfig, timing
from lf_sim.nodes.world_param import declare_world

_NS = 1_000_000_000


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
    due = int(math.floor(elapsed * rtf * _NS / exchange_ns + 1e-6))
    backlog = max(0, due - done)
    return min(backlog, max_exchanges), max(0, backlog - max_exchanges)


class Simulator(Node):
    """The kinematic simulator node (see the module docstring)."""

    NODE_NAME = 'simulator'

    def __init__(self, *, wall_clock: Callable[[], float] = time.monotonic,
                 **kwargs: Any) -> None:
        """Create the node; ``wall_clock`` [s] paces free-running mode (a seam for tests)."""
        super().__init__(self.NODE_NAME, **kwargs)
        self._wall_clock = wall_clock
        if self.get_parameter('use_sim_time').value:
            raise NodeConfigError("parameter 'use_sim_time' must be false for the simulator: "
                                  'it owns /clock')
        self.world = declare_world(self)
        self.params = declare_core(self, self.world.params)
        self._declare_own()
        w = self.world
        self.names = w.names
        self.n = len(self.names)
        self.origin = np.column_stack([w.positions, w.yaws])
        self.state = UnicycleState.at_rest(self.origin)
        self.obstacles = w.obstacles
        self.has_obstacles = not self.obstacles.empty
        self.cmd = np.zeros((self.n, 2))
        self.cmd_ns = np.full(self.n, -1, dtype=np.int64)   # sim time of the last cmd_vel
        self.tick_done = np.zeros(self.n, dtype=bool)
        self.k = 0                       # physics tick index; sim time t = k dt
        self.started = False
        self.finished = False
        self.exit_code = 0
        self.counts = {'robot_contacts': 0, 'obstacle_contacts': 0,
                       'd_c_violations': 0, 'd_o_violations': 0, 'gn_disconnected_steps': 0,
                       'd_c_violation_steps': 0, 'd_o_violation_steps': 0}
        # Per control period, as the batch metrics count their steps: the pairs (2) and robots
        # (3) with a violation somewhere in the period, summed over the periods.
        self.step_violations = {'d_c': 0, 'd_o': 0}
        self.pairs = pair_indices(self.n)
        self.period_d_c = np.zeros(len(self.pairs[0]), dtype=bool)
        self.period_d_o = np.zeros(self.n, dtype=bool)
        self.prev_x: np.ndarray | None = None          # positions at the previous tick
        self.prev_inside = np.zeros(self.n, dtype=bool)
        # Free-running catch-up: exchanges integrated beyond one per timer callback, and the
        # sim time dropped when a backlog exceeded max_catch_up.
        self.catch = {'catch_ups': 0, 'caught_up_ticks': 0, 'longest_catch_up': 0.0,
                      'drops': 0, 'dropped_time': 0.0}
        self.free_wall0 = 0.0            # wall_clock() at t = 0 (shifted by dropped time)
        self.free_done = 0               # exchanges integrated since t = 0
        self.clock_due_ns: int | None = None   # newest /clock stamp not yet published
        self.last_drop_warn = -math.inf
        self.in_contact: set = set()
        self.in_violation: set = set()
        self.minima = {'min_robot_distance': math.inf, 'min_obstacle_distance': math.inf}
        self.stuck = StuckDetector(self.stuck_rule)
        self.arcs = np.array([arc_length_of(p, w.path) for p in w.positions])
        self.best_arcs = self.arcs.copy()
        self.traj = open(self.trajectory_file, 'w') if self.trajectory_file else None
        if self.traj:
            cols = ','.join(f'{r}_x,{r}_y,{r}_yaw' for r in self.names)
            self.traj.write(f't,{cols}\n')

        # Warm up the compiled core (numba loads or compiles on first call) before t = 0.
        x0 = self.state.positions
        neighbor_graph(x0, sensing_graph(x0, self.obstacles, self.params), self.params)
        if self.has_obstacles:
            point_obstacle_distance(x0, self.obstacles)
        check_step(x0, None, self.obstacles, x0)

        self.clock_pub = make_publisher(self, Clock, '/clock', CLOCK_QOS)
        self.status_pub = make_publisher(self, String, '/sim/status', STATUS_QOS)
        self.odom_pubs = [make_publisher(self, Odometry, f'/{r}/odom', DATA_QOS)
                          for r in self.names]
        # One message object per robot and topic, refilled at each exchange (publish()
        # serializes at once, so reusing them is safe and saves building ~10 sub-messages).
        self.odom_msgs = [conv.odometry_msg(0, f'{r}/odom', f'{r}/base_link', 0, 0, 0, 0, 0)
                          for r in self.names]
        self.gt_msgs = [conv.odometry_msg(0, 'world', f'{r}/base_link', 0, 0, 0, 0, 0)
                        for r in self.names]
        self.gt_pubs = [make_publisher(self, Odometry, f'/{r}/ground_truth', DATA_QOS)
                        for r in self.names]
        # cmd_vel subscriptions are created before tick_done ones: the executor serves ready
        # subscriptions in creation order, and the tick advances from a guard condition served
        # after them, so a cmd_vel published before its tick_done is always applied.
        for i, r in enumerate(self.names):
            make_subscription(self, Twist, f'/{r}/cmd_vel',
                                     lambda m, i=i: self._on_cmd_vel(i, m), DATA_QOS)
        if self.lockstep:
            for i, r in enumerate(self.names):
                make_subscription(self, Header, f'/{r}/tick_done',
                                         lambda m, i=i: self._on_tick_done(i, m), DATA_QOS)
        # rclpy's EventsExecutor has no guard conditions; it also serves messages in arrival
        # order, so there the tick can advance right in the last tick_done callback.
        self.advance_guard = (self.create_guard_condition(self._lockstep_advance)
                              if self.defer_advance else None)
        self.wall_start = time.monotonic()
        self.wait_since = time.monotonic()
        self.last_republish = time.monotonic()
        self.gate_since = time.monotonic()
        self.gate_ready_at: float | None = None
        self.tick_timer = None
        self.watch_timer = self.create_timer(0.05, self._watch)
        self.get_logger().info(
            f'world {w.name!r}: {self.n} robots, physics {self.physics_rate:g} Hz, exchange '
            f'{_NS / self.exchange_ns:g} Hz, ground truth {_NS / self.gt_ns:g} Hz, '
            + ('lockstep' if self.lockstep else f'real_time_factor {self.rtf:g}')
            + f', T = {self.params.T:g} s, max {self.max_ticks * self.dt_ns / _NS:g} s sim')

    # ---------------------------------------------------------------- parameters
    def _declare_own(self) -> None:
        cfg = self.config = declare_all(self, SimulatorConfig)
        self.physics_rate = cfg.physics_rate
        self.rtf = cfg.real_time_factor
        self.lockstep = cfg.lockstep
        self.max_catch_up = cfg.max_catch_up
        self.limits = KobukiLimits(v_max=cfg.v_max, w_max=cfg.w_max, a_max=cfg.a_max,
                                   alpha_max=cfg.alpha_max)
        self.cmd_timeout_ns = int(round(_NS * cfg.cmd_vel_timeout))
        self.contact_distance = cfg.contact_distance
        self.robot_radius = cfg.robot_radius
        self.warn_after = cfg.tick_done_warn
        self.republish_after = cfg.republish_period
        self.wait_for_graph = cfg.wait_for_graph
        self.startup_timeout = cfg.startup_timeout
        self.startup_delay = cfg.startup_delay
        self.wait_for_nodes = [x.strip() for x in cfg.wait_for_nodes.split(',') if x.strip()]
        self.defer_advance = cfg.defer_advance
        self.exit_on_end = cfg.exit_on_end
        self.status_file = cfg.status_file
        self.trajectory_file = cfg.trajectory_file
        tm = timing(cfg, self.params.T, self.world.max_steps)
        self.dt_ns, self.T_ns, self.ticks_per_T = tm.dt_ns, tm.T_ns, tm.ticks_per_T
        self.exchange_ns, self.substeps = tm.exchange_ns, tm.substeps
        self.gt_ns, self.clock_ns = tm.gt_ns, tm.clock_ns
        self.max_catch_exchanges = tm.max_catch_exchanges
        self.max_ticks, self.duration_given = tm.max_ticks, tm.duration_given
        base = StuckRule.for_params(self.params)
        self.stuck_rule = StuckRule(window=int(cfg.stuck_window) or base.window,
                                    eps=float(cfg.stuck_eps) or base.eps)

    # ---------------------------------------------------------------- callbacks
    def _on_cmd_vel(self, i: int, msg: Twist) -> None:
        self.cmd[i] = conv.twist_to_command(msg)
        self.cmd_ns[i] = self.t_ns

    def _on_tick_done(self, i: int, msg: Header) -> None:
        if not self.started or self.finished:
            return
        if conv.ns_from_time(msg.stamp) != self.t_ns or self.tick_done[i]:
            return
        self.tick_done[i] = True
        if self.tick_done.all():
            if self.advance_guard is not None:
                self.advance_guard.trigger()
            else:
                self._lockstep_advance()

    def _lockstep_advance(self) -> None:
        if self.finished or not self.tick_done.all():
            return
        self._advance()

    def _free_tick(self) -> None:
        """Free-running: integrate every exchange due by the wall clock, up to the bound."""
        if self.finished:
            return
        n, dropped = catch_up_plan(self._wall_clock() - self.free_wall0, self.rtf,
                                   self.exchange_ns, self.free_done, self.max_catch_exchanges)
        if dropped:
            self._drop(dropped)
        for j in range(n):
            self._advance(last=j == n - 1)
            self.free_done += 1
            if self.finished:
                break
        if n > 1:
            ticks = (n - 1) * self.substeps
            self.catch['catch_ups'] += 1
            self.catch['caught_up_ticks'] += ticks
            self.catch['longest_catch_up'] = max(self.catch['longest_catch_up'],
                                                 ticks * self.dt_ns / _NS)

    def _drop(self, exchanges: int) -> None:
        """Give up a backlog of ``exchanges``: shift the wall origin, count, warn (throttled)."""
        lost = exchanges * self.exchange_ns / _NS
        self.free_wall0 += lost / self.rtf
        self.catch['drops'] += 1
        self.catch['dropped_time'] += lost
        now = time.monotonic()
        if now - self.last_drop_warn >= 5.0:
            self.last_drop_warn = now
            self.get_logger().warning(
                f't = {self.t_ns / _NS:.2f} s: {lost:.3f} s behind the wall clock beyond '
                f'max_catch_up = {self.max_catch_up:g} s; dropped (sim time runs slow; '
                f"{self.catch['dropped_time']:.3f} s dropped so far)")

    def _watch(self) -> None:
        now = time.monotonic()
        if self.finished:
            return
        if not self.started:
            self._startup_gate(now)
            return
        if not self.lockstep:
            return
        waited = now - self.wait_since
        if waited > self.warn_after and now - self.last_warn > self.warn_after:
            missing = [r for r, ok in zip(self.names, self.tick_done) if not ok]
            self.get_logger().warning(
                f'lockstep: waiting {waited:.1f} s (wall) for tick_done stamped '
                f'{self.t_ns / _NS:.3f} s from {", ".join(missing)}')
            self.last_warn = now
        if self.republish_after > 0 and now - self.last_republish > self.republish_after \
                and waited > self.republish_after:
            self._publish_state()
            self.last_republish = now

    def _graph_missing(self) -> list[str]:
        missing = []
        for r in self.names:
            need = [(f'/{r}/ground_truth', 'sub'), (f'/mocap/{r}/pose', 'sub'),
                    (f'/{r}/observation', 'sub'), (f'/{r}/observation', 'pub'),
                    (f'/{r}/cmd_vel', 'pub')]
            if self.lockstep:
                need.append((f'/{r}/tick_done', 'pub'))
            for topic, kind in need:
                count = (self.count_subscribers(topic) if kind == 'sub'
                         else self.count_publishers(topic))
                if count < 1:
                    missing.append(f'{topic} ({"subscriber" if kind == "sub" else "publisher"})')
        return missing

    def _startup_gate(self, now: float) -> None:
        if self.wait_for_graph or self.wait_for_nodes:
            missing = self._graph_missing() if self.wait_for_graph else []
            present = set(self.get_node_names())
            missing += [f'node {n}' for n in self.wait_for_nodes if n not in present]
            if missing:
                self.gate_ready_at = None
                waited = now - self.gate_since
                if self.startup_timeout > 0 and waited > self.startup_timeout:
                    self.get_logger().error('startup: gave up waiting for ' + ', '.join(missing))
                    self._finish('startup_failed')
                elif int(waited / 5.0) != int((waited - 0.05) / 5.0):
                    self.get_logger().info(f'startup: waiting for {len(missing)} endpoint(s), '
                                           f'e.g. {missing[0]}')
                return
        if self.gate_ready_at is None:
            self.gate_ready_at = now
        gated = self.wait_for_graph or self.wait_for_nodes
        if now - self.gate_ready_at < (self.startup_delay if gated else 0.0):
            return
        self.started = True
        self.wall_start = now
        # t = 0 is now: the work below (the t = 0 checks and messages) takes wall time too.
        self.free_wall0 = self._wall_clock()
        self.last_warn = now
        self.get_logger().info('starting at t = 0')
        self._check_contacts()           # the initial state counts too
        self._evaluate_period()
        self._publish_state()
        if not self.lockstep:
            period = self.exchange_ns / _NS / self.rtf
            self.tick_timer = self.create_timer(period, self._free_tick)

    # ---------------------------------------------------------------- the tick
    @property
    def t_ns(self) -> int:
        """Sim time of the current tick [ns]."""
        return self.k * self.dt_ns

    def _advance(self, last: bool = True) -> None:
        """Integrate one exchange [t, t + exchange) with the latched commands, publish its end.

        The exchange is ``substeps`` physics ticks; the commands latched at t are held for all
        of them (each through the acceleration limiter), and contacts are checked every tick.
        ``last`` False (inside a free-running catch-up) publishes only the ground truth of that
        exchange; odometry and a /clock stamp due here go out with the newest exchange.
        """
        dt = self.dt_ns / _NS
        for _ in range(self.substeps):
            stale = (self.cmd_ns < 0) | (self.t_ns - self.cmd_ns > self.cmd_timeout_ns)
            cmd = np.where(stale[:, None], 0.0, self.cmd)
            self.state = step(self.state, cmd[:, 0], cmd[:, 1], dt, self.limits)
            self.k += 1
            self._check_contacts()
        self.tick_done[:] = False
        # The state at the exchange goes out first, so the last state of a run (the one that
        # ends it) is in the recorded ground truth too.
        final = last or self.k >= self.max_ticks
        self._publish_state(exchange=final)
        if self.k % self.ticks_per_T == 0:
            self._evaluate_period()
            if self.finished and not final:      # a catch-up ended the run: its state too
                self._publish_state(exchange=True, ground_truth=False)
        if not self.finished and self.k >= self.max_ticks:
            self._finish('duration' if self.duration_given else 'stuck',
                         reason='max_duration' if self.duration_given else 'max_steps')

    def _publish_state(self, exchange: bool = True, ground_truth: bool = True) -> None:
        """Publish the current tick: /clock and odometry when ``exchange`` (else only note a
        due /clock, sent with the next exchange), ground truth when its period is due."""
        ns = self.t_ns
        if ns % self.clock_ns == 0:
            self.clock_due_ns = ns
        s = self.state
        stamp = conv.time_from_ns(ns)
        if exchange:
            if self.clock_due_ns is not None:
                self.clock_pub.publish(conv.clock_msg(self.clock_due_ns))
                self.clock_due_ns = None
            ox, oy, oyaw = world_to_odom(s, self.origin)
            for i in range(self.n):
                msg = self.odom_msgs[i]
                conv.fill_odometry(msg, stamp, ox[i], oy[i], oyaw[i], s.v[i], s.w[i])
                self.odom_pubs[i].publish(msg)
        if ground_truth and ns % self.gt_ns == 0:
            for i in range(self.n):
                msg = self.gt_msgs[i]
                conv.fill_odometry(msg, stamp, s.x[i], s.y[i], s.yaw[i], s.v[i], s.w[i])
                self.gt_pubs[i].publish(msg)
        now = time.monotonic()
        self.wait_since = now
        self.last_republish = now

    def _check_contacts(self) -> None:
        """Check the tick's motion (previous -> current positions; at t = 0 the state alone)."""
        x = self.state.positions
        t = self.t_ns / _NS
        log = self.get_logger()
        inside = (points_inside_obstacles(x, self.world.circles, self.world.polygons)
                  if self.has_obstacles else np.zeros(self.n, dtype=bool))
        check = check_step(x if self.prev_x is None else self.prev_x, None, self.obstacles,
                           None if self.prev_x is None else x, inside=inside | self.prev_inside)
        self.prev_x, self.prev_inside = x.copy(), inside
        viol = violated(check, self.params)
        self.period_d_c |= viol['d_c']
        self.period_d_o |= viol['d_o']
        events = set()
        if self.n > 1:
            d = check.robot_distance
            self.minima['min_robot_distance'] = min(self.minima['min_robot_distance'],
                                                    float(d.min()))
            for kind, hit in (('robot_contacts', below(d, self.contact_distance)),
                              ('d_c_violations', viol['d_c'])):
                for p in np.flatnonzero(hit):
                    events.add((kind, int(self.pairs[0][p]), int(self.pairs[1][p]),
                                float(d[p])))
        if self.has_obstacles:
            # the step's distance to the boundaries; negative (the depth) when inside now
            od = check.obstacle_distance
            if inside.any():
                od = np.where(inside, -point_obstacle_distance(x, self.obstacles), od)
            self.minima['min_obstacle_distance'] = min(self.minima['min_obstacle_distance'],
                                                       float(od.min()))
            for kind, hit in (('obstacle_contacts',
                               below(check.obstacle_distance, self.robot_radius) | check.inside),
                              ('d_o_violations', viol['d_o'])):
                for i in np.flatnonzero(hit):
                    events.add((kind, int(i), -1, float(od[i])))
        current = {(kind, i, j) for kind, i, j, _ in events}
        for kind, i, j, dist in sorted(events):
            if (kind, i, j) in self.in_contact:
                continue
            self.counts[kind] += 1
            who = self.names[i] + (f' and {self.names[j]}' if j >= 0 else '')
            what = {'robot_contacts': f'CONTACT between robots {who}: centre distance '
                                      f'{dist:.3f} m < {self.contact_distance:g} m',
                    'obstacle_contacts': f'CONTACT of {who} with an obstacle: '
                                         f'distance {dist:.3f} m < radius {self.robot_radius:g} m',
                    'd_c_violations': f'violation of (2): {who} {dist:.3f} m apart < d_c = '
                                      f'{self.params.d_c:g} m',
                    'd_o_violations': f'violation of (3): {who} {dist:.3f} m from an obstacle '
                                      f'< d_o = {self.params.d_o:g} m'}[kind]
            if kind.endswith('contacts'):
                log.error(f't = {t:.2f} s: {what}')
            else:
                log.warning(f't = {t:.2f} s: {what}')
        self.in_contact = current

    def _evaluate_period(self) -> None:
        """At t = k T: trajectory row, G_n connectivity, finish and stuck rules."""
        s = self.state
        x = s.positions
        step_k = self.k // self.ticks_per_T
        if self.traj:
            row = ','.join(f'{a:.6f},{b:.6f},{c:.6f}' for a, b, c in zip(s.x, s.y, s.yaw))
            self.traj.write(f'{self.t_ns / _NS:.6f},{row}\n')
            self.traj.flush()
        # Per control period, as the bag analysis and the batch metrics count their steps:
        # every tick since the last period checked along its motion (_check_contacts).
        self.counts['d_c_violation_steps'] += int(self.period_d_c.any())
        self.counts['d_o_violation_steps'] += int(self.period_d_o.any())
        self.step_violations['d_c'] += int(np.count_nonzero(self.period_d_c))
        self.step_violations['d_o'] += int(np.count_nonzero(self.period_d_o))
        self.period_d_c[:] = False
        self.period_d_o[:] = False
        if self.n > 1:
            e_n = neighbor_graph(x, sensing_graph(x, self.obstacles, self.params), self.params)
            if not is_connected(e_n):
                self.counts['gn_disconnected_steps'] += 1
                if self.counts['gn_disconnected_steps'] == 1:
                    self.get_logger().warning(f't = {self.t_ns / _NS:.2f} s: G_n (11) is '
                                              'disconnected')
        self.arcs = np.array([arc_length_of(p, self.world.path) for p in x])
        self.best_arcs = np.maximum(self.best_arcs, self.arcs)
        if np.all(self.arcs >= self.world.finish_arc_length):
            self._finish('success')
        elif self.stuck.update(step_k, self.arcs):
            self._finish('stuck', reason='no_progress')
        else:
            self.status_pub.publish(String(data=json.dumps(self.status('running'))))

    # ---------------------------------------------------------------- the end
    def status(self, outcome: str, reason: str = '') -> dict:
        """Return the status dictionary published on /sim/status."""
        wall = time.monotonic() - self.wall_start if self.started else 0.0
        sim = self.t_ns / _NS

        def num(v: float) -> float | None:
            return None if not math.isfinite(v) else round(float(v), 6)

        return {
            'outcome': outcome, 'reason': reason, 'sim_time': sim, 'ticks': self.k,
            'steps': self.k // self.ticks_per_T, 'wall_time': round(wall, 3),
            'rtf': round(sim / wall, 3) if wall > 0 else None, 'lockstep': self.lockstep,
            'robots': self.names, 'leader': self.names[self.world.leader],
            **self.counts, **{k: round(v, 6) if isinstance(v, float) else v
                              for k, v in self.catch.items()},
            'violations': self.counts['d_c_violations']
            + self.counts['d_o_violations'],
            'step_violations': dict(self.step_violations), 'along_step': True,
            'contacts': self.counts['robot_contacts'] + self.counts['obstacle_contacts'],
            **{k: num(v) for k, v in self.minima.items()},
            'arc_lengths': [round(float(a), 4) for a in self.arcs],
            'leader_arc_length': round(float(self.arcs[self.world.leader]), 4),
            'finish_arc_length': self.world.finish_arc_length,
        }

    def on_exit(self) -> None:
        """Called by run_node after spinning: an unfinished run is recorded as interrupted."""
        if not self.finished:
            self.exit_on_end = False
            self._finish('interrupted', publish=False)

    def _finish(self, outcome: str, reason: str = '', publish: bool = True) -> None:
        self.finished = True
        status = self.status(outcome, reason)
        self.final_status = status
        if publish:
            self.status_pub.publish(String(data=json.dumps(status)))
        if self.status_file:
            with open(self.status_file, 'w') as f:
                json.dump(status, f, indent=1)
        if self.traj:
            self.traj.close()
            self.traj = None
        line = (f"outcome={outcome}{' (' + reason + ')' if reason else ''} sim_time="
                f"{status['sim_time']:.2f}s steps={status['steps']} rtf={status['rtf']} "
                f"contacts={status['contacts']} violations={status['violations']} "
                f"min_distance={status['min_robot_distance']}")
        if self.context.ok():
            self.get_logger().info(line)
        else:
            print(f'[simulator] {line}', flush=True)
        if outcome == 'startup_failed':
            self.exit_code = 1
        if self.tick_timer is not None:
            self.tick_timer.cancel()
        if self.exit_on_end:
            # Give the last status a moment on the wire, then leave spin().
            self.create_timer(0.3, lambda: self.context.try_shutdown())


def main(args=None) -> int:
    """Run the simulator node."""
    return run_node(Simulator, args)


if __name__ == '__main__':
    raise SystemExit(main())
