<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>coop_teleop_master</name>
  <version>0.1.0</version>
  <description>Haptic master side: operator models, virtual plane, master node with energy tank.</description>
  <maintainer email="maintainers@coop-teleop.org">coop_teleop maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>coop_teleop_msgs</exec_depend>
  <exec_depend>coop_teleop_runtime</exec_depend>
  <exec_depend>coop_teleop_channel</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>coop_teleop_description</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
