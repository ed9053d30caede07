<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>parkact_ros</name>
  <version>0.2.0</version>
  <description>rclpy plumbing of the parkact nodes: QoS, the hot-path spin, the loop's wire format, service calls, diagnostics, parameters declared from the typed parameters, the managed nodes' main.</description>
  <maintainer email="dev@parkact.invalid">parkact developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>parkact_common</exec_depend>
  <exec_depend>parkact_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
