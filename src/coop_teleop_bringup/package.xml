<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>coop_teleop_bringup</name>
  <version>0.1.0</version>
  <description>Scenario runner, recorder, plots and launch files for coop_teleop.</description>
  <maintainer email="maintainers@coop-teleop.org">coop_teleop maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>coop_teleop_msgs</exec_depend>
  <exec_depend>coop_teleop_runtime</exec_depend>
  <exec_depend>coop_teleop_channel</exec_depend>
  <exec_depend>coop_teleop_master</exec_depend>
  <exec_depend>coop_teleop_slave</exec_depend>
  <exec_depend>coop_teleop_sim</exec_depend>
  <exec_depend>coop_teleop_description</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
