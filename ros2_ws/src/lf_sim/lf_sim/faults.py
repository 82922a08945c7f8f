"""Fault injection on the ROS stack: start the nodes by hand, break one, measure on ground truth.

Used by ``tests/test_faults.py`` (a fast subset) and ``benchmarks/chaos.py`` (every scenario,
at random sim times, printing the table of docs/ROS_STACK.md "Faults"). A `Stack` is the run of
``scripts/spawn_robots.sh`` without the script: the same ``launch_tools prepare`` files, each
node its own process (own process group), free-running. A `Monitor` (an rclpy node of the
caller) records every robot's ground truth, cmd_vel and control_state. The scenarios:

- ``kill:<node>`` - SIGKILL one process (a controller mid-drive, the sensor, the mocap):
  every affected robot must come to rest within its stop budget (`stop_budget`), the robot
  whose controller died within its planned step (the segment of its last ``control_state``,
  measured from its ground-truth pose at the plan's stamp), and the other controllers keep
  planning;
- ``inject`` - malformed messages on every input topic (observation, mocap pose, odometry,
  cmd_vel, ground truth): no robot moves on them (docs/ROS_STACK.md "Input rules").

Wall-clock waits are bounded; every process is stopped (SIGINT, then SIGKILL) when the stack is
closed, and `Stack.leftover` says whether any survived.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

__all__ = ["Stack", "Monitor", "Outcome", "stop_budget", "kill_scenario", "inject_scenario",
           "segment_overrun", "kill_groups", "groups_alive"]

NS = 1_000_000_000


def _killpg(pid: int, sig: int) -> None:
    try:
        os.killpg(pid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def kill_groups(pids: list[int], sig: int) -> None:
    """Send ``sig`` to each process group (led by each pid) that is still there."""
    for pid in pids:
        _killpg(pid, sig)


def groups_alive(pids: list[int]) -> int:
    """How many of the process groups (led by each pid) still have a process."""
    alive = 0
    for pid in pids:
        try:
            os.killpg(pid, 0)
            alive += 1
        except (ProcessLookupError, PermissionError):
            pass
    return alive


class Stack:
    """The nodes of one free-running run, each in its own process group (see the module doc).

    Parameters
    ----------
    world : str
        World file; ``T`` [s] overrides the world's control period (the short worlds use the
        simulation preset's 0.1 s, far too short for the Kobuki drive).
    run_dir : Path
        Logs, params.yaml, robots.txt.
    domain : int
        ROS_DOMAIN_ID of the run (lease it: `lf_sim.launch_tools.leased_domain`).
    """

    def __init__(self, world: str, run_dir: Path, domain: int, *, n: int, T: float = 0.5,
                 rtf: float = 1.0, duration: float = 120.0, cmd_vel_timeout: float = 0.6,
                 lockstep: bool = False) -> None:
        import yaml
        from lf_sim.model.world import load_world
        self.run_dir = Path(run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        raw = dict(load_world(world).raw)
        raw["param_overrides"] = {**(raw.get("param_overrides") or {}), "T": float(T)}
        raw.pop("params_file", None)
        wfile = self.run_dir / "world.yaml"
        if isinstance(raw.get("params"), str) and raw["params"].endswith((".yaml", ".yml")):
            raw["params"] = str((Path(world).parent / raw["params"]).resolve())
        wfile.write_text(yaml.safe_dump(raw, sort_keys=False))
        self.env = dict(os.environ, ROS_DOMAIN_ID=str(domain),
                        ROS_AUTOMATIC_DISCOVERY_RANGE=os.environ.get(
                            "ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST"))
        self.T, self.cmd_vel_timeout = float(T), float(cmd_vel_timeout)
        out = subprocess.run(
            [sys.executable, "-m", "lf_sim.launch_tools", "prepare", "--world", str(wfile), "--n",
             str(n), "--out", str(self.run_dir), "--rtf", str(rtf), "--duration", str(duration),
             "--cmd-vel-timeout", str(cmd_vel_timeout),
             # ground truth (at the mocap rate) every 0.1 s, the resolution stop_budget
             # allows for; the lockstep default would be the period boundaries only
             "--mocap-rate", str(GT_RATE), *(["--lockstep"] if lockstep else [])],
            capture_output=True, text=True, env=self.env, check=True)
        self.robots = [line.split(maxsplit=2) for line in out.stdout.splitlines() if line]
        self.names = [r[0] for r in self.robots]
        self.leader = next(r[0] for r in self.robots if r[1] == "leader")
        self.procs: dict[str, subprocess.Popen] = {}
        params = ["--params-file", str(self.run_dir / "params.yaml")]
        try:
            self._start("mocap", ["ros2", "run", "lf_sim", "mocap", "--ros-args", *params])
            self._start("sensor", ["ros2", "run", "lf_sim", "sensor", "--ros-args", *params])
            for name, _role, *extra in self.robots:
                self._start(name, ["ros2", "run", "lf_nav", "controller", "--ros-args", "-r",
                                   f"__ns:=/{name}", *params,
                                   *(extra[0].split() if extra else [])])
            self._start("simulator", ["ros2", "run", "lf_sim", "simulator", "--ros-args",
                                      *params])
        except BaseException:
            self.close()
            raise

    def _start(self, name: str, cmd: list[str]) -> None:
        log = open(self.run_dir / f"{name}.log", "w")
        self.procs[name] = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT,
                                            stdin=subprocess.DEVNULL, env=self.env,
                                            start_new_session=True)
        log.close()

    def kill(self, name: str, sig: int = signal.SIGKILL) -> None:
        """Send ``sig`` to the process group of ``name`` (a robot's controller, or a node)."""
        os.killpg(self.procs[name].pid, sig)

    def running(self, name: str) -> bool:
        return self.procs[name].poll() is None

    def close(self) -> None:
        """Stop every process group: SIGINT, up to 10 s, then SIGKILL (a group whose first
        process ended may still hold others)."""
        pids = [p.pid for p in self.procs.values()]
        kill_groups(pids, signal.SIGINT)
        deadline = time.monotonic() + 10.0
        for p in self.procs.values():
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass
        while self.leftover() and time.monotonic() < deadline:
            time.sleep(0.1)
        kill_groups(pids, signal.SIGKILL)
        for p in self.procs.values():
            try:
                p.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                pass

    def leftover(self) -> int:
        """How many of the run's process groups still have a process."""
        return groups_alive([p.pid for p in self.procs.values()])

    def log(self, name: str) -> str:
        return (self.run_dir / f"{name}.log").read_text(errors="replace")


@dataclass
class Track:
    """What one robot did: ground truth (t [s], x, y, yaw, v), plans, commands."""

    gt: list = field(default_factory=list)         # + the DDS source timestamp [ns; wall]
    plans: list = field(default_factory=list)      # driven (stamp [s], ux, uy) [m; body frame]
    cmds: list = field(default_factory=list)       # (receipt t [s] = newest gt, v, w, src)


class Monitor:
    """An rclpy node recording every robot's /<r>/ground_truth, control_state and cmd_vel."""

    def __init__(self, context, names: list[str]) -> None:
        import rclpy
        from geometry_msgs.msg import Twist
        from lf_msgs.msg import ControlState
        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor
        from std_msgs.msg import String
        from lf_nav.ros_toolkit import DATA_QOS, STATUS_QOS
        self.node = rclpy.create_node("fault_monitor", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.tracks = {n: Track() for n in names}
        self.status: dict = {}
        self.now = 0.0                                 # newest ground-truth stamp [s]
        self.nonfinite_gt = 0                          # injected ones (the simulator's are not)
        self.subs = []
        for n in names:
            t = self.tracks[n]
            self.subs += [
                self.node.create_subscription(Odometry, f"/{n}/ground_truth",
                                              lambda m, info, t=t: self._gt(t, m, info),
                                              DATA_QOS),
                self.node.create_subscription(ControlState, f"/{n}/control_state",
                                              lambda m, t=t: self._plan(t, m), DATA_QOS),
                self.node.create_subscription(Twist, f"/{n}/cmd_vel",
                                              lambda m, info, t=t: t.cmds.append(
                                                  (self.now, m.linear.x, m.angular.z,
                                                   int(info["source_timestamp"]))),
                                              DATA_QOS)]
        self.node.create_subscription(String, "/sim/status",
                                      lambda m: self.status.update(json.loads(m.data)),
                                      STATUS_QOS)

    @staticmethod
    def _plan(track: Track, msg) -> None:
        """A driven plan, once (a controller re-sends a plan's control_state when its latency
        totals change)."""
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec / NS
        if msg.driven and not (track.plans and track.plans[-1][0] == stamp):
            track.plans.append((stamp, msg.u.x, msg.u.y))

    def _gt(self, track: Track, msg, info) -> None:
        from lf_nav import conversions as conv
        ns, x, y, yaw = conv.stamped_xy_yaw(msg)
        if not all(map(math.isfinite, (x, y, yaw))):
            self.nonfinite_gt += 1
            return
        t = ns / NS
        self.now = max(self.now, t)
        track.gt.append((t, x, y, yaw, float(msg.twist.twist.linear.x),
                         int(info["source_timestamp"])))

    def sim_time_at(self, wall_ns: int) -> float:
        """The newest ground-truth stamp the simulator had published by wall time ``wall_ns``
        (DDS source timestamps) [s]: the sim time of an event, whatever the monitor's own lag
        in reading its queue (a lockstep run is far ahead of a loaded monitor)."""
        return max((g[0] for tr in self.tracks.values() for g in tr.gt if g[5] <= wall_ns),
                   default=0.0)

    def watching(self, min_plans: int = 2) -> bool:
        """Every subscription matched and every robot seen (ground truth, ``min_plans`` plans).
        Discovery of one endpoint can lag the others by a heartbeat; a scenario that starts
        before it would see nothing of that robot."""
        return (all(s.get_publisher_count() > 0 for s in self.subs)
                and all(t.gt and len(t.plans) >= min_plans for t in self.tracks.values()))

    def spin_until(self, predicate: Callable[[], bool], timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.02)
        return predicate()

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


#: The ground-truth (and mocap) rate of a Stack [Hz]: stop_budget allows 1 / GT_RATE for the
#: sampling.
GT_RATE = 10.0


def stop_budget(T: float, t_w: float, v: float, a_max: float = 0.3) -> float:
    """How long a robot may still move after a fault [s; sim time]: the watchdog t_w (a dead
    controller's last command) or the rest of its period T (a plan whose inputs stopped; the
    drive is at rest by the period end), then braking from v at a_max, plus one period of
    ground truth (1 / GT_RATE) for the sampling."""
    return max(t_w, T) + v / a_max + 1.0 / GT_RATE


def segment_overrun(track: Track, plan: tuple, end_xy: np.ndarray) -> tuple[float, float]:
    """(distance moved from the plan's start, ||u||) for the plan (stamp, ux, uy) [m]."""
    t_p = plan[0]
    start = min(track.gt, key=lambda g: abs(g[0] - t_p))
    return float(np.hypot(*(end_xy - np.array(start[1:3])))), float(np.hypot(plan[1], plan[2]))


@dataclass
class Outcome:
    """One row of the chaos table."""

    scenario: str
    robots_stopped: str              # "k/m" affected robots at rest within their budget
    step_bound_kept: str             # "yes (0.87 ||u||)" / "no (...)" / "n/a"
    survivors_planned: str           # "yes" / "no" / "n/a"
    notes: str = ""
    ok: bool = True


def _at_rest_after(track: Track, t0: float, hold: float = 0.5) -> float | None:
    """First ground-truth stamp >= t0 from which the robot stays at rest for ``hold`` s."""
    gt = [g for g in track.gt if g[0] >= t0]
    for i, g in enumerate(gt):
        if abs(g[4]) <= 1e-3 and all(abs(h[4]) <= 1e-3 for h in gt[i:] if h[0] <= g[0] + hold) \
                and gt[-1][0] >= g[0] + hold:
            return g[0]
    return None


def kill_scenario(stack: Stack, mon: Monitor, target: str, *, rng: np.random.Generator,
                  into_drive: float | None = None, startup_timeout: float = 90.0) -> Outcome:
    """SIGKILL ``target`` (a robot name: its controller; or ``sensor`` / ``mocap``) while a
    robot is driving; measure as described in the module docstring.

    ``target`` ``"follower"``: the controller of the first follower seen driving; ``"leader"``:
    the leader's. The kill comes ``into_drive`` seconds of sim time after the watched robot
    (the victim, or any robot) starts a straight drive, at a random one in [0, T / 2) if None;
    if it is no longer driving then, the next drive is taken."""
    robots = stack.names
    if not mon.spin_until(mon.watching, startup_timeout):
        return Outcome(f"kill {target}", "-", "-", "-", "the stack did not start", ok=False)
    pool = {"follower": [n for n in robots if n != stack.leader], "leader": [stack.leader]}.get(
        target, [target] if target in robots else robots)
    victim = None
    for _ in range(50):
        offset = float(rng.uniform(0.0, stack.T / 2)) if into_drive is None else into_drive
        n0 = {n: len(mon.tracks[n].cmds) for n in pool}
        driving = lambda: next((n for n in pool                          # noqa: E731
                                if any(c[1] > 0 for c in mon.tracks[n].cmds[n0[n]:])), None)
        if not mon.spin_until(lambda: driving() is not None, 60.0):
            return Outcome(f"kill {target}", "-", "-", "-", "no robot drove", ok=False)
        watch = driving()
        t_go = mon.now + offset
        mon.spin_until(lambda: mon.now >= t_go, 10.0)
        if mon.tracks[watch].cmds[-1][1] > 0:          # still driving: now
            break
    if target in ("follower", "leader") or target in robots:
        victim = target = watch
    w_kill = time.time_ns()
    stack.kill(target)
    affected = [victim] if victim else robots
    # Generous first: the monitor may lag the simulator; the budgets come from what was
    # published before the kill (source timestamps), once the monitor has read it.
    horizon = mon.now + stop_budget(stack.T, stack.cmd_vel_timeout, 0.7) + 1.0
    mon.spin_until(lambda: mon.now >= horizon, 60.0)
    t_kill = mon.sim_time_at(w_kill)

    def v_at_kill(tr: Track) -> float:
        gt = [abs(g[4]) for g in tr.gt if g[5] <= w_kill][-1:]
        return max(gt + [abs(c[1]) for c in tr.cmds if c[3] <= w_kill][-3:] + [0.0])
    v_kill = {n: v_at_kill(mon.tracks[n]) for n in robots}
    budget = {n: stop_budget(stack.T, stack.cmd_vel_timeout, v_kill[n]) for n in robots}
    end = t_kill + max(budget.values()) + 0.6         # the at-rest hold (0.5 s) read too
    mon.spin_until(lambda: mon.now >= end, 60.0)
    stopped = 0
    notes = []
    for n in affected:
        t_rest = _at_rest_after(mon.tracks[n], t_kill)
        if t_rest is not None and t_rest - t_kill <= budget[n]:
            stopped += 1
        else:
            notes.append(f"{n} at rest {t_rest if t_rest is None else round(t_rest - t_kill, 2)}"
                         f" s after (budget {budget[n]:.2f} s)")
    step = "n/a"
    ok = stopped == len(affected)
    if victim:
        track = mon.tracks[victim]
        plan = [p for p in track.plans if p[0] <= t_kill][-1]
        moved, length = segment_overrun(track, plan, np.array(track.gt[-1][1:3]))
        kept = moved <= length * (1 + 1e-3) + 1e-6
        step = f"{'yes' if kept else 'no'} ({moved * 1e3:.2f} of {length * 1e3:.2f} mm)"
        ok &= kept
    survivors = [n for n in robots if n != victim]
    if victim:
        planned = all(any(p[0] > t_kill for p in mon.tracks[n].plans) for n in survivors)
        surv = "yes" if planned else "no"
        ok &= planned
    else:
        surv = "n/a (every robot affected)"
    return Outcome(f"kill -9 {'controller of ' + target if victim else target}",
                   f"{stopped}/{len(affected)}", step, surv, "; ".join(notes), ok)


def inject_scenario(stack: Stack, mon: Monitor, context, *,
                    startup_timeout: float = 90.0) -> Outcome:
    """Publish malformed messages on every input topic of one follower and of the leader while
    the stack runs; no robot may move on them (see docs/ROS_STACK.md "Input rules")."""
    from geometry_msgs.msg import PoseStamped, Twist
    from lf_msgs.msg import LocalObservation as LocalObservationMsg
    from nav_msgs.msg import Odometry
    from lf_nav import conversions as conv
    from lf_nav.core.observation import LocalObservation
    from lf_nav.ros_toolkit import DATA_QOS
    follower = next(n for n in stack.names if n != stack.leader)
    if not mon.spin_until(mon.watching, startup_timeout):
        return Outcome("inject malformed", "-", "-", "-", "the stack did not start", ok=False)
    node = mon.node
    pubs = {
        "observation": node.create_publisher(LocalObservationMsg, f"/{follower}/observation",
                                             DATA_QOS),
        "mocap": node.create_publisher(PoseStamped, f"/mocap/{stack.leader}/pose", DATA_QOS),
        "odom": node.create_publisher(Odometry, f"/{follower}/odom", DATA_QOS),
        "cmd_vel": node.create_publisher(Twist, f"/{follower}/cmd_vel", DATA_QOS),
        "ground_truth": node.create_publisher(Odometry, f"/{follower}/ground_truth", DATA_QOS),
    }
    mon.spin_until(lambda: all(p.get_subscription_count() > 0 for p in pubs.values()), 10.0)
    now_ns = int(mon.now * NS)
    frame = f"{follower}/base_link"
    bad_obs = [conv.observation_msg(LocalObservation(robots=np.array([[1e300, 0.0]])), now_ns,
                                    frame),
               conv.observation_msg(LocalObservation(robots=np.array([[0.3, 0.2]])),
                                    now_ns + 1000 * NS, frame)]
    nan_obs = conv.observation_msg(LocalObservation(robots=np.array([[0.3, 0.2]])), now_ns,
                                   frame)
    nan_obs.robot_x = [math.nan]
    bad_obs.append(nan_obs)
    pose = conv.pose_stamped_msg(now_ns, "world", math.nan, 0.0, 0.0)
    odom = conv.odometry_msg(now_ns, f"{follower}/odom", frame, math.nan, 0.0, 0.0, 0.0, 0.0)
    gt = conv.odometry_msg(now_ns, "world", frame, math.inf, 0.0, 0.0, 0.0, 0.0)
    twist = conv.twist_msg(math.nan, math.inf)
    start_xy = {n: np.array(mon.tracks[n].gt[-1][1:3]) for n in stack.names}
    t0 = mon.now
    for m in bad_obs:
        pubs["observation"].publish(m)
    pubs["mocap"].publish(pose)
    pubs["odom"].publish(odom)
    pubs["cmd_vel"].publish(twist)
    pubs["ground_truth"].publish(gt)
    mon.spin_until(lambda: mon.now >= t0 + 3.0, 30.0)
    # The simulator's state stays finite: the only non-finite ground truth is the injected one.
    finite = mon.nonfinite_gt == 1 and all(
        np.isfinite(np.array([g[1:] for g in mon.tracks[n].gt])).all() for n in stack.names)
    # A sanity bound (u_i <= u_max by (49)-(50) whatever the input): each robot's motion in the
    # 3 s after the injection is at most one step per period; the rejections themselves are
    # the log lines below (and the in-process tests of each rule).
    from lf_nav.core.params import PRESETS
    u_max = max(PRESETS["simulation"].u_max, PRESETS["simulation"].u_max_leader)
    periods = math.ceil(3.0 / stack.T) + 1
    moved = max(float(np.hypot(*(np.array(mon.tracks[n].gt[-1][1:3]) - start_xy[n])))
                for n in stack.names)
    bounded = moved <= periods * u_max + 1e-6
    for p in pubs.values():
        node.destroy_publisher(p)
    logs = {"controller": stack.log(follower), "leader": stack.log(stack.leader),
            "simulator": stack.log("simulator"), "mocap": stack.log("mocap")}
    said = {"observation rejected": "observation rejected" in logs["controller"],
            "mocap pose rejected": "mocap pose rejected" in logs["leader"],
            "odom NaN": "odom contains NaN" in logs["controller"],
            "cmd_vel zeroed": "treated as v = w = 0" in logs["simulator"],
            "ground truth rejected": "ground_truth rejected" in logs["mocap"]}
    missing = [k for k, v in said.items() if not v]
    ok = finite and bounded and not missing
    return Outcome("malformed on every input topic", f"{len(stack.names)}/{len(stack.names)} "
                   f"kept finite" if finite else "non-finite pose", f"{'yes' if bounded else 'no'}"
                   f" ({moved * 1e3:.1f} mm <= {periods} x u_max)", "yes",
                   "not logged: " + ", ".join(missing) if missing else "every rejection logged",
                   ok)
