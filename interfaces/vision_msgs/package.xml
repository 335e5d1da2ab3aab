<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>vision_msgs</name>
  <version>0.1.0</version>
  <description>The 3-D detection messages of ROS 2 Jazzy's vision_msgs (Detection3DArray, Detection3D, ObjectHypothesisWithPose, ObjectHypothesis, BoundingBox3D) with the same names and fields, so that pr2/detections_3d can be published where no ROS installation provides the package. The 2-D and classification messages are not included.</description>
  <maintainer email="maintainers@pr2-perception.dev">pr2_perception maintainers</maintainer>
  <license>MIT</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>
  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
