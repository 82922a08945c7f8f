#!/usr/bin/env python3
"""Break each compiled kernel of the core on purpose and check that its tests fail.

    scripts/check_kernel_tests.py [--tests tests/test_core_kernels.py] [--only NAME ...]

For each mutation below (one small edit of one kernel: a bound off by a factor, a wrong sign,
a dropped clamp), the script copies ``ros2_ws/src/lf_nav`` into a temporary folder, applies
the edit, and runs the given test files against the copy (``PYTHONPATH``, a fresh numba cache
per mutation, so nothing stale is loaded). A mutation is *killed* when the tests fail. It
prints one line per mutation and a summary, and exits 1 if any mutation survived. Each
mutation recompiles the kernels the tests reach (about 30-60 s of CPU); run it after
``source scripts/env.sh``. Not part of ``scripts/test.sh`` (it takes minutes).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CORE = "lf_nav/core"

#: (name, module file, exact text, replacement): each must occur exactly once.
MUTATIONS = [
    ("point_segment_dist clamp", "geometry.py",
     "t = min(max((apx * abx + apy * aby) / den, 0.0), 1.0)",
     "t = min(max((apx * abx + apy * aby) / den, 0.0), 0.9)"),
    ("segment_segment_dist crossing", "geometry.py",
     "    if o1 * o2 < 0.0 and o3 * o4 < 0.0:\n        return 0.0",
     "    if o1 * o2 < 0.0 and o3 * o4 < 0.0:\n        return d"),
    ("point_triangle_dist inside", "geometry.py",
     "(c1 <= 0.0 and c2 <= 0.0 and c3 <= 0.0):\n        return 0.0",
     "(c1 <= 0.0 and c2 <= 0.0 and c3 <= 0.0):\n        return 0.01"),
    ("ray_hits range (9)", "sensing.py",
     "        if not t[k] <= d_s:                                                 # (9)",
     "        if not t[k] <= 0.9 * d_s:                                           # (9)"),
    ("targeted_hits occlusion (10)", "sensing.py",
     "        if dist <= t:\n", "        if dist <= 2.0 * t:\n"),
    ("sensed_pair LOS (8)", "sensing.py",
     "segs) >= d_l - LOS_ROUNDOFF)", "segs) >= 0.5 * d_l)"),
    ("deactivated (18) d_del", "deactivation.py",
     "cand = cr * cr <= dd2 * rj2 and", "cand = cr * cr <= 4.0 * dd2 * rj2 and"),
    ("deactivated (19) triangle clearance", "deactivation.py",
     "if point_triangle_dist(ox, oy, ax, ay, bx, by) < d_l:",
     "if point_triangle_dist(ox, oy, ax, ay, bx, by) < 0.5 * d_l:"),
    ("dphi_col_z (27)", "potentials.py",
     "(((2.0 * zr * nz - zr2) * d1", "(((2.0 * zr * nz + zr2) * d1"),
    ("dbarrier", "potentials.py",
     "/ (w * w * (dr - d0))", "/ (w * (dr - d0))"),
    ("follower LOS target (29)-(30)", "potentials.py",
     "if oj >= 0 and (bj < best or (bj == best and oj < ot)):", "if oj >= 0:"),
    ("u_bar_con1 (36)", "bounds.py",
     "max(0.5 * (d_n - math.sqrt(r2_back)), 0.0)", "max(0.6 * (d_n - math.sqrt(r2_back)), 0.0)"),
    ("u_bar_obs_points (44)", "bounds.py",
     "t = min(t, b - math.sqrt(d_o * d_o - l2))", "t = min(t, b - 0.5 * math.sqrt(d_o * d_o - l2))"),
    ("u_bar_los (45) side", "bounds.py",
     "if g * s > 0.0 and abs(g)", "if g * s < 0.0 and abs(g)"),
    ("leader carrot clamp", "leader.py",
     "return min(s_star + lookahead, s0[k])", "return s_star + lookahead"),
    ("control_step (49) drops the LOS bound", "controller.py",
     "u_bar = min(con1, con2, col, b_obs, b_los, limit)",
     "u_bar = min(con1, con2, col, b_obs, limit)"),
    # the extended method (docs/BEYOND.md); run with
    #   --tests tests/test_core_theorems.py tests/test_core_extended.py
    ("extended: the paper direction's bound applied along the extended one", "controller.py",
     "            v, bounds = w, b_w", "            v = w"),
    ("extended: MARGIN widens (44) instead of narrowing it", "controller.py",
     "margin_o = MARGIN_FRACTION * p.d_o if ext & MARGIN else 0.0",
     "margin_o = -MARGIN_FRACTION * p.d_o if ext & MARGIN else 0.0"),
    ("extended: SLIDE keeps the inward component", "extended.py",
     "        return wx - d * nx, wy - d * ny", "        return wx, wy"),
    ("extended: CLOSE pulls away from j*", "extended.py",
     "                wx += CLOSE_GAIN * s * ux", "                wx -= CLOSE_GAIN * s * ux"),
    ("extended: TURN takes a turned direction with the unturned bound", "controller.py",
     "                best, v, bounds = b_w[5], w, b_w", "                best, v = b_w[5], w"),
    ("extended: DETOUR takes a turned direction with the unturned bound", "controller.py",
     "                    best, v, bounds = b_d[5] * c, d, b_d",
     "                    best, v = b_d[5] * c, d"),
    ("extended: DETOUR heads for a taut link with the blocked direction's bound",
     "controller.py", "                            v, bounds = d, b_d",
     "                            v = d"),
    ("extended: GATHER leaves the neighbours behind at the paper's rest length",
     "extended.py", "every = (ext & GATHER) != 0", "every = False"),
    ("extended: WAIT without its floor", "extended.py",
     "return limit * min(max(f, WAIT_FLOOR), 1.0)", "return limit * min(max(f, 0.0), 1.0)"),
]


def run_one(name: str, module: str, old: str, new: str, tests: list[str]) -> tuple[bool, float]:
    """Apply one mutation to a copy of lf_nav and run the tests; (killed, seconds)."""
    with tempfile.TemporaryDirectory(prefix="lf-mutant-") as tmp:
        pkg = Path(tmp) / "lf_nav"
        shutil.copytree(ROOT / "ros2_ws/src/lf_nav", pkg,
                        ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        path = pkg / CORE / module
        text = path.read_text()
        if text.count(old) != 1:
            raise SystemExit(f"mutation {name!r}: the text occurs {text.count(old)} times in "
                             f"{module}, expected once (update MUTATIONS)")
        path.write_text(text.replace(old, new))
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join([str(pkg), str(ROOT / "ros2_ws/src/lf_sim"),
                                             env.get("PYTHONPATH", "")])
        env["NUMBA_CACHE_DIR"] = str(Path(tmp) / "numba")
        t0 = time.perf_counter()
        res = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider",
                              "-o", "addopts=", *tests], cwd=ROOT, env=env,
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        probe = subprocess.run([sys.executable, "-c", "import lf_nav.core as c; print(c.__file__)"],
                               cwd=ROOT, env=env, stdout=subprocess.PIPE, text=True)
        if not probe.stdout.startswith(str(pkg)):
            raise SystemExit(f"the tests did not import the mutant ({probe.stdout.strip()})")
        return res.returncode != 0, time.perf_counter() - t0


def main() -> int:
    """Run the mutations, print the table."""
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tests", nargs="+", default=["tests/test_core_kernels.py"],
                    help="test files to run against each mutant")
    ap.add_argument("--only", nargs="+", help="run only the mutations whose name contains "
                    "one of these strings")
    args = ap.parse_args()
    chosen = [m for m in MUTATIONS if not args.only or any(s in m[0] for s in args.only)]
    if not chosen:
        ap.error("--only matches no mutation")
    survived = []
    for name, module, old, new in chosen:
        killed, secs = run_one(name, module, old, new, args.tests)
        print(f"{'killed  ' if killed else 'SURVIVED'} {name} ({module}, {secs:.0f} s)",
              flush=True)
        if not killed:
            survived.append(name)
    print(f"{len(chosen) - len(survived)}/{len(chosen)} mutations killed by {' '.join(args.tests)}")
    return 1 if survived else 0


if __name__ == "__main__":
    sys.exit(main())
