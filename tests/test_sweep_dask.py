"""Sweeps on dask.distributed (`lf_sim.backends`): the same CSV rows as the local process pool.

A small sweep (2 widths x 2 seeds, 3 robots, 30 steps) runs on the local pool, on a dask
LocalCluster the sweep starts itself (``--backend dask``), and on a running two-worker cluster
given by its address (``--scheduler``); apart from ``wall_s`` and the order of the lines, the
three CSVs are equal. A scheduler that does not answer is a one-line refusal with nothing
written; resume works across backends.
"""

from __future__ import annotations

import csv
import socket
from pathlib import Path

import pytest

from lf_sim import backends, experiment

SMALL = ("sweep", "--study", "fig7", "--cases", "deact", "--widths", "0.5 0.6", "--seeds", "2",
         "--count", "3", "--max-steps", "30", "--jobs", "2", "--quiet")


def _rows(path: Path) -> list[dict[str, str]]:
    """The CSV's rows without ``wall_s`` (a timing), sorted by run id."""
    rows = list(csv.DictReader(open(path, newline="")))
    for r in rows:
        assert r.pop("wall_s"), r
    return sorted(rows, key=lambda r: r["run_id"])


@pytest.fixture(scope="module")
def cluster():
    """A running two-process LocalCluster (loopback, no dashboard), as a remote one would be."""
    with backends.local_cluster(2) as c:
        yield c


def test_dask_rows_equal_the_local_pool_rows(tmp_path, cluster):
    assert experiment.main([*SMALL, "--out", str(tmp_path / "local")]) == 0
    assert experiment.main([*SMALL, "--backend", "dask", "--out", str(tmp_path / "dask")]) == 0
    assert experiment.main([*SMALL, "--backend", "dask", "--scheduler",
                            cluster.scheduler_address, "--out", str(tmp_path / "remote")]) == 0
    local = _rows(tmp_path / "local" / "fig7.csv")
    assert [r["run_id"] for r in local] == [f"fig7/deact/w{w}/s{s}" for w in ("0.500", "0.600")
                                            for s in (0, 1)]
    for name in ("dask", "remote"):
        other = _rows(tmp_path / name / "fig7.csv")
        assert len(other) == len(local), name
        for a, b in zip(local, other):
            assert a == b, f"{name}: {a['run_id']} differs: " + ", ".join(
                f"{k} {a[k]!r} != {b[k]!r}" for k in a if a[k] != b[k])


def test_resume_across_backends(tmp_path, cluster):
    one = [a if a != "0.5 0.6" else "0.5" for a in SMALL]
    assert experiment.main([*one, "--out", str(tmp_path)]) == 0
    first = (tmp_path / "fig7.csv").read_text().splitlines()
    assert len(first) == 3                          # header + 2 seeds
    assert experiment.main([*SMALL, "--backend", "dask", "--scheduler",
                            cluster.scheduler_address, "--out", str(tmp_path)]) == 0
    lines = (tmp_path / "fig7.csv").read_text().splitlines()
    assert lines[:3] == first, "finished runs are kept as they were"
    assert sorted(r["run_id"] for r in _rows(tmp_path / "fig7.csv")) == [
        f"fig7/deact/w{w}/s{s}" for w in ("0.500", "0.600") for s in (0, 1)]


def test_pool_has_the_workers_asked_for(cluster):
    pool = backends.open_pool("dask", 1, cluster.scheduler_address)
    try:
        assert len(list(pool.workers)) == 2
        assert sorted(pool.imap_unordered(abs, [-3, 1, -2])) == [1, 2, 3]
        pool.close()
    finally:
        pool.join()


def test_a_scheduler_that_does_not_answer_is_refused(tmp_path, monkeypatch, capsys):
    with socket.socket() as s:                  # a free port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    monkeypatch.setattr(backends, "CONNECT_TIMEOUT_S", 2.0)
    out = tmp_path / "o"
    rc = experiment.main([*SMALL, "--backend", "dask", "--scheduler", f"tcp://127.0.0.1:{port}",
                          "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert f"--scheduler 'tcp://127.0.0.1:{port}': no dask scheduler answered" in err, err
    assert "Traceback" not in err
    assert not out.exists(), "nothing written"


def test_ctrl_c_cancels_the_tasks_and_keeps_the_finished_rows(tmp_path):
    """SIGINT to the process group (a terminal's Ctrl-C) of a dask sweep: exit 130, the CSV
    holds whole rows of finished runs only, nothing of the cluster is left, and the same
    command resumes to the full sweep."""
    import os
    import signal
    import subprocess
    import sys
    import time

    argv = [sys.executable, "-m", "lf_sim.experiment", "sweep", "--study", "fig7", "--cases",
            "deact", "--widths", "0.5 0.6", "--seeds", "4", "--count", "5", "--max-steps",
            "1500", "--jobs", "2", "--quiet", "--backend", "dask", "--out", str(tmp_path)]
    csv_path = tmp_path / "fig7.csv"
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if csv_path.exists() and len(csv_path.read_text().splitlines()) >= 2:
            break
        time.sleep(0.2)                     # polling a file another process writes
    assert proc.poll() is None, proc.communicate()[0]
    os.killpg(proc.pid, signal.SIGINT)
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 130, out
    assert "interrupted:" in out and "Traceback" not in out, out
    rows = _rows(csv_path)
    assert 1 <= len(rows) < 8, out
    assert all(r["outcome"] in ("success", "stuck") for r in rows)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.2)
    else:
        pytest.fail("processes of the sweep's cluster left behind")
    done = {r["run_id"]: r for r in rows}
    assert subprocess.run(argv, capture_output=True, timeout=300).returncode == 0
    again = _rows(csv_path)
    assert len(again) == 8
    assert all(done[r["run_id"]] == r for r in again if r["run_id"] in done)
