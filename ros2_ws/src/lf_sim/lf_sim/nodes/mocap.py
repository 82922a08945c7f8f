"""``lf_sim mocap``: a motion-capture-style pose source (the shape of vrpn_mocap).

Ground truth ``/<robot>/ground_truth`` in, ``/mocap/<robot>/pose`` (PoseStamped, frame
``world``, the measurement stamp) out at ``rate``, with optional noise, latency and dropout
drawn per robot from (``seed``, robot index); lockstep refuses latency and dropout. Parameters:
`lf_sim.config.MOCAP_PARAMETERS`; docs/ROS_STACK.md.
"""

from __future__ import annotations

import heapq
import math
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node

from lf_nav import conversions as conv
from lf_nav.param_table import require
from lf_nav.ros_toolkit import DATA_QOS, declare_all, make_publisher, make_subscription, run_node
from lf_sim.config import NS, MocapConfig, validate_mocap
from lf_sim.nodes.world_param import declare_world



class Mocap(Node):
    """The pose source node (see the module docstring)."""

    NODE_NAME = 'mocap'

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(self.NODE_NAME, **kwargs)
        world = declare_world(self)
        cfg = self.config = declare_all(self, MocapConfig)
        require(validate_mocap(cfg))
        self.names = world.names
        rate, seed = cfg.rate, cfg.seed
        self.period_ns = int(round(NS / rate))
        self.std_xy, self.std_yaw = cfg.noise_std_xy, cfg.noise_std_yaw
        self.latency_ns = int(round(NS * cfg.latency))
        self.dropout = cfg.dropout
        self.rngs = [np.random.default_rng([int(seed), i]) for i in range(len(self.names))]
        self.pubs = [make_publisher(self, PoseStamped, f'/mocap/{r}/pose', DATA_QOS)
                     for r in self.names]
        self.last_ns = [-1] * len(self.names)
        self.last_pose: list = [None] * len(self.names)
        self.queue: list = []            # (due [ns], sequence, robot index, message)
        self.seq = 0
        self.received = 0                # ground-truth messages taken
        self.rejected = [0] * len(self.names)    # malformed ground-truth messages, per robot
        self.dt_checked = False
        self.first_gt_ns: int | None = None
        for i, r in enumerate(self.names):
            make_subscription(self, Odometry, f'/{r}/ground_truth',
                                     lambda m, i=i: self._on_ground_truth(i, m), DATA_QOS)
        self.get_logger().info(f'{len(self.names)} robots at {rate:g} Hz, noise '
                               f'{self.std_xy:g} m / {self.std_yaw:g} rad, latency '
                               f'{self.latency_ns / NS:g} s, dropout {self.dropout:g}')

    def _on_ground_truth(self, i: int, msg: Odometry) -> None:
        problem = conv.pose_problem(msg)
        if problem is not None:        # never measured: no pose goes out (docs/ROS_STACK.md)
            self.rejected[i] += 1
            if self.rejected[i] == 1:
                self.get_logger().warning(f'/{self.names[i]}/ground_truth rejected: {problem} '
                                          f'(logged once per robot)')
            return
        ns, x, y, yaw = conv.stamped_xy_yaw(msg)
        self.received += 1
        if not self.dt_checked and i == 0:
            self._check_rate(ns)
        self._flush(ns)
        if ns % self.period_ns or ns < self.last_ns[i]:
            return                         # not a multiple of the period, or out of order
        if ns == self.last_ns[i]:          # the simulator re-sent a tick: re-send the pose
            if self.last_pose[i] is not None and self.latency_ns == 0:
                self.pubs[i].publish(self.last_pose[i])
            return
        self.last_ns[i] = ns
        self.last_pose[i] = None
        rng = self.rngs[i]
        if self.std_xy > 0.0:
            x, y = x + rng.normal(0.0, self.std_xy), y + rng.normal(0.0, self.std_xy)
        if self.std_yaw > 0.0:
            yaw = yaw + rng.normal(0.0, self.std_yaw)
        if self.dropout > 0.0 and rng.uniform() < self.dropout:
            return
        pose = conv.pose_stamped_msg(ns, 'world', x, y, yaw)
        self.last_pose[i] = pose
        if self.latency_ns == 0:
            self.pubs[i].publish(pose)
        else:
            heapq.heappush(self.queue, (ns + self.latency_ns, self.seq, i, pose))
            self.seq += 1

    def _check_rate(self, ns: int) -> None:
        """Warn once when the period is not a whole number of ground-truth intervals."""
        if self.first_gt_ns is None or ns <= self.first_gt_ns:
            self.first_gt_ns = ns
            return
        dt = ns - self.first_gt_ns
        self.dt_checked = True
        if self.period_ns % dt:
            lcm = self.period_ns * dt // math.gcd(self.period_ns, dt)
            self.get_logger().warning(
                f"parameter 'rate': the period {self.period_ns / NS:g} s is not a multiple of "
                f'the ground-truth interval {dt / NS:g} s; poses come every {lcm / NS:g} s')

    def _flush(self, now_ns: int) -> None:
        while self.queue and self.queue[0][0] <= now_ns:
            _, _, i, pose = heapq.heappop(self.queue)
            self.pubs[i].publish(pose)


def main(args=None) -> int:
    """Run the mocap node."""
    return run_node(Mocap, args)


if __name__ == '__main__':
    raise SystemExit(main())
