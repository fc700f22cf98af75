"""ros2 launch tractor_sil sil.launch.py [scenario:=n_shape] [params_file:=...] [record:=true] [bag:=DIR]

Starts the three nodes of the closed loop on simulated time (the dynamics node publishes
/clock) and, with record:=true, `ros2 bag record -s mcap` of every contract topic.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess, OpaqueFunction
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from tractor_common.topics import TOPICS


def _nodes(context, *args, **kwargs):
    share = get_package_share_directory("tractor_sil")
    scenario = LaunchConfiguration("scenario").perform(context)
    scenario_file = scenario if scenario.endswith((".yaml", ".yml")) else os.path.join(share, "config", "scenarios", f"{scenario}.yaml")
    params_file = LaunchConfiguration("params_file").perform(context) or os.path.join(share, "config", "tractor.yaml")
    common = {"scenario_file": scenario_file}
    return [
        Node(package="tractor_dynamics", executable="dynamics_node", name="dynamics_node", output="screen",
             parameters=[params_file, common, {"use_sim_time": False}]),
        Node(package="tractor_path_planner", executable="planner_node", name="planner_node", output="screen",
             parameters=[params_file, common, {"use_sim_time": True}]),
        Node(package="tractor_fuzzy_pid", executable="controller_node", name="controller_node", output="screen",
             parameters=[params_file, {"use_sim_time": True}]),
    ]


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument("scenario", default_value="n_shape", description="scenario name or YAML path"),
        DeclareLaunchArgument("params_file", default_value="", description="ROS 2 parameter file (default: the installed config/tractor.yaml)"),
        DeclareLaunchArgument("record", default_value="true", description="record every contract topic to an MCAP bag"),
        DeclareLaunchArgument("bag", default_value="tractor_sil_bag", description="bag directory to create"),
        OpaqueFunction(function=_nodes),
        ExecuteProcess(
            cmd=["ros2", "bag", "record", "-s", "mcap", "-o", LaunchConfiguration("bag"), *[t.name for t in TOPICS]],
            output="screen",
            condition=IfCondition(LaunchConfiguration("record")),
        ),
    ])
