# tf2_msgs/msg/TFMessage only: a stand-in for ROS 2 Jazzy's tf2_msgs where that package is not
# installed (the venv set-up: no wheel of it exists). Same type, so the same RIHS01 type hash.
# scripts/setup.sh skips this package when the underlay already has tf2_msgs (docs/ROS_STACK.md).
cmake_minimum_required(VERSION 3.8)
project(tf2_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TFMessage.msg"
  DEPENDENCIES geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
