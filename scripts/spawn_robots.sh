#!/usr/bin/env bash
# Spawn the ROS 2 stack for one run: simulator, mocap, sensor, recorder and N controllers.
#
#   scripts/spawn_robots.sh N [--world FILE] [--params FILE] [--bag DIR | --no-bag]
#                             [--duration S] [--rtf X | --lockstep] [--out DIR]
#                             [--physics-rate HZ] [--mocap-rate HZ] [--timeout S]
#                             [--composed] [--exchange-rate HZ] [--method paper|extended]
#                             [--cmd-vel-timeout S] [--processes P]
#                             [--check]
#
#   N             number of robots, an integer >= 1 and <= 1000; must match the world's robots,
#                 or the world uses robots: {generate} (then N replaces its count)
#   --world FILE  world file, must exist and be valid (docs/WORLD_FILE.md; default
#                 worlds/sec6_l_corridor.yaml)
#   --params FILE extra ROS params file given to every node after the generated one; must exist
#                 and be a ROS 2 params file
#   --bag DIR     record a bag there (default RUN/bag); DIR must not exist; --no-bag: no bag
#   --duration S  end after S seconds of sim time, a number in [0, 1e9] (default 0: the world's
#                 max_steps * T)
#   --rtf X       free-running at X times real time, a number in [0.001, 10000] (default 1)
#   --lockstep    as fast as the controllers allow, deterministic; refused with --rtf (the
#                 simulator does not read real_time_factor in lockstep)
#   --out DIR     run folder: params.yaml, status.json, outcome.txt, ground_truth.csv, one log
#                 per process (default out/runs/<date>-<pid>); must not be a file or lie below
#                 one; created only once every input is accepted
#   --physics-rate HZ  physics tick rate, in [1, 10000] (default 50); T must be a whole number
#                 of ticks
#   --mocap-rate HZ    mocap rate, in [0.001, 10000] (default: free-running the fastest
#                 <= 20 Hz that fits T; lockstep the period boundaries, 1/T, at most 0.5 s
#                 apart: a lockstep controller plans from nothing else)
#   --exchange-rate HZ rate of /clock, odom, tick_done and cmd_vel latching, in [0, 10000]
#                 (0 or default: lockstep 10 Hz at 50 Hz physics and T = 0.5 s, see
#                 docs/ROS_STACK.md; free-running the physics rate); its period must be a whole
#                 number of physics ticks and divide T
#   --timeout S   wall-clock limit of the whole run, a number in [0, 1e9] (default 0: none)
#   --composed    simulator, mocap, sensor and the N controllers in one process and one
#                 executor (the same nodes; the recorder stays apart); = --processes 1
#   --processes P the run in P processes (besides the recorder), an integer in [1, N + 1]:
#                 P = 1 is --composed; P >= 2: simulator, mocap and sensor in the first, the N
#                 controllers spread over the other P - 1 in contiguous blocks (logs
#                 controllers_1.log ...); default: one process per node, except where that
#                 is more processes than localhost discovery reaches (N + 4 > 30 with
#                 ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST): then P = 1 + ceil(N / 25), said so
#   --method M    the controllers' control law: paper or extended (default: the world's
#                 method key, else paper; docs/BEYOND.md)
#   --cmd-vel-timeout S  the base's cmd_vel watchdog t_w, in [0, 1e6] (default 0.6, Kobuki),
#                 given to the simulator and every controller: the simulator stops a robot
#                 without a cmd_vel for S; the controllers plan so that a robot whose
#                 controller dies stops within its step (docs/CONTROLLER.md)
#   --check       check every input as a run would, start nothing, write nothing
#
# A flag's value must not be empty (--out "", --bag "", --world "", --params "" are refused).
# Every input is checked (the numbers against the rules of the node parameters they become,
# the world as the nodes read it) before anything is written or started. Runs until the
# simulator reports finish, stuck or duration, then stops every process (SIGINT, then SIGTERM,
# then SIGKILL to each process group; the recorder last, so the bag is complete) and prints
#   spawn_robots: logs in RUN / spawn_robots: bag in DIR / outcome=success steps=... bag=DIR
# (the outcome line also in RUN/outcome.txt). Ctrl-C (SIGINT) and SIGTERM stop the run the same
# way and print the same lines with outcome=interrupted signal=SIGINT|SIGTERM.
# Exit status: 0 success or --duration reached; 1 stuck (or no outcome); 2 bad input (nothing
# written) or a node that exited early (named, outcome=node_failed node=NAME; the rest stopped,
# the bag finalized); 130 SIGINT; 143 SIGTERM.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
PROG=spawn_robots
# shellcheck source=run_lib.sh
source "$ROOT/scripts/run_lib.sh"   # usage, die, value, signals, run folder, start/stop, finish

[ $# -ge 1 ] || { usage "${BASH_SOURCE[0]}" >&2; exit 2; }
case "$1" in -h|--help) usage "${BASH_SOURCE[0]}"; exit 0 ;; esac
N=$1; shift
# N's range before anything else (bash arithmetic wraps at 2^63): the most robots a world has.
MAX_N=1000
[[ "$N" =~ ^[1-9][0-9]{0,3}$ ]] && [ "$N" -le $MAX_N ] \
  || die "N must be an integer >= 1 and <= $MAX_N, got '$N'"
WORLD="$ROOT/worlds/sec6_l_corridor.yaml"; USER_PARAMS=""; BAG=""; NO_BAG=""; DURATION=0
RTF=1.0; RTF_GIVEN=""; LOCKSTEP=""; OUT=""; PHYSICS=50.0; MOCAP_RATE=""; TIMEOUT=0; COMPOSED=""
EXCHANGE_RATE=""; CMD_VEL_TIMEOUT=""; PROCESSES=""
METHOD=""; CHECK_ONLY=""
while [ $# -gt 0 ]; do
  case "$1" in
    --world) WORLD=$(value "$@"); shift 2 ;;
    --params) USER_PARAMS=$(value "$@"); shift 2 ;;
    --bag) BAG=$(value "$@"); shift 2 ;;
    --no-bag) NO_BAG=1; shift ;;
    --duration) DURATION=$(value "$@"); shift 2 ;;
    --rtf) RTF=$(value "$@"); RTF_GIVEN=1; shift 2 ;;
    --lockstep) LOCKSTEP=1; shift ;;
    --out) OUT=$(value "$@"); shift 2 ;;
    --physics-rate) PHYSICS=$(value "$@"); shift 2 ;;
    --mocap-rate) MOCAP_RATE=$(value "$@"); shift 2 ;;
    --timeout) TIMEOUT=$(value "$@"); shift 2 ;;
    --composed) COMPOSED=1; shift ;;
    --exchange-rate) EXCHANGE_RATE=$(value "$@"); shift 2 ;;
    --method) METHOD=$(value "$@"); shift 2 ;;
    --cmd-vel-timeout) CMD_VEL_TIMEOUT=$(value "$@"); shift 2 ;;
    --processes) PROCESSES=$(value "$@"); shift 2 ;;
    --check) CHECK_ONLY=1; shift ;;
    -h|--help) usage "${BASH_SOURCE[0]}"; exit 0 ;;
    *) die "unknown option '$1' (see --help)" ;;
  esac
done

# lockstep runs as fast as the controllers allow: the simulator does not read real_time_factor
[ -z "$LOCKSTEP" ] || [ -z "$RTF_GIVEN" ] \
  || die "--rtf is free-running only; it cannot be combined with --lockstep (which runs as" \
    "fast as the controllers allow)"
if [ -n "$PROCESSES" ]; then
  [[ "$PROCESSES" =~ ^[1-9][0-9]*$ ]] && [ "$PROCESSES" -le $((N + 1)) ] \
    || die "--processes must be an integer in [1, N + 1] = [1, $((N + 1))], got '$PROCESSES'"
  [ -z "$COMPOSED" ] || [ "$PROCESSES" = 1 ] \
    || die "--composed is --processes 1; it cannot be combined with --processes $PROCESSES"
  [ "$PROCESSES" != 1 ] || { COMPOSED=1; PROCESSES=""; }
fi

# Localhost discovery (rmw_fastrtps, ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) announces to the
# ports of 32 participants only (its UDP transport's maxInitialPeersRange): a run of more
# processes does not discover itself (N = 50 with one process per node gave up on 23 robots).
# Keep 2 of the 32 for observers (a probe, ros2 topic).
MAX_PROCESSES=30
if [ "${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}" = LOCALHOST ] \
    && [ "${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}" = rmw_fastrtps_cpp ]; then
  if [ -z "$COMPOSED" ] && [ -z "$PROCESSES" ] && [ $((N + 4)) -gt $MAX_PROCESSES ]; then
    PROCESSES=$((1 + (N + 24) / 25))
    echo "spawn_robots: $N robots: one process per node would be $((N + 4)) DDS participants," \
      "more than the $MAX_PROCESSES that localhost discovery reaches; running with" \
      "--processes $PROCESSES (docs/ROS_STACK.md \"Several robots per process\")"
  fi
  [ -z "$PROCESSES" ] || [ $((PROCESSES + 1)) -le $MAX_PROCESSES ] \
    || die "--processes $PROCESSES: with the recorder that is more than the $MAX_PROCESSES" \
      "processes localhost discovery reaches; use at most $((MAX_PROCESSES - 1))"
fi

# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"

RUN=${OUT:-"$ROOT/out/runs/$(date +%Y%m%d-%H%M%S)-$$"}
if [ -n "$NO_BAG" ]; then BAG=""; else BAG=${BAG:-"$RUN/bag"}; fi   # --no-bag wins
CHECK=(--world "$WORLD" --n "$N" --out "$RUN" --rtf "$RTF" --physics-rate "$PHYSICS"
       --duration "$DURATION" --timeout "$TIMEOUT")
[ -n "$LOCKSTEP" ] && CHECK+=(--lockstep)
[ -n "$MOCAP_RATE" ] && CHECK+=(--mocap-rate "$MOCAP_RATE")
[ -n "$EXCHANGE_RATE" ] && CHECK+=(--exchange-rate "$EXCHANGE_RATE")
[ -n "$METHOD" ] && CHECK+=(--method "$METHOD")
[ -n "$CMD_VEL_TIMEOUT" ] && CHECK+=(--cmd-vel-timeout "$CMD_VEL_TIMEOUT")
[ -n "$USER_PARAMS" ] && CHECK+=(--params "$USER_PARAMS")
[ -n "$BAG" ] && CHECK+=(--bag "$BAG")
prepare_check "${CHECK[@]}"
[ -z "$CHECK_ONLY" ] || { echo "spawn_robots: every input accepted (--check: nothing started)"; exit 0; }
[ -z "$USER_PARAMS" ] || USER_PARAMS=$(realpath "$USER_PARAMS")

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

create_run                           # only now is anything written
prepare_run "${CHECK[@]}"

PARAMS=(--params-file "$RUN/params.yaml")
[ -n "$USER_PARAMS" ] && PARAMS+=(--params-file "$USER_PARAMS")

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
FILES=()
for ((i = 1; i < ${#PARAMS[@]}; i += 2)); do FILES+=(--params-file "${PARAMS[$i]}"); done
if [ -n "$COMPOSED" ]; then
  start simulator ros2 run lf_sim composed --robots "$RUN/robots.txt" "${FILES[@]}" \
    --sim-args "${SIM_ARGS[@]}"
elif [ -n "$PROCESSES" ]; then
  K=$((PROCESSES - 1))
  for ((k = 0; k < K; k++)); do      # block k: robots [k N / K, (k + 1) N / K)
    start "controllers_$((k + 1))" ros2 run lf_sim composed --robots "$RUN/robots.txt" \
      "${FILES[@]}" --no-world --controllers "$((k * N / K)):$(((k + 1) * N / K))"
  done
  start simulator ros2 run lf_sim composed --robots "$RUN/robots.txt" "${FILES[@]}" \
    --controllers none --sim-args "${SIM_ARGS[@]}"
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

# Whole seconds, rounded up (0: no limit); the value was checked by launch_tools prepare.
TIMEOUT_S=$(awk -v t="$TIMEOUT" 'BEGIN { s = int(t); if (s < t) s++; print s }')
watch_nodes simulator "$TIMEOUT_S" "$TIMEOUT"
finish_run python -m lf_sim.launch_tools summary "$RUN/status.json" --bag "${BAG:-}" \
  --signal "$INTERRUPTED" --failed "$FAILED"
