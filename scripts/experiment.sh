#!/usr/bin/env bash
# Batch experiments of lf:  scripts/experiment.sh {run,sweep,plot,world} [args ...]
# Same as `ros2 run lf_sim experiment ...`. Sources scripts/env.sh when present (the project's
# environment); otherwise runs with the python on PATH and the source tree on PYTHONPATH.
# See docs/REPRODUCTION.md for the commands that regenerate every figure.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
if [ -f "$ROOT/scripts/env.sh" ] && [ -z "${LF_NO_ENV:-}" ]; then
  # shellcheck disable=SC1091
  source "$ROOT/scripts/env.sh"   # the built workspace: the same import paths as the warm-up,
else                              # so the same numba cache (numba keys it by the file's path)
  export PYTHONPATH="$ROOT/ros2_ws/src/lf_nav:$ROOT/ros2_ws/src/lf_sim${PYTHONPATH:+:$PYTHONPATH}"
fi
export MPLBACKEND=${MPLBACKEND:-Agg}
exec "${PYTHON:-python3}" -m lf_sim.experiment "$@"
