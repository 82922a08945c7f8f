"""``experiment``: the CLI of the batch runs, the paper's Sec. V parameter studies and their plots.

    experiment run   --world FILE [--seed S] [--no-deactivation] --out DIR
    experiment sweep --study fig7|fig8|fig9|examples|all --out DIR [--seeds 30] [--jobs 2]
                     [--widths ...] [--sensing points|circles] [--backend local|dask]
                     [--scheduler ADDRESS]
    experiment plot  --sweep DIR --out DIR
    experiment plot  --run DIR --out DIR [--steps K ...] [--window XMIN XMAX YMIN YMAX]
    experiment world --study fig7 --width W [--case C] [--seed S] [--sensing M] --out FILE

Installed as the console script ``experiment`` of lf_sim (``ros2 run lf_sim experiment ...``);
also ``python -m lf_sim.experiment`` and ``scripts/experiment.sh``. The studies are
`lf_sim.studies`, the runs and the pool `lf_sim.sweep`, the figures `lf_sim.figures`.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

# Small matrices only: BLAS threads would just fight the process pool for the cores. Takes
# effect when this module is the first to import numpy (the CLI).
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

from lf_nav.core.extended import DEFAULT_TERMS, TERMS  # noqa: E402
from lf_nav.errors import (InputError, check_input_file, check_output_dir,  # noqa: E402
                           cli_main)
from lf_nav.rules import echo, number_problem  # noqa: E402
from lf_sim.backends import BACKENDS, check_backend  # noqa: E402
from lf_sim.figures import plot_run_dir, plot_sweep_dir  # noqa: E402
from lf_sim.studies import (FIG_WIDTHS, METHODS, SENSING_MODES, STUDIES,  # noqa: E402
                            case_by_name, case_world, check_method)
from lf_sim.sweep import run, run_examples, sweep  # noqa: E402


# ---------------------------------------------------------------------------- CLI


def _widths(text: str) -> list[float]:
    try:
        vals = [float(v) for v in text.replace(",", " ").split()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"widths must be numbers, got {text!r}") from None
    if not vals or any(not v > 0 or not math.isfinite(v) for v in vals):
        raise argparse.ArgumentTypeError(f"widths must be positive finite numbers [m], got "
                                         f"{text!r}")
    return vals


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (sub-commands run, sweep, plot, world)."""
    p = argparse.ArgumentParser(
        prog="experiment",
        description="Batch simulation of model (1) with the lf control law: single runs, the "
                    "paper's Sec. V parameter studies (Figs. 7-9) and their plots.",
        epilog="Examples:\n"
               "  experiment run --world worlds/sec6_l_corridor.yaml --out runs/sec6\n"
               "  experiment plot --run runs/sec6 --out runs/sec6/plots\n"
               "  experiment sweep --study fig7 --seeds 30 --jobs 2 --out sweeps/full\n"
               "  experiment plot --sweep sweeps/full --out sweeps/full/plots",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True, metavar="{run,sweep,plot,world}")

    r = sub.add_parser("run", help="simulate one world file; write trajectory.npz and "
                                   "metrics.json",
                       description="Simulate one world until success, stuck or max_steps.")
    r.add_argument("--world", required=True, metavar="FILE", help="world YAML (see "
                   "docs/WORLD_FILE.md)")
    r.add_argument("--seed", type=int, metavar="S", help="override robots.generate.seed")
    r.add_argument("--no-deactivation", action="store_true",
                   help="keep every E_n link (no link deactivation (24); Fig. 7 dashed line)")
    r.add_argument("--max-steps", type=int, metavar="N", help="override the world's max_steps")
    r.add_argument("--method", choices=METHODS,
                   help="override the world's method: paper (the default) or extended "
                        "(docs/BEYOND.md)")
    r.add_argument("--out", required=True, metavar="DIR", help="output directory")
    r.add_argument("--quiet", action="store_true", help="no progress bar")

    s = sub.add_parser("sweep", help="run a parameter study of Sec. V into DIR/<study>.csv",
                       description="Run the Fig. 7, 8 or 9 study (all: the three) on a "
                                   "process pool or a dask cluster (--backend). One CSV row "
                                   "per run, appended as it finishes; re-running the same "
                                   "command resumes.")
    s.add_argument("--study", required=True, choices=(*STUDIES, "examples", "all"),
                   help="fig7, fig8, fig9; examples: the recorded runs behind the Fig. 10 "
                        "snapshots and the Figs. 12-14 time series (DIR/runs/fig10, "
                        "DIR/runs/sec6); all: the three studies and the examples")
    s.add_argument("--sec6-world", metavar="FILE", type=Path,
                   help="Sec. VI world of the sec6 example (default: "
                        "worlds/sec6_l_corridor.yaml of the checkout)")
    s.add_argument("--out", required=True, metavar="DIR", help="directory of the CSV files")
    s.add_argument("--seeds", type=int, default=30, metavar="K",
                   help="random initial groups per width: seeds 0..K-1 (default 30)")
    s.add_argument("--jobs", type=int, default=2, metavar="J",
                   help="worker processes (default 2)")
    s.add_argument("--widths", type=_widths, default=list(FIG_WIDTHS), metavar="'W ...'",
                   help="passage widths 2 eta [m] (default: "
                        + " ".join(f"{w:g}" for w in FIG_WIDTHS) + ")")
    s.add_argument("--cases", nargs="+", metavar="CASE",
                   help="only these curves (fig7: deact no_deact; fig8: phi30_l0-1 phi30_l0-10 "
                        "phi90_l0-1 phi90_l0-10; fig9: M1 M2)")
    s.add_argument("--max-steps", type=int, metavar="N",
                   help="step budget per run (default: envgen.default_max_steps)")
    s.add_argument("--stuck-window", type=int, metavar="K",
                   help="stuck rule window [steps] (default 2000)")
    s.add_argument("--count", type=int, default=10, metavar="N",
                   help="robots per run (default 10, Sec. V)")
    s.add_argument("--sensing", choices=SENSING_MODES, default="points",
                   help="obstacle sensing: points = 360 rays, O_i sampled, u_bar_obs (44) "
                        "over the points (default); circles = the detected circles, "
                        "u_bar_obs of Appendix D (exact for the Fig. 6 worlds)")
    s.add_argument("--method", nargs="+", default=["paper"], metavar="METHOD",
                   help="control law(s): paper (default), extended, or an ablation "
                   f"extended:TERM+... (terms: {', '.join(TERMS)}; extended = "
                   f"{'+'.join(DEFAULT_TERMS)}); "
                   "'--method paper extended' runs both into one CSV (column 'method')")
    s.add_argument("--free-path", type=float, default=0.0, metavar="M",
                   help="metres of free path after the finish line, where the leader stops; "
                   "runs go on after success until the group regroups (regroup_steps; "
                   "default 0: the paper's worlds)")
    s.add_argument("--backend", choices=BACKENDS, default="local",
                   help="where the runs execute: local = a process pool of --jobs workers "
                        "(default); dask = a dask.distributed cluster: the one at --scheduler, "
                        "else a LocalCluster of --jobs workers on this machine. The CSV rows "
                        "are the same (only wall_s and their order differ)")
    s.add_argument("--scheduler", "--address", dest="scheduler", metavar="ADDRESS",
                   help="with --backend dask: the address of a running dask scheduler, e.g. "
                        "tcp://10.0.0.5:8786 (its workers need the same checkout and "
                        "environment; --jobs is then unused). Refused when it does not answer "
                        "within 20 s")
    s.add_argument("--quiet", action="store_true", help="no progress bar")

    q = sub.add_parser("plot", help="draw Figs. 7-9 from a sweep, or Figs. 10, 12-14 from a run",
                       description="PNG figures. --sweep DIR: success rate vs 2 eta per "
                                   "study (fig7/8/9.png), summary.md and report.md (the "
                                   "paper's claims beside ours). --run DIR: snapshots and "
                                   "time series.")
    g = q.add_mutually_exclusive_group(required=True)
    g.add_argument("--sweep", metavar="DIR", help="directory written by 'sweep'")
    g.add_argument("--run", metavar="DIR", help="directory written by 'run'")
    q.add_argument("--out", required=True, metavar="DIR", help="where to write the PNGs")
    q.add_argument("--steps", type=int, nargs="+", metavar="K",
                   help="with --run: the snapshot steps (negative counts from the end; "
                        "default 6 evenly spread)")
    q.add_argument("--window", type=float, nargs=4, metavar=("XMIN", "XMAX", "YMIN", "YMAX"),
                   help="with --run: the snapshot panels' view [m; world frame] (default: "
                        "every position with a 1 m margin)")

    w = sub.add_parser("world", help="write the world file of one study run (Fig. 6)",
                       description="Write the Fig. 6 environment of one study case as a world "
                                   "file, e.g. to run it alone with 'run'.")
    w.add_argument("--study", required=True, choices=tuple(STUDIES))
    w.add_argument("--case", help="curve name (default: the first of the study)")
    w.add_argument("--width", required=True, type=float, metavar="W", help="2 eta [m]")
    w.add_argument("--seed", type=int, default=0)
    w.add_argument("--count", type=int, default=10, help="robots (default 10, Sec. V)")
    w.add_argument("--sensing", choices=SENSING_MODES, default="points",
                   help="obstacle sensing mode written to the file (default points)")
    w.add_argument("--method", choices=METHODS, default="paper",
                   help="method written to the file (default paper)")
    w.add_argument("--free-path", type=float, default=0.0, metavar="M",
                   help="metres of free path after the finish line (a regroup world)")
    w.add_argument("--out", required=True, metavar="FILE")
    for name, sp in sub.choices.items():
        _state_rules(sp, name)
    return p


#: What each sub-command refuses before any work (its ``--help`` epilog; `check_arguments`).
REFUSED = {
    "run": "--out that is a file, lies below a file or cannot be created or written; "
           "--world that does not exist, is a folder or is not a valid world file",
    "sweep": "--out that is a file, lies below a file or cannot be created or written; "
             "--sec6-world that does not exist or is a folder; an unknown --cases, --method "
             "or term; --scheduler without --backend dask",
    "plot": "--out that is a file, lies below a file or cannot be created or written; --run "
            "without trajectory.npz and metrics.json; --sweep that is not a folder or has no "
            "sweep CSV; --steps without --run",
    "world": "--out that is a folder, or whose folder cannot be created or written; an "
             "unknown --case",
}


def rule_text(rule: Mapping[str, Any]) -> str:
    """The words of one `NUMERIC_FLAGS` rule: ``integer >= 1 and <= 256``, ``> 0``."""
    parts = []
    if "lo" in rule:
        parts.append(f"{'>' if rule.get('lo_open') else '>='} {rule['lo']:g}")
    if "hi" in rule:
        parts.append(f"<= {rule['hi']:g}")
    return ("integer " if rule.get("integer") else "finite ") + " and ".join(parts)


def _state_rules(parser: argparse.ArgumentParser, command: str) -> None:
    """Append each numeric flag's rule (from `NUMERIC_FLAGS`, the rules `check_arguments`
    applies) to its help text, and the refusals of `REFUSED` as the epilog."""
    rules = {flag: rule for _, flag, rule in NUMERIC_FLAGS[command]}
    for action in parser._actions:
        flag = next((f for f in action.option_strings if f in rules), None)
        if flag is not None:
            action.help = f"{action.help or flag[2:]} (must be {rule_text(rules[flag])})"
    numbers = ", ".join(f"{flag} {rule_text(rule)}" for flag, rule in rules.items())
    parser.epilog = ("Refused before any work (exit status 2, one line naming the flag and the "
                     f"rule, nothing written): {REFUSED[command]}"
                     + (f"; a number outside its rule ({numbers})." if numbers else "."))


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the process exit code (`lf_nav.errors.cli_main`: 2 bad input,
    130 interrupted, 70 a bug)."""
    args = build_parser().parse_args(argv)
    return cli_main("experiment", lambda: _command(args))


def _command(args: argparse.Namespace) -> int:
    """Check every input (`check_arguments`), then do the work of one sub-command."""
    check_arguments(args)
    if args.command == "run":
        m = run(args.world, Path(args.out), seed=args.seed,
                deactivation=not args.no_deactivation, max_steps=args.max_steps,
                method=args.method, progress=not args.quiet)
        print(json.dumps(m))
        print(f"wrote {Path(args.out) / 'trajectory.npz'} and "
              f"{Path(args.out) / 'metrics.json'}", file=sys.stderr)
    elif args.command == "sweep":
        for st in _studies(args.study):
            path = sweep(st, Path(args.out), seeds=args.seeds, jobs=args.jobs,
                         widths=args.widths, cases=args.cases, max_steps=args.max_steps,
                         window=args.stuck_window, count=args.count,
                         sensing=args.sensing, methods=tuple(dict.fromkeys(args.method)),
                         free_path=args.free_path, progress=not args.quiet,
                         backend=args.backend, scheduler=args.scheduler)
            print(f"wrote {path}", file=sys.stderr)
        if args.study in ("all", "examples"):
            for d in run_examples(Path(args.out), sec6_world=args.sec6_world,
                                  progress=not args.quiet):
                print(f"wrote {d}", file=sys.stderr)
    elif args.command == "plot":
        files = (plot_sweep_dir(Path(args.sweep), Path(args.out)) if args.sweep
                 else plot_run_dir(Path(args.run), Path(args.out), steps=args.steps,
                                   window=args.window))
        for f in files:
            print(f"wrote {f}", file=sys.stderr)
    elif args.command == "world":
        from lf_sim.model.world import dump_world
        case = case_by_name(args.study, args.case) if args.case else STUDIES[args.study][0]
        mapping = case_world(case, args.width, args.seed, count=args.count,
                             sensing=args.sensing, method=args.method,
                             free_path=args.free_path)
        from lf_sim.model.world import world_from_mapping
        world_from_mapping(mapping, source=f"{case.study}/{case.name} w={args.width:g}")
        dump_world(mapping, Path(args.out))
        print(f"wrote {args.out}", file=sys.stderr)
    return 0


def _studies(study: str) -> Iterable[str]:
    return STUDIES if study == "all" else () if study == "examples" else (study,)


#: The numeric flags of each sub-command: (attribute, flag, rule arguments of
#: `lf_nav.rules.number_problem`).
NUMERIC_FLAGS: dict[str, tuple[tuple[str, str, dict], ...]] = {
    "run": (("seed", "--seed", {"lo": 0, "integer": True}),
            ("max_steps", "--max-steps", {"lo": 1, "integer": True})),
    "sweep": (("seeds", "--seeds", {"lo": 1, "integer": True}),
              ("jobs", "--jobs", {"lo": 1, "hi": 256, "integer": True}),
              ("max_steps", "--max-steps", {"lo": 1, "integer": True}),
              ("stuck_window", "--stuck-window", {"lo": 1, "integer": True}),
              ("count", "--count", {"lo": 1, "hi": 1000, "integer": True}),
              ("free_path", "--free-path", {"lo": 0})),
    "plot": (),
    "world": (("width", "--width", {"lo": 0, "lo_open": True}),
              ("seed", "--seed", {"lo": 0, "integer": True}),
              ("count", "--count", {"lo": 1, "hi": 1000, "integer": True}),
              ("free_path", "--free-path", {"lo": 0})),
}


def check_arguments(args: argparse.Namespace) -> None:
    """Refuse bad input before any work and before anything is written: the output path
    first, then the input files, then the values (each numeric flag's range).

    Raises
    ------
    lf_nav.errors.InputError
        Naming the flag, the rule and the value.
    """
    if args.command == "world":
        out = Path(args.out)
        if out.is_dir():
            raise InputError(f"--out {args.out!r} is a folder; 'world' writes a file")
        check_output_dir(out.parent if str(out.parent) else Path("."), f"--out {args.out!r}: "
                         "its folder")
    else:
        check_output_dir(args.out)
    _check_files(args)
    for attr, flag, rule in NUMERIC_FLAGS[args.command]:
        value = getattr(args, attr)
        problem = None if value is None else number_problem(value, **rule)
        if problem:
            raise InputError(f"{flag} {problem} (got {echo(value)})")
    _check_choices(args)


def _check_files(args: argparse.Namespace) -> None:
    if args.command == "run":
        check_input_file(args.world, "--world")
    elif args.command == "sweep" and args.sec6_world is not None:
        check_input_file(args.sec6_world, "--sec6-world")
    elif args.command == "plot":
        flag, folder = ("--sweep", args.sweep) if args.sweep else ("--run", args.run)
        d = Path(folder)
        if not d.is_dir():
            raise InputError(f"{flag} {folder!r} " + ("is a file, not a folder" if d.exists()
                                                      else "does not exist"))
        if args.run:
            for name in ("trajectory.npz", "metrics.json"):
                check_input_file(d / name, f"--run {folder!r}: its")


def _flag(flag: str, check: Callable[..., object], *values: object) -> None:
    """Run ``check(*values)``; its InputError is re-raised naming ``flag``."""
    try:
        check(*values)
    except InputError as e:
        raise InputError(f"{flag}: {e}") from None


def _check_choices(args: argparse.Namespace) -> None:
    if args.command == "sweep":
        check_backend(args.backend, args.scheduler)
        for label in args.method:
            _flag("--method", check_method, label)
        for c in args.cases or ():
            studies = [st for st in _studies(args.study) if any(k.name == c for k in STUDIES[st])]
            if not studies:
                choices = sorted({k.name for st in _studies(args.study) for k in STUDIES[st]})
                raise InputError(f"--cases: unknown case {c!r} of --study {args.study} "
                                 f"(choices: {', '.join(choices) or 'none'})")
    elif args.command == "world" and args.case:
        _flag("--case", case_by_name, args.study, args.case)
    elif args.command == "plot":
        if args.sweep and (args.steps or args.window):
            raise InputError("--steps and --window go with --run, not --sweep")
        if args.window and not (all(math.isfinite(v) for v in args.window)
                                and args.window[0] < args.window[1]
                                and args.window[2] < args.window[3]):
            raise InputError(f"--window needs finite XMIN < XMAX and YMIN < YMAX (got "
                             f"{args.window})")


if __name__ == "__main__":
    sys.exit(main())
