<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pr2_perception</name>
  <version>0.1.0</version>
  <description>PR2 tabletop pick-and-place perception for ROS 2 Jazzy, with a MuJoCo simulator.</description>
  <maintainer email="maintainers@pr2-perception.dev">pr2_perception maintainers</maintainer>
  <license>MIT</license>

  <!-- Everything pr2_perception/, pr2_sim/, pr2_tools/ and ros2_subset/ import
       (test/test_packaging.py checks the two lists agree). An ament_python
       package compiles nothing against these, so they are all exec_depend. -->

  <!-- ROS 2 packages -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>pr2_perception_interfaces</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>  <!-- /clock from `ros2 bag play` -->  <!-- built by scripts/setup.sh where no ROS install has it -->

  <!-- Python libraries, by their keys in ros/rosdistro's rosdep/python.yaml.
       System-package keys (apt/dnf): -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-sklearn</exec_depend>  <!-- also brings threadpoolctl -->
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-pil</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-websockets</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- pip-only keys (no distribution package): rosdep installs them with pip,
       and a package depending on them can be built from source only. -->
  <exec_depend>python3-open3d-pip</exec_depend>
  <exec_depend>python3-mujoco-pip</exec_depend>
  <!-- skops has NO rosdep key at all (none in rosdep/python.yaml): the name
       below follows the pip-key convention, so rosdep must be told to skip it
       (its skip-keys option) and pip installs skops from requirements.txt. -->
  <exec_depend>python3-skops-pip</exec_depend>
  <!-- `ros2 bag` (ros2_subset): the MCAP libraries are on PyPI only; rosdistro's
       rosdep/python.yaml has no key for either (no python3-mcap), so these follow the
       pip-key convention and, like skops, rosdep must skip them (pip installs them from
       requirements.txt). On a full ROS install the real rosbag2 is used instead. -->
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-mcap-ros2-support-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-psutil</test_depend>
  <test_depend>python3-catkin-pkg-modules</test_depend>
  <test_depend>builtin_interfaces</test_depend>
  <!-- rosbags (PyPI only, no rosdep key: a pip key, skipped by rosdep like skops): an
       independent rosbag2 reader the tests open `ros2 bag record`'s output with. -->
  <test_depend>python3-rosbags-pip</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
