"""Fake lab hardware for testing ``scripts/run_hardware.sh`` on one machine: vrpn_mocap, Kobukis.

``python -m lf_sim.fakes --world FILE [--pose-topic T] [--cmd-vel-topic T] [--physics-rate HZ]
[--mocap-rate HZ] [--cmd-vel-timeout S] [--ros-args ...]`` runs one node, ``fake_lab``, that
stands in for what docs/HARDWARE.md connects to. The world's robots are kinematic unicycles
with the Kobuki limits: the simulator's physics (`lf_sim.kinematics.step`) and base watchdog
(`lf_sim.kinematics.commands_in_effect`), paced by the wall clock (`lf_sim.engine.FreeRunPacer`).
Every stamp is wall-clock time (``use_sim_time`` false, no /clock), as kobuki_node and
vrpn_mocap stamp theirs with now():

- fake Kobukis: geometry_msgs/Twist in on ``/<robot>/<cmd-vel-topic>`` (default
  ``commands/velocity``, kobuki_node's), zeroed after ``--cmd-vel-timeout`` (0.6 s, kobuki_node's
  ``cmd_vel_timeout``) without a command; nav_msgs/Odometry out on ``/<robot>/odom`` (frame
  ``<robot>/odom``, origin the start pose, twist in ``<robot>/base_link``) every physics tick;
- fake vrpn_mocap: geometry_msgs/PoseStamped out on the ``--pose-topic`` template (default
  ``/vrpn_mocap/{robot}/pose``), frame ``world``, best effort (``qos_profile_sensor_data``, as
  vrpn_mocap's ``sensor_data_qos`` default), every body of a frame with the frame's stamp;
- what a lab does not have, for the test's checks: ``/<robot>/ground_truth`` (Odometry, frame
  ``world``) with every mocap frame, and every robot-robot contact (centres closer than the
  Kobuki diameter) logged at ERROR and counted (``contacts`` in the last log line).
"""

from __future__ import annotations

import argparse
import time
from typing import Any, Sequence

import numpy as np
from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data

from lf_nav import conversions as conv
from lf_nav.ros_toolkit import DATA_QOS, init_cli, make_publisher, make_subscription, spin_nodes
from lf_nav.rules import robot_topic
from lf_sim.config import NS
from lf_sim.engine import FreeRunPacer
from lf_sim.kinematics import (KOBUKI_DIAMETER, KobukiLimits, UnicycleState, commands_in_effect,
                               robot_contacts, step, world_to_odom)

__all__ = ["FakeLab", "main"]

#: Most physics ticks one late timer callback integrates (a longer backlog is dropped).
MAX_CATCH_UP_TICKS = 5


class FakeLab(Node):
    """The fake Kobukis and vrpn_mocap of one world (see the module docstring).

    Parameters
    ----------
    world : lf_sim.model.world.World
        The robots' names and start poses.
    pose_topic : str
        Per-robot template of the mocap poses ({robot}: the robot's name).
    cmd_vel_topic : str
        The bases' velocity input, relative to ``/<robot>``.
    physics_rate, mocap_rate : float
        Physics tick and odometry rate; mocap frame rate (its period a whole number of ticks)
        [Hz].
    cmd_vel_timeout : float
        The bases' watchdog t_w [s].
    """

    NODE_NAME = "fake_lab"

    def __init__(self, world: Any, *, pose_topic: str = "/vrpn_mocap/{robot}/pose",
                 cmd_vel_topic: str = "commands/velocity", physics_rate: float = 50.0,
                 mocap_rate: float = 25.0, cmd_vel_timeout: float = 0.6,
                 **kwargs: Any) -> None:
        super().__init__(self.NODE_NAME, **kwargs)
        self.names = list(world.names)
        n = len(self.names)
        self.dt_ns = int(round(NS / physics_rate))
        self.mocap_ticks = int(round(NS / mocap_rate / self.dt_ns))
        if self.mocap_ticks < 1 or abs(self.mocap_ticks * self.dt_ns * mocap_rate - NS) > 1e3:
            raise ValueError(f"mocap rate {mocap_rate:g} Hz: its period must be a whole number "
                             f"of physics ticks ({self.dt_ns / NS:g} s)")
        self.timeout_ns = int(round(NS * cmd_vel_timeout))
        self.limits = KobukiLimits()
        self.origin = np.column_stack([world.positions, world.yaws])
        self.state = UnicycleState.at_rest(self.origin)
        self.cmd = np.zeros((n, 2))
        self.cmd_ns = np.full(n, -1, dtype=np.int64)
        self.k = 0
        self.contacts = 0
        self.in_contact: set = set()
        self.odom_pubs = [make_publisher(self, Odometry, f"/{r}/odom", DATA_QOS)
                          for r in self.names]
        self.gt_pubs = [make_publisher(self, Odometry, f"/{r}/ground_truth", DATA_QOS)
                        for r in self.names]
        self.pose_pubs = [make_publisher(self, PoseStamped, robot_topic(pose_topic, r),
                                         qos_profile_sensor_data) for r in self.names]
        for i, r in enumerate(self.names):
            make_subscription(self, Twist, f"/{r}/{cmd_vel_topic}",
                              lambda m, i=i: self._on_cmd(i, m), DATA_QOS)
        self.pacer = FreeRunPacer(1.0, self.dt_ns, MAX_CATCH_UP_TICKS)
        self.pacer.wall0 = self._mono0 = time.monotonic()
        self.epoch0_ns = time.time_ns()         # the wall-clock time of tick 0
        self.create_timer(self.dt_ns / NS, self._tick)
        self.get_logger().info(
            f"{n} fake Kobukis ({', '.join(self.names)}): Twist on /<robot>/{cmd_vel_topic}, "
            f"watchdog {cmd_vel_timeout:g} s, odom at {physics_rate:g} Hz; fake vrpn_mocap on "
            f"{pose_topic} at {NS / (self.mocap_ticks * self.dt_ns):g} Hz, best effort")

    def _on_cmd(self, i: int, msg: Twist) -> None:
        v, w = conv.twist_to_command(msg)
        finite = bool(np.isfinite(v) and np.isfinite(w))
        self.cmd[i] = (v, w) if finite else (0.0, 0.0)
        self.cmd_ns[i] = self.k * self.dt_ns

    def _stamp_ns(self) -> int:
        """Wall-clock time [ns since the epoch] of the current tick (a dropped backlog shifts
        the pacer's origin, and the stamps with it)."""
        shift_ns = int(round((self.pacer.wall0 - self._mono0) * NS))
        return self.epoch0_ns + shift_ns + self.k * self.dt_ns

    def _tick(self) -> None:
        """Integrate every physics tick due by the wall clock; publish odometry once, and the
        mocap frame when its tick came."""
        due, dropped = self.pacer.plan(time.monotonic())
        if dropped:
            self.pacer.drop(dropped)
        mocap_due = False
        for _ in range(due):
            cmd = commands_in_effect(self.cmd, self.cmd_ns, self.k * self.dt_ns,
                                     self.timeout_ns)
            self.state = step(self.state, cmd[:, 0], cmd[:, 1], self.dt_ns / NS, self.limits)
            self.k += 1
            self.pacer.done += 1
            mocap_due |= self.k % self.mocap_ticks == 0
            self._check_contacts()
        if due:
            self._publish(mocap_due)

    def _check_contacts(self) -> None:
        now = {(i, j) for i, j, _ in robot_contacts(self.state.positions, KOBUKI_DIAMETER)}
        for i, j in sorted(now - self.in_contact):
            self.contacts += 1
            d = float(np.hypot(*(self.state.positions[i] - self.state.positions[j])))
            self.get_logger().error(f"CONTACT between robots {self.names[i]} and "
                                    f"{self.names[j]}: centre distance {d:.3f} m < "
                                    f"{KOBUKI_DIAMETER:g} m")
        self.in_contact = now

    def _publish(self, mocap: bool) -> None:
        s, ns = self.state, self._stamp_ns()
        ox, oy, oyaw = world_to_odom(s, self.origin)
        for i, r in enumerate(self.names):
            self.odom_pubs[i].publish(conv.odometry_msg(ns, f"{r}/odom", f"{r}/base_link",
                                                        ox[i], oy[i], oyaw[i], s.v[i], s.w[i]))
            if mocap:
                self.pose_pubs[i].publish(conv.pose_stamped_msg(ns, conv.WORLD_FRAME, s.x[i],
                                                                s.y[i], s.yaw[i]))
                self.gt_pubs[i].publish(conv.odometry_msg(ns, conv.WORLD_FRAME,
                                                          f"{r}/base_link", s.x[i], s.y[i],
                                                          s.yaw[i], s.v[i], s.w[i]))

    def on_exit(self) -> None:
        """Called by `spin_nodes` at the end: the contact count, for the test's log check."""
        print(f"[fake_lab] ticks={self.k} contacts={self.contacts}", flush=True)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the fake lab until SIGINT / SIGTERM."""
    from lf_sim.model.world import load_world
    ap = argparse.ArgumentParser(prog="python -m lf_sim.fakes", description=__doc__.split(
        "\n")[0])
    ap.add_argument("--world", required=True, help="world file: the robots and start poses")
    ap.add_argument("--pose-topic", default="/vrpn_mocap/{robot}/pose")
    ap.add_argument("--cmd-vel-topic", default="commands/velocity")
    ap.add_argument("--physics-rate", type=float, default=50.0)
    ap.add_argument("--mocap-rate", type=float, default=25.0,
                    help="mocap frame rate, a whole number of physics ticks (default 25 Hz)")
    ap.add_argument("--cmd-vel-timeout", type=float, default=0.6)
    args, stop = init_cli(ap, argv)
    node = FakeLab(load_world(args.world), pose_topic=args.pose_topic,
                   cmd_vel_topic=args.cmd_vel_topic, physics_rate=args.physics_rate,
                   mocap_rate=args.mocap_rate, cmd_vel_timeout=args.cmd_vel_timeout)
    spin_nodes([node], stop)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
