"""How long is the file when the group clears the obstacles? A regroup run, sample by sample.

    scripts/regroup_profile.py RUN_DIR [--every K]

RUN_DIR is an ``experiment run --out`` folder of a regroup world (``--free-path M``;
trajectory.npz and metrics.json). Printed for the clear sample (``clear_step``), the cohesive
one (``clear_step + regroup_steps``) and every K-th sample in between (default 100):
- the spread, the largest distance of a robot from the centroid (``lf_sim.model.metrics.spread``,
  the definition the regroup metric uses) against the cohesion radius d_n sqrt(N) / 2;
- the file length: the arc length along the leader's path from the last robot to the leader;
- the leader's distance to the end of its path (0: it has stopped there);
- the links of the file: the distances between robots consecutive in arc length [m].
docs/BEYOND.md ("Regrouping") quotes this output. Exit 2 on a folder that is not a run or a
run that never cleared the obstacles.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run", type=Path, help="an `experiment run --out` folder of a regroup world")
    ap.add_argument("--every", type=int, default=100,
                    help="print every K-th sample between clear and cohesive (integer >= 1, "
                    "default 100)")
    a = ap.parse_args(argv)
    npz, mj = a.run / "trajectory.npz", a.run / "metrics.json"
    for f in (npz, mj):
        if not f.is_file():
            print(f"regroup_profile: {f}: no such file (RUN_DIR must be an `experiment run "
                  "--out` folder)", file=sys.stderr)
            return 2
    if a.every < 1:
        print(f"regroup_profile: --every must be an integer >= 1 (got {a.every})",
              file=sys.stderr)
        return 2
    m = json.loads(mj.read_text())
    clear = m.get("clear_step")
    if clear is None:
        print(f"regroup_profile: {mj}: the run never cleared the obstacles (no clear_step; a "
              "regroup world is written by `experiment world --free-path M`)", file=sys.stderr)
        return 2

    from lf_nav.core.leader import arc_lengths_of
    from lf_sim.model.metrics import cohesion_radius, spread
    from lf_sim.model.obstacles import path_length
    from lf_sim.model.world import WorldError, load_world

    z = np.load(npz)
    try:
        world = load_world(Path(str(z["world"])))
    except (OSError, WorldError) as e:
        print(f"regroup_profile: {z['world']}: {e}", file=sys.stderr)
        return 2
    positions, leader, path = z["positions"], int(z["leader"]), np.asarray(z["path"], float)
    n = positions.shape[1]
    end = path_length(path)
    radius = cohesion_radius(world.params, n)
    regroup = m.get("regroup_steps")
    last = positions.shape[0] - 1
    stop = clear + regroup if regroup is not None else last
    print(f"run: {m.get('outcome')} at step {m.get('steps')}, method {m.get('method')}; clear "
          f"at sample {clear}, regroup_steps {regroup}; cohesion radius {radius:.3f} m")
    ks = sorted({clear, min(stop, last), *range(clear, min(stop, last) + 1, a.every)})
    for k in ks:
        x = positions[k]
        arc = arc_lengths_of(x, path)
        order = np.argsort(arc)
        links = np.linalg.norm(np.diff(x[order], axis=0), axis=1)
        tags = [t for t, on in (("clear", k == clear),
                                ("cohesive", k == stop and regroup is not None)) if on]
        tag = f" ({', '.join(tags)})" if tags else ""
        print(f"k {k}{tag}: spread {spread(x):.3f} m, file {arc[leader] - arc[order[0]]:.3f} m, "
              f"leader {end - arc[leader]:.3f} m before its path end; links [m]: "
              + " ".join(f"{d:.2f}" for d in links))
    return 0


if __name__ == "__main__":
    sys.exit(main())
