#!/usr/bin/env python3
"""Is a corner of width 2 eta passable at all under d_c, d_o, d_l, d_n? (docs/BEYOND.md)

    scripts/corner_feasibility.py [--preset simulation] [--angle 90] [--widths 0.21 0.25 ...]

A necessary condition for a connected group to get round a corner: when the last robot is
still before the corner's bisector and every other robot is past it, the last robot keeps a
preserved link to one of them. That link straddles the bisector, is between d_c and d_n long,
both ends are at least d_o from the walls, and its line of sight keeps d_l from the inner
corner (the reflex vertex, on the inside of the turn). The script maximizes that clearance
over links with both ends on the outer walls (where it is largest), on a 4 mm grid, for a
corner of the given angle between two straight corridors of width 2 eta (the walls idealized
as lines), and says whether it reaches d_l.
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np


def _seg_dist(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d = b - a
    t = np.clip(np.sum((p - a) * d, -1) / np.sum(d * d, -1), 0.0, 1.0)
    return np.linalg.norm(a + t[..., None] * d - p, axis=-1)


def best_clearance(eta: float, angle: float, d_c: float, d_o: float, d_n: float,
                   reach: float = 2.0, step: float = 0.004) -> float:
    """Largest signed clearance [m] of the inner corner from a straddling link (see above);
    -inf when no admissible link exists. Leg 1 runs along +x to the corner, leg 2 leaves it
    turned left by ``angle`` [rad]; the centrelines meet at the origin."""
    if eta < d_o:
        return -math.inf
    e1 = np.array([1.0, 0.0])
    e2 = np.array([math.cos(angle), math.sin(angle)])
    n1, n2 = np.array([0.0, 1.0]), np.array([-e2[1], e2[0]])      # left normals
    # inner corner: intersection of the left walls (offset +eta along the left normals)
    m = np.array([e1, -e2]).T
    t = np.linalg.solve(m, eta * n2 - eta * n1)
    c = eta * n1 + t[0] * e1
    s = np.arange(-reach, reach, step)
    a = (-(eta - d_o) * n1)[None, :] + s[:, None] * e1                # outer wall of leg 1
    b = (-(eta - d_o) * n2)[None, :] + s[:, None] * e2                # outer wall of leg 2
    bis = (e1 + e2) / np.linalg.norm(e1 + e2)       # normal of the line inner-outer corner
    A, B = np.broadcast_arrays(a[:, None, :], b[None, :, :])
    ok = (A @ bis <= 0.0) & (B @ bis >= 0.0)
    L = np.linalg.norm(B - A, axis=-1)
    ok &= (L >= d_c) & (L <= d_n)
    clr = _seg_dist(c, A, B)
    d = B - A
    side = d[..., 0] * (c[1] - A[..., 1]) - d[..., 1] * (c[0] - A[..., 0])
    clr = np.where(side > 0.0, clr, -clr)          # the inner corner must lie inside the turn
    return float(clr[ok].max()) if ok.any() else -math.inf


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--preset", default="simulation", help="lf_nav.core.params preset")
    ap.add_argument("--angle", type=float, default=90.0, help="corner angle [deg]")
    ap.add_argument("--widths", type=float, nargs="+",
                    default=[0.21, 0.23, 0.25, 0.30, 0.35, 0.40], help="2 eta [m]")
    args = ap.parse_args(argv)
    from lf_nav.core.params import PRESETS
    if args.preset not in PRESETS:
        ap.error(f"--preset must be one of {', '.join(PRESETS)}")
    p = PRESETS[args.preset]
    print(f"preset {args.preset}: d_c {p.d_c}, d_o {p.d_o}, d_l {p.d_l}, d_n {p.d_n}; "
          f"corner {args.angle:g} deg")
    for w in args.widths:
        b = best_clearance(w / 2.0, math.radians(args.angle), p.d_c, p.d_o, p.d_n)
        band = w - 2.0 * p.d_o
        verdict = "feasible" if b >= p.d_l else f"INFEASIBLE (< d_l = {p.d_l:g})"
        print(f"2eta = {w:.3f} m: band for the robot centres {band:.3f} m, best line-of-sight "
              f"clearance of a straddling link {b:.4f} m: {verdict}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
