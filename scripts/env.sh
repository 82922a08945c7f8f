# Source this file to get a shell with lf's ready environment:  source scripts/env.sh
# It runs scripts/setup.sh first when the workspace is not built yet (quietly and quickly
# otherwise), then activates .venv and the colcon workspace.
#
# Discovery is localhost-only by default (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST); export
# another value before sourcing to change it. ROS_DOMAIN_ID is left as you set it.
# colcon's setup files read unset variables: relax nounset while sourcing, restore it after.
case $- in *u*) _lf_nounset=1; set +u ;; *) _lf_nounset= ;; esac
_lf_root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
if [ -f /opt/ros/jazzy/setup.bash ] && [ -z "${LF_USE_VENV:-}" ]; then
  # Native ROS 2 Jazzy: plain colcon build against /opt/ros/jazzy, no venv.
  # shellcheck disable=SC1091
  source /opt/ros/jazzy/setup.bash
  if [ ! -f "$_lf_root/ros2_ws/install/local_setup.bash" ]; then
    # The system tf2_msgs is used, not the workspace's stand-in (scripts/underlay.sh).
    # shellcheck source=underlay.sh
    source "$_lf_root/scripts/underlay.sh"
    # shellcheck disable=SC2046  # zero or more words
    (cd "$_lf_root/ros2_ws" && colcon build --symlink-install \
      $(lf_underlay_skips "$_lf_root")) >&2 || return 1
  fi
else
  if [ ! -f "$_lf_root/ros2_ws/install/local_setup.bash" ] || [ ! -x "$_lf_root/.venv/bin/python" ] \
     || [ -n "${LF_SETUP_ALWAYS:-}" ]; then
    "$_lf_root/scripts/setup.sh" || return 1
  fi
  export VIRTUAL_ENV="$_lf_root/.venv"
  case ":$PATH:" in *":$VIRTUAL_ENV/bin:"*) ;; *) export PATH="$VIRTUAL_ENV/bin:$PATH" ;; esac
  export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
  export CMAKE_PREFIX_PATH="$VIRTUAL_ENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
fi
# shellcheck disable=SC1091
source "$_lf_root/ros2_ws/install/local_setup.bash"
export RMW_IMPLEMENTATION=${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
export LF_ROOT="$_lf_root"
# numba's on-disk cache of the core's compiled kernels (filled by setup.sh, lf_nav.core.warmup)
export NUMBA_CACHE_DIR=${NUMBA_CACHE_DIR:-$_lf_root/.venv/numba_cache}
export MPLBACKEND=${MPLBACKEND:-Agg}
unset _lf_root
if [ -n "$_lf_nounset" ]; then set -u; fi
unset _lf_nounset
