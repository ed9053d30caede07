<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>parkact_cli</name>
  <version>0.2.0</version>
  <description>The parkact command: one module per verb, each parsing, calling a library and formatting.</description>
  <maintainer email="dev@parkact.invalid">parkact developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>parkact_bringup</exec_depend>
  <exec_depend>parkact_bag</exec_depend>
  <exec_depend>parkact_sim</exec_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
