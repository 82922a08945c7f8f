"""lf_sim.beyond: the paper vs extended tables, targets and figures from sweep rows."""

from __future__ import annotations

from lf_sim import beyond
from lf_sim.figures import plot_sweep_dir
from lf_sim.studies import CSV_FIELDS


def _row(case, width, seed, ok, method="paper", sensing="points", free="0", regroup=""):
    r = dict.fromkeys(CSV_FIELDS, "")
    r.update(run_id=f"{case}/{method}/{sensing}/{free}/{width}/{seed}", study="fig8", case=case,
             width=f"{width:.3f}", seed=str(seed), outcome="success" if ok else "stuck",
             steps="100", min_fiedler="0.1", min_robot_distance="0.3",
             min_obstacle_distance="0.1", min_los_clearance="0.05", v_d_c="0", v_d_o="0",
             v_d_n="0", v_los="0", wall_s="1.0", sensing=sensing, stop="success",
             checks="along_step", method=method, free_path=free, regroup_steps=regroup)
    return r


def _rows(paper_ok, ext_ok, width=0.35):
    return ([_row("phi90_l0-1", width, s, s < paper_ok) for s in range(30)]
            + [_row("phi90_l0-1", width, s, s < ext_ok, "extended") for s in range(30)])


def test_comparison_cells_and_targets() -> None:
    rows = _rows(0, 27)
    by = beyond.split(rows)
    text = "\n".join(beyond.comparison("fig8", by[("paper", "points", "0")],
                                       by[("extended", "points", "0")], {}, "extended", "points"))
    assert "0/30 → **27/30**" in text
    assert "90 % at every width ≥ 0.35 m: **met**" in text
    assert "more than 1 run worse than the paper: **met**" in text
    text = "\n".join(beyond.comparison("fig8", *[beyond.split(_rows(29, 26))[k] for k in
                                                 (("paper", "points", "0"),
                                                  ("extended", "points", "0"))],
                                       {}, "extended", "points"))
    assert "**not met**: phi90_l0-1 at 0.35: 87 %" in text         # 26/30 < 90 %
    assert "worse than the paper: **not met**: phi90_l0-1 at 0.35: 29 → 26" in text


def test_regroup_summary_counts_a_run_that_never_regrouped_as_never() -> None:
    rows = [_row("deact", 0.4, s, True, m, free="10", regroup=v) for s, (m, v) in
            enumerate([("paper", "600"), ("paper", "800"), ("paper", ""),
                       ("extended", "200"), ("extended", "300"), ("extended", "400")])]
    for r in rows:
        r["study"] = "fig7"
    s = beyond.regroup_summary(rows)
    p, e = s[("fig7", "deact", "paper")], s[("fig7", "deact", "extended")]
    assert (p["runs"], p["regrouped"], p["median"], p["median_all"]) == (3, 2, 700.0, 800.0)
    assert (e["regrouped"], e["median"], e["median_all"]) == (3, 300.0, 300.0)
    report = beyond.beyond_report({"fig7": rows}, {})
    assert "median regroup time 0.38 x the paper's (target <= 0.5: **met**)" in report


def test_plot_sweep_dir_writes_the_comparison_only_with_another_method(tmp_path) -> None:
    import csv
    for name, rows in (("only_paper", _rows(20, 20)[:30]), ("both", _rows(20, 25))):
        d = tmp_path / name
        d.mkdir()
        with open(d / "fig8.csv", "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=CSV_FIELDS)
            w.writeheader()
            w.writerows(rows)
        files = {p.name for p in plot_sweep_dir(d, d / "plots")}
        assert {"fig8.png", "summary.md", "report.md"} <= files
        assert ("beyond.md" in files) == (name == "both")
        assert ("fig8_methods.png" in files) == (name == "both")
    report = (tmp_path / "both" / "plots" / "report.md").read_text()
    assert "60 runs" not in report and "30 runs" in report     # the paper's rows only


def test_methods_table_puts_ablations_side_by_side() -> None:
    rows = _rows(0, 27) + [_row("phi90_l0-1", 0.35, s, s < 2, "extended:slide")
                           for s in range(5)]
    table = beyond.methods_table("fig8", rows, {})
    assert table[0] == "### fig8: every method side by side (successes / runs)"
    assert "| `paper` | 0/30 |" in table and "| `extended` | 27/30 |" in table
    assert "| `extended:slide` | 2/5 |" in table
    assert beyond.methods_table("fig8", _rows(0, 27), {}) == []      # two methods: no table


def test_beyond_collect_relabels_the_earlier_default(tmp_path) -> None:
    """scripts/beyond_collect.py: the new sweep's rows plus the earlier 'extended' rows under
    the ablation label (method column and run id), nothing else changed or duplicated."""
    import csv
    import importlib.util
    from pathlib import Path
    spec = importlib.util.spec_from_file_location(
        "beyond_collect", Path(__file__).parents[1] / "scripts" / "beyond_collect.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    new, old, out = tmp_path / "new", tmp_path / "old", tmp_path / "out"
    new.mkdir()
    old.mkdir()
    label = "extended:slide+close"

    def write(path, rows):
        with path.open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=CSV_FIELDS)
            w.writeheader()
            w.writerows(rows)

    def row(seed, method, ok):
        r = _row("phi90_l0-1", 0.35, seed, ok, method)
        r["run_id"] = f"fig8/phi90_l0-1/{method}/w0.350/s{seed}"
        return r

    write(new / "fig8.csv", [row(0, "paper", False), row(0, "extended", True),
                             row(1, label, True)])
    write(old / "fig8.csv", [row(0, "paper", False), row(0, "extended", False),
                             row(1, "extended", False)])
    assert mod.main(["--sweep", str(new), "--earlier", str(old), "--label", label,
                     "--out", str(out)]) == 0
    with (out / "fig8.csv").open(newline="") as f:
        got = list(csv.DictReader(f))
    assert [(r["run_id"], r["method"], r["outcome"]) for r in got] == [
        ("fig8/phi90_l0-1/paper/w0.350/s0", "paper", "stuck"),
        ("fig8/phi90_l0-1/extended/w0.350/s0", "extended", "success"),
        (f"fig8/phi90_l0-1/{label}/w0.350/s1", label, "success"),      # the sweep's own kept
        (f"fig8/phi90_l0-1/{label}/w0.350/s0", label, "stuck")]        # the earlier one added
    # --keep-ablations: the earlier rows of other ablation labels come along unchanged
    other = "extended:slide+close+wait"
    old2 = tmp_path / "old2"
    old2.mkdir()
    write(old2 / "fig8.csv", [row(0, "paper", False), row(0, "extended", False),
                              row(2, other, True), row(1, label, False)])
    out3 = tmp_path / "out3"
    assert mod.main(["--sweep", str(new), "--earlier", str(old2), "--label", label,
                     "--keep-ablations", "--out", str(out3)]) == 0
    with (out3 / "fig8.csv").open(newline="") as f:
        got3 = [(r["run_id"], r["method"], r["outcome"]) for r in csv.DictReader(f)]
    assert got3 == [
        ("fig8/phi90_l0-1/paper/w0.350/s0", "paper", "stuck"),
        ("fig8/phi90_l0-1/extended/w0.350/s0", "extended", "success"),
        (f"fig8/phi90_l0-1/{label}/w0.350/s1", label, "success"),      # the sweep's wins
        (f"fig8/phi90_l0-1/{label}/w0.350/s0", label, "stuck"),
        (f"fig8/phi90_l0-1/{other}/w0.350/s2", other, "success")]
    # without --sweep: the earlier CSV itself, its 'extended' rows relabelled, none kept as is
    out2 = tmp_path / "out2"
    assert mod.main(["--earlier", str(old), "--label", label, "--out", str(out2)]) == 0
    with (out2 / "fig8.csv").open(newline="") as f:
        assert [(r["method"], r["outcome"]) for r in csv.DictReader(f)] == [
            ("paper", "stuck"), (label, "stuck"), (label, "stuck")]


def _script(name):
    import importlib.util
    from pathlib import Path
    spec = importlib.util.spec_from_file_location(
        name, Path(__file__).parents[1] / "scripts" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_corner_stall_names_the_binding_line_of_sight(tmp_path, capsys) -> None:
    """scripts/corner_stall.py on the 0.23 m corner of docs/BEYOND.md ("What limits it"): the
    leader and its one preserved neighbour stop by step 400, their link's line of sight at d_l
    from the inner corner and (47) zero for both, paper and extended without ANYLINK alike."""
    from lf_sim import experiment
    world, run = tmp_path / "w.yaml", tmp_path / "run"
    assert experiment.main(["world", "--study", "fig8", "--case", "phi30_l0-1", "--width",
                            "0.23", "--seed", "0", "--method", "extended",
                            "--out", str(world)]) == 0
    # the extended method as it was before ANYLINK joined the default (which gets through)
    with world.open("a") as f:
        f.write("extended_terms: [slide, close, compact, margin, turn, detour]\n")
    assert experiment.main(["run", "--world", str(world), "--max-steps", "600", "--quiet",
                            "--out", str(run)]) == 0
    capsys.readouterr()
    mod = _script("corner_stall")
    assert mod.main([str(run)]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert "link robot_9-robot_10: 0.901 m long, line of sight 0.0500 m" in out
    last = [int(ln.rsplit(" ", 1)[1]) for ln in lines if "last moved at step" in ln]
    assert len(last) == 2 and max(last) < 400, out
    inputs = [ln for ln in lines if "|u|" in ln]
    assert len(inputs) == 4 and all("u_bar_los 0.000, u_bar 0.000" in ln for ln in inputs), out
    # a folder that is not a run: one line, exit 2
    assert mod.main([str(tmp_path)]) == 2
    assert "no such file" in capsys.readouterr().err


def test_regroup_profile_prints_the_file_from_clear_to_cohesive(tmp_path, capsys) -> None:
    """scripts/regroup_profile.py on a Fig. 7 regroup world (10 m of free path, the paper's
    method): the clear and the cohesive sample are the ones metrics.json records, the spread
    is above the cohesion radius at clear and within it when cohesive, nine links per line;
    folders that are not runs, or runs of a world without free path, exit 2 with one line."""
    import json
    import re
    from lf_sim import experiment
    world, run = tmp_path / "w.yaml", tmp_path / "run"
    assert experiment.main(["world", "--study", "fig7", "--case", "deact", "--width", "0.6",
                            "--seed", "0", "--free-path", "10", "--out", str(world)]) == 0
    assert experiment.main(["run", "--world", str(world), "--quiet", "--out", str(run)]) == 0
    capsys.readouterr()
    m = json.loads((run / "metrics.json").read_text())
    clear, regroup = m["clear_step"], m["regroup_steps"]
    assert clear is not None and regroup > 0
    mod = _script("regroup_profile")
    assert mod.main([str(run), "--every", "100"]) == 0
    out = capsys.readouterr().out
    radius = float(re.search(r"cohesion radius ([0-9.]+) m", out).group(1))
    rows = {int(k): (tag, float(sp), ln) for k, tag, sp, ln in re.findall(
        r"^k (\d+)( \([a-z, ]+\))?: spread ([0-9.]+) m, .*links \[m\]: (.*)$", out, re.M)}
    assert sorted(rows) == sorted({clear, clear + regroup, *range(clear, clear + regroup, 100)})
    assert rows[clear][0] == " (clear)" and rows[clear][1] > radius
    assert rows[clear + regroup][0] == " (cohesive)" and rows[clear + regroup][1] <= radius
    assert all(len(ln.split()) == 9 for _, _, ln in rows.values())
    # not a run folder; a run that never cleared (a world without free path: no clear_step)
    assert mod.main([str(tmp_path)]) == 2
    assert "no such file" in capsys.readouterr().err
    assert mod.main([str(run), "--every", "0"]) == 2
    assert "--every must be an integer >= 1" in capsys.readouterr().err
    m["clear_step"] = None
    (run / "metrics.json").write_text(json.dumps(m))
    assert mod.main([str(run)]) == 2
    assert "never cleared the obstacles" in capsys.readouterr().err
