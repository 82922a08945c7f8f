#!/usr/bin/env bash
# Run the stack on real robots (docs/HARDWARE.md): the sensor, N controllers and the recorder,
# on wall-clock time; no simulator and no mocap node (kobuki_node and vrpn_mocap run already).
#
#   scripts/run_hardware.sh N --world FILE [--params FILE] [--pose-topic T] [--pose-qos Q]
#                           [--cmd-vel-topic T] [--twist-stamped] [--bag DIR | --no-bag]
#                           [--out DIR] [--method paper|extended] [--cmd-vel-timeout S]
#                           [--check]
#
#   N             number of robots, an integer >= 1 and <= 1000; must match the world's robots
#                 (their names are the mocap rigid bodies and the robots' namespaces /<robot>)
#   --world FILE  world file, must exist and be valid (docs/WORLD_FILE.md): the obstacles and
#                 the leader's path in the mocap's world frame; its start poses are not used
#   --params FILE extra ROS params file given to every node after the generated one; must exist
#                 and be a ROS 2 params file (e.g. /**: {ros__parameters: {T: 1.0}})
#   --pose-topic T  the mocap poses: an absolute topic with {robot} for each robot's name
#                 (default /mocap/{robot}/pose; vrpn_mocap: '/vrpn_mocap/{robot}/pose')
#   --pose-qos Q  reliable or sensor_data (best effort: vrpn_mocap's default; default reliable)
#   --cmd-vel-topic T  the bases' velocity input, remapped from each controller's cmd_vel: a
#                 ROS 2 topic name, relative ones in /<robot> (Kobuki: commands/velocity;
#                 default cmd_vel)
#   --twist-stamped  publish geometry_msgs/TwistStamped (frame <robot>/base_link, the odometry's
#                 stamp) instead of Twist, for bases driven by diff_drive_controller
#   --bag DIR     record a bag there (default RUN/bag); DIR must not exist; --no-bag: no bag
#   --out DIR     run folder: params.yaml, outcome.txt, one log per process (default
#                 out/runs/<date>-<pid>-hw); must not be a file or lie below one
#   --method M    the controllers' control law: paper or extended (default: the world's)
#   --cmd-vel-timeout S  the bases' cmd_vel watchdog t_w, in [0, 1e6] (default 0.6: kobuki_node's
#                 cmd_vel_timeout; set both to the same value): the controllers plan so that a
#                 robot whose controller dies stops within its step (docs/CONTROLLER.md)
#   --check       check every input as a run would, start nothing, write nothing
#
# Every node runs with use_sim_time false: the controllers take time from the stamps of their
# odometry and mocap pose, the sensor stamps each observation with its poses' stamp.
# Discovery: ROS_AUTOMATIC_DISCOVERY_RANGE defaults to SUBNET here (the robots are other
# machines; export LOCALHOST for a test on one machine), and ROS_DOMAIN_ID is the caller's
# (default 0), the one kobuki_node and vrpn_mocap use.
# Runs until Ctrl-C (SIGINT) or SIGTERM, or until a node exits; then stops every process
# (SIGINT, then SIGTERM, then SIGKILL to each process group; the recorder last, so the bag is
# complete) and prints
#   run_hardware: logs in RUN / run_hardware: bag in DIR / outcome=interrupted signal=SIGINT ...
# (the outcome line also in RUN/outcome.txt). Exit status: 130 SIGINT; 143 SIGTERM; 2 bad input
# (nothing written) or a node that exited early (named, outcome=node_failed node=NAME; the rest
# stopped, the bag finalized).
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
PROG=run_hardware
# shellcheck source=run_lib.sh
source "$ROOT/scripts/run_lib.sh"   # usage, die, value, signals, run folder, start/stop, finish

[ $# -ge 1 ] || { usage "${BASH_SOURCE[0]}" >&2; exit 2; }
case "$1" in -h|--help) usage "${BASH_SOURCE[0]}"; exit 0 ;; esac
N=$1; shift
MAX_N=1000                           # before anything else (bash arithmetic wraps at 2^63)
[[ "$N" =~ ^[1-9][0-9]{0,3}$ ]] && [ "$N" -le $MAX_N ] \
  || die "N must be an integer >= 1 and <= $MAX_N, got '$N'"
WORLD=""; USER_PARAMS=""; BAG=""; NO_BAG=""; OUT=""; METHOD=""; CMD_VEL_TIMEOUT=""
POSE_TOPIC="/mocap/{robot}/pose"; POSE_QOS=reliable; CMD_VEL_TOPIC=""; STAMPED=""
CHECK_ONLY=""
while [ $# -gt 0 ]; do
  case "$1" in
    --world) WORLD=$(value "$@"); shift 2 ;;
    --params) USER_PARAMS=$(value "$@"); shift 2 ;;
    --pose-topic) POSE_TOPIC=$(value "$@"); shift 2 ;;
    --pose-qos) POSE_QOS=$(value "$@"); shift 2 ;;
    --cmd-vel-topic) CMD_VEL_TOPIC=$(value "$@"); shift 2 ;;
    --twist-stamped) STAMPED=1; shift ;;
    --bag) BAG=$(value "$@"); shift 2 ;;
    --no-bag) NO_BAG=1; shift ;;
    --out) OUT=$(value "$@"); shift 2 ;;
    --method) METHOD=$(value "$@"); shift 2 ;;
    --cmd-vel-timeout) CMD_VEL_TIMEOUT=$(value "$@"); shift 2 ;;
    --check) CHECK_ONLY=1; shift ;;
    -h|--help) usage "${BASH_SOURCE[0]}"; exit 0 ;;
    *) die "unknown option '$1' (see --help)" ;;
  esac
done
[ -n "$WORLD" ] || die "--world FILE is required (the obstacles and the leader's path)"

# Real robots are other machines: discovery beyond localhost unless the caller chose.
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-SUBNET}
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-0}

RUN=${OUT:-"$ROOT/out/runs/$(date +%Y%m%d-%H%M%S)-$$-hw"}
if [ -n "$NO_BAG" ]; then BAG=""; else BAG=${BAG:-"$RUN/bag"}; fi   # --no-bag wins
CHECK=(--hardware --world "$WORLD" --n "$N" --out "$RUN" --pose-topic "$POSE_TOPIC"
       --pose-qos "$POSE_QOS")
[ -n "$CMD_VEL_TOPIC" ] && CHECK+=(--cmd-vel-topic "$CMD_VEL_TOPIC")
[ -n "$STAMPED" ] && CHECK+=(--twist-stamped)
[ -n "$METHOD" ] && CHECK+=(--method "$METHOD")
[ -n "$CMD_VEL_TIMEOUT" ] && CHECK+=(--cmd-vel-timeout "$CMD_VEL_TIMEOUT")
[ -n "$USER_PARAMS" ] && CHECK+=(--params "$USER_PARAMS")
[ -n "$BAG" ] && CHECK+=(--bag "$BAG")
prepare_check "${CHECK[@]}"
[ -z "$CHECK_ONLY" ] \
  || { echo "run_hardware: every input accepted (--check: nothing started)"; exit 0; }
[ -z "$USER_PARAMS" ] || USER_PARAMS=$(realpath "$USER_PARAMS")

create_run                           # only now is anything written
prepare_run "${CHECK[@]}"

PARAMS=(--params-file "$RUN/params.yaml")
[ -n "$USER_PARAMS" ] && PARAMS+=(--params-file "$USER_PARAMS")
REMAP=()
[ -n "$CMD_VEL_TOPIC" ] && REMAP=(-r "cmd_vel:=$CMD_VEL_TOPIC")

trap cleanup EXIT

echo "run_hardware: $N robots, world $WORLD, poses $POSE_TOPIC ($POSE_QOS), commands on" \
  "/<robot>/${CMD_VEL_TOPIC:-cmd_vel} ($([ -n "$STAMPED" ] && echo TwistStamped || echo Twist))," \
  "ROS_DOMAIN_ID=$ROS_DOMAIN_ID, discovery $ROS_AUTOMATIC_DISCOVERY_RANGE, run folder $RUN"

if [ -n "$BAG" ]; then
  start recorder ros2 run lf_sim recorder --out "$BAG" --ros-args "${PARAMS[@]}"
fi
start sensor ros2 run lf_sim sensor --ros-args "${PARAMS[@]}"
while read -r name role extra; do
  # shellcheck disable=SC2086  # $extra: the leader's -p role:=leader -p path:=[...]
  start "controller_$name" ros2 run lf_nav controller --ros-args -r "__ns:=/$name" \
    "${REMAP[@]}" "${PARAMS[@]}" $extra
done <"$RUN/robots.txt"

STARTED=$SECONDS
watch_nodes "" 0
finish_run python -m lf_sim.launch_tools summary --hardware --bag "${BAG:-}" \
  --signal "$INTERRUPTED" --failed "$FAILED" --wall "$((SECONDS - STARTED))"
