#!/usr/bin/env python3
"""The ROS stack at scale (issue #16; a benchmark, not a test): the targets' table.

    python benchmarks/bench_scale.py [--duration S] [--out DIR] [--rows ROW ...]

Each row is ``N:MODE[:SPAWN ARGS]``, MODE ``lockstep`` or ``rtf1``, e.g. ``50:lockstep`` (the
script's own choice of processes), ``20:lockstep:--processes 2``. Each runs
`bench_stack.run_one` (the open world of benchmarks/bench_stack.py, Sec. VI parameters, no
bag) and the table gives: real-time factor; periods held for latency (``held_periods``, in %
of N x steps) and late commands; wall seconds from the spawn command to t = 0 (``ready``) and
the start-up gate's part of it; total proportional set size of the run's processes (shared
pages counted once) and their number; the load average after the run. Writes DIR/scale.json.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_stack import run_one  # noqa: E402

#: The targets of issue #16 and the rows around them.
DEFAULT_ROWS = ["7:lockstep", "7:lockstep:--processes 1", "7:lockstep:--processes 3",
                "20:lockstep", "20:lockstep:--processes 1", "20:lockstep:--processes 3",
                "50:lockstep", "50:lockstep:--processes 2", "20:rtf1",
                "20:rtf1:--processes 3", "50:rtf1"]


def parse_row(row: str) -> tuple[int, str, list[str]]:
    n, mode, *rest = row.split(":", 2)
    if mode not in ("lockstep", "rtf1") or not n.isdigit() or int(n) < 1:
        raise SystemExit(f"bench_scale: bad row {row!r}: want N:lockstep|rtf1[:SPAWN ARGS]")
    return int(n), mode, shlex.split(rest[0]) if rest else []


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=20.0, help="sim seconds per run")
    ap.add_argument("--out", default=None, help="output folder (default: a temp folder)")
    ap.add_argument("--domain", type=int, default=97, help="ROS domain of the runs")
    ap.add_argument("--rows", nargs="+", default=DEFAULT_ROWS, metavar="N:MODE[:ARGS]")
    args = ap.parse_args(argv)
    rows = [parse_row(r) for r in args.rows]
    out = Path(args.out or tempfile.mkdtemp(prefix="lf_scale_"))
    out.mkdir(parents=True, exist_ok=True)
    results = []
    print("| N | mode | spawn args | processes | RTF | held periods | late commands | "
          "ready [s] (gate) | total PSS [MiB] | load after |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for i, (n, mode, spawn) in enumerate(rows):
        (out / f"row{i}").mkdir(exist_ok=True)
        r = run_one(n, mode, args.duration, out / f"row{i}", args.domain, spawn, False)
        results.append(r)
        steps, held = r.get("steps") or 0, r.get("held_periods")
        share = f"{held} ({100.0 * held / (n * steps):.2f} %)" if held is not None and steps \
            else "-"
        print(f"| {n} | {mode} | {' '.join(spawn) or '-'} | {r['process_count']} | {r['rtf']} "
              f"| {share} | {r.get('late_commands')} | {r.get('ready_after')} "
              f"({r.get('startup_time')}) | {r['total_pss_mib']} | {r['loadavg_after'][0]} |",
              flush=True)
        (out / "scale.json").write_text(json.dumps(results, indent=1))
    print(f"wrote {out / 'scale.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
