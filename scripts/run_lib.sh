# The parts of a run that scripts/spawn_robots.sh and scripts/run_hardware.sh share; sourced by
# them (after `set -euo pipefail`), never run on its own. The caller sets PROG (its name in
# messages) before sourcing, and RUN, BAG (empty: none) before create_run.
#
#   usage SCRIPT           the script's header comment (its --help)
#   die MESSAGE            "PROG: error: MESSAGE" on stderr, exit 2
#   value FLAG "$@"        a flag's value, refused when missing or another option
#   INTERRUPTED, interrupted_exit   SIGINT / SIGTERM seen (trapped from sourcing on), 130 / 143
#   prepare_check ARGS     python -m lf_sim.launch_tools prepare --check ARGS, exit 2 on refusal
#   create_run             the run folder (and the bag's parent); undo removes what it made
#   prepare_run ARGS       launch_tools prepare ARGS --out RUN > RUN/robots.txt (undo on refusal)
#   start NAME CMD...      CMD in its own session / process group, logged to RUN/NAME.log
#   watch_nodes MAIN S [LABEL]  wait while MAIN (empty: none) is alive, until a signal, a node
#                          that exited (FAILED=its name) or S wall seconds (0: no limit; LABEL:
#                          how the timeout message shows it)
#   finish_run SUMMARY...  stop every node (the recorder last), print where the logs and bag are
#                          and the outcome line of SUMMARY (also in RUN/outcome.txt); exit with
#                          its status, 2 for a failed node, 130 / 143 on a signal

usage() { sed -n '2,/^set -euo/p' "$1" | sed '$d' | sed 's/^# \{0,1\}//'; }
die() { echo "$PROG: error: $*" >&2; exit 2; }
value() {  # value FLAG "$@": the flag's value, refused when missing, empty or another option
  [ $# -ge 2 ] && [[ "$2" != --* ]] || die "$1 needs a value (see --help)"
  [ -n "$2" ] || die "$1 must not be empty (got '')"
  printf '%s' "$2"
}

# Interrupted before the nodes start: remove what this run created, then exit 130 / 143.
INTERRUPTED=""
trap 'INTERRUPTED=SIGINT' INT
trap 'INTERRUPTED=SIGTERM' TERM
interrupted_exit() { [ "$INTERRUPTED" = SIGTERM ] && exit 143; exit 130; }

prepare_check() {  # prepare_check ARGS...: every input checked, nothing written
  python -m lf_sim.launch_tools prepare --check "$@" \
    || { [ -z "$INTERRUPTED" ] || interrupted_exit; exit 2; }
  [ -z "$INTERRUPTED" ] || interrupted_exit
}

# Only from here on is anything written. A run refused later removes what it created: the run
# folder when it made it, else only its own files (never a user's other files).
CREATED_RUN=""
create_run() {
  [ -e "$RUN" ] || CREATED_RUN=1
  local why
  why=$(mkdir -p -- "$RUN" 2>&1) \
    || die "--out '$RUN' cannot be created (${why##*: }); an output folder must be one this" \
      "process can create and write in"
  RUN=$(realpath "$RUN")
  if [ -n "$BAG" ]; then
    why=$(mkdir -p -- "$(dirname "$BAG")" 2>&1) \
      || { undo; die "--bag '$BAG': its folder cannot be created (${why##*: })"; }
    BAG=$(realpath -m "$BAG")
    [ ! -e "$BAG" ] || { undo; die "--bag $BAG exists already (a bag is never overwritten)"; }
  fi
}
undo() {
  if [ -n "$CREATED_RUN" ]; then rm -rf -- "$RUN"
  else rm -f -- "$RUN/robots.txt" "$RUN/params.yaml" "$RUN/world.yaml"; fi
}
prepare_run() {  # prepare_run ARGS...: RUN/params.yaml and RUN/robots.txt
  python -m lf_sim.launch_tools prepare "$@" --out "$RUN" >"$RUN/robots.txt" \
    || { undo; [ -z "$INTERRUPTED" ] || interrupted_exit; exit 2; }
  [ -z "$INTERRUPTED" ] || { undo; interrupted_exit; }
}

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
    sleep 0.1 || true       # a Ctrl-C from the terminal also ends the sleep: go on stopping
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

FAILED=""
watch_nodes() {  # watch_nodes MAIN TIMEOUT_S [LABEL]
  local main=$1 timeout_s=$2 label=${3:-$2} start=$SECONDS name
  while { [ -z "$main" ] || alive "${PIDS[$main]}"; } && [ -z "$INTERRUPTED" ]; do
    for name in "${ORDER[@]}"; do
      if [ "$name" != "$main" ] && ! alive "${PIDS[$name]}"; then
        FAILED=$name; return
      fi
    done
    if [ "$timeout_s" != 0 ] && [ $((SECONDS - start)) -ge "$timeout_s" ]; then
      echo "$PROG: wall-clock timeout of $label s" >&2; return
    fi
    sleep 0.2 || true         # a Ctrl-C from the terminal ends the sleep too; the trap has run
  done
}

finish_run() {  # finish_run SUMMARY_CMD...
  if [ -n "$FAILED" ]; then
    echo "$PROG: $FAILED exited early, stopping the others; its log ($RUN/$FAILED.log)" \
      "ends with:" >&2
    tail -n 5 "$RUN/$FAILED.log" >&2
  fi
  [ -z "$INTERRUPTED" ] || echo "$PROG: $INTERRUPTED received, stopping the run" >&2
  cleanup
  trap - EXIT
  set +e
  echo "$PROG: logs in $RUN"
  [ -n "$BAG" ] && echo "$PROG: bag in $BAG"
  "$@" | tee "$RUN/outcome.txt"
  local rc=${PIPESTATUS[0]}
  [ -n "$INTERRUPTED" ] && interrupted_exit
  [ -n "$FAILED" ] && exit 2
  exit "$rc"
}
