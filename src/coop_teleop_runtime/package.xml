<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>coop_teleop_runtime</name>
  <version>0.1.0</version>
  <description>Runtime helpers of the coop_teleop nodes: node start and clean exit, guarded subscriptions and rejection counting, liveliness watching, start-up readiness, run-time parameters, the lockstep tick manifests and the safe-state machine.</description>
  <maintainer email="maintainers@coop-teleop.org">coop_teleop maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>coop_teleop_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
