"""``experiment``: the CLI of the batch runs, the paper's Sec. V parameter studies and their plots.

    experiment run   --world FILE [--seed S] [--no-deactivation] --out DIR
    experiment sweep --study fig7|fig8|fig9|examples|all --out DIR [--seeds 30] [--jobs 2]
                     [--widths ...] [--sensing points|circles]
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
import os
import sys
from pathlib import Path
from typing import Iterable, Sequence

# Small matrices only: BLAS threads would just fight the process pool for the cores. Takes
# effect when this module is the first to import numpy (the CLI).
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

from lf_sim.figures import plot_run_dir, plot_sweep_dir  # noqa: E402
from lf_sim.studies import (FIG_WIDTHS, METHODS, SENSING_MODES, STUDIES,  # noqa: E402
                            case_by_name, case_world)
from lf_sim.sweep import run, run_examples, sweep  # noqa: E402


# ---------------------------------------------------------------------------- CLI


def _widths(text: str) -> list[float]:
    try:
        vals = [float(v) for v in text.replace(",", " ").split()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"widths must be numbers, got {text!r}") from None
    if not vals or any(v <= 0 for v in vals):
        raise argparse.ArgumentTypeError("widths must be positive numbers [m]")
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
                                   "process pool. One CSV row per run, appended as it "
                                   "finishes; re-running the same command resumes.")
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
                   "extended:TERM+... (terms: slide, close, compact, cohesion, wait); "
                   "'--method paper extended' runs both into one CSV (column 'method')")
    s.add_argument("--free-path", type=float, default=0.0, metavar="M",
                   help="metres of free path after the finish line, where the leader stops; "
                   "runs go on after success until the group regroups (regroup_steps; "
                   "default 0: the paper's worlds)")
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
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the process exit code."""
    args = build_parser().parse_args(argv)
    from lf_sim.model.world import WorldError
    try:
        if args.command == "run":
            m = run(args.world, Path(args.out), seed=args.seed,
                    deactivation=not args.no_deactivation, max_steps=args.max_steps,
                    method=args.method, progress=not args.quiet)
            print(json.dumps(m))
            print(f"wrote {Path(args.out) / 'trajectory.npz'} and "
                  f"{Path(args.out) / 'metrics.json'}", file=sys.stderr)
        elif args.command == "sweep":
            studies: Iterable[str] = (STUDIES if args.study == "all" else
                                      () if args.study == "examples" else (args.study,))
            for st in studies:
                cases = args.cases
                if cases:
                    for c in cases:
                        if args.study != "all":
                            case_by_name(st, c)
                path = sweep(st, Path(args.out), seeds=args.seeds, jobs=args.jobs,
                             widths=args.widths, cases=cases, max_steps=args.max_steps,
                             window=args.stuck_window, count=args.count,
                             sensing=args.sensing, methods=tuple(dict.fromkeys(args.method)),
                             free_path=args.free_path, progress=not args.quiet)
                print(f"wrote {path}", file=sys.stderr)
            if args.study in ("all", "examples"):
                for d in run_examples(Path(args.out), sec6_world=args.sec6_world,
                                      progress=not args.quiet):
                    print(f"wrote {d}", file=sys.stderr)
        elif args.command == "plot":
            if args.sweep and (args.steps or args.window):
                raise ValueError("--steps and --window go with --run, not --sweep")
            if args.window and not (args.window[0] < args.window[1]
                                    and args.window[2] < args.window[3]):
                raise ValueError(f"--window needs XMIN < XMAX and YMIN < YMAX, got "
                                 f"{args.window}")
            files = (plot_sweep_dir(Path(args.sweep), Path(args.out)) if args.sweep
                     else plot_run_dir(Path(args.run), Path(args.out), steps=args.steps,
                                       window=args.window))
            for f in files:
                print(f"wrote {f}", file=sys.stderr)
        elif args.command == "world":
            from lf_sim.model.world import dump_world
            case = case_by_name(args.study, args.case) if args.case else STUDIES[args.study][0]
            dump_world(case_world(case, args.width, args.seed, count=args.count,
                                  sensing=args.sensing, method=args.method,
                                  free_path=args.free_path), Path(args.out))
            print(f"wrote {args.out}", file=sys.stderr)
    except WorldError as e:
        print(f"experiment: {e}", file=sys.stderr)
        return 2
    except (ValueError, FileNotFoundError) as e:
        print(f"experiment: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
