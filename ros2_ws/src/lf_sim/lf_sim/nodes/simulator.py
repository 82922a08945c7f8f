"""``lf_sim simulator``: N Kobuki-like unicycles, the owner of sim time (/clock).

ROS input and output only; the simulation is `lf_sim.engine.SimEngine` (pacing, exchange
schedule, lockstep gate, physics, contact and violation counting, success and stuck). The node
subscribes ``/<robot>/cmd_vel`` (and in lockstep ``/<robot>/tick_done``), publishes ``/clock``,
``/<robot>/odom`` (frame ``<robot>/odom``, origin = initial pose), ``/<robot>/ground_truth``
(frame ``world``), TF (REP-105: ``/tf_static`` world -> ``<robot>/odom`` once, ``/tf``
``<robot>/odom`` -> ``<robot>/base_link`` with the ground truth), ``/world/markers`` and a
JSON status on ``/sim/status``, waits for the ROS graph before t = 0 and
shuts down at the end of the run. Protocol: docs/ARCHITECTURE.md; parameters, status keys and
the free-running catch-up: docs/ROS_STACK.md.
"""

from __future__ import annotations

import json
import math
import time
from typing import Any, Callable

from geometry_msgs.msg import Twist
from lf_msgs.msg import ControlState
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Header, String
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import MarkerArray

from lf_nav import conversions as conv
from lf_nav.ros_toolkit import (CLOCK_QOS, DATA_QOS, STATUS_QOS, TF_QOS, TF_STATIC_QOS,
                                NodeConfigError, declare_all, declare_core, make_publisher,
                                make_subscription, run_node)
from lf_sim.config import NS, SimulatorConfig
from lf_sim.engine import (Finished, LockstepWatch, Log, Publish, SimEngine, StartupGate, Status,
                           required_endpoints)
from lf_sim.kinematics import world_to_odom

#: Wall seconds between two checks of the ROS graph before t = 0 (a check queries every
#: required endpoint: 5-6 per robot).
GRAPH_CHECK_PERIOD = 0.25
from lf_sim.nodes.world_param import declare_world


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
        world = declare_world(self)
        params = declare_core(self, world.params)
        cfg = self.config = declare_all(self, SimulatorConfig)
        self.engine = eng = SimEngine(world, params, cfg)
        self.names = world.names
        self.lockstep = cfg.lockstep
        self.wait_for_nodes = [x.strip() for x in cfg.wait_for_nodes.split(',') if x.strip()]
        self.exit_code = 0
        self.last_drop_warn = -math.inf

        self.clock_pub = make_publisher(self, Clock, '/clock', CLOCK_QOS)
        self.status_pub = make_publisher(self, String, '/sim/status', STATUS_QOS)
        # The world for RViz/Foxglove, once, kept for late subscribers (transient local).
        self.world_markers_pub = make_publisher(self, MarkerArray, '/world/markers',
                                                STATUS_QOS)
        self.world_markers_pub.publish(conv.world_markers_msg(
            world.circles, world.polygons, world.path, world.finish_arc_length,
            conv.time_from_ns(0)))
        self.odom_pubs = [make_publisher(self, Odometry, f'/{r}/odom', DATA_QOS)
                          for r in self.names]
        self.gt_pubs = [make_publisher(self, Odometry, f'/{r}/ground_truth', DATA_QOS)
                        for r in self.names]
        # Odometry and ground truth are refilled in their serialized form, one buffer per robot
        # and topic: at N = 50 ~5x cheaper than publishing message objects
        # (conv.SerializedOdometry, docs/ROS_STACK.md "Performance").
        base_links = [f'{r}/base_link' for r in self.names]
        self.odom_cdr = conv.SerializedOdometry([f'{r}/odom' for r in self.names], base_links)
        self.gt_cdr = conv.SerializedOdometry([conv.WORLD_FRAME] * eng.n, base_links)
        # TF (REP-105): world -> <robot>/odom is each robot's initial pose, once, kept for late
        # subscribers; <robot>/odom -> <robot>/base_link is its odometry pose, with the ground
        # truth. One TFMessage for every robot per publication, built once and refilled.
        self.tf_static_pub = make_publisher(self, TFMessage, '/tf_static', TF_STATIC_QOS)
        origin = eng.origin
        self.tf_static_pub.publish(conv.tf_message(
            [conv.WORLD_FRAME] * eng.n, [f'{r}/odom' for r in self.names], 0,
            origin[:, 0], origin[:, 1], origin[:, 2]))
        # /tf is refilled in its serialized form: at N = 50 that is ~20 times cheaper than
        # publishing the message object (conv.SerializedTF, docs/ROS_STACK.md "TF").
        self.tf_pub = make_publisher(self, TFMessage, '/tf', TF_QOS)
        zeros = [0.0] * eng.n
        self.tf_cdr = conv.SerializedTF([f'{r}/odom' for r in self.names],
                                        [f'{r}/base_link' for r in self.names], 0,
                                        zeros, zeros, zeros)
        self.tf_last_ns = -1            # a re-sent tick (same stamp) is not re-sent on /tf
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
        else:        # the controllers' latency budget, for the status (lockstep: always 0)
            for i, r in enumerate(self.names):
                make_subscription(self, ControlState, f'/{r}/control_state',
                                  lambda m, i=i: self.engine.controller_report(
                                      i, m.held_periods, m.late_commands, m.response),
                                  DATA_QOS)
        # rclpy's EventsExecutor has no guard conditions; it also serves messages in arrival
        # order, so there the tick can advance right in the last tick_done callback.
        self.advance_guard = (self.create_guard_condition(self._lockstep_advance)
                              if cfg.defer_advance else None)
        now = time.monotonic()
        self.gate = StartupGate(cfg.wait_for_graph or bool(self.wait_for_nodes),
                                cfg.startup_delay, cfg.startup_timeout, since=now)
        self.watch = LockstepWatch(cfg.tick_done_warn, cfg.republish_period)
        self.watch.published(now)
        self.tick_timer = None
        self.last_gone_check = 0.0
        self.last_graph_check = -math.inf
        self.watch_timer = self.create_timer(0.05, self._watch)
        tm = eng.timing
        self.get_logger().info(
            f'world {world.name!r}: {eng.n} robots, physics {cfg.physics_rate:g} Hz, exchange '
            f'{NS / tm.exchange_ns:g} Hz, ground truth {NS / tm.gt_ns:g} Hz, '
            + ('lockstep' if self.lockstep else f'real_time_factor {cfg.real_time_factor:g}')
            + f', T = {params.T:g} s, max {tm.max_ticks * tm.dt_ns / NS:g} s sim')

    # ---------------------------------------------------------------- ROS input
    def _on_cmd_vel(self, i: int, msg: Twist) -> None:
        """Latch robot i's command; a non-finite one is a zero command, logged once per robot
        (docs/ROS_STACK.md "Input rules")."""
        if not self.engine.command(i, *conv.twist_to_command(msg)) and \
                self.engine.rejected_cmd_vel[i] == 1:
            self.get_logger().warning(f'/{self.names[i]}/cmd_vel: {conv.twist_problem(msg)}: '
                                      f'treated as v = w = 0 (logged once per robot; counted '
                                      f'in /sim/status rejected_cmd_vel)')

    def _on_tick_done(self, i: int, msg: Header) -> None:
        if self.engine.tick_done(i, conv.ns_from_time(msg.stamp)):
            if self.advance_guard is not None:
                self.advance_guard.trigger()
            else:
                self._lockstep_advance()

    def _lockstep_advance(self) -> None:
        if self.engine.finished or not self.engine.gate.open():
            return
        self._handle(self.engine.step())

    def _free_tick(self) -> None:
        """Free-running: integrate every exchange due by the wall clock, up to the bound."""
        eng = self.engine
        if eng.finished:
            return
        n, dropped = eng.pacer.plan(self._wall_clock())
        if dropped:
            self._warn_drop(eng.pacer.drop(dropped))
        for j in range(n):
            self._handle(eng.step(last=j == n - 1))
            eng.pacer.done += 1
            if eng.finished:
                break
        if n > 1:
            eng.pacer.caught_up(n, eng.timing.substeps, eng.timing.dt_ns)

    def _warn_drop(self, lost: float) -> None:
        now = time.monotonic()
        if now - self.last_drop_warn >= 5.0:
            self.last_drop_warn = now
            self.get_logger().warning(
                f't = {self.engine.t_ns / NS:.2f} s: {lost:.3f} s behind the wall clock beyond '
                f'max_catch_up = {self.config.max_catch_up:g} s; dropped (sim time runs slow; '
                f"{self.engine.pacer.catch['dropped_time']:.3f} s dropped so far)")

    def _watch(self) -> None:
        now = time.monotonic()
        eng = self.engine
        if eng.finished:
            return
        if not eng.started:
            self._startup_gate(now)
            return
        if not self.lockstep:
            return
        waited, resend = self.watch.check(now)
        if now - self.last_gone_check >= 0.5:
            self.last_gone_check = now
            self._drop_gone_controllers()
        if waited is not None:
            self.get_logger().warning(
                f'lockstep: waiting {waited:.1f} s (wall) for tick_done stamped '
                f'{eng.t_ns / NS:.3f} s from {", ".join(eng.gate.missing(self.names))}')
        if resend:
            self._handle([eng.republish()])

    def _drop_gone_controllers(self) -> None:
        """Lockstep: a robot whose controller left the graph (no tick_done publisher) is no
        longer waited for, so the others keep running; its last cmd_vel times out after
        ``cmd_vel_timeout`` (the controller planned for it) and it stands still."""
        eng = self.engine
        for r in eng.gate.missing(self.names):
            if self.count_publishers(f'/{r}/tick_done') == 0:
                self.get_logger().warning(
                    f'lockstep: the controller of {r} left (no /{r}/tick_done publisher): no '
                    f'longer waited for; its last cmd_vel times out after cmd_vel_timeout')
                eng.gate.drop(self.names.index(r))
        if eng.gate.gone.all():               # nobody left to wait for: the run is over
            self._handle([eng.finish('interrupted', reason='every controller left')])
        elif eng.gate.open():                 # as a last tick_done does (cmd_vel first)
            if self.advance_guard is not None:
                self.advance_guard.trigger()
            else:
                self._lockstep_advance()

    def _graph_missing(self) -> tuple[list[str], int]:
        """The endpoints and nodes the start waits for (graph queries) that are missing, and
        how many it waits for."""
        missing, total = [], len(self.wait_for_nodes)
        if self.config.wait_for_graph:
            required = required_endpoints(self.names, self.lockstep)
            total += len(required)
            for topic, kind in required:
                count = (self.count_subscribers(topic) if kind == 'sub'
                         else self.count_publishers(topic))
                if count < 1:
                    missing.append(f'{topic} '
                                   f'({"subscriber" if kind == "sub" else "publisher"})')
        if self.wait_for_nodes:
            present = set(self.get_node_names())
            missing += [f'node {n}' for n in self.wait_for_nodes if n not in present]
        return missing, total

    def _startup_gate(self, now: float) -> None:
        if self.gate.gated and now - self.last_graph_check < GRAPH_CHECK_PERIOD:
            return
        self.last_graph_check = now
        verdict, events = self.gate.update(now, *(self._graph_missing() if self.gate.gated
                                                  else ([], 0)))
        self.engine.startup_time = self.gate.took
        self._handle(events)
        if verdict == 'failed':
            self._handle([self.engine.finish('startup_failed')])
        if verdict != 'start':
            return
        self.watch.last_warn = now
        # t = 0 is now: the work below (the t = 0 checks and messages) takes wall time too.
        self.engine.pacer.wall0 = self._wall_clock()
        self._handle(self.engine.start())
        if not self.lockstep:
            period = self.engine.timing.exchange_ns / NS / self.config.real_time_factor
            self.tick_timer = self.create_timer(period, self._free_tick)

    # ---------------------------------------------------------------- ROS output
    def _handle(self, events: list) -> None:
        """Turn the engine's events into messages and log lines, in order."""
        log = self.get_logger()
        for ev in events:
            if isinstance(ev, Publish):
                self._publish(ev)
            elif isinstance(ev, Status):
                self.status_pub.publish(String(data=json.dumps(ev.status)))
            elif isinstance(ev, Log):
                # one call site per severity: rclpy refuses two severities from one site
                if ev.level == 'error':
                    log.error(ev.text)
                elif ev.level == 'warning':
                    log.warning(ev.text)
                else:
                    log.info(ev.text)
            elif isinstance(ev, Finished):
                self._finished(ev)

    def _publish(self, ev: Publish) -> None:
        s = ev.state
        if ev.clock_ns is not None:
            self.clock_pub.publish(conv.clock_msg(ev.clock_ns))
        if ev.odom or ev.ground_truth:
            ox, oy, oyaw = world_to_odom(s, self.engine.origin)
        if ev.odom:
            self.odom_cdr.fill(ev.t_ns, ox, oy, oyaw, s.v, s.w)
            for i, pub in enumerate(self.odom_pubs):
                pub.publish(self.odom_cdr.serialized(i))
        if ev.ground_truth:
            self.gt_cdr.fill(ev.t_ns, s.x, s.y, s.yaw, s.v, s.w)
            for i, pub in enumerate(self.gt_pubs):
                pub.publish(self.gt_cdr.serialized(i))
            if ev.t_ns > self.tf_last_ns:   # tf2 drops a repeated stamp, with a warning
                self.tf_cdr.fill(ev.t_ns, ox, oy, oyaw)
                self.tf_pub.publish(self.tf_cdr.data)
                self.tf_last_ns = ev.t_ns
        self.watch.published(time.monotonic())

    def _finished(self, ev: Finished) -> None:
        if ev.publish:
            self.status_pub.publish(String(data=json.dumps(ev.status)))
        line = self.engine.summary()
        if self.context.ok():
            self.get_logger().info(line)
        else:
            print(f'[simulator] {line}', flush=True)
        if ev.status['outcome'] == 'startup_failed':
            self.exit_code = 1
        if self.tick_timer is not None:
            self.tick_timer.cancel()
        if self.config.exit_on_end and ev.publish:
            # Give the last status a moment on the wire, then leave spin().
            self.create_timer(0.3, lambda: self.context.try_shutdown())

    @property
    def final_status(self) -> dict | None:
        """The final status once the run is over."""
        return self.engine.final_status

    @property
    def finished(self) -> bool:
        """The run is over."""
        return self.engine.finished

    def on_exit(self) -> None:
        """Called by run_node after spinning: an unfinished run is recorded as interrupted."""
        if not self.engine.finished:
            self._handle([self.engine.finish('interrupted', publish=False)])


def main(args=None) -> int:
    """Run the simulator node."""
    return run_node(Simulator, args)


if __name__ == '__main__':
    raise SystemExit(main())
