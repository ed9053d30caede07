<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>parkact_tools</name>
  <version>0.1.0</version>
  <description>The parkact command: run, shift, fault, record, replay, report, bench.</description>
  <maintainer email="dev@parkact.invalid">parkact developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>parkact_msgs</exec_depend>
  <exec_depend>parkact_common</exec_depend>
  <exec_depend>parkact_plant</exec_depend>
  <exec_depend>parkact_controller</exec_depend>
  <exec_depend>parkact_selector</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
