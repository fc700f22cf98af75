<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tractor_driver</name>
  <version>0.1.0</version>
  <description>A real tractor's driver interfaces: the ISO 11783-7 guidance bridge (curvature commands over ISOBUS) and a simulated steering ECU.</description>
  <maintainer email="tractor-sil@example.com">tractor SIL team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>tractor_common</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>python3-can</exec_depend>
  <!-- the bridge's address claim: can-j1939 from PyPI (no rosdep key); without it, address_claim: false -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
