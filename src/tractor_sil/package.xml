<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tractor_sil</name>
  <version>0.1.0</version>
  <description>Bringup of the tractor SIL: launch file, ROS-free simulation runner, bag tools, metrics and CLI.</description>
  <maintainer email="tractor-sil@example.com">tractor SIL team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>tractor_common</exec_depend>
  <exec_depend>tractor_dynamics</exec_depend>
  <exec_depend>tractor_path_planner</exec_depend>
  <exec_depend>tractor_fuzzy_pid</exec_depend>
  <exec_depend>tractor_driver</exec_depend>
  <exec_depend>ros2launch</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>ros2bag</exec_depend>
  <exec_depend>rosbag2_storage_mcap</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-shapely</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- no rosdep key, pip-installed (requirements.txt): rosbags, mcap and zstandard (bags without ROS), optuna
       and cmaes (tune), pynmeagps (import-log of an NMEA 0183 recording); optional: dask (sweeps on a
       cluster), pyarrow (results.parquet) and pyogrio (the covered area exported by report as a shapefile) -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
