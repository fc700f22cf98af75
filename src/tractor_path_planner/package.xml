<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tractor_path_planner</name>
  <version>0.1.0</version>
  <description>Timed reference trajectories (trapezoidal segments, blended corners) and the planner ROS 2 node.</description>
  <maintainer email="tractor-sil@example.com">tractor SIL team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>tractor_common</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <!-- fields (tractor-sil plan): clothoids, frames, geometry; paper scenarios need none of them -->
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-pyproj</exec_depend>
  <exec_depend>python3-shapely</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- a field at sea (longitude and latitude swapped): global-land-mask from PyPI, no rosdep key;
       without it the field file is read without that warning -->
  <!-- K-turns (tractor-sil plan, reverse allowed): rsplan from PyPI (requirements.txt), no rosdep
       key; only plans that reverse import it -->

  <!-- farm files (tractor-sil plan of ISOXML task data, shapefiles, KML/KMZ, GeoPackages; the node never
       reads them): defusedxml vets the XML; isoxml and pyogrio from PyPI (requirements.txt), no rosdep key -->
  <exec_depend>python3-defusedxml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
