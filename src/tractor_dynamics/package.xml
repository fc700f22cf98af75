<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tractor_dynamics</name>
  <version>0.1.0</version>
  <description>Front-wheel-steer, rear-wheel-drive tractor model (kinematic and dynamic) and its ROS 2 node.</description>
  <maintainer email="tractor-sil@example.com">tractor SIL team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>tractor_common</exec_depend>
  <exec_depend>tractor_driver</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>ackermann_msgs</exec_depend>  <!-- command_interface: ackermann -->
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>python3-pyproj</exec_depend>  <!-- driver_sensors -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
