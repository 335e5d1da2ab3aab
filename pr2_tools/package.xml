<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pr2_tools</name>
  <version>0.2.0</version>
  <description>Tools above PR2 perception and its simulator: demo, bringup, capture, training, scene checks, viewer.</description>
  <maintainer email="maintainers@pr2-perception.dev">pr2_perception maintainers</maintainer>
  <license>MIT</license>

  <!-- bringup and demo start the other packages' executables. -->
  <exec_depend>pr2_perception</exec_depend>
  <exec_depend>pr2_pick_place</exec_depend>
  <exec_depend>pr2_sim</exec_depend>
  <!-- capture_features trains on recorded bags through ros2_subset's rosbag2 reader. -->
  <exec_depend>ros2_subset</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>pr2_perception_interfaces</exec_depend>
  <!-- foxglove_bridge forwards tf and the vision_msgs detections. -->
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>vision_msgs</exec_depend>
  <!-- Python libraries by their keys in ros/rosdistro's rosdep/python.yaml; a -pip key installs with pip. -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-sklearn</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-pil</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-websockets</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- foxglove_bridge serves the Foxglove app through the Foxglove SDK's server. -->
  <exec_depend>python3-foxglove-sdk-pip</exec_depend>
  <!-- The repository's tests (test/, at its root) run the whole stack; their own libraries: -->
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-psutil</test_depend>
  <test_depend>python3-catkin-pkg-modules</test_depend>
  <test_depend>builtin_interfaces</test_depend>
  <test_depend>python3-rosbags-pip</test_depend>
  <!-- test_foxglove_bridge decodes the bridge's messages with the schemas it advertises. -->
  <test_depend>python3-protobuf</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
