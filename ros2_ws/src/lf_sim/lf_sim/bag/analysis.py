"""Bag -> arrays -> the batch simulator's metrics and the paper's figures.

Steps (each a plain function, testable without ROS):

1. :func:`ground_truth_tracks`: every ``/<robot>/ground_truth`` (nav_msgs/Odometry, world
   frame) of the bag, decoded with the definitions embedded in the bag: per robot the header
   stamps [s; sim time], positions (T_i, 2) [m; world frame] and yaws (T_i,) [rad].
2. :func:`resample`: onto one time grid for all robots. ``grid="period"`` (default): the
   multiples of the control period T (``params.T``) inside the span every robot covers, so a
   grid step is a step k of the paper's model (1), as in the batch simulator (whose stuck rule
   counts steps). ``grid="stamps"``: the first robot's ground-truth stamps in that span.
   Positions are interpolated linearly in time and yaws on the unwrapped angle; in lockstep
   runs every robot is stamped at the same physics ticks, so grid points are samples, not
   interpolations. Between two grid points the trajectory is kept as recorded: every robot's
   stamps inside the grid step (all robots interpolated there, ``Trajectory.between``) make it
   a chain of straight synchronous steps, consecutive ground-truth samples joined by segments.
3. :func:`analyze_arrays`: G_sigma(k) from the core (``lf_nav.core.graph.sigma_graph``, each
   robot's own decision, at that step's yaws) and ``lf_sim.model.metrics.compute_metrics`` /
   ``time_series``: the same keys and the same code as the batch simulator's ``metrics.json``,
   every grid step k checked along that chain with G_sigma(k).
4. :func:`write_figures`: trajectories with obstacles; Figs. 12-14 (``lf_sim.plots.
   plot_time_series``); Fig. 15-style snapshots (``lf_sim.plots.plot_snapshots``).

The world (obstacles, parameters, leader, path, finish) is the ``--world`` file, else the one
the recorder stored in the bag (`lf_sim.bag.run_record`), else, for older bags, the lookup of
:func:`find_world`; see :func:`run_world`.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shutil
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import numpy as np
from numpy.typing import NDArray

from lf_nav.errors import InputError, check_output_dir
from lf_nav.conversions import seconds_from_time, yaw_from_quaternion
from lf_sim.bag.checks import number_errors, refuse
from lf_sim.bag.reader import DAMAGED, BagError, BagReader, typestore_from_msgdefs

GROUND_TRUTH_SUFFIX = "/ground_truth"
ODOMETRY_TYPE = "nav_msgs/msg/Odometry"
CONTROL_STATE_SUFFIX = "/control_state"
CONTROL_STATE_TYPE = "lf_msgs/msg/ControlState"
#: The simulator's JSON status (`lf_sim.engine`); its last message holds the run's outcome.
SIM_STATUS_TOPIC = "/sim/status"
SIM_STATUS_TYPE = "std_msgs/msg/String"
#: Outcomes of the simulator that are no verdict on the formation: the run was cut short.
CUT_SHORT = ("duration",)
GRIDS = ("period", "stamps")
#: The rules of the analysis' numbers (`lf_sim.bag.checks`).
RULES = {"--snapshots": ">= 1"}


class AnalysisError(InputError, RuntimeError):
    """The bag (or world) cannot be analyzed; the message says why."""


@dataclasses.dataclass
class Track:
    """One robot's ground truth: stamps [s; sim time], xy (T, 2) [m; world], yaw (T,) [rad]."""

    name: str
    t: NDArray[np.float64]
    xy: NDArray[np.float64]
    yaw: NDArray[np.float64]


@dataclasses.dataclass
class Trajectory:
    """All robots on one grid: t (K,) [s], positions (K, N, 2) [m], yaws (K, N) [rad].

    ``between``: for each grid step k (K - 1 entries, or none), the positions (M_k, N, 2)
    [m; world frame] at every robot's ground-truth stamps strictly inside (t_k, t_k+1), in time
    order; empty when the grid steps are taken as straight.
    """

    names: list[str]
    t: NDArray[np.float64]
    positions: NDArray[np.float64]
    yaws: NDArray[np.float64]
    between: list[NDArray[np.float64]] = dataclasses.field(default_factory=list)


def ground_truth_topics(topics: dict[str, str]) -> dict[str, str]:
    """Robot name -> topic of every ``/<robot>/ground_truth`` Odometry topic (topic -> type in)."""
    out = {}
    for name, msgtype in sorted(topics.items()):
        if name.endswith(GROUND_TRUTH_SUFFIX) and msgtype == ODOMETRY_TYPE:
            robot = name[1:-len(GROUND_TRUTH_SUFFIX)]
            if robot and "/" not in robot:
                out[robot] = name
    return out


def _ground_truth_robots(reader: BagReader, bag: str | os.PathLike) -> dict[str, str]:
    """Robot -> ground-truth topic of the bag; refused when there is none with messages."""
    topics = {n: t.type for n, t in reader.topics.items()}
    robots = ground_truth_topics(topics)
    if not robots or not any(reader.topics[t].message_count for t in robots.values()):
        raise AnalysisError(
            f"{bag}: no ground truth to analyze: the analysis needs /<robot>/ground_truth "
            f"({ODOMETRY_TYPE}, world frame) from the simulator; the bag has "
            f"{sorted(topics) or 'no topics'}")
    return robots


def ground_truth_tracks(bag: str | os.PathLike, *,
                        progress: Callable[[Iterable], Iterable] | None = None
                        ) -> dict[str, Track]:
    """Decode every robot's ground truth from the bag (sorted by stamp).

    Raises
    ------
    AnalysisError
        The bag has no ``/<robot>/ground_truth`` topic of type nav_msgs/msg/Odometry.
    """
    with BagReader(bag) as reader:
        robots = _ground_truth_robots(reader, bag)
        store = typestore_from_msgdefs({ODOMETRY_TYPE: reader.msgdefs[ODOMETRY_TYPE]})
        by_topic = {t: r for r, t in robots.items()}
        rows: dict[str, list[tuple[float, float, float, float]]] = {r: [] for r in robots}
        msgs: Iterable = reader.messages(list(robots.values()))
        if progress is not None:
            msgs = progress(msgs)
        for m in msgs:
            odom = _decode(reader, store, m, ODOMETRY_TYPE)
            p, q = odom.pose.pose.position, odom.pose.pose.orientation
            rows[by_topic[m.topic]].append((seconds_from_time(odom.header.stamp), p.x, p.y,
                                            yaw_from_quaternion(q)))
    tracks = {}
    for robot, r in rows.items():
        if not r:
            continue
        a = np.array(sorted(r), dtype=np.float64)
        _, first = np.unique(a[:, 0], return_index=True)  # one sample per stamp
        a = a[first]
        tracks[robot] = Track(robot, a[:, 0], a[:, 1:3], a[:, 3])
    return tracks


def _decode(reader: BagReader, store: Any, m: Any, msgtype: str) -> Any:
    """One raw bag message decoded as ``msgtype``; a damaged one is a BagError naming the
    file, the topic and the log time."""
    from rosbags.serde import SerdeError
    try:
        return store.deserialize_cdr(m.data, msgtype)
    except (*DAMAGED, SerdeError) as e:
        raise BagError(f"{reader.path}: a {m.topic} message (log time {m.log_time_ns} ns) is "
                       f"not a valid {msgtype} ({type(e).__name__}: {e})") from e


def latency_record(bag: str | os.PathLike) -> dict[str, Any] | None:
    """The controllers' latency budget in the bag: periods held and late commands per robot
    (the totals in each robot's last ``control_state``; docs/CONTROLLER.md "The latency
    budget"). None when the bag has no control_state or was recorded before those fields."""
    with BagReader(bag) as reader:
        topics = {t: s.type for t, s in reader.topics.items()
                  if t.endswith(CONTROL_STATE_SUFFIX) and s.type == CONTROL_STATE_TYPE}
        msgdef = reader.msgdefs.get(CONTROL_STATE_TYPE, "")
        if not topics or "held_periods" not in msgdef:
            return None
        store = typestore_from_msgdefs({CONTROL_STATE_TYPE: msgdef})
        last = {m.topic: m for m in reader.messages(list(topics))}
        by_robot = {}
        for topic, m in sorted(last.items()):
            state = _decode(reader, store, m, CONTROL_STATE_TYPE)
            by_robot[topic[1:-len(CONTROL_STATE_SUFFIX)]] = {
                "held_periods": int(state.held_periods),
                "late_commands": int(state.late_commands)}
    return {"held_periods": sum(r["held_periods"] for r in by_robot.values()),
            "late_commands": sum(r["late_commands"] for r in by_robot.values()),
            "by_robot": by_robot}


def simulator_outcome(bag: str | os.PathLike) -> str | None:
    """The ``outcome`` of the last ``/sim/status`` the bag holds (``success``, ``stuck``,
    ``duration``, ...); None when the bag has no such status (not recorded, not JSON)."""
    with BagReader(bag) as reader:
        spec = reader.topics.get(SIM_STATUS_TOPIC)
        msgdef = reader.msgdefs.get(SIM_STATUS_TYPE)
        if spec is None or spec.type != SIM_STATUS_TYPE or msgdef is None:
            return None
        last = None
        for last in reader.messages([SIM_STATUS_TOPIC]):
            pass
        if last is None:
            return None
        store = typestore_from_msgdefs({SIM_STATUS_TYPE: msgdef})
        text = _decode(reader, store, last, SIM_STATUS_TYPE).data
    try:
        status = json.loads(text)
    except ValueError:
        return None
    outcome = status.get("outcome") if isinstance(status, dict) else None
    return outcome if isinstance(outcome, str) else None


def run_outcome(derived: str, simulator: str | None) -> str:
    """The outcome analyze reports: the one derived from the ground truth (``success`` or
    ``stuck``, the batch simulator's rule), except that a run the simulator ended by its
    ``--duration`` (`CUT_SHORT`) before success is ``duration``, not ``stuck``."""
    if derived != "success" and simulator in CUT_SHORT:
        return simulator
    return derived


def resample(tracks: dict[str, Track], names: Sequence[str], *, period: float,
             grid: str = "period") -> Trajectory:
    """All ``names`` on one time grid (see the module docstring).

    Parameters
    ----------
    period : float
        Control period T [s] (grid spacing for ``grid="period"``).
    """
    if grid not in GRIDS:
        raise ValueError(f"grid must be one of {GRIDS}, got {grid!r}")
    missing = [n for n in names if n not in tracks]
    if missing:
        raise AnalysisError(f"the world's robots {missing} have no ground truth in the bag "
                            f"(it has {sorted(tracks)})")
    sel = [tracks[n] for n in names]
    lo = max(tr.t[0] for tr in sel)
    hi = min(tr.t[-1] for tr in sel)
    if hi < lo:
        raise AnalysisError(f"the robots' ground truth spans do not overlap ({lo} > {hi} s)")
    eps = 1e-9
    if grid == "period":
        k0, k1 = math.ceil(lo / period - eps), math.floor(hi / period + eps)
        t = np.arange(k0, k1 + 1, dtype=np.float64) * period
    else:
        t0 = sel[0].t
        t = t0[(t0 >= lo - eps) & (t0 <= hi + eps)]
    if len(t) == 0:
        raise AnalysisError(f"no grid point in the common span [{lo}, {hi}] s "
                            f"(period {period} s)")
    positions = _positions_at(t, sel)
    yaws = np.stack([np.interp(t, tr.t, np.unwrap(tr.yaw)) for tr in sel], axis=1)
    return Trajectory(list(names), t, positions, (yaws + np.pi) % (2 * np.pi) - np.pi,
                      _between(t, sel, eps))


def _positions_at(t: NDArray[np.float64], tracks: Sequence[Track]) -> NDArray[np.float64]:
    """Every track's position at the times t, linear between its samples: (len(t), N, 2)."""
    return np.stack([np.column_stack([np.interp(t, tr.t, tr.xy[:, 0]),
                                      np.interp(t, tr.t, tr.xy[:, 1])]) for tr in tracks],
                    axis=1)


def _between(t: NDArray[np.float64], tracks: Sequence[Track], eps: float
             ) -> list[NDArray[np.float64]]:
    """``Trajectory.between`` of the grid t: all robots at every stamp strictly inside each
    grid step (stamps within eps of a grid point are that point)."""
    if len(t) < 2:
        return []
    stamps = np.unique(np.concatenate([tr.t for tr in tracks]))
    stamps = stamps[(stamps > t[0] + eps) & (stamps < t[-1] - eps)]
    step = np.searchsorted(t, stamps) - 1                 # t[step] < stamp <= t[step + 1]
    inner = (stamps - t[step] > eps) & (t[step + 1] - stamps > eps)
    stamps, step = stamps[inner], step[inner]
    x = _positions_at(stamps, tracks)
    bounds = np.searchsorted(step, np.arange(len(t)))
    return [x[bounds[k]:bounds[k + 1]] for k in range(len(t) - 1)]


def analyze_arrays(traj: Trajectory, world: Any, *,
                   progress: Callable[[Iterable], Iterable] | None = None
                   ) -> tuple[dict[str, Any], NDArray[np.bool_], dict[str, NDArray]]:
    """Metrics (batch ``metrics.json`` keys), G_sigma (K, N, N) and the per-step series.

    Step k runs from grid point k to k + 1 through ``traj.between[k]`` (when given), with
    G_sigma(k); the series' entry k is that step (``lf_sim.model.metrics``).
    """
    from lf_nav.core.graph import sigma_graph
    from lf_sim.model.metrics import compute_metrics, time_series

    obstacles, params = world.obstacles, world.params
    steps: Iterable = range(len(traj.t))
    if progress is not None:
        steps = progress(steps)
    sigma = np.array([sigma_graph(traj.positions[k], traj.yaws[k], obstacles, params,
                                  world.n_rays) for k in steps], dtype=bool)
    between = traj.between or None
    metrics = compute_metrics(traj.positions, traj.names, world.leader, obstacles, params,
                              sigma, path=world.path, finish=world.finish_arc_length,
                              between=between)
    return metrics, sigma, time_series(traj.positions, sigma, obstacles, params, between)


def _world_from_params(params_file: Path) -> Path | None:
    """``simulator.ros__parameters.world_file`` of a run's ``params.yaml``, if it exists."""
    from lf_nav.params_file import node_parameter, read_params_file
    try:
        path = node_parameter(read_params_file(params_file), "simulator", "world_file")
    except ValueError:
        return None
    if not isinstance(path, str) or not path:
        return None
    path = Path(path) if Path(path).is_absolute() else params_file.parent / path
    return path if path.is_file() else None


def find_world(bag: str | os.PathLike, world: str | os.PathLike | None = None) -> Path:
    """The world file of a bag, first found of:

    1. ``world`` (``--world``);
    2. ``<bag>/world.yaml``;
    3. ``<bag>/../world.yaml`` (a run folder of ``scripts/spawn_robots.sh`` with a generated
       group);
    4. the ``world_file`` parameter of the simulator in ``<bag>/../params.yaml`` (the run
       folder's parameters file that ``scripts/spawn_robots.sh`` writes).
    """
    if world is not None:
        if not Path(world).is_file():
            raise AnalysisError(f"--world {world}: no such file")
        return Path(world)
    bag = Path(bag)
    run = bag.resolve().parent
    for cand in (bag / "world.yaml", run / "world.yaml"):
        if cand.is_file():
            return cand
    found = _world_from_params(run / "params.yaml")
    if found is not None:
        return found
    raise AnalysisError(f"{bag}: no world file: pass --world FILE, or put the run's world at "
                        f"{bag / 'world.yaml'} or {run / 'world.yaml'} (or a params.yaml with "
                        f"simulator.ros__parameters.world_file in {run})")


def run_world(bag: str | os.PathLike, world: str | os.PathLike | None = None
              ) -> tuple[Any, str]:
    """The world of a bag's run and where it is from: the ``world`` file (``--world``), else
    the world stored in the bag, else the file :func:`find_world` finds (older bags)."""
    from lf_sim.bag.run_record import embedded_world
    from lf_sim.model.world import load_world
    if world is None:
        stored = embedded_world(bag)
        if stored is not None:
            return stored, stored.source
    path = find_world(bag, world)
    return load_world(path), str(path)


def snapshot_steps(n_steps: int, count: int = 6) -> list[int]:
    """``count`` evenly spread steps of a trajectory, first and last included."""
    return sorted({int(round(v)) for v in np.linspace(0, n_steps - 1, min(count, n_steps))})


def plot_trajectories(traj: Trajectory, world: Any, out: str | os.PathLike) -> Path:
    """Every robot's path over the run (leader blue, followers red) with the obstacles."""
    import matplotlib.pyplot as plt
    from lf_sim import plots

    first_follower = next((i for i in range(len(traj.names)) if i != world.leader), None)
    fig, ax = plt.subplots(figsize=(7.0, 5.0))
    plots.draw_world(ax, path=world.path, circles=world.circles,
                     polygons=list(world.polygons))
    for i, name in enumerate(traj.names):
        xy = traj.positions[:, i]
        leader = i == world.leader
        ax.plot(xy[:, 0], xy[:, 1], "-", lw=1.6 if leader else 0.9,
                color="tab:blue" if leader else "tab:red", alpha=0.9,
                label="leader" if leader else ("followers" if i == first_follower else None))
        ax.plot(xy[0, 0], xy[0, 1], "o", ms=3, color="0.3")
        ax.plot(xy[-1, 0], xy[-1, 1], "s", ms=3, color="tab:blue" if leader else "tab:red")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{world.name}: trajectories ({traj.t[-1] - traj.t[0]:.1f} s)")
    ax.legend(loc="best", fontsize=8)
    ax.grid(True, alpha=0.3)
    return plots.save_figure(fig, out)


def write_figures(traj: Trajectory, sigma: NDArray[np.bool_], series: dict[str, NDArray],
                  world: Any, out_dir: str | os.PathLike, *, snapshots: int = 6,
                  dt: float | None = None) -> list[Path]:
    """trajectories.png, time_series.png (Figs. 12-14), snapshots.png (Fig. 15 style)."""
    from lf_nav.core.sensing import neighbor_graph, sensing_graph
    from lf_sim import plots

    out_dir = Path(out_dir)
    params, obstacles = world.params, world.obstacles
    written = [plot_trajectories(traj, world, out_dir / "trajectories.png")]
    written.append(plots.plot_time_series(series, out_dir / "time_series.png", d_c=params.d_c,
                                          d_o=params.d_o, d_l=params.d_l, dt=dt))
    steps = snapshot_steps(len(traj.t), snapshots)
    e_n = np.array([neighbor_graph(traj.positions[k],
                                   sensing_graph(traj.positions[k], obstacles, params), params)
                    for k in steps])
    written.append(plots.plot_snapshots(
        traj.positions, sigma, world.leader, steps, out_dir / "snapshots.png", path=world.path,
        circles=world.circles, polygons=list(world.polygons), e_n=e_n,
        times=[traj.t[k] - traj.t[0] for k in steps]))
    return written


def check_inputs(bag: str | os.PathLike, out_dir: str | os.PathLike, *,
                 world: str | os.PathLike | None = None, snapshots: int = 6) -> Path:
    """Refuse what `analyze_bag` cannot work with, before any work, in this order: the output
    folder (a file, below a file, not writable), the bag (not a readable, complete bag; no
    ground truth), the ``world`` file (missing, a folder), ``snapshots`` < 1.

    Returns the output folder; raises `InputError` (`AnalysisError`, `BagError`).
    """
    from lf_nav.errors import check_input_file
    out = check_output_dir(out_dir)
    with BagReader(bag) as reader:
        reader.check_chunks()
        _ground_truth_robots(reader, bag)
    if world is not None:
        check_input_file(world, "--world")
    refuse(number_errors({"--snapshots": snapshots}, RULES))
    return out


def analyze_bag(bag: str | os.PathLike, out_dir: str | os.PathLike, *,
                world: str | os.PathLike | None = None, grid: str = "period",
                snapshots: int = 6, progress: bool = False) -> dict[str, Any]:
    """The whole analysis: writes ``metrics.json``, ``analysis.json`` and the PNGs.

    Returns the metrics dict (keys ``lf_sim.model.metrics.METRIC_KEYS`` and ``method``, the
    control law of the run's world: ``paper`` or ``extended``).
    """
    bar = None
    if progress:
        from functools import partial

        from tqdm import tqdm
        bar = partial(tqdm, unit="msg", dynamic_ncols=True, mininterval=0.5)
    out_dir = check_inputs(bag, out_dir, world=world, snapshots=snapshots)
    w, world_source = run_world(bag, world)        # a broken world is refused before the work
    tracks = ground_truth_tracks(bag, progress=(lambda it: bar(it, desc="ground truth"))
                                 if bar else None)
    traj = resample(tracks, w.names, period=w.params.T, grid=grid)
    metrics, sigma, series = analyze_arrays(
        traj, w, progress=(lambda it: bar(it, desc="G_sigma", unit="step")) if bar else None)
    metrics["outcome"] = run_outcome(metrics["outcome"], simulator_outcome(bag))
    metrics["method"] = w.method                    # as the batch metrics.json (lf_sim.sweep)
    created = not out_dir.exists()
    out_dir.mkdir(parents=True, exist_ok=True)
    try:
        (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
        dt = float(np.median(np.diff(traj.t))) if len(traj.t) > 1 else None
        figures = write_figures(traj, sigma, series, w, out_dir, snapshots=snapshots, dt=dt)
        (out_dir / "analysis.json").write_text(json.dumps({
            "bag": str(bag), "world": world_source, "grid": grid, "dt": dt,
            "t_start": float(traj.t[0]), "t_end": float(traj.t[-1]), "robots": traj.names,
            "ground_truth_samples": {n: int(len(tr.t)) for n, tr in tracks.items()},
            "straight_steps": int(sum(len(b) + 1 for b in traj.between)),
            "latency": latency_record(bag),
            "figures": [p.name for p in figures]}, indent=2) + "\n")
    except BaseException:
        if created:                                 # a failed run leaves nothing behind
            shutil.rmtree(out_dir, ignore_errors=True)
        raise
    return metrics
