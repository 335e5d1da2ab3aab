cmake_minimum_required(VERSION 3.16)
project(vision_msgs)

# The part of ROS 2 Jazzy's vision_msgs (4.x) that 3-D detections need, for the venv
# where no wheel provides the package (scripts/setup.sh builds this only when
# `vision_msgs` does not import already). Names and fields are Jazzy's, so the wire
# type matches what a full ROS install's subscribers and RViz plugins expect.
find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/BoundingBox3D.msg"
  "msg/Detection3D.msg"
  "msg/Detection3DArray.msg"
  "msg/ObjectHypothesis.msg"
  "msg/ObjectHypothesisWithPose.msg"
  DEPENDENCIES std_msgs geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
