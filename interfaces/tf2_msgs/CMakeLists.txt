cmake_minimum_required(VERSION 3.16)
project(tf2_msgs)

# The tf2 interfaces of ROS 2 Jazzy, for the venv where no wheel provides them
# (scripts/setup.sh builds this only when `tf2_msgs` does not import already).
find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TF2Error.msg"
  "msg/TFMessage.msg"
  "srv/FrameGraph.srv"
  "action/LookupTransform.action"
  DEPENDENCIES builtin_interfaces geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
