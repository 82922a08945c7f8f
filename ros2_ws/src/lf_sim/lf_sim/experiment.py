"""``experiment``: batch runs, the paper's Sec. V parameter studies, and their plots.

    experiment run   --world FILE [--seed S] [--no-deactivation] --out DIR
    experiment sweep --study fig7|fig8|fig9|examples|all --out DIR [--seeds 30] [--jobs 2]
                     [--widths ...] [--sensing points|circles]
    experiment plot  --sweep DIR --out DIR
    experiment plot  --run DIR --out DIR [--steps K ...] [--window XMIN XMAX YMIN YMAX]
    experiment world --study fig7 --width W [--case C] [--seed S] [--sensing M] --out FILE

Installed as the console script ``experiment`` of lf_sim (``ros2 run lf_sim experiment ...``);
also ``python -m lf_sim.experiment`` and ``scripts/experiment.sh``.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Sequence

# Small matrices only: BLAS threads would just fight the process pool for the cores. Takes
# effect when this module is the first to import numpy (the CLI).
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

FIG_WIDTHS = (0.21, 0.23, 0.25, 0.30, 0.35, 0.40, 0.45, 0.50, 0.55, 0.60)
"""Passage widths 2 eta [m] of the studies (Fig. 7: 2 eta from 0.21 to 0.6)."""

CSV_FIELDS = (
    "run_id", "study", "case", "width", "eta", "seed", "deactivation", "M", "phis", "ell_0",
    "outcome", "steps", "min_fiedler", "min_robot_distance", "min_obstacle_distance",
    "min_los_clearance", "v_d_c", "v_d_o", "v_d_n", "v_los", "wall_s", "sensing", "stop",
    "checks",
)
"""Columns of a sweep CSV. ``stop``: why the run ended (``success``, ``no_progress``: the stuck
rule, ``budget``: max_steps); ``checks``: ``along_step`` when the violations were counted along
every step x(k) -> x(k+1) (``lf_sim.model.metrics``); both empty in rows of older CSVs."""

SENSING_MODES = ("points", "circles")
"""Obstacle sensing of a run: ``points``, O_i sampled by rays (9), (10) and u_bar_obs over the
points (44); ``circles``, the detected circles themselves and u_bar_obs of Appendix D."""


@dataclass(frozen=True)
class Case:
    """One curve of a figure: an environment family and the deactivation mode."""

    study: str
    name: str
    label: str
    phis: tuple[float, ...] = ()
    ells: tuple[float, ...] = ()
    ell_0: float = 1.0
    deactivation: bool = True


STUDIES: dict[str, tuple[Case, ...]] = {
    # Fig. 7: straight path (M = 0), ell_0 = ell_s = 1 m, with and without deactivation
    "fig7": (
        Case("fig7", "deact", "with link deactivation"),
        Case("fig7", "no_deact", "without link deactivation", deactivation=False),
    ),
    # Fig. 8: one corner, phi_1 = pi/6 and pi/2, ell_0 = 1 and 10 m, ell_1 = 1.5 m
    "fig8": tuple(
        Case("fig8", f"phi{deg}_l0-{l0:g}", f"phi1 = {deg} deg, l0 = {l0:g} m",
             (math.radians(deg),), (1.5,), float(l0))
        for deg in (30, 90) for l0 in (1, 10)
    ),
    # Fig. 9: M = 1 (phi_1 = pi/2) and M = 2 (phi = (pi/2, -pi/2)), ell_1 = ell_2 = 1.5 m
    "fig9": (
        Case("fig9", "M1", "M = 1", (math.pi / 2,), (1.5,)),
        Case("fig9", "M2", "M = 2", (math.pi / 2, -math.pi / 2), (1.5, 1.5)),
    ),
}


def _check_sensing(sensing: str) -> None:
    """ValueError naming the choices unless ``sensing`` is one of ``SENSING_MODES``."""
    if sensing not in SENSING_MODES:
        raise ValueError(f"sensing must be one of {', '.join(SENSING_MODES)}, got {sensing!r}")


def run_id(case: Case, width: float, seed: int, sensing: str = "points") -> str:
    """Stable identifier of one sweep run (the resume key).

    Points mode keeps the short form ``fig7/deact/w0.300/s0``; circles mode inserts the mode:
    ``fig7/deact/circles/w0.300/s0``.
    """
    mode = "" if sensing == "points" else f"/{sensing}"
    return f"{case.study}/{case.name}{mode}/w{width:.3f}/s{seed}"


def case_by_name(study: str, name: str) -> Case:
    """Look a case up; ValueError naming the choices."""
    for c in STUDIES[study]:
        if c.name == name:
            return c
    raise ValueError(f"unknown case {name!r} of {study} (choices: "
                     f"{', '.join(c.name for c in STUDIES[study])})")


def case_world(case: Case, width: float, seed: int, count: int = 10,
               max_steps: int | None = None, sensing: str = "points") -> dict[str, Any]:
    """The world mapping of one run (Fig. 6 environment, simulation preset)."""
    from lf_sim.model.envgen import Fig6Spec, fig6_world
    _check_sensing(sensing)
    spec = Fig6Spec(eta=width / 2.0, phis=case.phis, ells=case.ells, ell_0=case.ell_0)
    world = fig6_world(spec, count=count, seed=seed, max_steps=max_steps)
    world["sensing"]["circles"] = sensing == "circles"
    return world


def _sweep_task(task: tuple[Case, float, int, int | None, int | None, int, str]
                ) -> dict[str, Any]:
    """Worker: build the world, simulate without recording, return the CSV row."""
    from lf_sim.model.batch import simulate
    from lf_sim.model.stuck import StuckRule
    from lf_sim.model.world import world_from_mapping
    case, width, seed, max_steps, window, count, sensing = task
    t0 = time.perf_counter()
    rid = run_id(case, width, seed, sensing)
    world = world_from_mapping(case_world(case, width, seed, count=count, max_steps=max_steps,
                                          sensing=sensing), source=rid)
    rule = StuckRule.for_params(world.params)
    if window is not None:
        rule = StuckRule(window=window, eps=rule.eps)
    m = simulate(world, deactivation=case.deactivation, record=False, stuck_rule=rule).metrics
    v = m["violations"]
    return {
        "run_id": rid, "study": case.study, "case": case.name,
        "width": f"{width:.3f}", "eta": f"{width / 2:.4f}", "seed": seed,
        "deactivation": int(case.deactivation), "M": len(case.phis),
        "phis": " ".join(f"{p:.6f}" for p in case.phis), "ell_0": case.ell_0,
        "outcome": m["outcome"], "steps": m["steps"],
        **{k: "" if m[k] is None else repr(float(m[k]))
           for k in ("min_fiedler", "min_robot_distance", "min_obstacle_distance",
                     "min_los_clearance")},
        "v_d_c": v["d_c"], "v_d_o": v["d_o"], "v_d_n": v["d_n"], "v_los": v["los"],
        "wall_s": f"{time.perf_counter() - t0:.2f}", "sensing": sensing,
        "stop": m["stop"], "checks": "along_step" if m.get("along_step") else "",
    }


def read_rows(csv_path: Path) -> list[dict[str, str]]:
    """Rows of a sweep CSV; a torn last line (killed mid-write) is dropped from the file."""
    if not csv_path.exists():
        return []
    text = csv_path.read_text()
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
        csv_path.write_text(text)
    rows = list(csv.DictReader(text.splitlines()))
    rows = [r for r in rows if r.get("wall_s") not in (None, "")]
    for r in rows:  # CSVs written before the sensing column hold points-mode runs
        r["sensing"] = r.get("sensing") or "points"
    return rows


def _upgrade_header(csv_path: Path) -> None:
    """Rewrite a sweep CSV whose header is an older column set as ``CSV_FIELDS``.

    Appending rows under a different header would shift the columns; the old rows keep their
    values and get the defaults of the new columns (``sensing`` = points).
    """
    if not csv_path.exists() or csv_path.stat().st_size == 0:
        return
    with open(csv_path, newline="") as f:
        header = next(csv.reader(f), [])
    if tuple(header) == CSV_FIELDS:
        return
    unknown = set(header) - set(CSV_FIELDS)
    if unknown:
        raise ValueError(f"{csv_path}: unknown columns {sorted(unknown)}; not a sweep CSV of "
                         "this version, use another --out")
    rows = read_rows(csv_path)
    tmp = csv_path.with_suffix(".csv.tmp")
    with open(tmp, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=CSV_FIELDS, restval="")
        writer.writeheader()
        writer.writerows(rows)
    tmp.replace(csv_path)


def sweep(study: str, out: Path, *, seeds: int = 30, jobs: int = 2,
          widths: Sequence[float] = FIG_WIDTHS, cases: Sequence[str] | None = None,
          max_steps: int | None = None, window: int | None = None, count: int = 10,
          sensing: str = "points", progress: bool = True) -> Path:
    """Run one study into ``out/<study>.csv``, skipping runs already there (resume).

    Each finished run is appended as one CSV line and flushed; on Ctrl-C the workers are
    stopped and the file holds exactly the finished runs. Both sensing modes can share a CSV
    (the ``sensing`` column tells them apart).
    """
    import multiprocessing as mp

    from tqdm import tqdm

    _check_sensing(sensing)
    out.mkdir(parents=True, exist_ok=True)
    csv_path = out / f"{study}.csv"
    _upgrade_header(csv_path)
    done = {r["run_id"] for r in read_rows(csv_path)}
    selected = [c for c in STUDIES[study] if cases is None or c.name in cases]
    tasks = [(c, float(w), s, max_steps, window, count, sensing) for c in selected
             for w in widths for s in range(seeds)
             if run_id(c, float(w), s, sensing) not in done]
    new_file = not csv_path.exists() or csv_path.stat().st_size == 0
    total = len(selected) * len(widths) * seeds
    with open(csv_path, "a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=CSV_FIELDS)
        if new_file:
            writer.writeheader()
            f.flush()
        bar = tqdm(total=total, initial=total - len(tasks), desc=study, unit="run",
                   disable=not progress, dynamic_ncols=True)
        if not tasks:
            bar.close()
            return csv_path
        ctx = mp.get_context("fork" if sys.platform.startswith("linux") else "spawn")
        pool = ctx.Pool(max(1, jobs), initializer=_worker_init)
        old_int = signal.signal(signal.SIGINT, _interrupt)  # also when started with SIGINT ignored
        old_term = signal.signal(signal.SIGTERM, _interrupt)
        try:
            for row in pool.imap_unordered(_sweep_task, tasks, chunksize=1):
                writer.writerow(row)
                f.flush()
                bar.update(1)
                bar.set_postfix_str(f"last {row['case']} w={row['width']} {row['outcome']}")
            pool.close()
        except KeyboardInterrupt:
            pool.terminate()
            bar.close()
            print(f"\ninterrupted: {csv_path} holds every finished run; run the same command "
                  "again to resume", file=sys.stderr)
            raise
        finally:
            pool.join()
            bar.close()
            signal.signal(signal.SIGINT, old_int)
            signal.signal(signal.SIGTERM, old_term)
    return csv_path


def _interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def _worker_init() -> None:
    """Workers leave Ctrl-C and SIGTERM to the parent, which terminates them cleanly."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


# ---------------------------------------------------------------------------- run


def run(world_path: str, out: Path, *, seed: int | None = None, deactivation: bool = True,
        max_steps: int | None = None, progress: bool = True) -> dict[str, Any]:
    """Simulate one world; write ``trajectory.npz`` and ``metrics.json`` into ``out``."""
    from tqdm import tqdm

    from lf_sim.model.batch import simulate
    from lf_sim.model.world import load_world

    world = load_world(world_path)
    if seed is not None:
        world = world.with_seed(seed)
    for w in world.warnings:
        print(f"warning: {w}", file=sys.stderr)
    budget = world.max_steps if max_steps is None else max_steps
    bar = tqdm(total=budget, desc=world.name, unit="step", disable=not progress,
               dynamic_ncols=True, mininterval=0.5)
    res = simulate(world, deactivation=deactivation, record=True, max_steps=max_steps,
                   on_step=lambda k, x: bar.update(1))
    bar.close()
    out.mkdir(parents=True, exist_ok=True)
    save_run(out, world, res, deactivation)
    return res.metrics


def save_run(out: Path, world: Any, res: Any, deactivation: bool) -> None:
    """Write a run: ``trajectory.npz`` (positions, names, sigma, leader + the world's geometry
    for plotting) and ``metrics.json``."""
    import dataclasses

    obstacles = world.obstacles
    np.savez_compressed(
        out / "trajectory.npz", positions=res.positions.astype(np.float64),
        names=np.array(res.names), sigma=res.sigma.astype(bool), leader=np.int64(res.leader),
        yaws=world.yaws, path=world.path, circles=obstacles.circles,
        segments=obstacles.segments, boundary_points=world.boundary_points,
        finish=np.float64(world.finish_arc_length), n_rays=np.int64(world.n_rays),
        deactivation=np.bool_(deactivation), world=np.array(str(world.source)),
        params_json=np.array(json.dumps(dataclasses.asdict(world.params))))
    (out / "metrics.json").write_text(json.dumps(res.metrics, indent=2) + "\n")


# ---------------------------------------------------------------------------- examples

EXAMPLES = ("fig10", "sec6")
"""Single recorded runs that ``sweep --study all`` (or ``examples``) adds to a sweep directory,
for the paper's snapshot and time-series figures: ``fig10``, the Fig. 9 M = 2 world at
2 eta = 0.6 m, seed 0 (Fig. 10: "snap shots of the case where M = 2"; the paper does not give
its width; at 0.5 m seeds 0-2 got stuck at the first corner, at 0.6 m seed 0 passes); ``sec6``,
the Sec. VI world ``worlds/sec6_l_corridor.yaml`` (Figs. 11-14)."""


def _example_world(name: str, sec6_world: Path | None) -> Any:
    from lf_sim.model.world import load_world, world_from_mapping
    if name == "fig10":
        return world_from_mapping(case_world(case_by_name("fig9", "M2"), 0.6, 0),
                                  source="fig10: fig9/M2/w0.600/s0")
    if name == "sec6":
        path = sec6_world or default_sec6_world()
        if not path.exists():
            raise FileNotFoundError(f"Sec. VI world {path} not found (pass --sec6-world)")
        return load_world(str(path))
    raise ValueError(f"unknown example {name!r} (choices: {', '.join(EXAMPLES)})")


def default_sec6_world() -> Path:
    """``worlds/sec6_l_corridor.yaml`` of the checkout: under ``$LF_ROOT`` (set by
    scripts/env.sh), else found upwards from this file, else relative to the working
    directory."""
    rel = Path("worlds/sec6_l_corridor.yaml")
    roots = [Path(os.environ["LF_ROOT"])] if os.environ.get("LF_ROOT") else []
    roots += list(Path(__file__).resolve().parents)
    for root in roots:
        if (root / rel).exists():
            return root / rel
    return rel


def run_examples(out: Path, *, names: Sequence[str] = EXAMPLES, sec6_world: Path | None = None,
                 progress: bool = True) -> list[Path]:
    """Run each example into ``out/runs/<name>/`` (skipped when its metrics.json exists)."""
    from tqdm import tqdm

    from lf_sim.model.batch import simulate
    dirs = []
    for name in names:
        run_dir = out / "runs" / name
        dirs.append(run_dir)
        if (run_dir / "metrics.json").exists():
            continue
        world = _example_world(name, sec6_world)
        bar = tqdm(total=world.max_steps, desc=f"example {name}", unit="step",
                   disable=not progress, dynamic_ncols=True, mininterval=0.5)
        res = simulate(world, record=True, on_step=lambda k, x: bar.update(1))
        bar.close()
        run_dir.mkdir(parents=True, exist_ok=True)
        save_run(run_dir, world, res, True)
    return dirs


# ---------------------------------------------------------------------------- plot


def plot_sweep_dir(sweep_dir: Path, out: Path) -> list[Path]:
    """Figs. 7-9 from every ``<study>.csv`` in ``sweep_dir``, plus ``summary.md`` (tables) and
    ``report.md`` (the paper's claims beside ours, `lf_sim.report`)."""
    from lf_sim import plots
    from lf_sim.report import sweep_report

    out.mkdir(parents=True, exist_ok=True)
    written = []
    summary = []
    raw: dict[str, list[dict[str, str]]] = {}
    for study in STUDIES:
        csv_path = sweep_dir / f"{study}.csv"
        rows = read_rows(csv_path)
        if not rows:
            continue
        raw[study] = rows
        rows, labels = _curves(study, rows)
        png = out / f"{study}.png"
        plots.plot_success_rates(rows, png, title=_TITLES[study], labels=labels)
        written.append(png)
        summary.append(summarize(study, rows, labels))
    examples = {}
    for name in EXAMPLES:
        run_dir = sweep_dir / "runs" / name
        if (run_dir / "trajectory.npz").exists():
            written += plot_run_dir(run_dir, out / name)
            examples[name] = json.loads((run_dir / "metrics.json").read_text())
    if not written:
        raise FileNotFoundError(f"no sweep CSV (fig7.csv, fig8.csv, fig9.csv) and no example "
                                f"runs (runs/{{{','.join(EXAMPLES)}}}) in {sweep_dir}")
    md = out / "summary.md"
    md.write_text("\n\n".join(summary) + "\n" if summary else "no sweep CSV\n")
    report = out / "report.md"
    report.write_text(sweep_report(raw, {st: {c.name: c.label for c in STUDIES[st]}
                                         for st in raw}, examples=examples))
    written += [md, report]
    return written


def _curves(study: str, rows: Sequence[dict[str, str]]
            ) -> tuple[list[dict[str, str]], dict[str, str]]:
    """One curve per (case, sensing mode): circles-mode rows get the case key ``<case>+circles``
    and the label suffix "(circles, App. D)"."""
    labels: dict[str, str] = {}
    out = []
    for c in STUDIES[study]:
        for mode in SENSING_MODES:
            key = c.name if mode == "points" else f"{c.name}+{mode}"
            labels[key] = c.label if mode == "points" else f"{c.label} (circles, App. D)"
    for r in rows:
        mode = r.get("sensing") or "points"
        out.append({**r, "case": r["case"] if mode == "points" else f"{r['case']}+{mode}"})
    return out, labels


_TITLES = {
    "fig7": "Fig. 7: rate of cases without deadlock, M = 0",
    "fig8": "Fig. 8: M = 1, phi1 = pi/6 and pi/2",
    "fig9": "Fig. 9: M = 1 and 2, phi = (pi/2, -pi/2)",
}


def summarize(study: str, rows: Sequence[dict[str, str]], labels: dict[str, str]) -> str:
    """Markdown table: success rate per case and width, min Fiedler, violations."""
    from lf_sim.report import rates, totals
    by_case = rates(rows)
    widths = sorted({float(r["width"]) for r in rows})
    cases = [c for c in labels if c in by_case]
    head = "| case | " + " | ".join(f"2η={w:.3f}" for w in widths) + " |"
    lines = [f"### {study}", "", "success rate [%] (successes / runs)", "", head,
             "|" + "---|" * (len(widths) + 1)]
    for c in cases:
        cells = [f"{e[0]:.0f} ({e[1]}/{e[2]})" if (e := by_case[c].get(w)) else "-"
                 for w in widths]
        lines.append(f"| {labels[c]} | " + " | ".join(cells) + " |")
    t = totals(rows)
    mins, viol, steps, wall = t["min"], t["violations"], t["steps"], t["cpu_s"]

    def g4(key: str) -> str:
        return "nan" if mins[key] is None else f"{mins[key]:.4g}"

    lines += ["", f"runs: {len(rows)}; min Fiedler value of G_sigma over all runs: "
              f"{g4('min_fiedler')}; min robot distance {g4('min_robot_distance')} m; "
              f"min obstacle distance {g4('min_obstacle_distance')} m; "
              f"min LOS clearance {g4('min_los_clearance')} m",
              f"violations (steps with one, per pair or robot; "
              + ("along every step" if t["along_step"] else "at x(k) only: older CSV rows")
              + "): "
              f"d_c {viol['v_d_c']}, d_o {viol['v_d_o']}, d_n {viol['v_d_n']}, "
              f"los {viol['v_los']}",
              f"steps per run: mean {np.mean(steps):.0f}, max {max(steps)}; "
              f"CPU time {wall:.0f} s ({wall / len(rows):.1f} s per run)"]
    return "\n".join(lines)


def plot_run_dir(run_dir: Path, out: Path, *, snapshots: int = 6,
                 steps: Sequence[int] | None = None,
                 window: Sequence[float] | None = None) -> list[Path]:
    """Fig. 10-style snapshots and Figs. 12-14-style time series of one ``run`` output.

    ``steps``: the snapshot steps (negative: from the end; default ``snapshots`` evenly
    spread); ``window``: (x_min, x_max, y_min, y_max) [m] of the snapshot panels."""
    from lf_nav.core.params import params_from_mapping
    from lf_nav.core.sensing import Obstacles, neighbor_graph, sensing_graph
    from lf_sim import plots
    from lf_sim.model.metrics import time_series

    d = np.load(run_dir / "trajectory.npz")
    params = params_from_mapping(json.loads(str(d["params_json"])))
    obstacles = Obstacles(circles=d["circles"], segments=d["segments"])
    x, sigma = d["positions"], d["sigma"]
    if steps:
        bad = [k for k in steps if not -len(x) <= k < len(x)]
        if bad:
            raise ValueError(f"--steps: {bad} outside the run's steps 0..{len(x) - 1}")
        steps = np.unique([k % len(x) for k in steps])
    else:
        steps = np.unique(np.linspace(0, len(x) - 1, snapshots).round().astype(int))
    e_n = np.array([neighbor_graph(x[k], sensing_graph(x[k], obstacles, params), params)
                    for k in steps])
    out.mkdir(parents=True, exist_ok=True)
    snap = out / "snapshots.png"
    plots.plot_snapshots(x, sigma, int(d["leader"]), steps, snap, path=d["path"],
                         circles=d["circles"], boundary_points=d["boundary_points"], e_n=e_n,
                         d_s=None, window=tuple(window) if window else None)
    series = time_series(x, sigma, obstacles, params)
    ts = out / "time_series.png"
    plots.plot_time_series(series, ts, d_c=params.d_c, d_o=params.d_o, d_l=params.d_l,
                           dt=None)
    return [snap, ts]


# ---------------------------------------------------------------------------- CLI


def _widths(text: str) -> list[float]:
    try:
        vals = [float(v) for v in text.replace(",", " ").split()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"widths must be numbers, got {text!r}") from None
    if not vals or any(v <= 0 for v in vals):
        raise argparse.ArgumentTypeError("widths must be positive numbers [m]")
    return vals


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (sub-commands run, sweep, plot, world)."""
    p = argparse.ArgumentParser(
        prog="experiment",
        description="Batch simulation of model (1) with the lf control law: single runs, the "
                    "paper's Sec. V parameter studies (Figs. 7-9) and their plots.",
        epilog="Examples:\n"
               "  experiment run --world worlds/sec6_l_corridor.yaml --out runs/sec6\n"
               "  experiment plot --run runs/sec6 --out runs/sec6/plots\n"
               "  experiment sweep --study fig7 --seeds 30 --jobs 2 --out sweeps/full\n"
               "  experiment plot --sweep sweeps/full --out sweeps/full/plots",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True, metavar="{run,sweep,plot,world}")

    r = sub.add_parser("run", help="simulate one world file; write trajectory.npz and "
                                   "metrics.json",
                       description="Simulate one world until success, stuck or max_steps.")
    r.add_argument("--world", required=True, metavar="FILE", help="world YAML (see "
                   "docs/WORLD_FILE.md)")
    r.add_argument("--seed", type=int, metavar="S", help="override robots.generate.seed")
    r.add_argument("--no-deactivation", action="store_true",
                   help="keep every E_n link (no link deactivation (24); Fig. 7 dashed line)")
    r.add_argument("--max-steps", type=int, metavar="N", help="override the world's max_steps")
    r.add_argument("--out", required=True, metavar="DIR", help="output directory")
    r.add_argument("--quiet", action="store_true", help="no progress bar")

    s = sub.add_parser("sweep", help="run a parameter study of Sec. V into DIR/<study>.csv",
                       description="Run the Fig. 7, 8 or 9 study (all: the three) on a "
                                   "process pool. One CSV row per run, appended as it "
                                   "finishes; re-running the same command resumes.")
    s.add_argument("--study", required=True, choices=(*STUDIES, "examples", "all"),
                   help="fig7, fig8, fig9; examples: the recorded runs behind the Fig. 10 "
                        "snapshots and the Figs. 12-14 time series (DIR/runs/fig10, "
                        "DIR/runs/sec6); all: the three studies and the examples")
    s.add_argument("--sec6-world", metavar="FILE", type=Path,
                   help="Sec. VI world of the sec6 example (default: "
                        "worlds/sec6_l_corridor.yaml of the checkout)")
    s.add_argument("--out", required=True, metavar="DIR", help="directory of the CSV files")
    s.add_argument("--seeds", type=int, default=30, metavar="K",
                   help="random initial groups per width: seeds 0..K-1 (default 30)")
    s.add_argument("--jobs", type=int, default=2, metavar="J",
                   help="worker processes (default 2)")
    s.add_argument("--widths", type=_widths, default=list(FIG_WIDTHS), metavar="'W ...'",
                   help="passage widths 2 eta [m] (default: "
                        + " ".join(f"{w:g}" for w in FIG_WIDTHS) + ")")
    s.add_argument("--cases", nargs="+", metavar="CASE",
                   help="only these curves (fig7: deact no_deact; fig8: phi30_l0-1 phi30_l0-10 "
                        "phi90_l0-1 phi90_l0-10; fig9: M1 M2)")
    s.add_argument("--max-steps", type=int, metavar="N",
                   help="step budget per run (default: envgen.default_max_steps)")
    s.add_argument("--stuck-window", type=int, metavar="K",
                   help="stuck rule window [steps] (default 2000)")
    s.add_argument("--count", type=int, default=10, metavar="N",
                   help="robots per run (default 10, Sec. V)")
    s.add_argument("--sensing", choices=SENSING_MODES, default="points",
                   help="obstacle sensing: points = 360 rays, O_i sampled, u_bar_obs (44) "
                        "over the points (default); circles = the detected circles, "
                        "u_bar_obs of Appendix D (exact for the Fig. 6 worlds)")
    s.add_argument("--quiet", action="store_true", help="no progress bar")

    q = sub.add_parser("plot", help="draw Figs. 7-9 from a sweep, or Figs. 10, 12-14 from a run",
                       description="PNG figures. --sweep DIR: success rate vs 2 eta per "
                                   "study (fig7/8/9.png), summary.md and report.md (the "
                                   "paper's claims beside ours). --run DIR: snapshots and "
                                   "time series.")
    g = q.add_mutually_exclusive_group(required=True)
    g.add_argument("--sweep", metavar="DIR", help="directory written by 'sweep'")
    g.add_argument("--run", metavar="DIR", help="directory written by 'run'")
    q.add_argument("--out", required=True, metavar="DIR", help="where to write the PNGs")
    q.add_argument("--steps", type=int, nargs="+", metavar="K",
                   help="with --run: the snapshot steps (negative counts from the end; "
                        "default 6 evenly spread)")
    q.add_argument("--window", type=float, nargs=4, metavar=("XMIN", "XMAX", "YMIN", "YMAX"),
                   help="with --run: the snapshot panels' view [m; world frame] (default: "
                        "every position with a 1 m margin)")

    w = sub.add_parser("world", help="write the world file of one study run (Fig. 6)",
                       description="Write the Fig. 6 environment of one study case as a world "
                                   "file, e.g. to run it alone with 'run'.")
    w.add_argument("--study", required=True, choices=tuple(STUDIES))
    w.add_argument("--case", help="curve name (default: the first of the study)")
    w.add_argument("--width", required=True, type=float, metavar="W", help="2 eta [m]")
    w.add_argument("--seed", type=int, default=0)
    w.add_argument("--count", type=int, default=10, help="robots (default 10, Sec. V)")
    w.add_argument("--sensing", choices=SENSING_MODES, default="points",
                   help="obstacle sensing mode written to the file (default points)")
    w.add_argument("--out", required=True, metavar="FILE")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the process exit code."""
    args = build_parser().parse_args(argv)
    from lf_sim.model.world import WorldError
    try:
        if args.command == "run":
            m = run(args.world, Path(args.out), seed=args.seed,
                    deactivation=not args.no_deactivation, max_steps=args.max_steps,
                    progress=not args.quiet)
            print(json.dumps(m))
            print(f"wrote {Path(args.out) / 'trajectory.npz'} and "
                  f"{Path(args.out) / 'metrics.json'}", file=sys.stderr)
        elif args.command == "sweep":
            studies: Iterable[str] = (STUDIES if args.study == "all" else
                                      () if args.study == "examples" else (args.study,))
            for st in studies:
                cases = args.cases
                if cases:
                    for c in cases:
                        if args.study != "all":
                            case_by_name(st, c)
                path = sweep(st, Path(args.out), seeds=args.seeds, jobs=args.jobs,
                             widths=args.widths, cases=cases, max_steps=args.max_steps,
                             window=args.stuck_window, count=args.count,
                             sensing=args.sensing, progress=not args.quiet)
                print(f"wrote {path}", file=sys.stderr)
            if args.study in ("all", "examples"):
                for d in run_examples(Path(args.out), sec6_world=args.sec6_world,
                                      progress=not args.quiet):
                    print(f"wrote {d}", file=sys.stderr)
        elif args.command == "plot":
            if args.sweep and (args.steps or args.window):
                raise ValueError("--steps and --window go with --run, not --sweep")
            if args.window and not (args.window[0] < args.window[1]
                                    and args.window[2] < args.window[3]):
                raise ValueError(f"--window needs XMIN < XMAX and YMIN < YMAX, got "
                                 f"{args.window}")
            files = (plot_sweep_dir(Path(args.sweep), Path(args.out)) if args.sweep
                     else plot_run_dir(Path(args.run), Path(args.out), steps=args.steps,
                                       window=args.window))
            for f in files:
                print(f"wrote {f}", file=sys.stderr)
        elif args.command == "world":
            from lf_sim.model.world import dump_world
            case = case_by_name(args.study, args.case) if args.case else STUDIES[args.study][0]
            dump_world(case_world(case, args.width, args.seed, count=args.count,
                                  sensing=args.sensing), Path(args.out))
            print(f"wrote {args.out}", file=sys.stderr)
    except WorldError as e:
        print(f"experiment: {e}", file=sys.stderr)
        return 2
    except (ValueError, FileNotFoundError) as e:
        print(f"experiment: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
