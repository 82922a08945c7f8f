"""The reproduction report (lf_sim.report) on hand-made sweep rows: tables and verdicts."""

from __future__ import annotations

import pytest

from lf_sim.report import sweep_report


def row(case, width, seed, outcome, *, sensing="points", fiedler=0.2, dist=0.35, obst=0.12,
        los=0.08, v_d_o=0, v_d_c=0, v_d_n=0, v_los=0, stop=None, checks="along_step"):
    return {"case": case, "width": f"{width:.3f}", "seed": str(seed), "outcome": outcome,
            "stop": stop or ("success" if outcome == "success" else "no_progress"),
            "checks": checks,
            "steps": "100", "wall_s": "1.5", "sensing": sensing,
            "min_fiedler": repr(fiedler), "min_robot_distance": repr(dist),
            "min_obstacle_distance": repr(obst), "min_los_clearance": repr(los),
            "v_d_c": str(v_d_c), "v_d_o": str(v_d_o), "v_d_n": str(v_d_n), "v_los": str(v_los)}


LABELS = {"fig7": {"deact": "with", "no_deact": "without"},
          "fig9": {"M1": "M = 1", "M2": "M = 2"}}


def test_fig7_rates_and_verdicts():
    rows = [row("deact", 0.3, s, "success") for s in range(3)]
    rows += [row("deact", 0.6, 0, "stuck", fiedler=0.0979), row("deact", 0.6, 1, "success")]
    rows += [row("no_deact", 0.3, s, "stuck") for s in range(3)]
    text = sweep_report({"fig7": rows}, LABELS)
    assert "| 0.30 | 100 % (3/3) | 0 % (0/3) |" in text
    assert "| 0.60 | 50 % (1/2) | - |" in text
    assert "with 80 %, without 0 %; with > without at 1 of 1 widths | holds" in text
    assert "0.0979 (8 runs) | holds" in text
    assert "d_c violations 0 | holds" in text
    assert "does not hold" not in text


def test_violations_and_a_broken_claim_are_reported():
    rows = [row("M1", 0.3, 0, "stuck"), row("M2", 0.3, 0, "success", v_d_o=4, obst=0.099995),
            row("M2", 0.3, 1, "success", v_los=1)]
    text = sweep_report({"fig9": rows}, LABELS)
    assert "success M = 1: 0 %, M = 2: 100 % | **does not hold**" in text
    assert "d_o violations (steps) 4; below d_o by at most 5e-06 m in 1 runs" in text
    assert "LOS violations 1" in text


def test_sensing_modes_get_separate_sections():
    rows = [row("deact", 0.3, 0, "success"), row("deact", 0.3, 0, "stuck", sensing="circles")]
    text = sweep_report({"fig7": rows}, LABELS)
    assert "### fig7, sensing `points`: 1 runs" in text
    assert "### fig7, sensing `circles`: 1 runs" in text


@pytest.mark.parametrize("l0_1,l0_10,verdict", [("stuck", "success", "holds"),
                                               ("success", "stuck", "**does not hold**")])
def test_fig8_corner_claim(l0_1, l0_10, verdict):
    rows = [row("phi90_l0-1", 0.3, 0, l0_1), row("phi90_l0-10", 0.3, 0, l0_10)]
    text = sweep_report({"fig8": rows}, {"fig8": {}})
    line = next(ln for ln in text.splitlines() if "increased for ℓ0 = 1 m" in ln)
    assert line.endswith(f"| {verdict} (rule: ℓ0 = 1 not better) |")


def test_wide_claim_is_judged_per_width_not_pooled():
    """3/3 at 0.55 and 0.6 but 1/3 at 0.5: pooled that is 78 %, yet one width fails."""
    rows = [row("M1", w, s, "success") for w in (0.55, 0.6) for s in range(3)]
    rows += [row("M1", 0.5, 0, "success"), row("M1", 0.5, 1, "stuck"), row("M1", 0.5, 2, "stuck")]
    rows += [row("M2", w, s, "success") for w in (0.5, 0.55, 0.6) for s in range(3)]
    text = sweep_report({"fig9": rows}, LABELS)
    line = next(ln for ln in text.splitlines() if "most cases of 2η ≥ 0.5" in ln)
    assert "M1: 33 % at 0.50 m" in line and "M2: 100 % at 0.50 m" in line
    assert line.endswith("| **does not hold** (rule: > 50 % at every width ≥ 0.5 m in every "
                         "case) |")


def test_stop_reasons_and_checks_are_reported():
    rows = [row("deact", 0.3, 0, "success"), row("deact", 0.3, 1, "stuck", stop="budget"),
            row("deact", 0.3, 2, "stuck")]
    text = sweep_report({"fig7": rows}, LABELS)
    assert "Runs ended by: budget 1, no_progress 1, success 1" in text
    assert "Violations counted along every step" in text
    old = [dict(r, stop="", checks="") for r in rows]
    text = sweep_report({"fig7": old}, LABELS)
    assert "unrecorded 2" in text and "at the sampled x(k) only" in text


def test_many_cases_rule_needs_half_stuck():
    rows = [row("phi30_l0-10", 0.25, s, "success" if s < 2 else "stuck") for s in range(3)]
    text = sweep_report({"fig8": rows}, {"fig8": {}})
    line = next(ln for ln in text.splitlines() if "got stuck in many cases" in ln)
    assert line.endswith("| **does not hold** (rule: stuck in at least half of those runs) |")


def test_examples_cite_their_own_figures():
    m = {"outcome": "success", "steps": 10, "min_fiedler": 0.1, "violations": {}}
    text = sweep_report({}, {}, examples={"fig10": m, "sec6": m})
    fig10 = text[text.index("Fig. 10 example"):text.index("Sec. VI world")]
    assert "Fig. 12" not in fig10 and "(Sec. V text)" in fig10
    assert "(Fig. 12)" in text[text.index("Sec. VI world"):]
