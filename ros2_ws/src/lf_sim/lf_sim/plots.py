"""Figures in the style of the paper (matplotlib, Agg backend, PNG).

Every function takes plain arrays, so the batch simulator's CLI and the bag analysis share them:

* :func:`plot_success_rates`: Figs. 7-9, rate of runs without deadlock vs passage width 2 eta;
* :func:`plot_snapshots`: Fig. 10 / Fig. 15, robots, preserved (active) and deactivated links,
  obstacles, the leader's path;
* :func:`plot_time_series`: Figs. 12-14, Fiedler value of G_sigma, minimum inter-robot distance
  and minimum distance to obstacles over time.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection, PatchCollection  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402
from numpy.typing import NDArray  # noqa: E402

_STYLES = ("-o", "-.s", "--^", ":v", "-D", "--x")


def success_rates(rows: Sequence[Mapping[str, Any]]) -> dict[str, tuple[NDArray, NDArray,
                                                                         NDArray]]:
    """Per case: widths (W,), success rate [%] (W,), run counts (W,), from sweep CSV rows."""
    out = {}
    for case in dict.fromkeys(r["case"] for r in rows):
        rs = [r for r in rows if r["case"] == case]
        widths = sorted({float(r["width"]) for r in rs})
        rate, count = [], []
        for w in widths:
            sel = [r for r in rs if abs(float(r["width"]) - w) < 1e-9]
            count.append(len(sel))
            rate.append(100.0 * sum(r["outcome"] == "success" for r in sel) / len(sel))
        out[case] = (np.array(widths), np.array(rate), np.array(count))
    return out


def plot_success_rates(rows: Sequence[Mapping[str, Any]], out: str | Path, *, title: str = "",
                       labels: Mapping[str, str] | None = None) -> Path:
    """Figs. 7-9: percentage of runs in which all robots passed, vs 2 eta [m]."""
    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    for k, (case, (w, rate, n)) in enumerate(success_rates(rows).items()):
        ax.plot(w, rate, _STYLES[k % len(_STYLES)], label=(labels or {}).get(case, case)
                + f" (n = {int(n.min())}{'' if n.min() == n.max() else f'-{int(n.max())}'})")
    ax.set_xlabel(r"passage width $2\eta$ [m]")
    ax.set_ylabel("cases without deadlock [%]")
    ax.set_ylim(-3, 103)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", framealpha=0.9, fontsize=8)
    ax.set_title(title, fontsize=10)
    return save_figure(fig, out)


def save_figure(fig: Any, out: str | Path) -> Path:
    """Lay out, write (PNG, 120 dpi) and close a figure; return its path."""
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return Path(out)


def draw_world(ax: Any, *, path: NDArray | None = None, circles: NDArray | None = None,
               boundary_points: NDArray | None = None,
               polygons: Sequence[NDArray] | None = None) -> None:
    """Obstacles (grey) and the leader's target path (thick black) on ``ax``."""
    if circles is not None and len(circles):
        ax.add_collection(PatchCollection([Circle((x, y), r) for x, y, r in circles],
                                          facecolor="0.85", edgecolor="0.4", lw=0.5))
    for poly in polygons or ():
        ax.fill(poly[:, 0], poly[:, 1], facecolor="0.85", edgecolor="0.4", lw=0.5)
    if boundary_points is not None and len(boundary_points):
        ax.plot(boundary_points[:, 0], boundary_points[:, 1], ".", color="0.4", ms=1.5)
    if path is not None:
        ax.plot(path[:, 0], path[:, 1], "-", color="k", lw=2.0, alpha=0.5, zorder=1)


def _links(x: NDArray, adj: NDArray) -> list:
    i, j = np.nonzero(np.triu(adj, 1))
    return [[x[a], x[b]] for a, b in zip(i, j)]


def plot_snapshots(positions: NDArray[np.float64], sigma: NDArray[np.bool_], leader: int,
                   steps: Sequence[int], out: str | Path, *, path: NDArray | None = None,
                   circles: NDArray | None = None, boundary_points: NDArray | None = None,
                   polygons: Sequence[NDArray] | None = None, e_n: NDArray | None = None,
                   d_s: float | None = None, times: Sequence[float] | None = None,
                   ncols: int = 3,
                   window: tuple[float, float, float, float] | None = None) -> Path:
    """Fig. 10: one panel per step in ``steps``.

    Parameters
    ----------
    positions : (T, N, 2) [m; world frame]
    sigma : (T, N, N) bool, preserved links G_sigma (red, solid)
    leader : index of the leader (blue; followers red)
    e_n : (len(steps), N, N) bool, optional
        E_n at those steps; its edges missing from G_sigma are drawn as deactivated (dashed grey).
    times : optional labels [s] per snapshot (default: the step number)
    window : optional (x_min, x_max, y_min, y_max) [m] of every panel (default: all positions
        with a 1 m margin)
    """
    steps = list(steps)
    nrows = int(np.ceil(len(steps) / ncols))
    x_all = positions.reshape(-1, 2)
    lo, hi = x_all.min(axis=0) - 1.0, x_all.max(axis=0) + 1.0
    if window is not None:
        lo, hi = np.array([window[0], window[2]]), np.array([window[1], window[3]])
    span = hi - lo
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.0 * ncols, 4.0 * nrows * span[1]
                                                    / max(span[0], 1e-9) + 0.6),
                             squeeze=False)
    for n, ax in enumerate(axes.flat):
        if n >= len(steps):
            ax.axis("off")
            continue
        k = steps[n]
        x = positions[k]
        draw_world(ax, path=path, circles=circles, boundary_points=boundary_points,
                   polygons=polygons)
        if e_n is not None:
            off = np.asarray(e_n[n], dtype=bool) & ~np.asarray(sigma[k], dtype=bool)
            ax.add_collection(LineCollection(_links(x, off), colors="0.5", linestyles="--",
                                             lw=0.8, label="deactivated"))
        ax.add_collection(LineCollection(_links(x, np.asarray(sigma[k], dtype=bool)),
                                         colors="tab:red", lw=1.0, label="preserved"))
        fol = np.arange(len(x)) != leader
        ax.plot(x[fol, 0], x[fol, 1], "o", color="tab:red", ms=4, mfc="white")
        ax.plot(x[leader, 0], x[leader, 1], "o", color="tab:blue", ms=6)
        if d_s is not None:
            ax.add_patch(Circle(tuple(x[leader]), d_s, fill=False, ls=":", color="tab:blue"))
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.set_title(f"t = {times[n]:.0f} s" if times is not None else f"k = {k}", fontsize=9)
        ax.tick_params(labelsize=7)
        if n == 0:
            ax.legend(loc="upper left", fontsize=7)
    return save_figure(fig, out)


def plot_time_series(series: Mapping[str, NDArray[np.float64]], out: str | Path, *,
                     d_c: float, d_o: float, d_l: float | None = None,
                     dt: float | None = None) -> Path:
    """Figs. 12-14: Fiedler value, min inter-robot distance, min robot-obstacle distance.

    ``series`` as from ``lf_sim.model.metrics.time_series`` (keys ``fiedler``,
    ``min_robot_distance``, ``min_obstacle_distance`` and optionally ``min_los_clearance``).
    The allowed minima d_c, d_o (and d_l) are dashed. Time axis [s] when ``dt`` is given,
    steps otherwise.
    """
    keys = [("fiedler", "Fiedler value of $G_\\sigma$", None),
            ("min_robot_distance", "min inter-robot distance [m]", d_c),
            ("min_obstacle_distance", "min distance to obstacles [m]", d_o)]
    if d_l is not None and "min_los_clearance" in series:
        keys.append(("min_los_clearance", "min LOS clearance of preserved links [m]", d_l))
    n = len(next(iter(series.values())))
    t = np.arange(n) * (dt if dt else 1.0)
    fig, axes = plt.subplots(len(keys), 1, figsize=(6.5, 2.0 * len(keys)), sharex=True)
    for ax, (k, label, limit) in zip(axes, keys):
        ax.plot(t, series[k], "-", lw=1.0)
        if limit is not None:
            ax.axhline(limit, ls="--", color="k", lw=0.8)
        ax.set_ylabel(label, fontsize=8)
        ax.grid(True, alpha=0.3)
        ax.set_ylim(bottom=0)
    axes[-1].set_xlabel("time [s]" if dt else "step k")
    return save_figure(fig, out)
