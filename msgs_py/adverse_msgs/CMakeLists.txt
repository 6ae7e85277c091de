cmake_minimum_required(VERSION 3.16)
project(adverse_msgs)

# Built by scikit-build-core (see pyproject.toml) against the ROS 2 Jazzy wheels
# installed in the current Python environment. The install prefix is the wheel's
# data tree, i.e. the environment root (sys.prefix), the same layout the ROS wheels
# use: lib/lib*.so, share/<pkg>/..., share/ament_index/..., and the Python package
# under lib/pythonX.Y/site-packages.

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(sensor_msgs REQUIRED)
find_package(action_msgs REQUIRED)
find_package(unique_identifier_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/VehicleControl.msg"
  "msg/RouteCommand.msg"
  "msg/Infractions.msg"
  "msg/LineSegment.msg"
  "msg/AttackPattern.msg"
  "msg/EpisodeSummary.msg"
  "srv/SetDecal.srv"
  "srv/ApplyPattern.srv"
  "action/RunEpisode.action"
  DEPENDENCIES builtin_interfaces std_msgs sensor_msgs action_msgs unique_identifier_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
