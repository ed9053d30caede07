<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>parkact_sim</name>
  <version>0.2.0</version>
  <description>The closed loop of the plant and controller cores without ROS: scenarios, the metrics, tuning, the fault judge, core benchmarks.</description>
  <maintainer email="dev@parkact.invalid">parkact developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>parkact_common</exec_depend>
  <exec_depend>parkact_plant</exec_depend>
  <exec_depend>parkact_controller</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
