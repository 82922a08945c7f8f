<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tf2_msgs</name>
  <version>0.1.0</version>
  <description>Interface-only stand-in for ROS 2 Jazzy's tf2_msgs: tf2_msgs/msg/TFMessage (the /tf and /tf_static type) with the same definition and type hash. Built only where the system tf2_msgs is absent.</description>
  <maintainer email="lf@example.invalid">lf developers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>geometry_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
