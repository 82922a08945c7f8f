"""The sweep engine: one study on a pool into a resumable CSV; single and example runs.

Every run is `lf_sim.model.batch.simulate` of a world from `lf_sim.studies`; a sweep appends one
CSV row (`lf_sim.studies.CSV_FIELDS`) per finished run and resumes where it stopped. The pool is
a local process pool or a dask.distributed cluster (`lf_sim.backends`); the rows are the same
either way. The CLI is `lf_sim.experiment`.
"""

from __future__ import annotations

import csv
import json
import signal
import sys
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from lf_nav.errors import InputError
from lf_sim.backends import check_backend, open_pool
from lf_sim.studies import (CSV_FIELDS, EXAMPLES, FIG_WIDTHS, STUDIES, Case, case_world,
                            check_method, check_sensing, example_world, run_id)

#: A sweep task: case, width, seed, max_steps, stuck window, robots, sensing, method, free path.
Task = tuple[Case, float, int, "int | None", "int | None", int, str, str, float]

def _sweep_task(task: Task) -> dict[str, Any]:
    """Worker: build the world, simulate without recording, return the CSV row."""
    from lf_sim.model.batch import simulate
    from lf_sim.model.stuck import StuckRule
    from lf_sim.model.world import world_from_mapping
    case, width, seed, max_steps, window, count, sensing, method, free = task
    t0 = time.perf_counter()
    rid = run_id(case, width, seed, sensing, method, free)
    world = world_from_mapping(case_world(case, width, seed, count=count, max_steps=max_steps,
                                          sensing=sensing, method=method, free_path=free),
                               source=rid)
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
        "method": method, "free_path": f"{free:g}",
        **{k: "" if m[k] is None else m[k] for k in ("clear_step", "regroup_steps")},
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
    for r in rows:  # CSVs written before the sensing / method columns: points, paper
        r["sensing"] = r.get("sensing") or "points"
        r["method"] = r.get("method") or "paper"
        r["free_path"] = r.get("free_path") or "0"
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
        raise InputError(f"{csv_path}: unknown columns {sorted(unknown)}; not a sweep CSV of "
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
          sensing: str = "points", methods: Sequence[str] = ("paper",),
          free_path: float = 0.0, progress: bool = True, backend: str = "local",
          scheduler: str | None = None) -> Path:
    """Run one study into ``out/<study>.csv``, skipping runs already there (resume).

    Each finished run is appended as one CSV line and flushed; on Ctrl-C the workers are
    stopped (dask: the unfinished tasks cancelled) and the file holds exactly the finished runs.
    Both sensing modes can share a CSV (the ``sensing`` column tells them apart), and so can both
    methods (``method``). ``backend`` is ``local`` (a pool of ``jobs`` processes) or ``dask``
    (the scheduler at ``scheduler``, else a LocalCluster of ``jobs`` workers;
    `lf_sim.backends.open_pool`).
    """
    from tqdm import tqdm

    check_backend(backend, scheduler)
    check_sensing(sensing)
    for method in methods:
        check_method(method)
    if not free_path >= 0:
        raise InputError(f"free path must be >= 0 m, got {free_path}")
    csv_path = out / f"{study}.csv"
    _upgrade_header(csv_path)
    done = {r["run_id"] for r in read_rows(csv_path)}
    selected = [c for c in STUDIES[study] if cases is None or c.name in cases]
    tasks = [(c, float(w), s, max_steps, window, count, sensing, m, float(free_path))
             for m in methods for c in selected for w in widths for s in range(seeds)
             if run_id(c, float(w), s, sensing, m, free_path) not in done]
    new_file = not csv_path.exists() or csv_path.stat().st_size == 0
    total = len(methods) * len(selected) * len(widths) * seeds
    if not tasks:
        if new_file:
            out.mkdir(parents=True, exist_ok=True)
            _write_header(csv_path)
        tqdm(total=total, initial=total, desc=study, unit="run", disable=not progress,
             dynamic_ncols=True).close()
        return csv_path
    if backend == "local" and sys.platform.startswith("linux") and jobs > 1:
        _warm_kernels(tasks[0])        # compiled once here, inherited by every worker
    # Before the CSV is touched: a scheduler that does not answer is refused with nothing written.
    pool = open_pool(backend, jobs, scheduler, initializer=_worker_init)
    old_int = signal.signal(signal.SIGINT, _interrupt)  # also when started with SIGINT ignored
    old_term = signal.signal(signal.SIGTERM, _interrupt)
    bar = tqdm(total=total, initial=total - len(tasks), desc=study, unit="run",
               disable=not progress, dynamic_ncols=True)
    try:
        out.mkdir(parents=True, exist_ok=True)
        with open(csv_path, "a", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=CSV_FIELDS)
            if new_file:
                writer.writeheader()
                f.flush()
            for row in pool.imap_unordered(_sweep_task, tasks, chunksize=1):
                writer.writerow(row)
                f.flush()
                bar.update(1)
                bar.set_postfix_str(f"last {row['case']} w={row['width']} {row['outcome']}")
        pool.close()
    except BaseException as e:
        # any failure (Ctrl-C, an unwritable CSV, a worker's error) stops the workers first;
        # join() after neither close() nor terminate() would hide ``e`` behind "Pool is
        # still running"
        pool.terminate()
        bar.close()
        if isinstance(e, KeyboardInterrupt):
            print(f"\ninterrupted: {csv_path} holds every finished run; run the same command "
                  "again to resume", file=sys.stderr)
        raise
    finally:
        pool.join()
        bar.close()
        signal.signal(signal.SIGINT, old_int)
        signal.signal(signal.SIGTERM, old_term)
    return csv_path


def _write_header(csv_path: Path) -> None:
    with open(csv_path, "w", newline="") as f:
        csv.DictWriter(f, fieldnames=CSV_FIELDS).writeheader()


def _interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def _warm_kernels(task: Task) -> None:
    """Two steps of the first task's run in this process, so that forked workers inherit the
    loaded (or, on a cold cache, freshly compiled) kernels instead of each compiling them."""
    from lf_sim.model.batch import simulate
    from lf_sim.model.world import world_from_mapping
    case, width, seed, _, _, count, sensing, method, free = task
    simulate(world_from_mapping(case_world(case, width, seed, count=count, sensing=sensing,
                                           method=method, free_path=free)),
             deactivation=case.deactivation, record=False, max_steps=2)


def _worker_init() -> None:
    """Workers leave Ctrl-C and SIGTERM to the parent, which terminates them cleanly."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


# ---------------------------------------------------------------------------- run


def run(world_path: str, out: Path, *, seed: int | None = None, deactivation: bool = True,
        max_steps: int | None = None, method: str | None = None,
        progress: bool = True) -> dict[str, Any]:
    """Simulate one world; write ``trajectory.npz`` and ``metrics.json`` into ``out``.
    ``method`` overrides the world's ``method`` key (paper | extended)."""
    from tqdm import tqdm

    from lf_sim.model.batch import simulate
    from lf_sim.model.world import load_world

    world = load_world(world_path)
    if seed is not None:
        world = world.with_seed(seed)
    if method is not None:
        check_method(method)
        world = world.with_method(method)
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
    metrics = {**res.metrics, "method": world.method}
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")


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
        world = example_world(name, sec6_world)
        bar = tqdm(total=world.max_steps, desc=f"example {name}", unit="step",
                   disable=not progress, dynamic_ncols=True, mininterval=0.5)
        res = simulate(world, record=True, on_step=lambda k, x: bar.update(1))
        bar.close()
        run_dir.mkdir(parents=True, exist_ok=True)
        save_run(run_dir, world, res, True)
    return dirs
