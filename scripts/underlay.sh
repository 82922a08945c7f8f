# Sourced by setup.sh and env.sh: the workspace packages that the underlay already provides.
#
#   lf_underlay_skips ROOT   prints the colcon arguments that leave them out (nothing if none)
#
# ros2_ws/src/tf2_msgs is a stand-in for ROS 2 Jazzy's tf2_msgs (no wheel of it exists), built
# only where no prefix of AMENT_PREFIX_PATH other than this workspace's own install has
# tf2_msgs in its ament index (a native /opt/ros/jazzy has it). Elsewhere colcon is told to
# ignore it (--packages-ignore: as if it were not in src, so lf_nav and lf_sim resolve their
# dependency on tf2_msgs to the system package); remove a stand-in that an earlier build
# installed (install/tf2_msgs), or it shadows the system one.
lf_underlay_skips() {
  local root=$1 prefix
  local -a prefixes
  IFS=: read -ra prefixes <<< "${AMENT_PREFIX_PATH:-}"
  for prefix in "${prefixes[@]}"; do
    case "$prefix" in ""|"$root"/ros2_ws/install|"$root"/ros2_ws/install/*) continue ;; esac
    if [ -e "$prefix/share/ament_index/resource_index/packages/tf2_msgs" ]; then
      printf '%s\n' --packages-ignore tf2_msgs
      return 0
    fi
  done
}
