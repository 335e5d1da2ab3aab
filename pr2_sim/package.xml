<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pr2_sim</name>
  <version>0.2.0</version>
  <description>A MuJoCo simulator of the PR2 tabletop pick-and-place task, as ROS 2 Jazzy nodes.</description>
  <maintainer email="maintainers@pr2-perception.dev">pr2_perception maintainers</maintainer>
  <license>MIT</license>

  <exec_depend>pr2_perception</exec_depend>
  <exec_depend>pr2_pick_place</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>pr2_perception_interfaces</exec_depend>
  <!-- Python libraries by their keys in ros/rosdistro's rosdep/python.yaml; a -pip key installs with pip. -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-pil</exec_depend>
  <exec_depend>python3-mujoco-pip</exec_depend>
  <exec_depend>python3-open3d-pip</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
