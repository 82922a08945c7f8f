"""``ros2 run lf_sim analyze BAG --out DIR [--world FILE]``: metrics and figures of a bag.

A CLI (no node: it reads files only). The work is :func:`lf_sim.bag.analysis.analyze_bag`.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Sequence

from lf_nav.errors import cli_main
from lf_sim.bag import checks
from lf_sim.bag.analysis import GRIDS, RULES


def build_parser() -> argparse.ArgumentParser:
    """The analyze command line."""
    p = argparse.ArgumentParser(
        prog="ros2 run lf_sim analyze",
        description="Analyze a bag of the ROS stack: reads every /<robot>/ground_truth, "
                    "resamples it to the control period, and writes DIR/metrics.json (the "
                    "batch simulator's keys, same functions), DIR/analysis.json and the "
                    "figures trajectories.png, time_series.png (Figs. 12-14) and "
                    "snapshots.png (Fig. 15 style). Refuses bags without ground truth.",
        epilog="Refused before any work (exit status 2, one line, nothing written): an --out "
               "that is a file, lies below a file or in a folder that cannot be written; a BAG "
               "that does not exist or is not a readable, complete rosbag2 MCAP bag (a "
               "truncated one names the recover command); a --world that does not exist, is "
               "a folder or is not a valid world file; --snapshots below 1.")
    p.add_argument("bag", help="bag directory (metadata.yaml + .mcap)")
    p.add_argument("--out", required=True,
                   help="output directory (created; may exist; must not be a file)")
    p.add_argument("--world", default=None, metavar="FILE",
                   help="world file of the run, overriding the world stored in the bag; bags "
                        "without one (recorded before, or without a world): default "
                        "BAG/world.yaml, then BAG/../world.yaml, then the world_file of "
                        "BAG/../params.yaml")
    p.add_argument("--grid", choices=GRIDS, default="period",
                   help="time grid: multiples of the control period T (default) or the first "
                        "robot's ground-truth stamps")
    p.add_argument("--snapshots", type=int, default=6,
                   help=checks.with_rule("panels of snapshots.png", RULES, "--snapshots", 6))
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run lf_sim analyze``."""
    args = build_parser().parse_args(sys.argv[1:] if argv is None else list(argv))
    return cli_main("analyze", lambda: analyze(args))


def analyze(args: argparse.Namespace) -> int:
    """Analyze (its inputs checked first, `lf_sim.bag.analysis.check_inputs`), print the
    metrics."""
    from lf_sim.bag.analysis import analyze_bag
    metrics = analyze_bag(args.bag, args.out, world=args.world, grid=args.grid,
                          snapshots=args.snapshots, progress=not args.no_progress)
    print(json.dumps(metrics, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
