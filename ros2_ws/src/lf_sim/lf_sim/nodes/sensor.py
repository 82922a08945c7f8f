"""``lf_sim sensor``: emulation of each robot's on-board sensing, from the mocap poses.

The poses come from ``pose_topic`` (``/mocap/{robot}/pose``; vrpn_mocap's
``/vrpn_mocap/{robot}/pose`` on hardware) with the QoS ``pose_qos`` names.

For a pose stamp t it publishes every robot's ``/<robot>/observation`` (stamp t, frame
``<robot>/base_link``) computed by ``lf_nav.core.sensing.observe``, (7)-(10), once the frame
holds every robot's pose (free-running: an incomplete frame is published after
``frame_timeout``; lockstep: never). Parameters: `lf_sim.config.SENSOR_PARAMETERS`;
docs/ROS_STACK.md.
"""

from __future__ import annotations

import collections
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseStamped
from lf_msgs.msg import LocalObservation as LocalObservationMsg
from rclpy.node import Node

from lf_nav.core.sensing import observe
from lf_nav import conversions as conv
from lf_nav.param_table import require
from lf_nav.ros_toolkit import (DATA_QOS, declare_all, declare_core, make_pose_subscription,
                                make_publisher, run_node)
from lf_nav.rules import robot_topic
from lf_sim.config import NS, SensorConfig, validate_sensor
from lf_sim.nodes.world_param import declare_world



class Sensor(Node):
    """The sensor emulation node (see the module docstring)."""

    NODE_NAME = 'sensor'

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(self.NODE_NAME, **kwargs)
        world = declare_world(self)
        self.params = declare_core(self, world.params)
        cfg = self.config = declare_all(self, SensorConfig, defaults={
            'n_rays': int(world.n_rays), 'circles': bool(world.circles_mode)})
        self.names = world.names
        require(validate_sensor(cfg, self.names))
        self.n = len(self.names)
        self.obstacles = world.obstacles
        self.n_rays, self.circles, self.lockstep = cfg.n_rays, cfg.circles, cfg.lockstep
        self.max_age_ns = int(round(NS * cfg.max_pose_age))
        self.timeout_ns = int(round(NS * cfg.frame_timeout))
        self.frames: dict[int, dict[int, tuple[float, float, float]]] = {}
        # The last few poses of each robot, for incomplete frames (free-running only).
        self.history = [collections.deque(maxlen=16) for _ in range(self.n)]
        self.published_ns = -1
        self.cache: dict[int, LocalObservationMsg] = {}
        self.frames_published = 0
        self.frames_incomplete = 0
        self.rejected = [0] * self.n
        self.pubs = [make_publisher(self, LocalObservationMsg, f'/{r}/observation', DATA_QOS)
                     for r in self.names]
        self.pose_topics = [robot_topic(cfg.pose_topic, r) for r in self.names]
        for i, topic in enumerate(self.pose_topics):
            make_pose_subscription(self, topic, cfg.pose_qos, lambda m, i=i: self._on_pose(i, m))
        # Warm up the compiled core (numba loads or compiles on first call) before t = 0.
        observe(world.positions, world.yaws, 0, self.obstacles, self.params, self.n_rays,
                circles=self.circles)
        self.get_logger().info(f'{self.n} robots, {len(self.obstacles.segments)} obstacle '
                               f'edges + {len(self.obstacles.circles)} circles, {self.n_rays} '
                               f'rays, circles mode {self.circles}, d_s = {self.params.d_s:g} m,'
                               f' d_l = {self.params.d_l:g} m; poses from {cfg.pose_topic} '
                               f'({cfg.pose_qos})')

    def _on_pose(self, i: int, msg: PoseStamped) -> None:
        problem = conv.pose_problem(msg)
        if problem is not None:        # not sensed: robot i's frame stays incomplete
            self.rejected[i] += 1
            self.get_logger().warning(f'{self.pose_topics[i]} rejected: {problem} '
                                      f'({self.rejected[i]} so far)', throttle_duration_sec=5.0)
            return
        ns, x, y, yaw = conv.stamped_xy_yaw(msg)
        if ns <= self.published_ns:
            if ns == self.published_ns and i in self.cache:
                self.pubs[i].publish(self.cache[i])     # a re-sent tick: re-send the view
            return
        self.history[i].append((ns, x, y, yaw))
        frame = self.frames.setdefault(ns, {})
        frame[i] = (x, y, yaw)
        if len(frame) == self.n:
            if not self.lockstep:
                for old in sorted(t for t in self.frames if t < ns):
                    self._publish(old)
            self._publish(ns)
        elif not self.lockstep:
            for old in sorted(t for t in self.frames if ns - t >= self.timeout_ns and t < ns):
                self._publish(old)

    def _publish(self, ns: int) -> None:
        frame = self.frames.pop(ns)
        for t in [t for t in self.frames if t < ns]:
            del self.frames[t]
        observers = sorted(frame)
        members = dict(frame)
        if len(frame) < self.n:
            self.frames_incomplete += 1
            for j, hist in enumerate(self.history):
                older = [p for p in hist if p[0] <= ns]
                if j not in members and older:
                    last = max(older)
                    if ns - last[0] <= self.max_age_ns:
                        members[j] = last[1:]
            left_out = [self.names[j] for j in range(self.n) if j not in members]
            self.get_logger().warning(
                f'frame {ns / NS:.3f} s incomplete: no pose from '
                + ', '.join(self.names[j] for j in range(self.n) if j not in frame)
                + (f'; left out: {", ".join(left_out)}' if left_out else ''),
                throttle_duration_sec=5.0)
        order = sorted(members)
        poses = np.array([members[j] for j in order], dtype=np.float64).reshape(-1, 3)
        self.cache = {}
        for i in observers:
            obs = observe(poses[:, :2], poses[:, 2], order.index(i), self.obstacles,
                          self.params, self.n_rays, circles=self.circles)
            msg = conv.observation_msg(obs, ns, f'{self.names[i]}/base_link')
            self.cache[i] = msg
            self.pubs[i].publish(msg)
        self.published_ns = ns
        self.frames_published += 1


def main(args=None) -> int:
    """Run the sensor node."""
    return run_node(Sensor, args)


if __name__ == '__main__':
    raise SystemExit(main())
