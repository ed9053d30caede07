<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>parkact_bringup</name>
  <version>0.2.0</version>
  <description>The stack launcher (managed nodes), scenario runner over DDS, fault matrix and soak over DDS, two-host deployment, stack benchmarks.</description>
  <maintainer email="dev@parkact.invalid">parkact developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>parkact_common</exec_depend>
  <exec_depend>parkact_ros</exec_depend>
  <exec_depend>parkact_bag</exec_depend>
  <exec_depend>parkact_sim</exec_depend>
  <exec_depend>parkact_plant</exec_depend>
  <exec_depend>parkact_controller</exec_depend>
  <exec_depend>parkact_selector</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
