"""The bad-input corpus of the CLIs (issue #14): ``experiment`` and ``scripts/spawn_robots.sh``.

Each case is one clean refusal (`bad_input.assert_refused`): exit status 2, no traceback, the
message names the flag and the rule, nothing written. ``experiment`` runs in process; the
spawn script in a subprocess, and every such case fails before any ROS node starts (a second
or two each). Last, SIGINT and SIGTERM to a running ``spawn_robots.sh 3 --world
worlds/short_corridor.yaml --lockstep``: exit 130 / 143, the outcome line, the log and bag
lines, the outcome file, no process left behind.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

from bad_input import REPO, Case, assert_refused, run_cli
from lf_sim import experiment

WORLD = str(REPO / "worlds" / "short_corridor.yaml")
RUN = ("run", "--world", WORLD, "--quiet")
SWEEP = ("sweep", "--study", "fig7", "--quiet")
WORLD_CMD = ("world", "--study", "fig7", "--width", "0.3")

# experiment, in process: argv after ``experiment``; ``{tmp}`` is the test's folder, which
# holds a file ``afile`` and a folder ``adir``.
EXPERIMENT_CASES = [
    Case("run-max-steps-0", (*RUN, "--max-steps", "0", "--out", "{tmp}/o"),
         ("--max-steps", ">= 1", "got 0"), not_written=("{tmp}/o",)),
    Case("run-max-steps-negative", (*RUN, "--max-steps", "-3", "--out", "{tmp}/o"),
         ("--max-steps", ">= 1", "-3"), not_written=("{tmp}/o",)),
    Case("run-seed-negative", (*RUN, "--seed", "-1", "--out", "{tmp}/o"),
         ("--seed", ">= 0"), not_written=("{tmp}/o",)),
    Case("run-out-is-file", (*RUN, "--out", "{tmp}/afile"), ("--out", "is a file")),
    Case("run-out-below-file", (*RUN, "--out", "{tmp}/afile/sub"),
         ("--out", "lies below", "which is a file"), not_written=("{tmp}/afile/sub",)),
    Case("run-world-missing", ("run", "--world", "{tmp}/none.yaml", "--out", "{tmp}/o"),
         ("--world", "does not exist"), not_written=("{tmp}/o",)),
    Case("run-world-is-folder", ("run", "--world", "{tmp}/adir", "--out", "{tmp}/o"),
         ("--world", "is a folder"), not_written=("{tmp}/o",)),
    Case("run-out-checked-before-world", ("run", "--world", "{tmp}/none.yaml", "--out",
                                          "{tmp}/afile"), ("--out", "is a file")),
    Case("sweep-seeds-0", (*SWEEP, "--seeds", "0", "--out", "{tmp}/o"), ("--seeds", ">= 1"),
         not_written=("{tmp}/o",)),
    Case("sweep-jobs-0", (*SWEEP, "--jobs", "0", "--out", "{tmp}/o"), ("--jobs", ">= 1"),
         not_written=("{tmp}/o",)),
    Case("sweep-jobs-huge", (*SWEEP, "--jobs", "100000", "--out", "{tmp}/o"),
         ("--jobs", "<= 256"), not_written=("{tmp}/o",)),
    Case("sweep-count-0", (*SWEEP, "--count", "0", "--out", "{tmp}/o"), ("--count", ">= 1"),
         not_written=("{tmp}/o",)),
    Case("sweep-max-steps-0", (*SWEEP, "--max-steps", "0", "--out", "{tmp}/o"),
         ("--max-steps", ">= 1"), not_written=("{tmp}/o",)),
    Case("sweep-stuck-window-0", (*SWEEP, "--stuck-window", "0", "--out", "{tmp}/o"),
         ("--stuck-window", ">= 1"), not_written=("{tmp}/o",)),
    Case("sweep-free-path-negative", (*SWEEP, "--free-path", "-1", "--out", "{tmp}/o"),
         ("--free-path", ">= 0"), not_written=("{tmp}/o",)),
    Case("sweep-free-path-nan", (*SWEEP, "--free-path", "nan", "--out", "{tmp}/o"),
         ("--free-path", "finite"), not_written=("{tmp}/o",)),
    Case("sweep-unknown-case", (*SWEEP, "--cases", "zz", "--out", "{tmp}/o"),
         ("--cases", "zz", "deact"), not_written=("{tmp}/o",)),
    Case("sweep-unknown-method", (*SWEEP, "--method", "fancy", "--out", "{tmp}/o"),
         ("--method", "fancy", "paper"), not_written=("{tmp}/o",)),
    Case("sweep-unknown-term", (*SWEEP, "--method", "extended:warp", "--out", "{tmp}/o"),
         ("--method", "warp", "slide"), not_written=("{tmp}/o",)),
    Case("sweep-sec6-world-missing", ("sweep", "--study", "examples", "--sec6-world",
                                      "{tmp}/none.yaml", "--out", "{tmp}/o"),
         ("--sec6-world", "does not exist"), not_written=("{tmp}/o",)),
    Case("sweep-out-is-file", (*SWEEP, "--out", "{tmp}/afile"), ("--out", "is a file")),
    Case("sweep-scheduler-without-dask", (*SWEEP, "--scheduler", "tcp://127.0.0.1:9",
                                          "--out", "{tmp}/o"),
         ("--scheduler", "--backend dask"), not_written=("{tmp}/o",)),
    Case("sweep-scheduler-empty", (*SWEEP, "--backend", "dask", "--scheduler", " ",
                                   "--out", "{tmp}/o"),
         ("--scheduler", "needs an address"), not_written=("{tmp}/o",)),
    Case("plot-run-missing", ("plot", "--run", "{tmp}/none", "--out", "{tmp}/o"),
         ("--run", "does not exist"), not_written=("{tmp}/o",)),
    Case("plot-run-without-trajectory", ("plot", "--run", "{tmp}/adir", "--out", "{tmp}/o"),
         ("--run", "trajectory.npz", "does not exist"), not_written=("{tmp}/o",)),
    Case("plot-sweep-is-file", ("plot", "--sweep", "{tmp}/afile", "--out", "{tmp}/o"),
         ("--sweep", "is a file"), not_written=("{tmp}/o",)),
    Case("plot-sweep-empty", ("plot", "--sweep", "{tmp}/adir", "--out", "{tmp}/o"),
         ("no sweep csv",), not_written=("{tmp}/o",)),
    Case("plot-steps-with-sweep", ("plot", "--sweep", "{tmp}/adir", "--steps", "3", "--out",
                                   "{tmp}/o"), ("--steps", "--run"), not_written=("{tmp}/o",)),
    Case("world-width-0", (*WORLD_CMD[:3], "--width", "0", "--out", "{tmp}/w.yaml"),
         ("--width", "> 0"), not_written=("{tmp}/w.yaml",)),
    Case("world-width-negative", (*WORLD_CMD[:3], "--width", "-0.3", "--out", "{tmp}/w.yaml"),
         ("--width", "> 0"), not_written=("{tmp}/w.yaml",)),
    Case("world-count-0", (*WORLD_CMD, "--count", "0", "--out", "{tmp}/w.yaml"),
         ("--count", ">= 1"), not_written=("{tmp}/w.yaml",)),
    Case("world-seed-negative", (*WORLD_CMD, "--seed", "-2", "--out", "{tmp}/w.yaml"),
         ("--seed", ">= 0"), not_written=("{tmp}/w.yaml",)),
    Case("world-free-path-negative", (*WORLD_CMD, "--free-path", "-5", "--out",
                                      "{tmp}/w.yaml"), ("--free-path", ">= 0"),
         not_written=("{tmp}/w.yaml",)),
    Case("world-unknown-case", (*WORLD_CMD, "--case", "zz", "--out", "{tmp}/w.yaml"),
         ("--case", "zz", "deact"), not_written=("{tmp}/w.yaml",)),
    Case("world-out-is-folder", (*WORLD_CMD, "--out", "{tmp}/adir"), ("--out", "is a folder")),
    Case("world-out-below-file", (*WORLD_CMD, "--out", "{tmp}/afile/w.yaml"),
         ("--out", "is a file"), not_written=("{tmp}/afile/w.yaml",)),
    # a folder os.access calls writable that cannot be created (root under /proc): refused
    # before the run, not after it with a FileNotFoundError
    Case("run-out-cannot-be-created", (*RUN, "--out", "/proc/x"),
         ("--out", "'/proc/x'", "cannot be created"), not_written=("/proc/x",)),
    Case("run-out-deep-cannot-be-created", (*RUN, "--out", "/proc/x/y/z"),
         ("--out", "cannot be created"), not_written=("/proc/x",)),
    Case("sweep-out-cannot-be-created", (*SWEEP, "--out", "/proc/x"),
         ("--out", "'/proc/x'", "cannot be created"), not_written=("/proc/x",)),
    Case("plot-out-cannot-be-created", ("plot", "--run", "{tmp}/adir", "--out", "/proc/x"),
         ("--out", "cannot be created"), not_written=("/proc/x",)),
    Case("world-out-cannot-be-created", (*WORLD_CMD, "--out", "/proc/x/w.yaml"),
         ("--out", "'/proc/x'", "cannot be created"), not_written=("/proc/x",)),
    Case("run-out-empty", (*RUN, "--out", ""), ("--out", "must not be empty")),
    Case("sweep-out-empty", (*SWEEP, "--out", ""), ("--out", "must not be empty")),
    Case("run-world-empty", ("run", "--world", "", "--out", "{tmp}/o"),
         ("--world", "must not be empty"), not_written=("{tmp}/o",)),
]


@pytest.fixture
def tmp(tmp_path: Path) -> Path:
    (tmp_path / "afile").write_text("a user's file\n")
    (tmp_path / "adir").mkdir()
    return tmp_path


@pytest.mark.parametrize("case", EXPERIMENT_CASES, ids=[c.id for c in EXPERIMENT_CASES])
def test_experiment_refuses(case: Case, tmp: Path, capsys) -> None:
    argv = [a.replace("{tmp}", str(tmp)) for a in case.argv]
    code = experiment.main(argv)
    out, err = capsys.readouterr()
    result = subprocess.CompletedProcess(argv, code, out, err)
    assert_refused(result, ("experiment: error", *case.names), case.code,
                   [Path(p.replace("{tmp}", str(tmp))) for p in case.not_written])
    assert sorted(p.name for p in tmp.iterdir()) == ["adir", "afile"], "nothing written"
    assert not any((tmp / "adir").iterdir())


def test_sweep_error_is_not_hidden_by_the_pool(monkeypatch, tmp, capsys) -> None:
    """A failure while the pool runs is the one reported (not "Pool is still running")."""
    from lf_sim import sweep

    def unwritable(*a, **k):
        raise PermissionError("the CSV cannot be written")
    monkeypatch.setattr(sweep.csv, "DictWriter", unwritable)
    code = experiment.main(["sweep", "--study", "fig7", "--out", str(tmp / "o"), "--seeds", "1",
                            "--jobs", "2", "--widths", "0.6", "--cases", "deact", "--count",
                            "3", "--max-steps", "5", "--quiet"])
    err = capsys.readouterr().err
    assert code == 70 and "PermissionError: the CSV cannot be written" in err, err
    assert "Pool is still running" not in err, err


@pytest.mark.parametrize("command", ["run", "sweep", "plot", "world"])
def test_experiment_help_lists_the_rules(command, capsys) -> None:
    """Each numeric flag's help says its rule, from the rules `check_arguments` applies, and
    an epilog lists what is refused before any work."""
    with pytest.raises(SystemExit):
        experiment.main([command, "--help"])
    flat = " ".join(capsys.readouterr().out.split())
    assert "Refused before any work" in flat and "cannot be created" in flat
    for _, flag, rule in experiment.NUMERIC_FLAGS[command]:
        assert f"(must be {experiment.rule_text(rule)})" in flat, (flag, flat)
    expected = {"run": ("--max-steps N override the world's max_steps (must be integer >= 1)",
                        "(must be integer >= 0)"),
                "sweep": ("(must be integer >= 1 and <= 256)", "--stuck-window",
                          "(must be finite >= 0)"),
                "plot": ("--steps without --run",),
                "world": ("2 eta [m] (must be finite > 0)", "--count")}[command]
    for words in expected:
        assert words in flat, (words, flat)


def test_experiment_a_bug_is_not_bad_input(monkeypatch, tmp, capsys) -> None:
    """The one handler tells a bug from bad input: traceback, 'this is a bug', exit 70."""
    def broken(*a, **k):
        raise ZeroDivisionError("boom")
    monkeypatch.setattr(experiment, "run", broken)
    assert experiment.main([*RUN, "--out", str(tmp / "o")]) == 70
    err = capsys.readouterr().err
    assert "Traceback" in err and "this is a bug" in err


SPAWN = ("scripts/spawn_robots.sh", "3", "--world", WORLD, "--lockstep")
PREPARE = ("prepare", "--check", "--n", "3", "--world", WORLD, "--lockstep")

# The flags of spawn_robots.sh, checked by what the script calls first, in process:
# ``python -m lf_sim.launch_tools prepare --check`` (the script passes its flags unchanged).
PREPARE_CASES = [
    Case("timeout-abc", (*PREPARE, "--timeout", "abc", "--out", "{tmp}/o"),
         ("--timeout", "must be a number", "abc")),
    Case("timeout-negative", (*PREPARE, "--timeout", "-1", "--out", "{tmp}/o"),
         ("--timeout", ">= 0")),
    Case("duration-abc", (*PREPARE, "--duration", "abc", "--out", "{tmp}/o"),
         ("--duration", "must be a number", "max_duration")),
    Case("duration-negative", (*PREPARE, "--duration", "-5", "--out", "{tmp}/o"),
         ("--duration", ">= 0", "-5")),
    Case("duration-nan", (*PREPARE, "--duration", "nan", "--out", "{tmp}/o"),
         ("--duration", "finite")),
    Case("rtf-0", (*PREPARE, "--rtf", "0", "--out", "{tmp}/o"),
         ("--rtf", ">= 0.001", "real_time_factor")),
    Case("rtf-huge", (*PREPARE, "--rtf", "1e9", "--out", "{tmp}/o"), ("--rtf", "<= 10000")),
    Case("physics-rate-0", (*PREPARE, "--physics-rate", "0", "--out", "{tmp}/o"),
         ("--physics-rate", ">= 1")),
    Case("physics-rate-not-fitting-T", (*PREPARE, "--physics-rate", "7", "--out", "{tmp}/o"),
         ("--physics-rate", "whole number of physics ticks")),
    Case("mocap-rate-0", (*PREPARE, "--mocap-rate", "0", "--out", "{tmp}/o"),
         ("--mocap-rate", ">= 0.001")),
    Case("exchange-rate-not-fitting", (*PREPARE, "--exchange-rate", "3", "--out", "{tmp}/o"),
         ("exchange_rate", "whole number of physics ticks", "divide t")),
    Case("cmd-vel-timeout-negative", (*PREPARE, "--cmd-vel-timeout", "-0.1", "--out",
                                      "{tmp}/o"), ("--cmd-vel-timeout", ">= 0", "cmd_vel_timeout")),
    Case("cmd-vel-timeout-abc", (*PREPARE, "--cmd-vel-timeout", "soon", "--out", "{tmp}/o"),
         ("--cmd-vel-timeout", "must be a number")),
    Case("exchange-rate-abc", (*PREPARE, "--exchange-rate", "fast", "--out", "{tmp}/o"),
         ("--exchange-rate", "must be a number")),
    Case("exchange-rate-negative", (*PREPARE, "--exchange-rate", "-10", "--out", "{tmp}/o"),
         ("--exchange-rate", ">= 0")),
    Case("method-unknown", (*PREPARE, "--method", "fancy", "--out", "{tmp}/o"),
         ("--method", "paper", "extended", "fancy")),
    Case("world-missing", ("prepare", "--check", "--n", "3", "--world", "{tmp}/none.yaml",
                           "--out", "{tmp}/o"), ("--world", "does not exist")),
    Case("world-is-folder", ("prepare", "--check", "--n", "3", "--world", "{tmp}/adir",
                             "--out", "{tmp}/o"), ("--world", "is a folder")),
    Case("world-bad", ("prepare", "--check", "--n", "3", "--world", "{tmp}/afile", "--out",
                       "{tmp}/o"), ("invalid world", "must be a mapping")),
    Case("n-not-matching-world", ("prepare", "--check", "--n", "4", "--world", WORLD, "--out",
                                  "{tmp}/o"), ("3 robots, 4 requested",)),
    Case("params-missing", (*PREPARE, "--params", "{tmp}/none.yaml", "--out", "{tmp}/o"),
         ("--params", "does not exist")),
    Case("params-not-a-params-file", (*PREPARE, "--params", "{tmp}/afile", "--out", "{tmp}/o"),
         ("afile",)),
    Case("out-is-file", (*PREPARE, "--out", "{tmp}/afile"), ("--out", "is a file")),
    Case("out-below-file", (*PREPARE, "--out", "{tmp}/afile/run"), ("--out", "lies below")),
    Case("bag-exists", (*PREPARE, "--bag", "{tmp}/adir", "--out", "{tmp}/o"),
         ("--bag", "exists already")),
    Case("bag-below-file", (*PREPARE, "--bag", "{tmp}/afile/bag", "--out", "{tmp}/o"),
         ("--bag", "lies below")),
    Case("out-cannot-be-created", (*PREPARE, "--out", "/proc/x"),
         ("--out", "'/proc/x'", "cannot be created")),
    Case("bag-cannot-be-created", (*PREPARE, "--bag", "/proc/x/bag", "--out", "{tmp}/o"),
         ("--bag", "'/proc/x/bag'", "cannot be created")),
    Case("out-empty", (*PREPARE, "--out", ""), ("--out", "must not be empty")),
    Case("world-empty", ("prepare", "--check", "--n", "3", "--world", "", "--out", "{tmp}/o"),
         ("--world", "must not be empty")),
    Case("params-empty", (*PREPARE, "--params", "", "--out", "{tmp}/o"),
         ("--params", "must not be empty")),
]


@pytest.mark.parametrize("case", PREPARE_CASES, ids=[c.id for c in PREPARE_CASES])
def test_spawn_flags_refused(case: Case, tmp: Path, capsys) -> None:
    from lf_sim import launch_tools
    argv = [a.replace("{tmp}", str(tmp)) for a in case.argv]
    code = launch_tools.main(argv)
    out, err = capsys.readouterr()
    assert_refused(subprocess.CompletedProcess(argv, code, out, err),
                   ("spawn_robots: error", *case.names), case.code)
    assert sorted(p.name for p in tmp.iterdir()) == ["adir", "afile"], "nothing written"
    assert not any((tmp / "adir").iterdir())


# The script itself, in a subprocess: what bash checks, and that the script refuses what
# prepare refuses before it writes or starts anything.
SPAWN_CASES = [
    Case("world-no-value", ("scripts/spawn_robots.sh", "3", "--world"),
         ("--world", "needs a value")),
    Case("world-value-is-option", ("scripts/spawn_robots.sh", "3", "--world", "--lockstep",
                                   "--out", "{tmp}/o"), ("--world", "needs a value"),
         not_written=("{tmp}/o",)),
    Case("timeout-no-value", (*SPAWN, "--timeout"), ("--timeout", "needs a value")),
    Case("n-not-a-number", ("scripts/spawn_robots.sh", "three"), ("n must be an integer",)),
    Case("n-zero", ("scripts/spawn_robots.sh", "0"), ("n must be an integer >= 1",)),
    Case("unknown-option", (*SPAWN, "--speed", "2"), ("unknown option", "--speed")),
    Case("script-duration-abc", (*SPAWN, "--duration", "abc", "--out", "{tmp}/o"),
         ("--duration", "must be a number"), not_written=("{tmp}/o",)),
    Case("script-timeout-abc", (*SPAWN, "--timeout", "abc", "--out", "{tmp}/o"),
         ("--timeout", "must be a number"), not_written=("{tmp}/o",)),
    Case("processes-zero", (*SPAWN, "--processes", "0"), ("--processes", "[1, n + 1]")),
    Case("processes-abc", (*SPAWN, "--processes", "abc"), ("--processes", "integer")),
    Case("processes-more-than-n-plus-1", (*SPAWN, "--processes", "5"),
         ("--processes", "[1, 4]", "got '5'")),
    Case("processes-with-composed", (*SPAWN, "--composed", "--processes", "2"),
         ("--composed is --processes 1",)),
    Case("script-n-not-matching-world", ("scripts/spawn_robots.sh", "4", "--world", WORLD,
                                         "--out", "{tmp}/o"), ("3 robots, 4 requested",),
         not_written=("{tmp}/o",)),
    Case("n-huge", ("scripts/spawn_robots.sh", "99999999999999999999", "--world", WORLD),
         ("n must be an integer >= 1 and <= 1000", "got '99999999999999999999'")),
    Case("n-1001", ("scripts/spawn_robots.sh", "1001", "--world", WORLD),
         ("n must be an integer >= 1 and <= 1000", "got '1001'")),
    Case("script-out-cannot-be-created", (*SPAWN, "--out", "/proc/x"),
         ("--out", "'/proc/x'", "cannot be created"), not_written=("/proc/x",)),
    Case("script-out-cannot-be-created-check", (*SPAWN, "--out", "/proc/x", "--check"),
         ("--out", "'/proc/x'", "cannot be created"), not_written=("/proc/x",)),
    Case("script-bag-cannot-be-created", (*SPAWN, "--bag", "/proc/x/bag", "--out", "{tmp}/o"),
         ("--bag", "cannot be created"), not_written=("{tmp}/o", "/proc/x")),
    Case("rtf-with-lockstep", (*SPAWN, "--rtf", "2", "--out", "{tmp}/o"),
         ("--rtf", "--lockstep", "cannot be combined"), not_written=("{tmp}/o",)),
    Case("lockstep-after-rtf", ("scripts/spawn_robots.sh", "3", "--world", WORLD, "--rtf", "2",
                                "--lockstep", "--check"), ("--rtf", "--lockstep")),
    Case("script-out-empty", (*SPAWN, "--out", ""), ("--out", "must not be empty")),
    Case("script-bag-empty", (*SPAWN, "--bag", ""), ("--bag", "must not be empty")),
    Case("script-world-empty", ("scripts/spawn_robots.sh", "3", "--world", ""),
         ("--world", "must not be empty")),
    Case("script-params-empty", (*SPAWN, "--params", ""), ("--params", "must not be empty")),
]


@pytest.mark.parametrize("case", SPAWN_CASES, ids=[c.id for c in SPAWN_CASES])
def test_spawn_refuses_before_anything_starts(case: Case, tmp: Path) -> None:
    result = run_cli(case.argv, tmp, timeout=60)
    assert_refused(result, ("spawn_robots: error", *case.names), case.code,
                   [Path(p.replace("{tmp}", str(tmp))) for p in case.not_written])
    assert sorted(p.name for p in tmp.iterdir()) == ["adir", "afile"], "nothing written"
    assert "run folder" not in result.stdout, "no run was started"


def test_spawn_huge_n_is_refused_before_any_arithmetic(tmp: Path) -> None:
    """No wrapped numbers, no --processes the user never gave."""
    out = run_cli(("scripts/spawn_robots.sh", "99999999999999999999", "--world", WORLD), tmp)
    text = out.stdout + out.stderr
    assert out.returncode == 2 and "participants" not in text and "--processes" not in text


HARDWARE = ("scripts/run_hardware.sh", "3", "--world", WORLD)


@pytest.mark.parametrize("argv,names", [
    ((*HARDWARE, "--out", "/proc/x", "--check"), ("--out", "'/proc/x'", "cannot be created")),
    ((*HARDWARE, "--out", "", "--check"), ("--out", "must not be empty")),
    (("scripts/run_hardware.sh", "99999999999999999999"), ("n must be an integer >= 1 and "
                                                          "<= 1000",)),
], ids=["out-cannot-be-created", "out-empty", "n-huge"])
def test_run_hardware_refuses(argv, names, tmp: Path) -> None:
    result = run_cli(argv, tmp, timeout=60)
    assert_refused(result, ("run_hardware: error", *names), not_written=[Path("/proc/x")])
    assert sorted(p.name for p in tmp.iterdir()) == ["adir", "afile"], "nothing written"


def test_run_lib_create_run_fails_cleanly(tmp: Path) -> None:
    """The run folder's mkdir, should it fail after the checks: one line, exit 2, and a bag
    folder that cannot be made removes the run folder it created."""
    lib = REPO / "scripts" / "run_lib.sh"
    for run, bag, names in (("/proc/x", "", ("--out", "'/proc/x'", "cannot be created")),
                            ("{tmp}/run", "/proc/x/bag", ("--bag", "cannot be created"))):
        script = (f"set -euo pipefail; PROG=spawn_robots; source {lib}; RUN={run}; "
                  f"BAG={bag!r}; create_run; echo created")
        result = run_cli(("bash", "-c", script), tmp, timeout=30)
        assert_refused(result, ("spawn_robots: error", *names),
                       not_written=[Path("/proc/x"), tmp / "run"])
        assert "created" not in result.stdout


def test_spawn_refusal_leaves_a_users_folder_as_it_was(tmp: Path) -> None:
    """An existing --out keeps its contents and gets no robots.txt from a refused run."""
    result = run_cli((*SPAWN[:4], "--rtf", "0", "--out", "{tmp}/adir"), tmp)  # free-running
    assert_refused(result, ("--rtf", "real_time_factor"))
    assert not any((tmp / "adir").iterdir())
    assert sorted(p.name for p in tmp.iterdir()) == ["adir", "afile"]


def test_spawn_help_lists_the_rules(tmp: Path) -> None:
    out = run_cli(("scripts/spawn_robots.sh", "--help"), tmp).stdout
    for rule in ("integer >= 1", "[0, 1e9]", "[0.001, 10000]", "[1, 10000]", "must not exist",
                 "130", "143", "--check", "<= 1000", "refused with --rtf", "must not be empty"):
        assert rule in out, rule


def test_spawn_check_accepts_good_input_and_writes_nothing(tmp: Path) -> None:
    result = run_cli((*SPAWN, "--duration", "5", "--out", "{tmp}/o", "--check"), tmp)
    assert result.returncode == 0, result.stdout + result.stderr
    assert not (tmp / "o").exists()


# ------------------------------------------------------------------ signals to a running run

def _pids_of_run(run: Path) -> list[int]:
    f = run / "pids.txt"
    return [int(line.split()[1]) for line in f.read_text().splitlines()] if f.is_file() else []


def _wait(predicate, timeout: float, step: float = 0.1) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(step)
    return predicate()


@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)],
                         ids=["SIGINT", "SIGTERM"])
def test_spawn_signal_prints_outcome_and_leaves_nothing(sig, code, ros_domain, tmp_path):
    run, bag = tmp_path / "run", tmp_path / "run" / "bag"
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain))
    proc = subprocess.Popen([*[str(REPO / SPAWN[0])], *SPAWN[1:], "--out", str(run)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True,
                            # as from a terminal (see test_e2e_spawn: bash cannot trap a
                            # signal ignored on entry)
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    pids: list[int] = []
    try:
        log = run / "simulator.log"
        assert _wait(lambda: proc.poll() is not None or (
            log.is_file() and "starting at t = 0" in log.read_text()), 90), "never started"
        assert proc.poll() is None, proc.communicate()[0]
        pids = _pids_of_run(run)
        assert len(pids) == 7, "recorder, mocap, sensor, 3 controllers, simulator"
        # the whole process group, as a terminal's Ctrl-C does (SIGTERM: as kill does)
        os.killpg(proc.pid, sig) if sig == signal.SIGINT else proc.send_signal(sig)
        out, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        for pid in pids or _pids_of_run(run):      # never leave nodes behind, even on failure
            try:
                os.killpg(pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
    assert proc.returncode == code, out
    name = sig.name
    assert f"outcome=interrupted signal={name}" in out, out
    assert f"spawn_robots: logs in {run}" in out and f"spawn_robots: bag in {bag}" in out, out
    assert (run / "outcome.txt").read_text().startswith(f"outcome=interrupted signal={name}")
    assert "Traceback" not in out
    assert _wait(lambda: not [p for p in pids if os.path.exists(f"/proc/{p}")], 10), \
        "processes left behind"
    assert (bag / "metadata.yaml").is_file(), "the recorder finalized the bag"


def test_corpus_size() -> None:
    assert len(EXPERIMENT_CASES) + len(PREPARE_CASES) + len(SPAWN_CASES) >= 60
    ids = [c.id for c in EXPERIMENT_CASES + PREPARE_CASES + SPAWN_CASES]
    assert len(set(ids)) == len(ids)
