"""Batch simulator (lf_sim.model.batch) and the experiment CLI, on tiny worlds."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from lf_nav.core.controller import compute_input
from lf_nav.core.leader import path_to_body
from lf_nav.core.sensing import observe_indexed
from lf_sim import experiment
from lf_sim.model import batch
from lf_sim.model.envgen import Fig6Spec, fig6_world
from lf_sim.model.world import load_world, world_from_mapping

ROOT = Path(__file__).resolve().parents[1]
SHORT = ROOT / "worlds" / "short_corridor.yaml"


def test_batch_step_equals_observe_indexed_and_compute_input():
    """batch.step (one compiled call) gives what observe_indexed + compute_input give robot by
    robot (S_i from sensed_row, the per-robot sensing path), on perturbed random states."""
    w = world_from_mapping(fig6_world(Fig6Spec(eta=0.2), count=10, seed=3))
    rng = np.random.default_rng(0)
    for trial in range(20):
        x = w.positions + rng.uniform(-0.4, 0.4, size=(10, 2)) + [rng.uniform(0.0, 3.0), 0.0]
        yaws = rng.uniform(-np.pi, np.pi, size=10)
        u, sigma = batch.step(w, x, yaws)
        keep = np.zeros((10, 10), dtype=bool)
        for i in range(10):
            obs, idx = observe_indexed(x, yaws, i, w.obstacles, w.params, w.n_rays)
            path = path_to_body(w.path, x[i], float(yaws[i])) if i == w.leader else None
            res = compute_input(obs, w.params, path_body=path)
            c, s_ = np.cos(yaws[i]), np.sin(yaws[i])
            assert_allclose(u[i], [c * res.u[0] - s_ * res.u[1], s_ * res.u[0] + c * res.u[1]],
                            atol=1e-12, err_msg=f"trial {trial} robot {i}")
            keep[i, idx[res.sigma]] = True
        assert np.array_equal(sigma, keep & keep.T), trial


def test_short_corridor_end_to_end():
    w = load_world(SHORT)
    res = batch.simulate(w, keep_series=True)
    m = res.metrics
    assert m["outcome"] == "success", m
    assert m["violations"] == {"d_c": 0, "d_o": 0, "d_n": 0, "los": 0}
    assert m["min_fiedler"] > 0
    n = len(w.robots)
    assert res.positions.shape == (m["steps"] + 1, n, 2)
    assert res.sigma.shape == (m["steps"] + 1, n, n)
    assert np.array_equal(res.sigma, np.transpose(res.sigma, (0, 2, 1)))
    assert_allclose(res.positions[0], w.positions)
    # model (1): every step at most u_max (leader: u_max^l)
    steps = np.linalg.norm(np.diff(res.positions, axis=0), axis=2)
    assert steps[:, :].max() <= w.params.u_max + 1e-12
    assert steps[:, w.leader].max() <= w.params.u_max_leader + 1e-12
    # the last recorded state is the first where everyone is past the finish
    arcs = batch.arc_lengths(res.positions[-1], w.path)
    assert arcs.min() >= w.finish_arc_length
    assert batch.arc_lengths(res.positions[-2], w.path).min() < w.finish_arc_length
    assert_allclose(np.nanmin(res.series["fiedler"]), m["min_fiedler"])


def test_budget_exhausted_is_stuck():
    w = load_world(SHORT)
    res = batch.simulate(w, max_steps=50, record=False)
    assert res.outcome == "stuck" and res.steps == 50 and res.positions is None
    assert res.metrics["stop"] == "budget"


def test_cli_run_writes_files(tmp_path):
    out = tmp_path / "run"
    rc = experiment.main(["run", "--world", str(SHORT), "--out", str(out), "--quiet",
                          "--max-steps", "40"])
    assert rc == 0
    d = np.load(out / "trajectory.npz")
    m = json.loads((out / "metrics.json").read_text())
    assert list(m) == ["outcome", "steps", "min_fiedler", "min_robot_distance",
                       "min_obstacle_distance", "min_los_clearance", "violations",
                       "along_step", "clear_step", "regroup_steps", "stop", "method"]
    assert m["method"] == "paper"
    assert m["stop"] == "budget"
    assert m["steps"] == 40 and m["outcome"] == "stuck"
    assert d["positions"].shape == (41, 3, 2) and d["positions"].dtype == np.float64
    assert d["sigma"].shape == (41, 3, 3) and d["sigma"].dtype == bool
    assert d["names"].tolist() == ["robot_1", "robot_2", "robot_3"] and int(d["leader"]) == 2
    rc = experiment.main(["plot", "--run", str(out), "--out", str(tmp_path / "plots")])
    assert rc == 0
    assert (tmp_path / "plots" / "snapshots.png").stat().st_size > 1000
    assert (tmp_path / "plots" / "time_series.png").stat().st_size > 1000
    rc = experiment.main(["plot", "--run", str(out), "--out", str(tmp_path / "zoom"),
                          "--steps", "0", "-1", "--window", "-1", "1", "-0.5", "0.5"])
    assert rc == 0 and (tmp_path / "zoom" / "snapshots.png").stat().st_size > 1000
    for bad in (["--steps", "41"], ["--window", "1", "-1", "0", "1"]):
        assert experiment.main(["plot", "--run", str(out), "--out", str(tmp_path / "x"),
                                *bad]) == 2
    assert not (tmp_path / "x" / "snapshots.png").exists()


def test_cli_bad_world_is_a_clean_error(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\n")
    assert experiment.main(["run", "--world", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "params: is required" in err and "max_steps: is required" in err


def test_cli_seed_needs_generate(tmp_path, capsys):
    rc = experiment.main(["run", "--world", str(SHORT), "--seed", "3", "--out",
                          str(tmp_path / "o"), "--quiet"])
    assert rc == 2 and "--seed needs" in capsys.readouterr().err


def _sweep(out, seeds):
    return experiment.main(["sweep", "--study", "fig7", "--out", str(out), "--seeds", str(seeds),
                            "--jobs", "2", "--widths", "0.6", "--cases", "deact",
                            "--count", "3", "--max-steps", "30", "--quiet"])


def test_sweep_resumes(tmp_path):
    assert _sweep(tmp_path, 2) == 0
    rows = list(csv.DictReader(open(tmp_path / "fig7.csv")))
    assert sorted(r["run_id"] for r in rows) == ["fig7/deact/w0.600/s0", "fig7/deact/w0.600/s1"]
    assert all(r["outcome"] == "stuck" and r["steps"] == "30" for r in rows)
    # a torn last line (killed mid-write) is dropped; finished runs are not redone
    with open(tmp_path / "fig7.csv", "a") as f:
        f.write("fig7/deact/w0.600/s2,fig7,de")
    assert _sweep(tmp_path, 3) == 0
    rows2 = list(csv.DictReader(open(tmp_path / "fig7.csv")))
    assert [r["run_id"] for r in rows2[:2]] == [r["run_id"] for r in rows]
    assert [r["wall_s"] for r in rows2[:2]] == [r["wall_s"] for r in rows]
    assert sorted(r["run_id"] for r in rows2) == [f"fig7/deact/w0.600/s{k}" for k in range(3)]
    assert experiment.main(["plot", "--sweep", str(tmp_path), "--out",
                            str(tmp_path / "plots")]) == 0
    assert (tmp_path / "plots" / "fig7.png").exists()
    assert "| with link deactivation | 0 (0/3) |" in (tmp_path / "plots" / "summary.md"
                                                     ).read_text()


def test_help_mentions_every_command(capsys):
    with pytest.raises(SystemExit):
        experiment.main(["--help"])
    out = capsys.readouterr().out
    for cmd in ("run", "sweep", "plot", "world"):
        assert cmd in out


def test_no_progress_stop_is_named():
    """A path through an obstacle: the leader stops at d_o, the stuck rule ends the run."""
    m = {"name": "wall", "params": "simulation",
         "robots": [{"name": "L", "x": 0.0, "y": 0.0, "yaw": 0.0}], "leader": "L",
         "path": [[0.0, 0.0], [3.0, 0.0]],
         "obstacles": {"circles": [{"x": 0.6, "y": 0.0, "r": 0.2}]},
         "finish": {"arc_length": 2.0}, "max_steps": 100000,
         "sensing": {"n_rays": 360, "circles": False}}
    res = batch.simulate(world_from_mapping(m), record=False)
    assert res.outcome == "stuck" and res.metrics["stop"] == "no_progress"
    assert res.steps < 100000
