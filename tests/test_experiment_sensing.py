"""The experiment CLI's obstacle-sensing switch (``--sensing points|circles``) and CSV upgrade."""

from __future__ import annotations

import csv

import pytest

from lf_sim import experiment, studies, sweep
from lf_sim.model.world import world_from_mapping

FIG7_DEACT = studies.case_by_name("fig7", "deact")


def test_run_id_keeps_points_form_and_names_circles():
    assert studies.run_id(FIG7_DEACT, 0.3, 4) == "fig7/deact/w0.300/s4"
    assert studies.run_id(FIG7_DEACT, 0.3, 4, "circles") == "fig7/deact/circles/w0.300/s4"


@pytest.mark.parametrize("mode,expected", [("points", False), ("circles", True)])
def test_case_world_sets_the_sensing_mode(mode, expected):
    world = world_from_mapping(studies.case_world(FIG7_DEACT, 0.4, 0, count=3,
                                                     sensing=mode))
    assert world.circles_mode is expected


def test_case_world_rejects_an_unknown_mode():
    with pytest.raises(ValueError, match="sensing must be one of points, circles"):
        studies.case_world(FIG7_DEACT, 0.4, 0, sensing="lidar")


def _sweep(out, mode):
    return experiment.main(["sweep", "--study", "fig7", "--out", str(out), "--seeds", "1",
                            "--jobs", "1", "--widths", "0.6", "--cases", "deact",
                            "--count", "3", "--max-steps", "20", "--sensing", mode,
                            "--quiet"])


def test_both_modes_share_a_csv_and_plot_as_separate_curves(tmp_path):
    assert _sweep(tmp_path, "points") == 0
    assert _sweep(tmp_path, "circles") == 0
    assert _sweep(tmp_path, "circles") == 0  # resumes: nothing new
    rows = list(csv.DictReader(open(tmp_path / "fig7.csv")))
    assert sorted((r["run_id"], r["sensing"]) for r in rows) == [
        ("fig7/deact/circles/w0.600/s0", "circles"), ("fig7/deact/w0.600/s0", "points")]
    assert experiment.main(["plot", "--sweep", str(tmp_path), "--out",
                            str(tmp_path / "plots")]) == 0
    summary = (tmp_path / "plots" / "summary.md").read_text()
    assert "| with link deactivation | 0 (0/1) |" in summary
    assert "| with link deactivation (circles, App. D) | 0 (0/1) |" in summary


def test_old_csv_without_sensing_column_is_upgraded_in_place(tmp_path):
    old_fields = [f for f in studies.CSV_FIELDS if f != "sensing"]
    path = tmp_path / "fig7.csv"
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=old_fields)
        w.writeheader()
        w.writerow({k: "" for k in old_fields} | {
            "run_id": "fig7/deact/w0.600/s0", "study": "fig7", "case": "deact",
            "width": "0.600", "seed": "0", "outcome": "success", "steps": "7",
            "v_d_c": "0", "v_d_o": "0", "v_d_n": "0", "v_los": "0", "wall_s": "1.0"})
    # the finished run is kept (not redone) and the new run lands under the new header
    assert _sweep(tmp_path, "circles") == 0
    with open(path, newline="") as f:
        assert next(csv.reader(f)) == list(studies.CSV_FIELDS)
    rows = {r["run_id"]: r for r in csv.DictReader(open(path))}
    assert rows["fig7/deact/w0.600/s0"]["sensing"] == "points"
    assert rows["fig7/deact/w0.600/s0"]["steps"] == "7"
    assert rows["fig7/deact/circles/w0.600/s0"]["sensing"] == "circles"


def test_foreign_csv_is_refused_and_left_alone(tmp_path):
    path = tmp_path / "fig7.csv"
    path.write_text("run_id,colour\nx,red\n")
    with pytest.raises(ValueError, match=r"unknown columns \['colour'\]"):
        sweep.sweep("fig7", tmp_path, seeds=1, jobs=1, widths=[0.6], cases=["deact"],
                         max_steps=5, count=3, progress=False)
    assert path.read_text() == "run_id,colour\nx,red\n"


def test_help_lists_the_sensing_modes(capsys):
    with pytest.raises(SystemExit):
        experiment.main(["sweep", "--help"])
    out = capsys.readouterr().out
    assert "--sensing {points,circles}" in out and "Appendix D" in out


def test_examples_run_once_and_plot_into_the_report(tmp_path):
    short = studies.default_sec6_world().parent / "short_corridor.yaml"
    (run_dir,) = sweep.run_examples(tmp_path, names=["sec6"], sec6_world=short,
                                         progress=False)
    assert run_dir == tmp_path / "runs" / "sec6"
    stamp = (run_dir / "metrics.json").stat().st_mtime_ns
    sweep.run_examples(tmp_path, names=["sec6"], sec6_world=short, progress=False)
    assert (run_dir / "metrics.json").stat().st_mtime_ns == stamp  # resumed, not rerun
    assert experiment.main(["plot", "--sweep", str(tmp_path), "--out",
                            str(tmp_path / "plots")]) == 0
    assert (tmp_path / "plots" / "sec6" / "snapshots.png").exists()
    assert (tmp_path / "plots" / "sec6" / "time_series.png").exists()
    report = (tmp_path / "plots" / "report.md").read_text()
    assert "## Sec. VI world" in report and "| Fiedler value of G_σ always positive" in report


def test_examples_need_the_sec6_world(tmp_path):
    with pytest.raises(FileNotFoundError, match="pass --sec6-world"):
        sweep.run_examples(tmp_path, names=["sec6"], sec6_world=tmp_path / "none.yaml",
                                progress=False)
