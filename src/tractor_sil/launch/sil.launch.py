"""ros2 launch tractor_sil sil.launch.py [scenario:=n_shape] [params_file:=FILE] [record:=true]
    [bag:=DIR] [rtf:=1.0] [duration:=0] [realism:=ideal] [until_stopped:=false]
    [localisation:=direct|robot_localization]

Starts the closed loop on simulated time (the dynamics node publishes /clock, the others use
it) and, with record:=true, `ros2 bag record -s mcap` of every contract topic into a new bag
(default runs/ros-<time>/bag). The launch ends by itself when the scenario is done
(trajectory + settle_time, or `duration` simulated seconds), with the bag closed; a node that
fails ends it too, named, and `ros2 launch` then exits non-zero. The parameter file and the
scenario are checked first, with the same messages as `tractor-sil run`. With
localisation:=robot_localization the dynamics publishes the raw sensors, ekf_node and
navsat_transform_node (config/localisation/) fuse them, and the controller reads
/odometry/filtered (docs/real_tractor.md).
"""

import datetime
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import (
    DeclareLaunchArgument,
    EmitEvent,
    ExecuteProcess,
    LogInfo,
    OpaqueFunction,
    RegisterEventHandler,
)
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from tractor_common.topics import TOPICS
from tractor_sil.config import check_launch

PACKAGES = {"dynamics_node": "tractor_dynamics", "planner_node": "tractor_path_planner", "controller_node": "tractor_fuzzy_pid"}


class NodeFailed(RuntimeError):
    """Raised from the exit handler so that `ros2 launch` exits non-zero."""


def _on_exit(event, context):
    name = event.action.name
    if context.is_shutdown:
        return None
    if event.returncode == 0 and name.startswith("planner_node"):
        return [LogInfo(msg="tractor_sil: the run is done; stopping"), EmitEvent(event=Shutdown(reason="run done"))]
    if event.returncode != 0:
        # An exception in an event handler makes the launch service shut everything down and
        # return 1 (a Shutdown event alone would end with 0).
        raise NodeFailed(f"{name} exited with status {event.returncode}")
    return None


def _node_parameter_file(node: str, values: dict, folder: str) -> str:
    """A parameter file for one node: a node's own block beats the shared file's, while
    launch_ros writes parameter dictionaries under /**, which would not."""
    import yaml

    path = os.path.join(folder, f"{node}.launch.yaml")
    with open(path, "w", encoding="utf-8") as stream:
        yaml.safe_dump({node: {"ros__parameters": values}}, stream)
    return path


def _graph(context, *args, **kwargs):
    share = get_package_share_directory("tractor_sil")
    get = lambda name: LaunchConfiguration(name).perform(context)  # noqa: E731
    scenario = get("scenario")
    scenario_file = scenario if scenario.endswith((".yaml", ".yml")) else os.path.join(share, "config", "scenarios", f"{scenario}.yaml")
    params_file = get("params_file") or os.path.join(share, "config", "tractor.yaml")
    rtf, duration = get("rtf"), get("duration")
    realism = get("realism")
    realism_file = realism if realism.endswith((".yaml", ".yml")) else os.path.join(share, "config", "realism", f"{realism}.yaml")
    for warning in check_launch(params_file, scenario_file, rtf, duration, realism_file):  # raises on a bad file
        print(f"[tractor_sil] warning: {warning}")
    record = get("record").lower() in ("true", "1", "yes")
    bag = get("bag") or os.path.join("runs", f"ros-{datetime.datetime.now():%Y%m%d-%H%M%S}", "bag")
    waiting = 2 if record else 1  # the controller, and the recorder when there is one
    node_values = {
        "dynamics_node": {"scenario_file": scenario_file, "use_sim_time": False, "real_time_factor": float(rtf),
                          "wait_for_subscribers": waiting},
        "planner_node": {"scenario_file": scenario_file, "use_sim_time": True, "run_duration": float(duration),
                         "exit_when_done": get("until_stopped").lower() not in ("true", "1", "yes"),
                         "wait_for_subscribers": waiting},
        "controller_node": {"use_sim_time": True},
    }
    import tempfile

    folder = tempfile.mkdtemp(prefix="tractor_sil_launch_")
    actions = []
    fused = get("localisation") == "robot_localization"
    if get("localisation") not in ("direct", "robot_localization"):
        raise ValueError(f"localisation: expected direct or robot_localization, got {get('localisation')!r}")
    topics = [t.name for t in TOPICS]
    remappings = {}
    if fused:
        # The raw sensors from the dynamics; odom -> base_link from the ekf alone; /tractor/odom
        # is read by the recorder only then.
        node_values["dynamics_node"].update(driver_sensors=True, publish_odom_tf=False, wait_for_subscribers=waiting - 1)
        remappings["controller_node"] = [("/tractor/odom", "/odometry/filtered")]
        topics += ["/tractor/gps/fix", "/tractor/imu/data", "/tractor/wheel/odometry", "/tf_static", "/odometry/filtered",
                   "/odometry/gps"]
        localisation = os.path.join(share, "config", "localisation")
        actions.append(Node(package="robot_localization", executable="ekf_node", name="ekf_filter_node", output="screen",
                            parameters=[os.path.join(localisation, "ekf.yaml")]))
        actions.append(Node(package="robot_localization", executable="navsat_transform_node", name="navsat_transform",
                            output="screen", parameters=[os.path.join(localisation, "navsat.yaml")],
                            remappings=[("imu", "/tractor/imu/data"), ("gps/fix", "/tractor/gps/fix")]))
    if record:
        os.makedirs(os.path.dirname(os.path.abspath(bag)), exist_ok=True)
        actions.append(ExecuteProcess(cmd=["ros2", "bag", "record", "-s", "mcap", "-o", bag, *topics],
                                      output="screen", name="recorder"))
        actions.append(LogInfo(msg=f"tractor_sil: recording to {bag}"))
    for node in ("controller_node", "planner_node", "dynamics_node"):
        actions.append(Node(package=PACKAGES[node], executable=node, name=node, output="screen",
                            parameters=[params_file, realism_file, _node_parameter_file(node, node_values[node], folder)],
                            remappings=remappings.get(node, [])))
    return actions


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument("scenario", default_value="n_shape", description="scenario name or YAML path"),
        DeclareLaunchArgument("params_file", default_value="", description="ROS 2 parameter file (default: the installed config/tractor.yaml)"),
        DeclareLaunchArgument("record", default_value="true", description="record every contract topic to an MCAP bag"),
        DeclareLaunchArgument("bag", default_value="", description="bag directory to create (default: runs/ros-<time>/bag, new per launch)"),
        DeclareLaunchArgument("rtf", default_value="1.0", description="real-time factor: simulated seconds per wall second"),
        DeclareLaunchArgument("duration", default_value="0", description="simulated seconds to run (0: until the scenario is done)"),
        DeclareLaunchArgument("realism", default_value="ideal", description="realism profile: name in config/realism or a YAML path"),
        DeclareLaunchArgument("until_stopped", default_value="false", description="true: run until Ctrl-C"),
        DeclareLaunchArgument("localisation", default_value="direct",
                              description="direct: the controller reads /tractor/odom; robot_localization: ekf_node + navsat_transform_node fuse the raw sensors"),
        RegisterEventHandler(OnProcessExit(on_exit=_on_exit)),
        OpaqueFunction(function=_graph),
    ])
