"""Figures and summaries of the batch experiments: Figs. 7-9 of a sweep, Figs. 10, 12-14 of a run.

Reads what `lf_sim.sweep` writes (``<study>.csv``, ``runs/<name>/``); plots with `lf_sim.plots`,
the paper-vs-ours report with `lf_sim.report` (rows of the paper's method), the paper vs
extended comparison with `lf_sim.beyond`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Sequence

import numpy as np

from lf_nav.errors import InputError
from lf_sim.studies import EXAMPLES, SENSING_MODES, STUDIES, TITLES
from lf_sim.sweep import read_rows

def plot_sweep_dir(sweep_dir: Path, out: Path) -> list[Path]:
    """Figs. 7-9 from every ``<study>.csv`` in ``sweep_dir``, plus ``summary.md`` (tables) and
    ``report.md`` (the paper's claims beside ours, `lf_sim.report`)."""
    from lf_sim import plots
    from lf_sim.report import sweep_report

    _no_sweep = InputError(f"no sweep CSV (fig7.csv, fig8.csv, fig9.csv) and no example runs "
                           f"(runs/{{{','.join(EXAMPLES)}}}) in {sweep_dir}")
    if not any((sweep_dir / f"{st}.csv").is_file() for st in STUDIES) and \
            not any((sweep_dir / "runs" / n / "trajectory.npz").is_file() for n in EXAMPLES):
        raise _no_sweep
    out.mkdir(parents=True, exist_ok=True)
    written = []
    summary = []
    raw: dict[str, list[dict[str, str]]] = {}
    from lf_sim import beyond
    every: dict[str, list[dict[str, str]]] = {}
    for study in STUDIES:
        csv_path = sweep_dir / f"{study}.csv"
        every[study] = read_rows(csv_path)
        rows = beyond.paper_rows(every[study])      # the reproduction: the paper's method
        if not rows:
            continue
        raw[study] = rows
        rows, labels = _curves(study, rows)
        png = out / f"{study}.png"
        plots.plot_success_rates(rows, png, title=TITLES[study], labels=labels)
        written.append(png)
        summary.append(summarize(study, rows, labels))
    examples = {}
    for name in EXAMPLES:
        run_dir = sweep_dir / "runs" / name
        if (run_dir / "trajectory.npz").exists():
            written += plot_run_dir(run_dir, out / name)
            examples[name] = json.loads((run_dir / "metrics.json").read_text())
    others = beyond.write_all({k: v for k, v in every.items() if v},
                              {st: {c.name: c.label for c in STUDIES[st]} for st in every},
                              TITLES, out)
    if not written and not others:
        raise _no_sweep
    if written:                 # the paper's reproduction (rows of the paper's method)
        md = out / "summary.md"
        md.write_text("\n\n".join(summary) + "\n" if summary else "no sweep CSV\n")
        report = out / "report.md"
        report.write_text(sweep_report(raw, {st: {c.name: c.label for c in STUDIES[st]}
                                             for st in raw}, examples=examples))
        written += [md, report]
    return written + others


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
            raise InputError(f"--steps: {bad} outside the run's steps 0..{len(x) - 1}")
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
