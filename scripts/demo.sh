#!/usr/bin/env bash
# The paper's Sec. VI experiment end to end on the ROS 2 stack: 7 robots through the L-shaped
# corridor (worlds/sec6_l_corridor.yaml), lockstep, recorded, then analyzed into figures.
# The nodes run composed (one process, one executor: the same simulator, mocap, sensor and 7
# controller nodes, each controller still seeing only its own topics), which is the faster mode
# on a quiet 2-core machine; pass --separate to run one process per node instead.
#
#   scripts/demo.sh [OUT [--separate] [SPAWN_ARGS ...]]   (default OUT = out/demo; it is replaced)
#
# SPAWN_ARGS go to spawn_robots.sh, e.g. --duration 30 for a short smoke run. They are checked
# (spawn_robots.sh --check) before OUT is replaced: a refused argument leaves OUT as it was.
# Prints the run's one-line outcome and the paths of the figures. Exit status: spawn_robots.sh's
# (0 success, 1 stuck, 2 bad input or a node that exited early, 130 / 143 interrupted).
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
OUT=${1:-"$ROOT/out/demo"}
[ $# -gt 0 ] && shift
MODE=(--composed)
if [ "${1:-}" = --separate ]; then MODE=(); shift; fi
# The simulated bases' cmd_vel watchdog is 0.1 s, not the Kobuki's default 0.6 s: the braking
# plan keeps a robot whose controller dies on its step for either (docs/CONTROLLER.md, "A
# controller that dies"), but with 0.6 s each 0.5 s period covers less than half a step and the
# run needs more than the world's 8,000 periods. Poses and ground truth at 10 Hz, not the
# lockstep default of the period boundaries (2 Hz): the same run, but the bag then shows the
# motion between boundaries, which the analysis checks and plots. Later SPAWN_ARGS win.
SPAWN=("$ROOT/scripts/spawn_robots.sh" 7 --world "$ROOT/worlds/sec6_l_corridor.yaml" --lockstep
       "${MODE[@]}" --cmd-vel-timeout 0.1 --mocap-rate 10 --out "$OUT" "$@")
# The old OUT (with its bag) goes only after the arguments are accepted; checked with --no-bag,
# since OUT/bag of the previous demo is still there.
"${SPAWN[@]}" --no-bag --check >/dev/null || exit 2
rm -rf "$OUT"
set +e
"${SPAWN[@]}" --bag "$OUT/bag"
rc=$?
set -e
if [ ! -f "$OUT/outcome.txt" ]; then
  echo "demo: the run produced no outcome (exit $rc)" >&2
  [ "$rc" = 0 ] && exit 1
  exit "$rc"
fi
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"
EXES=$(ros2 pkg executables lf_sim 2>/dev/null || true)
if [[ " ${EXES//$'\n'/ } " == *" analyze "* ]] && [ -d "$OUT/bag" ]; then
  ros2 run lf_sim analyze "$OUT/bag" --out "$OUT/analysis" --no-progress >"$OUT/analysis.log" \
    2>&1 || echo "demo: analysis failed, see $OUT/analysis.log" >&2
else
  echo "demo: WARNING: lf_sim analyze or the bag is not available; no figures" >&2
fi
echo "demo: outcome: $(cat "$OUT/outcome.txt")"
if [ -d "$OUT/analysis" ]; then
  for f in "$OUT"/analysis/*.png "$OUT"/analysis/*.json; do
    [ -e "$f" ] && echo "demo: $f"
  done
fi
exit "$rc"
