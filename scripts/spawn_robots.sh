#!/usr/bin/env bash
# Spawn the ROS 2 stack for one run: simulator, mocap, sensor, recorder and N controllers.
#
#   scripts/spawn_robots.sh N [--world FILE] [--params FILE] [--bag DIR | --no-bag]
#                             [--duration S] [--rtf X | --lockstep] [--out DIR]
#                             [--physics-rate HZ] [--mocap-rate HZ] [--timeout S]
#                             [--composed] [--exchange-rate HZ] [--method paper|extended]
#
#   N             number of robots; must match the world, or the world uses robots: {generate}
#   --world       world file (default worlds/sec6_l_corridor.yaml)
#   --params      extra ROS params file given to every node after the generated one
#   --bag DIR     record a bag there (default RUN/bag); --no-bag records nothing
#   --duration S  end after S seconds of sim time (default: the world's max_steps * T)
#   --rtf X       free-running at X times real time (default 1); --lockstep: as fast as the
#                 controllers allow, deterministic
#   --out DIR     run folder: params.yaml, status.json, ground_truth.csv, one log per process
#                 (default out/runs/<date>-<pid>)
#   --timeout S   wall-clock limit of the whole run (default none)
#   --composed    simulator, mocap, sensor and the N controllers in one process and one
#                 executor (the same nodes; the recorder stays apart)
#   --exchange-rate HZ  rate of /clock, odom, tick_done and cmd_vel latching (default: lockstep
#                 10 Hz at 50 Hz physics and T = 0.5 s, see docs/ROS_STACK.md; free-running
#                 the physics rate); physics integrates in between with the held commands
#   --method M    the controllers' control law: paper or extended (default: the world's
#                 method key, else paper; docs/BEYOND.md)
#
# Runs until the simulator reports finish, stuck or duration, then stops every process (SIGINT,
# then SIGTERM, then SIGKILL to each process group) and prints one line:
#   outcome=success steps=... min_distance=... bag=DIR
# Ctrl-C / SIGTERM stop the run the same way. Exit status: 0 success or --duration reached,
# 1 stuck (or no outcome), 2 bad arguments or a node that refused to start, 130 interrupted.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)

usage() { sed -n '2,28p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; }
die() { echo "spawn_robots: $*" >&2; exit 2; }

[ $# -ge 1 ] || { usage >&2; exit 2; }
case "$1" in -h|--help) usage; exit 0 ;; esac
N=$1; shift
[[ "$N" =~ ^[1-9][0-9]*$ ]] || die "N must be a positive integer, got '$N'"
WORLD="$ROOT/worlds/sec6_l_corridor.yaml"; USER_PARAMS=""; BAG=""; NO_BAG=""; DURATION=0
RTF=1.0; LOCKSTEP=""; OUT=""; PHYSICS=50.0; MOCAP_RATE=""; TIMEOUT=0; COMPOSED=""
EXCHANGE_RATE=""
METHOD=""
while [ $# -gt 0 ]; do
  case "$1" in
    --world) WORLD=$2; shift 2 ;;
    --params) USER_PARAMS=$(realpath "$2"); shift 2 ;;
    --bag) BAG=$2; shift 2 ;;
    --no-bag) NO_BAG=1; shift ;;
    --duration) DURATION=$2; shift 2 ;;
    --rtf) RTF=$2; shift 2 ;;
    --lockstep) LOCKSTEP=1; shift ;;
    --out) OUT=$2; shift 2 ;;
    --physics-rate) PHYSICS=$2; shift 2 ;;
    --mocap-rate) MOCAP_RATE=$2; shift 2 ;;
    --timeout) TIMEOUT=$2; shift 2 ;;
    --composed) COMPOSED=1; shift ;;
    --exchange-rate) EXCHANGE_RATE=$2; shift 2 ;;
    --method) METHOD=$2; shift 2 ;;
    -h|--help) usage; exit 0 ;;
    *) die "unknown option '$1' (see --help)" ;;
  esac
done
[ -f "$WORLD" ] || die "no world file '$WORLD'"
[ -z "$USER_PARAMS" ] || [ -f "$USER_PARAMS" ] || die "no params file '$USER_PARAMS'"

# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"

# A ROS domain: the caller's, or one no other lf run or test holds (same leases as the tests).
if [ -z "${ROS_DOMAIN_ID:-}" ]; then
  mkdir -p /tmp/lf-ros-domain-locks
  for d in $(shuf -i 100-232); do
    exec {LOCK_FD}>"/tmp/lf-ros-domain-locks/$d.lock"
    if flock -n "$LOCK_FD"; then export ROS_DOMAIN_ID=$d; break; fi
    exec {LOCK_FD}>&-
  done
  [ -n "${ROS_DOMAIN_ID:-}" ] || die "no free ROS domain in 100..232"
fi

RUN=${OUT:-"$ROOT/out/runs/$(date +%Y%m%d-%H%M%S)-$$"}
mkdir -p "$RUN"
RUN=$(realpath "$RUN")
if [ -z "$NO_BAG" ]; then
  BAG=${BAG:-"$RUN/bag"}
  mkdir -p "$(dirname "$BAG")"
  BAG=$(realpath -m "$BAG")
  [ ! -e "$BAG" ] || die "bag directory $BAG exists already"
fi

PREP=(--world "$WORLD" --n "$N" --out "$RUN" --rtf "$RTF" --physics-rate "$PHYSICS"
      --duration "$DURATION")
[ -n "$LOCKSTEP" ] && PREP+=(--lockstep)
[ -n "$MOCAP_RATE" ] && PREP+=(--mocap-rate "$MOCAP_RATE")
[ -n "$EXCHANGE_RATE" ] && PREP+=(--exchange-rate "$EXCHANGE_RATE")
[ -n "$METHOD" ] && PREP+=(--method "$METHOD")
python -m lf_sim.launch_tools prepare "${PREP[@]}" >"$RUN/robots.txt" || exit 2

PARAMS=(--params-file "$RUN/params.yaml")
[ -n "$USER_PARAMS" ] && PARAMS+=(--params-file "$USER_PARAMS")

declare -A PIDS=()
ORDER=()
start() {  # start NAME CMD...: own session/process group, log to RUN/NAME.log
  local name=$1; shift
  setsid "$@" >"$RUN/$name.log" 2>&1 </dev/null &
  PIDS[$name]=$!
  ORDER+=("$name")
  echo "$name $!" >>"$RUN/pids.txt"
}

stop_group() {  # stop_group SIGNAL NAME...
  local sig=$1; shift
  for name in "$@"; do
    kill "-$sig" -- "-${PIDS[$name]}" 2>/dev/null || true
  done
}

alive() { kill -0 "$1" 2>/dev/null; }

wait_gone() {  # wait_gone SECONDS NAME...: true when every group has exited in time
  local until=$((SECONDS + $1)); shift
  while [ $SECONDS -le $until ]; do
    local any=""
    for name in "$@"; do
      if kill -0 -- "-${PIDS[$name]}" 2>/dev/null; then any=1; fi
    done
    [ -z "$any" ] && return 0
    sleep 0.1
  done
  return 1
}

CLEANED=""
cleanup() {
  [ -n "$CLEANED" ] && return
  CLEANED=1
  local others=() name
  for name in "${ORDER[@]}"; do [ "$name" != recorder ] && others+=("$name"); done
  if [ ${#others[@]} -gt 0 ]; then
    stop_group INT "${others[@]}"
    wait_gone 5 "${others[@]}" || { stop_group TERM "${others[@]}"; wait_gone 2 "${others[@]}" \
      || stop_group KILL "${others[@]}"; }
  fi
  if [ -n "${PIDS[recorder]:-}" ]; then     # last, so it has everything; it closes the bag
    stop_group INT recorder
    wait_gone 15 recorder || { stop_group TERM recorder; wait_gone 5 recorder \
      || stop_group KILL recorder; }
  fi
  wait 2>/dev/null || true
}
INTERRUPTED=""
trap 'INTERRUPTED=1' INT TERM
trap cleanup EXIT

echo "spawn_robots: $N robots, world $WORLD, $([ -n "$LOCKSTEP" ] && echo lockstep \
  || echo "rtf $RTF"), ROS_DOMAIN_ID=$ROS_DOMAIN_ID, run folder $RUN"

WAIT_NODES=""
if [ -z "$NO_BAG" ]; then
  EXES=$(ros2 pkg executables lf_sim 2>/dev/null || true)
  if [[ " ${EXES//$'\n'/ } " == *" recorder "* ]]; then
    start recorder ros2 run lf_sim recorder --out "$BAG" --ros-args "${PARAMS[@]}"
    WAIT_NODES=recorder
  else
    echo "spawn_robots: WARNING: lf_sim recorder not available, no bag is recorded" >&2
    BAG=""
  fi
fi
SIM_ARGS=()
[ -n "$WAIT_NODES" ] && SIM_ARGS=(-p "wait_for_nodes:=$WAIT_NODES" -p "startup_delay:=1.5")
if [ -n "$COMPOSED" ]; then
  FILES=()
  for ((i = 1; i < ${#PARAMS[@]}; i += 2)); do FILES+=(--params-file "${PARAMS[$i]}"); done
  start simulator ros2 run lf_sim composed --robots "$RUN/robots.txt" "${FILES[@]}" \
    --sim-args "${SIM_ARGS[@]}"
else
  start mocap ros2 run lf_sim mocap --ros-args "${PARAMS[@]}"
  start sensor ros2 run lf_sim sensor --ros-args "${PARAMS[@]}"
  while read -r name role extra; do
    # shellcheck disable=SC2086  # $extra: the leader's -p role:=leader -p path:=[...]
    start "controller_$name" ros2 run lf_nav controller --ros-args -r "__ns:=/$name" \
      "${PARAMS[@]}" $extra
  done <"$RUN/robots.txt"
  start simulator ros2 run lf_sim simulator --ros-args "${PARAMS[@]}" "${SIM_ARGS[@]}"
fi

SIM=${PIDS[simulator]}
START=$SECONDS
FAILED=""
while alive "$SIM" && [ -z "$INTERRUPTED" ]; do
  for name in "${ORDER[@]}"; do
    if [ "$name" != simulator ] && ! alive "${PIDS[$name]}"; then
      FAILED=$name; break 2
    fi
  done
  if [ "$TIMEOUT" != 0 ] && [ $((SECONDS - START)) -ge "${TIMEOUT%.*}" ]; then
    echo "spawn_robots: wall-clock timeout of $TIMEOUT s" >&2; break
  fi
  sleep 0.2
done
if [ -n "$FAILED" ]; then
  echo "spawn_robots: $FAILED exited early; its log ($RUN/$FAILED.log) ends with:" >&2
  tail -n 5 "$RUN/$FAILED.log" >&2
fi
cleanup
trap - EXIT
echo "spawn_robots: logs in $RUN"
[ -n "$BAG" ] && echo "spawn_robots: bag in $BAG"
set +e
python -m lf_sim.launch_tools summary "$RUN/status.json" --bag "${BAG:-}" | tee "$RUN/outcome.txt"
rc=${PIPESTATUS[0]}
[ -n "$INTERRUPTED" ] && exit 130
[ -n "$FAILED" ] && exit 2
exit "$rc"
