#!/usr/bin/env bash
# Run every test of lf:  scripts/test.sh [pytest args ...]
# Sets up on first use (scripts/setup.sh via scripts/env.sh). Tests run on localhost-only
# discovery; each ROS test leases its own ROS domain (tests/ros_helpers.py).
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
cd "$ROOT"
set +e
python -m pytest -q -p no:cacheprovider --timeout=600 "$@"   # no paths: testpaths in pytest.ini
rc=$?
set -e
if [ "$rc" = 5 ]; then echo "test.sh: pytest collected no tests" >&2; exit 1; fi
exit "$rc"
