<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tractor_fuzzy_pid</name>
  <version>0.1.0</version>
  <description>Self-tuning fuzzy PID tracking controller and its ROS 2 node.</description>
  <maintainer email="tractor-sil@example.com">tractor SIL team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>tractor_common</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>ackermann_msgs</exec_depend>  <!-- command_interface: ackermann -->
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <!-- skfuzzy_reference (tests and the bench only): scikit-fuzzy from PyPI, no rosdep key -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
