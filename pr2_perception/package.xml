<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pr2_perception</name>
  <version>0.2.0</version>
  <description>PR2 tabletop perception for ROS 2 Jazzy: filter, support surfaces, clusters, recognition.</description>
  <maintainer email="maintainers@pr2-perception.dev">pr2_perception maintainers</maintainer>
  <license>MIT</license>

  <!-- An ament_python package compiles nothing against its dependencies: all are exec_depend. -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>vision_msgs</exec_depend>
  <exec_depend>pr2_perception_interfaces</exec_depend>
  <!-- Python libraries by their keys in ros/rosdistro's rosdep/python.yaml; a -pip key installs with pip. -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-sklearn</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-open3d-pip</exec_depend>
  <!-- skops has no rosdep key at all: the name follows the pip-key convention, so rosdep must skip it (its skip-keys option) and pip installs it. -->
  <exec_depend>python3-skops-pip</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
