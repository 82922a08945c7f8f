#!/usr/bin/env python3
"""Collect the corner-study CSVs of docs/BEYOND.md: a new sweep plus an earlier method's rows.

    python scripts/beyond_collect.py [--sweep DIR] --earlier OLD_DIR --label LABEL --out OUT_DIR

For each of fig7.csv, fig8.csv, fig9.csv in DIR (a ``sweep --method paper extended`` folder),
write OUT_DIR/<study>.csv with every row of DIR plus the rows of OLD_DIR/<study>.csv whose
method is ``extended``, relabelled ``LABEL`` (method column and run id). This is how the rows of
the previous default (``extended`` before DETOUR, the same code path as the label
``extended:slide+close+compact+margin+turn`` today) sit beside the new default in one CSV, so
that ``experiment plot --sweep OUT_DIR`` compares the three. Rows of LABEL already in DIR are
kept and the earlier ones with the same run id are dropped. Without --sweep, OUT_DIR gets the
earlier CSVs themselves with their ``extended`` rows relabelled (an ablation screen of the
earlier default, to resume with new labels). With --keep-ablations the earlier rows of every
ablation label (method ``extended:...``) are carried over too, unchanged (unless DIR has the
same run id): the ablation screens of earlier sweeps stay beside the new rows. Nothing else is
changed.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

STUDIES = ("fig7", "fig8", "fig9")


def relabel(row: dict[str, str], label: str) -> dict[str, str]:
    """The row with method ``label``: the run id's ``/extended/`` component becomes ``/label/``."""
    out = dict(row)
    parts = row["run_id"].split("/")
    if "extended" not in parts:
        raise SystemExit(f"run id {row['run_id']!r} has no 'extended' component")
    parts[parts.index("extended")] = label
    out["run_id"] = "/".join(parts)
    out["method"] = label
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sweep", type=Path,
                    help="the new sweep's folder (default: none, the earlier rows only)")
    ap.add_argument("--earlier", type=Path, required=True,
                    help="the folder of the earlier CSVs (their 'extended' rows are taken)")
    ap.add_argument("--label", required=True,
                    help="the method label of the earlier rows, e.g. "
                         "extended:slide+close+compact+margin+turn")
    ap.add_argument("--out", type=Path, required=True, help="where to write the CSVs")
    ap.add_argument("--keep-ablations", action="store_true",
                    help="also carry the earlier rows of every ablation label 'extended:...' "
                         "over, unchanged")
    a = ap.parse_args(argv)
    if not a.label.startswith("extended:"):
        ap.error("--label must be an ablation label 'extended:TERM+...'")
    a.out.mkdir(parents=True, exist_ok=True)
    for st in STUDIES:
        old = a.earlier / f"{st}.csv"
        new = a.sweep / f"{st}.csv" if a.sweep else old
        if not new.is_file():
            continue
        with new.open(newline="") as f:
            reader = csv.DictReader(f)
            fields = list(reader.fieldnames or [])
            rows = [r for r in reader if a.sweep or r.get("method") != "extended"]
        have = {r["run_id"] for r in rows}
        added = 0
        if old.is_file():
            with old.open(newline="") as f:
                for r in csv.DictReader(f):
                    method = r.get("method") or ""
                    keep = a.keep_ablations and a.sweep and method.startswith("extended:")
                    if method == "extended" or keep:
                        r = relabel(r, a.label) if method == "extended" else r
                        if r["run_id"] not in have:
                            rows.append({k: r.get(k, "") for k in fields})
                            have.add(r["run_id"])
                            added += 1
        with (a.out / f"{st}.csv").open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=fields)
            w.writeheader()
            w.writerows(rows)
        print(f"{a.out / f'{st}.csv'}: {len(rows) - added} rows of {new}, {added} earlier rows "
              f"(their 'extended' as {a.label}"
              + (", the ablation labels as they were)" if a.keep_ablations else ")"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
