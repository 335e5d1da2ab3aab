<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tf2_msgs</name>
  <version>0.1.0</version>
  <description>The tf2 messages, service and action with the names, fields and constants of ROS 2 Jazzy's tf2_msgs, so that /tf and /tf_static (tf2_msgs/msg/TFMessage) can be used where no ROS installation provides the package.</description>
  <maintainer email="maintainers@pr2-perception.dev">pr2_perception maintainers</maintainer>
  <license>MIT</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
  <depend>builtin_interfaces</depend>
  <depend>geometry_msgs</depend>
  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
