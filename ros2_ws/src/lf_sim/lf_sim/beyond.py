"""Paper vs extended method: the comparison tables, targets and figures of docs/BEYOND.md.

Pure functions of sweep CSV rows (`lf_sim.sweep.read_rows`); `lf_sim.figures.plot_sweep_dir`
writes ``beyond.md``, ``<study>_methods.png`` and, for regroup sweeps (``--free-path``),
``regroup.png`` whenever a sweep holds rows of another method than ``paper``. Every number is
computed here from the rows: nothing is typed in by hand.
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from lf_sim.report import Rows, rates, totals

__all__ = ["split", "comparison", "methods_table", "plot_methods", "regroup_summary",
           "plot_regroup", "beyond_report", "write_all", "paper_rows"]

#: The issue's targets (docs/BEYOND.md): success at every width >= this in Figs. 8-9 ...
TARGET_WIDTH = 0.35
#: ... of at least this rate [%] ...
TARGET_RATE = 90.0
#: ... and never more than this many runs (of 30) worse than the paper at any width.
TARGET_SLACK = 1


def split(rows: Rows) -> dict[tuple[str, str, str], list[Mapping[str, str]]]:
    """(method label, sensing mode, free path) -> rows."""
    out: dict[tuple[str, str, str], list[Mapping[str, str]]] = {}
    for r in rows:
        key = (r.get("method") or "paper", r.get("sensing") or "points",
               r.get("free_path") or "0")
        out.setdefault(key, []).append(r)
    return out


def _successes(rows: Rows) -> dict[tuple[str, float], tuple[int, int]]:
    """(case, width) -> (successes, runs)."""
    out = {}
    for case, by_w in rates(rows).items():
        for w, (_, k, n) in by_w.items():
            out[(case, w)] = (k, n)
    return out


def comparison(study: str, paper: Rows, other: Rows, labels: Mapping[str, str],
               method: str, mode: str) -> list[str]:
    """Markdown: per case and width, paper vs ``method`` successes, and the targets."""
    a, b = _successes(paper), _successes(other)
    keys = sorted(set(a) & set(b), key=lambda k: (list(labels).index(k[0])
                                                  if k[0] in labels else 99, k[1]))
    widths = sorted({w for _, w in keys})
    cases = list(dict.fromkeys(c for c, _ in keys))
    lines = [f"### {study}, sensing `{mode}`: paper vs `{method}` (successes / runs)", "",
             "| case | " + " | ".join(f"{w:.2f}" for w in widths) + " |",
             "|" + "---|" * (len(widths) + 1)]
    worse, below, narrow = [], [], {}
    for c in cases:
        cells = []
        for w in widths:
            if (c, w) not in a or (c, w) not in b:
                cells.append("-")
                continue
            (ka, na), (kb, nb) = a[(c, w)], b[(c, w)]
            cells.append(f"{ka}/{na} → **{kb}/{nb}**")
            if (ka / na - kb / nb) * max(na, nb) > TARGET_SLACK + 1e-9:
                worse.append(f"{labels.get(c, c)} at {w:.2f}: {ka} → {kb}")
            if study != "fig7" and w >= TARGET_WIDTH - 1e-9 and 100.0 * kb / nb < TARGET_RATE:
                below.append(f"{labels.get(c, c)} at {w:.2f}: {100.0 * kb / nb:.0f} %")
            if 2 * kb >= nb:
                narrow[c] = min(narrow.get(c, w), w)
        lines.append(f"| {labels.get(c, c)} | " + " | ".join(cells) + " |")
    lines += [""]
    if study != "fig7":
        lines.append(f"- target ≥ {TARGET_RATE:.0f} % at every width ≥ {TARGET_WIDTH:.2f} m: "
                     + ("**met**" if not below else "**not met**: " + "; ".join(below)))
    lines.append(f"- target never more than {TARGET_SLACK} run worse than the paper: "
                 + ("**met**" if not worse else "**not met**: " + "; ".join(worse)))
    lines.append("- narrowest width with ≥ 50 % success: " + "; ".join(
        f"{labels.get(c, c)} {narrow[c]:.2f} m" if c in narrow else f"{labels.get(c, c)} none"
        for c in cases))
    t = totals(other)
    v = t["violations"]
    lines += [f"- `{method}`: violations d_c {v['v_d_c']}, d_o {v['v_d_o']} (in "
              f"{t['runs_with']['v_d_o']} runs), d_n {v['v_d_n']}, LOS {v['v_los']}; "
              f"min Fiedler {t['min']['min_fiedler']:.4g}, min obstacle distance "
              f"{t['min']['min_obstacle_distance']:.7g} m", ""]
    return lines


def methods_table(study: str, rows: Rows, labels: Mapping[str, str]) -> list[str]:
    """Markdown: one row per method label, one column per (case, width, mode) where a method
    other than the paper's ran; cells successes / runs, "-" where a method did not run
    (ablations side by side; only with at least three methods)."""
    by = split(rows)
    keys = [k for k in by if k[2] == "0"]
    per: dict[tuple[str, str], dict] = {}
    for (method, mode, _) in keys:
        per[(method, mode)] = _successes(by[(method, mode, "0")])
    cols = {(c, w, mode) for (method, mode), succ in per.items() if method != "paper"
            for c, w in succ}                 # where another method ran
    if not cols or len({m for m, _ in per}) < 3:
        return []
    cols_sorted = sorted(cols, key=lambda k: (k[2] != "points", k[2], k[0], k[1]))
    out = [f"### {study}: every method side by side (successes / runs)", "",
           "| method | " + " | ".join(f"{labels.get(c, c)}, {w:.2f}, {m}"
                                      for c, w, m in cols_sorted) + " |",
           "|" + "---|" * (len(cols_sorted) + 1)]
    for method in sorted({m for m, _ in per}, key=lambda m: (m != "paper", m)):
        cells = []
        for c, w, m in cols_sorted:
            k, n = per.get((method, m), {}).get((c, w), (None, None))
            cells.append("-" if k is None else f"{k}/{n}")
        out.append(f"| `{method}` | " + " | ".join(cells) + " |")
    return out + [""]


def plot_methods(study: str, by_key: Mapping[tuple[str, str, str], Rows],
                 labels: Mapping[str, str], out: Path, title: str) -> Path:
    """Success rate vs 2 eta: one panel per sensing mode, one colour per case, the paper
    dashed and each other method solid."""
    from lf_sim import plots
    plt = plots.plt
    modes = sorted({m for (_, m, f) in by_key if f == "0"}, key=lambda m: m != "points")
    fig, axes = plt.subplots(1, len(modes), figsize=(6.0 * len(modes), 4.2), squeeze=False)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, mode in zip(axes[0], modes):
        methods = sorted({m for (m, md, f) in by_key if md == mode and f == "0"},
                         key=lambda m: (m != "paper", m))
        for mi, method in enumerate(methods):
            curves = plots.success_rates(by_key[(method, mode, "0")])
            for ci, (case, (w, rate, n)) in enumerate(curves.items()):
                style = "--" if method == "paper" else "-"
                marker = "o^sDvx"[mi % 6]
                ax.plot(w, rate, style, marker=marker, color=colours[ci % len(colours)],
                        label=f"{labels.get(case, case)}, {method}", markersize=4)
        ax.set_xlabel(r"passage width $2\eta$ [m]")
        ax.set_ylabel("cases without deadlock [%]")
        ax.set_ylim(-3, 103)
        ax.grid(True, alpha=0.3)
        ax.set_title(f"{title} ({mode})", fontsize=10)
        ax.legend(loc="lower right", fontsize=7, framealpha=0.9)
    return plots.save_figure(fig, out)


def regroup_summary(rows: Rows) -> dict[tuple[str, str, str], dict]:
    """(study, case, method) -> runs, successes, regrouped, median / quartiles of
    regroup_steps (over the runs that regrouped) and the median with a run that did not
    regroup counted as never (inf)."""
    out: dict[tuple[str, str, str], dict] = {}
    for r in rows:
        key = (r["study"], r["case"], r.get("method") or "paper")
        e = out.setdefault(key, {"runs": 0, "successes": 0, "steps": []})
        e["runs"] += 1
        e["successes"] += r["outcome"] == "success"
        e["steps"].append(float(r["regroup_steps"]) if r.get("regroup_steps") not in
                          (None, "") else np.inf)
    for e in out.values():
        s = np.array(e["steps"])
        fin = s[np.isfinite(s)]
        e["regrouped"] = int(fin.size)
        e["median_all"] = float(np.median(s))
        e["median"] = float(np.median(fin)) if fin.size else None
        e["q1"], e["q3"] = ((float(np.percentile(fin, 25)), float(np.percentile(fin, 75)))
                            if fin.size else (None, None))
    return out


def plot_regroup(rows: Rows, out: Path) -> Path:
    """Box plot of regroup_steps per (study, case) and method (runs that regrouped): one
    horizontal box per pair, the method's label beside it, the paper first in each group."""
    from lf_sim import plots
    plt = plots.plt
    summ = regroup_summary(rows)
    groups = sorted({(s, c) for s, c, _ in summ})
    methods = sorted({m for _, _, m in summ}, key=lambda m: (m != "paper", m))
    pos, data, names = [], [], []
    for gi, g in enumerate(groups):
        for mi, m in enumerate(methods):
            e = summ.get((*g, m))
            if not e:
                continue
            pos.append(-(gi * (len(methods) + 1) + mi))         # top to bottom
            fin = [v for v in e["steps"] if np.isfinite(v)]
            data.append(fin or [np.nan])
            names.append(f"{g[0]} {g[1]}, {m} ({e['regrouped']}/{e['runs']})")
    longest = max((len(n) for n in names), default=10)
    fig, ax = plt.subplots(figsize=(6.0 + 0.07 * longest, 1.0 + 0.32 * len(pos)))
    ax.boxplot(data, positions=pos, widths=0.7, vert=False)
    ax.set_yticks(pos, names, fontsize=7)
    ax.set_xlabel("regroup time [steps] (runs that regrouped; in brackets: regrouped / runs)")
    ax.grid(True, axis="x", alpha=0.3)
    ax.set_title("regrouping after the obstacle area", fontsize=10)
    fig.tight_layout()
    return plots.save_figure(fig, out)


def beyond_report(rows_by_study: Mapping[str, Rows],
                  labels_by_study: Mapping[str, Mapping[str, str]]) -> str:
    """Markdown of every comparison of another method with the paper in the sweeps, and of
    the regroup sweeps."""
    out = ["# Paper vs extended method (generated by `experiment plot --sweep`)", "",
           "Every number is computed from the sweep CSVs (`lf_sim.beyond`). Each cell: the "
           "paper's successes → the method's, same worlds and seeds.", ""]
    regroup: list[Mapping[str, str]] = []
    for study, rows in rows_by_study.items():
        by_key = split(rows)
        labels = labels_by_study.get(study, {})
        out += methods_table(study, rows, labels)
        for (method, mode, free), mrows in sorted(by_key.items()):
            if free != "0":
                regroup += mrows
                continue
            if method == "paper" or ("paper", mode, "0") not in by_key:
                continue
            out += comparison(study, by_key[("paper", mode, "0")], mrows, labels, method, mode)
    if regroup:
        out += ["## Regrouping", "",
                "| study | case | method | runs | successes | regrouped | median regroup "
                "[steps] (quartiles) | median, not regrouped = never |", "|---|---|---|---|---|"
                "---|---|---|"]
        for (study, case, method), e in sorted(regroup_summary(regroup).items()):
            med = ("-" if e["median"] is None else
                   f"{e['median']:.0f} ({e['q1']:.0f}-{e['q3']:.0f})")
            out.append(f"| {study} | {case} | {method} | {e['runs']} | {e['successes']} | "
                       f"{e['regrouped']} | {med} | {e['median_all']:.0f} |")
        out.append("")
        summ = regroup_summary(regroup)
        for (study, case, method), e in sorted(summ.items()):
            ref = summ.get((study, case, "paper"))
            if method == "paper" or ref is None:
                continue
            ratio = e["median_all"] / ref["median_all"] if ref["median_all"] > 0 else np.inf
            out.append(f"- {study} {case}, `{method}`: median regroup time {ratio:.2f} x the "
                       f"paper's (target <= 0.5: **{'met' if ratio <= 0.5 else 'not met'}**); "
                       f"successes {e['successes']}/{e['runs']} vs the paper's "
                       f"{ref['successes']}/{ref['runs']}")
        out.append("")
    return "\n".join(out) + "\n"


def write_all(raw: Mapping[str, Rows], labels_by_study: Mapping[str, Mapping[str, str]],
              titles: Mapping[str, str], out: Path) -> list[Path]:
    """``beyond.md``, ``<study>_methods.png`` and ``regroup.png`` when the sweeps hold
    another method than the paper's or regroup runs; nothing otherwise."""
    written: list[Path] = []
    regroup: list[Mapping[str, str]] = []
    any_other = False
    for study, rows in raw.items():
        by_key = split(rows)
        regroup += [r for (m, md, f), rs in by_key.items() if f != "0" for r in rs]
        if any(m != "paper" and f == "0" for (m, md, f) in by_key):
            any_other = True
            written.append(plot_methods(study, by_key, labels_by_study.get(study, {}),
                                        out / f"{study}_methods.png", titles.get(study, study)))
    if regroup:
        written.append(plot_regroup(regroup, out / "regroup.png"))
    if any_other or regroup:
        md = out / "beyond.md"
        md.write_text(beyond_report(raw, labels_by_study))
        written.append(md)
    return written


def paper_rows(rows: Sequence[Mapping[str, str]]) -> list[Mapping[str, str]]:
    """The rows of the paper's method on the paper's worlds (no free path)."""
    return [r for r in rows if (r.get("method") or "paper") == "paper"
            and (r.get("free_path") or "0") == "0"]
