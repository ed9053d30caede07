cmake_minimum_required(VERSION 3.16)
project(parkact_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(action_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/GearRequest.msg"
  "msg/MotorCommand.msg"
  "msg/Current.msg"
  "msg/ActuatorStatus.msg"
  "msg/PlantState.msg"
  "msg/SelectorDecision.msg"
  "msg/SupplyVoltage.msg"
  "msg/RigState.msg"
  "msg/VehicleState.msg"
  "srv/InjectFault.srv"
  "srv/SetSupply.srv"
  "action/Shift.action"
  DEPENDENCIES std_msgs builtin_interfaces action_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
