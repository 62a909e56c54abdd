<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>coop_teleop_channel</name>
  <version>0.1.0</version>
  <description>Passivity layer (energy tanks, SETP, level controller, saturation) and link models with a relay node.</description>
  <maintainer email="maintainers@coop-teleop.org">coop_teleop maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>coop_teleop_msgs</exec_depend>
  <exec_depend>coop_teleop_runtime</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>coop_teleop_description</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
