"""The reproduction report: the paper's Sec. V claims beside a sweep's measured results.

``experiment plot --sweep DIR --out OUT`` writes it as ``OUT/report.md``, next to the Fig. 7-9
curves. Every figure in it is computed from the sweep CSV rows; the paper's side is quoted from
Sec. V of Sakai, Fukushima, Matsuno (the figures' curves are not given as numbers in the text,
so the paper's side is qualitative). Each claim gets a verdict computed from the rows, with the
rule written beside it, so a reader can check how "holds" was decided.
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

from lf_nav.core.params import PRESETS
from lf_sim.plots import success_rates

__all__ = ["sweep_report", "rates", "totals", "PAPER_FIEDLER_MIN"]

PAPER_FIEDLER_MIN = 9.8e-2
"""Sec. V: "The minimum Fiedler value of G_sigma in all the cases was 9.8 x 10^-2"."""

_SIM = PRESETS["simulation"]
_TOL = 1e-9  # [m] round-off allowed by the metrics (lf_sim.model.metrics)

Rows = Sequence[Mapping[str, str]]


def rates(rows: Rows) -> dict[str, dict[float, tuple[float, int, int]]]:
    """case -> width [m] -> (success %, successes, runs), from sweep CSV rows."""
    out = {}
    for case, (w, rate, n) in success_rates(rows).items():
        out[case] = {float(a): (float(r), int(round(r * k / 100.0)), int(k))
                     for a, r, k in zip(w, rate, n)}
    return out


def _cell(entry: tuple[float, int, int] | None) -> str:
    return "-" if entry is None else f"{entry[0]:.0f} % ({entry[1]}/{entry[2]})"


def _rate_table(rows: Rows, labels: Mapping[str, str]) -> list[str]:
    by_case = rates(rows)
    widths = sorted({w for r in by_case.values() for w in r})
    cases = [c for c in labels if c in by_case] + [c for c in by_case if c not in labels]
    lines = ["| 2η [m] | " + " | ".join(labels.get(c, c) for c in cases) + " |",
             "|---|" + "---|" * len(cases)]
    for w in widths:
        lines.append(f"| {w:.2f} | " + " | ".join(_cell(by_case[c].get(w)) for c in cases)
                     + " |")
    return lines


def _mean_rate(rates: Mapping[float, tuple[float, int, int]],
               pred=lambda w: True) -> float | None:
    sel = [(v[1], v[2]) for w, v in rates.items() if pred(w)]
    if not sel:
        return None
    return 100.0 * sum(s for s, _ in sel) / sum(n for _, n in sel)


def _pct(v: float | None) -> str:
    return "not run" if v is None else f"{v:.0f} %"


def _verdict(ok: bool | None) -> str:
    return "not run" if ok is None else ("holds" if ok else "**does not hold**")


_MINIMA = ("min_fiedler", "min_robot_distance", "min_obstacle_distance", "min_los_clearance")
_VIOLATIONS = ("v_d_c", "v_d_o", "v_d_n", "v_los")


def totals(rows: Rows) -> dict:
    """Over sweep CSV rows: ``min`` (each metric of ``_MINIMA`` -> its smallest value, None
    when no row has one), ``violations`` (column -> summed counts: steps with the violation,
    per pair or robot), ``runs_with`` (column -> runs with any), ``steps`` (list), ``cpu_s``
    (summed worker time [s]), ``stops`` (stop reason -> runs; ``unrecorded`` for rows of
    older CSVs), ``along_step`` (every row counted along the steps)."""
    mins = {}
    for k in _MINIMA:
        vals = [float(r[k]) for r in rows if r.get(k)]
        mins[k] = min(vals) if vals else None
    stops: dict[str, int] = {}
    for r in rows:
        key = r.get("stop") or ("success" if r.get("outcome") == "success" else "unrecorded")
        stops[key] = stops.get(key, 0) + 1
    return {"min": mins,
            "violations": {k: sum(int(r[k] or 0) for r in rows) for k in _VIOLATIONS},
            "runs_with": {k: sum(int(r[k] or 0) > 0 for r in rows) for k in _VIOLATIONS},
            "steps": [int(r["steps"]) for r in rows],
            "cpu_s": sum(float(r["wall_s"]) for r in rows),
            "stops": stops,
            "along_step": bool(rows) and all(r.get("checks") == "along_step" for r in rows)}


def _safety_claims(rows: Rows) -> list[str]:
    """Connectivity, collision, obstacle, d_n / LOS of kept links, over the given rows."""
    t = totals(rows)
    f, dist, obst, los = (t["min"][k] for k in _MINIMA)
    v, runs_with = t["violations"], t["runs_with"]
    lines = []
    if f is not None:
        lines.append(f"| min Fiedler value of G_σ over all cases: 9.8 × 10⁻² (> 0: connected) "
                     f"| {f:.4g} ({len(rows)} runs) | {_verdict(f > 0)}: connected in every "
                     f"run; {abs(f - PAPER_FIEDLER_MIN) / PAPER_FIEDLER_MIN * 100:.1f} % from "
                     "the paper's minimum |")
    if dist is not None:
        lines.append(f"| no inter-robot collision; min distance \"almost the same as\" "
                     f"d_c = {_SIM.d_c:g} m | min {dist:.8g} m; d_c violations "
                     f"{v['v_d_c']} | {_verdict(v['v_d_c'] == 0)} |")
    if obst is not None:
        m = obst
        deficit = _SIM.d_o - m
        extra = (f"; below d_o by at most {deficit:.2g} m in {runs_with['v_d_o']} runs "
                 "(point-sampled obstacles, see docs/CONTROL_LAW.md)" if v["v_d_o"] else "")
        lines.append(f"| obstacle avoidance; min distance \"almost the same as\" d_o = "
                     f"{_SIM.d_o:g} m | min {m:.7g} m; d_o violations (steps) "
                     f"{v['v_d_o']}{extra} | {_verdict(v['v_d_o'] == 0)} |")
    lines.append(f"| kept links stay in E_n: length ≤ d_n = {_SIM.d_n:g} m, LOS clearance ≥ "
                 f"d_l = {_SIM.d_l:g} m (Theorem 2) | d_n violations {v['v_d_n']}, LOS "
                 f"violations {v['v_los']}"
                 + (f"; min LOS clearance {los:.6g} m" if los is not None else "")
                 + f" | {_verdict(v['v_d_n'] == 0 and v['v_los'] == 0)} |")
    return lines


def _worst(rates: Mapping[float, tuple[float, int, int]], pred) -> tuple[float, float] | None:
    """(width, rate %) of the lowest success rate among the widths that satisfy ``pred``."""
    sel = [(v[0], w) for w, v in rates.items() if pred(w)]
    if not sel:
        return None
    r, w = min(sel)
    return w, r


def _fig7_claims(by_case) -> list[str]:
    d, n = by_case.get("deact"), by_case.get("no_deact")
    lines = []
    if d:
        worst = _worst(d, lambda w: w <= 0.4 + 1e-9)
        lines.append(f"| with deactivation, all robots passed \"in most cases\" for "
                     f"0.21 ≤ 2η ≤ 0.4 (Sec. V, Fig. 7 solid line) | lowest rate at "
                     f"2η ≤ 0.4: "
                     + ("not run" if worst is None else f"{worst[1]:.0f} % at {worst[0]:.2f} m")
                     + f"; overall {_pct(_mean_rate(d))} | "
                     f"{_verdict(None if worst is None else worst[1] > 50)} (rule: > 50 % at "
                     "every width ≤ 0.4 m) |")
    if d and n:
        common = sorted(set(d) & set(n))
        better = [w for w in common if d[w][0] > n[w][0]]
        lines.append(f"| deactivation effective \"in contrast to the results without link "
                     f"deactivation\" (dashed line) | with {_pct(_mean_rate(d))}, without "
                     f"{_pct(_mean_rate(n))}; with > without at {len(better)} of {len(common)} "
                     f"widths | {_verdict(bool(common) and len(better) * 2 > len(common))} "
                     "(rule: higher at most widths) |")
    return lines


def _fig8_claims(by_case) -> list[str]:
    lines = []
    for deg, w_stuck, rule in ((30, lambda w: abs(w - 0.25) < 1e-9, "2η = 0.25"),
                               (90, lambda w: w <= 0.4 + 1e-9, "2η ≤ 0.4")):
        r10 = by_case.get(f"phi{deg}_l0-10")
        if r10:
            m = _mean_rate(r10, w_stuck)
            lines.append(f"| ℓ0 = 10 m, ϕ1 = {deg}°: robots \"got stuck in many cases\" at "
                         f"{rule} | success {_pct(m)} there | "
                         f"{_verdict(None if m is None else m <= 50)} (rule: stuck in at least "
                         "half of those runs) |")
    for deg in (30, 90):
        r1, r10 = by_case.get(f"phi{deg}_l0-1"), by_case.get(f"phi{deg}_l0-10")
        if r1 and r10:
            a, b = _mean_rate(r1), _mean_rate(r10)
            lines.append(f"| ϕ1 = {deg}°: \"the possibility of getting stuck is increased for "
                         f"ℓ0 = 1 m\" | success ℓ0 = 1: {_pct(a)}, ℓ0 = 10: {_pct(b)} | "
                         f"{_verdict(a <= b)} (rule: ℓ0 = 1 not better) |")
    lines += _wide_claim(by_case)
    return lines


def _wide_claim(by_case) -> list[str]:
    """"Most cases of 2η ≥ 0.5", judged per width and case (not pooled over widths)."""
    worst = {c: _worst(r, lambda w: w >= 0.5 - 1e-9) for c, r in by_case.items()}
    worst = {c: w for c, w in worst.items() if w is not None}
    if not worst:
        return []
    text = ", ".join(f"{c}: {r:.0f} % at {w:.2f} m" for c, (w, r) in worst.items())
    return [f"| \"robots can successfully go through paths in most cases of 2η ≥ 0.5\" | "
            f"lowest rate at 2η ≥ 0.5 per case: {text} | "
            f"{_verdict(all(r > 50 for _, r in worst.values()))} (rule: > 50 % at every width "
            "≥ 0.5 m in every case) |"]


def _fig9_claims(by_case) -> list[str]:
    m1, m2 = by_case.get("M1"), by_case.get("M2")
    if not (m1 and m2):
        return []
    a, b = _mean_rate(m1), _mean_rate(m2)
    return [f"| \"the rate of getting stuck is higher for M = 2\" | success M = 1: {_pct(a)}, "
            f"M = 2: {_pct(b)} | {_verdict(b <= a)} (rule: M = 2 not better overall) |"
            ] + _wide_claim(by_case)


_CLAIMS = {"fig7": _fig7_claims, "fig8": _fig8_claims, "fig9": _fig9_claims}
_HEADINGS = {
    "fig7": "Fig. 7: straight path (M = 0), ℓ0 = ℓs = 1 m",
    "fig8": "Fig. 8: one corner (M = 1), ϕ1 = π/6 and π/2, ℓ0 = 1 and 10 m, ℓ1 = 1.5 m",
    "fig9": "Fig. 9: M = 1 (ϕ1 = π/2) and M = 2 (ϕ = (π/2, −π/2)), ℓ1 = ℓ2 = 1.5 m",
}


def _split_modes(rows: Rows) -> dict[str, list[Mapping[str, str]]]:
    modes: dict[str, list[Mapping[str, str]]] = {}
    for r in rows:
        modes.setdefault(r.get("sensing") or "points", []).append(r)
    return modes


def _example_lines(name: str, m: Mapping) -> list[str]:
    """Sec. VI / Fig. 10 example: Figs. 12-14 claims against one run's metrics.json."""
    p = PRESETS["experiment" if name == "sec6" else "simulation"]
    v = m.get("violations", {})
    fied = m.get("min_fiedler")
    title = {"sec6": "Sec. VI world (worlds/sec6_l_corridor.yaml), batch simulator",
             "fig10": "Fig. 10 example: M = 2, 2η = 0.6 m, seed 0"}.get(name, name)
    # the Sec. VI experiment shows its curves in Figs. 12-14; Sec. V states them in its text
    fig = ({"f": " (Fig. 12)", "c": " (Fig. 13)", "o": " (Fig. 14)"} if name == "sec6" else
           {"f": " (Sec. V text)", "c": " (Sec. V text)", "o": " (Sec. V text)"})

    def num(key: str, fmt: str = ".6g") -> str:
        return "-" if m.get(key) is None else format(float(m[key]), fmt)

    return [f"## {title}", "",
            f"Outcome **{m.get('outcome')}** in {m.get('steps')} steps"
            + (f" (stop: {m['stop']})" if m.get("stop") else "")
            + (", violations counted along every step" if m.get("along_step") else "")
            + "; figures in "
            f"`{name}/snapshots.png` and `{name}/time_series.png`.", "",
            "| claim of the paper | ours | verdict |", "|---|---|---|",
            f"| Fiedler value of G_σ always positive{fig['f']} | min {num('min_fiedler', '.4g')} "
            f"| {_verdict(None if fied is None else fied > 0)} |",
            f"| inter-robot distance never below d_c = {p.d_c:g} m{fig['c']} | min "
            f"{num('min_robot_distance')} m, {v.get('d_c', 0)} violations | "
            f"{_verdict(v.get('d_c', 0) == 0)} |",
            f"| distance to obstacles never below d_o = {p.d_o:g} m{fig['o']} | min "
            f"{num('min_obstacle_distance')} m, {v.get('d_o', 0)} violations | "
            f"{_verdict(v.get('d_o', 0) == 0)} |",
            f"| kept links within d_n = {p.d_n:g} m with LOS clearance d_l = {p.d_l:g} m | "
            f"{v.get('d_n', 0)} / {v.get('los', 0)} violations, min clearance "
            f"{num('min_los_clearance')} m | "
            f"{_verdict(v.get('d_n', 0) == 0 and v.get('los', 0) == 0)} |", ""]


def sweep_report(rows_by_study: Mapping[str, Rows],
                 labels_by_study: Mapping[str, Mapping[str, str]], *,
                 examples: Mapping[str, Mapping] | None = None) -> str:
    """Markdown report of the studies present in ``rows_by_study`` (raw CSV rows, any modes).

    ``labels_by_study`` maps each study's case names to the curve labels; ``examples`` maps an
    example run's name (``fig10``, ``sec6``) to its metrics.json content.
    """
    out = ["# Reproduction report: Sec. V of the paper vs this sweep", "",
           "Generated by `experiment plot --sweep`; every number below is computed from the "
           "sweep CSVs. The paper gives its Figs. 7-9 as curves only, so its side is quoted.",
           "Verdicts use the rule written beside them. `points`: 360 rays sample O_i; "
           "`circles`: the Appendix D obstacle model.", ""]
    for study, rows in rows_by_study.items():
        if not rows:
            continue
        labels = labels_by_study.get(study, {})
        out += [f"## {_HEADINGS.get(study, study)}", ""]
        for mode, mrows in _split_modes(rows).items():
            seeds = sorted({int(r["seed"]) for r in mrows})
            t = totals(mrows)
            cpu, steps = t["cpu_s"], t["steps"]
            out += [f"### {study}, sensing `{mode}`: {len(mrows)} runs",
                    "",
                    f"Seeds {seeds[0]}..{seeds[-1]} ({len(seeds)} per width and case); steps per "
                    f"run: mean {np.mean(steps):.0f}, max {max(steps)}; worker time "
                    f"{cpu:.0f} s ({cpu / len(mrows):.1f} s per run). Runs ended by: "
                    + ", ".join(f"{k} {v}" for k, v in sorted(t["stops"].items()))
                    + " (`no_progress`: the stuck rule, `budget`: max_steps). Violations "
                    + ("counted along every step x(k) → x(k+1)." if t["along_step"] else
                       "counted at the sampled x(k) only (rows of an older CSV)."), "",
                    "Rate of runs in which every robot passed the obstacle area (success), "
                    "successes / runs:", ""]
            out += _rate_table(mrows, labels)
            out += ["", "| claim of the paper (Sec. V) | ours | verdict |", "|---|---|---|"]
            out += _CLAIMS.get(study, lambda r: [])(rates(mrows))
            out += _safety_claims(mrows)
            out.append("")
    for name, metrics in (examples or {}).items():
        out += _example_lines(name, metrics)
    return "\n".join(out) + "\n"
