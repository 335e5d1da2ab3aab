<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ros2_subset</name>
  <version>0.2.0</version>
  <description>A subset of the ros2 command line (run, topic, node, param, service, interface, bag) for rclpy-only installs.</description>
  <maintainer email="maintainers@pr2-perception.dev">pr2_perception maintainers</maintainer>
  <license>MIT</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <!-- Python libraries by their keys in ros/rosdistro's rosdep/python.yaml; a -pip key installs with pip. -->
  <exec_depend>python3-yaml</exec_depend>
  <!-- The MCAP libraries are on PyPI only and rosdistro has no key for them: pip-key names that rosdep must skip. -->
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-mcap-ros2-support-pip</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
