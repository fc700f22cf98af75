"""ros2 launch tractor_sil sil.launch.py [scenario:=n_shape] [params_file:=FILE] [record:=true]
    [bag:=DIR] [rtf:=1.0] [duration:=0] [realism:=ideal] [until_stopped:=false]
    [controller:=paper|improved|pure_pursuit|stanley] [feasible_blends:=true|false] [localisation:=direct|robot_localization]
    [command_interface:=float64|ackermann|twist|isobus] [engage_on_start:=true|false]

Starts the closed loop on simulated time (the dynamics node publishes /clock, the others use
it) and, with record:=true, `ros2 bag record -s mcap` of every contract topic into a new bag
(default runs/ros-<time>/bag). The launch ends by itself when the scenario is done
(trajectory + settle_time, or `duration` simulated seconds), with the bag closed; a node that
fails ends it too, named, and `ros2 launch` then exits non-zero (also when it fails while the
launch stops). The parameter file and the scenario are checked first, with the same messages as
`tractor-sil run`; an unknown argument is refused (exit 2).

Scenario and realism names are files of the config folder `tractor-sil` uses:
$TRACTOR_SIL_CONFIG_DIR if set, else the source tree's `config/` wherever it can be found (a
--symlink-install, or an install inside the repository), else the installed copy (the launch
prints which); any YAML path is taken as it is. `controller` and `feasible_blends` (empty: the parameter
file's) override the parameter file, and the bag's identity records them.
With localisation:=robot_localization the dynamics publishes the raw sensors, ekf_node and
navsat_transform_node (config/localisation/) fuse them, and the controller reads
/odometry/filtered (docs/real_tractor.md). With command_interface:=isobus the controller's
steering reaches the dynamics node's simulated steering ECU as ISO 11783-7 curvature commands
from guidance_bridge_node (config/isobus.yaml) over a CAN bus between the processes (python-can
udp_multicast, this machine only, UDP port 6300 + ROS_DOMAIN_ID). With engage_on_start:=false
the graph starts as a real tractor does: zero commands and the reference held at its start until
`ros2 service call /tractor/controller/engage std_srvs/srv/SetBool "{data: true}"`.
"""

import datetime
import os
import signal
import sys

import yaml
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

from tractor_common.errors import TractorSilError
from tractor_common.topics import TOPICS
from tractor_sil.cli.launch_check import check_launch, recorder_qos_overrides
from tractor_sil.config.files import config_dir, default_parameter_file, realism_path, scenario_path

PACKAGES = {"dynamics_node": "tractor_dynamics", "planner_node": "tractor_path_planner", "controller_node": "tractor_fuzzy_pid",
            "guidance_bridge_node": "tractor_driver"}
COMMAND_INTERFACES = ("float64", "ackermann", "twist", "isobus")


ARGUMENTS = {
    "scenario": ("n_shape", "scenario name (config/scenarios) or YAML path"),
    "params_file": ("", "ROS 2 parameter file (default: config/tractor.yaml of the config folder)"),
    "record": ("true", "record every contract topic to an MCAP bag"),
    "bag": ("", "bag directory to create (default: runs/ros-<time>/bag, new per launch)"),
    "rtf": ("1.0", "real-time factor: simulated seconds per wall second"),
    "duration": ("0", "simulated seconds to run (0: until the scenario is done)"),
    "realism": ("ideal", "realism profile: name in config/realism or a YAML path"),
    "until_stopped": ("false", "true: run until Ctrl-C"),
    "controller": ("", "tracking controller: paper, improved, pure_pursuit, stanley (empty: the parameter file's)"),
    "feasible_blends": ("", "true: lengthen blends the tractor cannot follow (empty: the parameter file's)"),
    "localisation": ("direct", "direct: the controller reads /tractor/odom; robot_localization: ekf_node + "
                               "navsat_transform_node fuse the raw sensors (docs/real_tractor.md)"),
    "command_interface": ("", "float64, ackermann, twist or isobus (empty: the parameter file's); isobus adds "
                              "guidance_bridge_node (docs/real_tractor.md)"),
    "engage_on_start": ("true", "false: start disengaged (zero commands, the reference held) until "
                                "/tractor/controller/engage is called"),
}
BOOLEAN = {"true": True, "1": True, "yes": True, "false": False, "0": False, "no": False}


class NodeFailed(RuntimeError):
    """Raised from the exit handler so that `ros2 launch` exits non-zero."""


def _on_exit(event, context):
    name = event.action.name
    code = event.returncode
    if context.is_shutdown:
        # While the launch stops, a node ends with 0 (its own stop on SIGINT) or by the signal
        # itself during its start-up; anything else is a failure, and the launch says so.
        if code not in (0, -signal.SIGINT):
            raise NodeFailed(f"{name} exited with status {code} while the launch stopped")
        return None
    if code == 0 and name.startswith("planner_node"):
        return [LogInfo(msg="tractor_sil: the run is done; stopping"), EmitEvent(event=Shutdown(reason="run done"))]
    if code != 0:
        # An exception in an event handler makes the launch service shut everything down and
        # return 1 (a Shutdown event alone would end with 0).
        raise NodeFailed(f"{name} exited with status {code}")
    return None


def _node_parameter_file(node: str, values: dict, folder: str) -> str:
    """A parameter file for one node: a node's own block beats the shared file's, while
    launch_ros writes parameter dictionaries under /**, which would not."""
    path = os.path.join(folder, f"{node}.launch.yaml")
    with open(path, "w", encoding="utf-8") as stream:
        yaml.safe_dump({node: {"ros__parameters": values}}, stream)
    return path


def _refuse(message):
    """One line and exit status 2, before anything has started (as the shell launcher does)."""
    print(f"sil.launch.py: {message}", file=sys.stderr, flush=True)
    os._exit(2)  # noqa: SLF001 - nothing runs yet; ros2 launch would otherwise exit 1 with its own words


def _flag(get, name):
    text = get(name).lower()
    if text == "":
        return None
    if text not in BOOLEAN:
        _refuse(f"{name}:={get(name)}: expected true or false")
    return BOOLEAN[text]


def _graph(context, *args, **kwargs):
    unknown = sorted(set(context.launch_configurations) - set(ARGUMENTS))
    if unknown:
        _refuse(f"unknown argument {unknown[0]}:={context.launch_configurations[unknown[0]]} "
                f"(expected: {', '.join(ARGUMENTS)})")
    get = lambda name: LaunchConfiguration(name).perform(context)  # noqa: E731
    controller = get("controller") or None
    feasible_blends = _flag(get, "feasible_blends")
    try:
        scenario_file = str(scenario_path(get("scenario")))
        realism_file = str(realism_path(get("realism")))
        params_file = get("params_file") or str(default_parameter_file())
        rtf, duration = get("rtf"), get("duration")
        warnings = check_launch(params_file, scenario_file, rtf, duration, realism_file, controller, feasible_blends,
                                spelling="argument {}")
    except TractorSilError as exc:
        _refuse(str(exc))
    print(f"[tractor_sil] config folder {config_dir()}; scenario {scenario_file}", flush=True)
    for warning in warnings:
        print(f"[tractor_sil] warning: {warning}")
    record = _flag(get, "record") is not False
    bag = get("bag") or os.path.join("runs", f"ros-{datetime.datetime.now():%Y%m%d-%H%M%S}", "bag")
    waiting = 2 if record else 1  # the controller, and the recorder when there is one
    node_values = {
        "dynamics_node": {"scenario_file": scenario_file, "use_sim_time": False, "real_time_factor": float(rtf),
                          "wait_for_subscribers": waiting},
        "planner_node": {"scenario_file": scenario_file, "use_sim_time": True, "run_duration": float(duration),
                         "exit_when_done": _flag(get, "until_stopped") is not True,
                         "wait_for_subscribers": waiting},
        "controller_node": {"use_sim_time": True, "wait_for_subscribers": waiting - 1},
    }
    if controller is not None:
        node_values["controller_node"]["controller"] = controller
    if feasible_blends is not None:
        node_values["planner_node"]["feasible_blends"] = feasible_blends
    if _flag(get, "engage_on_start") is False:  # the reference's clock waits for the engagement too
        node_values["controller_node"]["engage_on_start"] = False
        node_values["planner_node"]["wait_for_engage"] = True
    import tempfile

    folder = tempfile.mkdtemp(prefix="tractor_sil_launch_")
    actions = []
    fused = get("localisation") == "robot_localization"
    if get("localisation") not in ("direct", "robot_localization"):
        _refuse(f"localisation:={get('localisation')}: expected direct or robot_localization")
    interface = get("command_interface")
    if interface not in ("", *COMMAND_INTERFACES):
        _refuse(f"command_interface:={interface}: expected {', '.join(COMMAND_INTERFACES)}")
    nodes = ["controller_node", "planner_node", "dynamics_node"]
    if interface:
        for node in ("controller_node", "dynamics_node"):
            node_values[node]["command_interface"] = interface
    if interface == "isobus":  # the guidance system and the ECU's bus, a graph's own port
        can_port = 6300 + int(os.environ.get("ROS_DOMAIN_ID", "0") or 0)
        node_values["dynamics_node"]["can_port"] = can_port
        node_values["guidance_bridge_node"] = {"use_sim_time": True, "can_port": can_port}
        nodes.insert(2, "guidance_bridge_node")
    topics = [t.name for t in TOPICS]
    remappings = {}
    if fused:
        # The raw sensors from the dynamics; odom -> base_link from the ekf alone; /tractor/odom
        # is read by the recorder only then.
        node_values["dynamics_node"].update(driver_sensors=True, publish_odom_tf=False, wait_for_subscribers=waiting - 1)
        remappings["controller_node"] = [("/tractor/odom", "/odometry/filtered")]
        topics += ["/tractor/gps/fix", "/tractor/imu/data", "/tractor/wheel/odometry", "/tf_static", "/odometry/filtered",
                   "/odometry/gps"]
        localisation = os.path.join(str(config_dir()), "localisation")
        actions.append(Node(package="robot_localization", executable="ekf_node", name="ekf_filter_node", output="screen",
                            parameters=[os.path.join(localisation, "ekf.yaml")]))
        actions.append(Node(package="robot_localization", executable="navsat_transform_node", name="navsat_transform",
                            output="screen", parameters=[os.path.join(localisation, "navsat.yaml")],
                            remappings=[("imu", "/tractor/imu/data"), ("gps/fix", "/tractor/gps/fix")]))
    if record:
        os.makedirs(os.path.dirname(os.path.abspath(bag)), exist_ok=True)
        recorder_qos = os.path.join(folder, "recorder_qos.yaml")  # a queue deep enough for a loaded machine
        with open(recorder_qos, "w", encoding="utf-8") as stream:
            yaml.safe_dump(recorder_qos_overrides(), stream, sort_keys=False)
        actions.append(ExecuteProcess(cmd=["ros2", "bag", "record", "-s", "mcap", "--storage-preset-profile", "zstd_fast",
                                           "--qos-profile-overrides-path",
                                           recorder_qos, "-o", bag, *topics],
                                      output="screen", name="recorder"))
        actions.append(LogInfo(msg=f"tractor_sil: recording to {bag}"))
    for node in nodes:
        files = [params_file, realism_file] if node != "guidance_bridge_node" else [
            params_file, os.path.join(str(config_dir()), "isobus.yaml")]
        actions.append(Node(package=PACKAGES[node], executable=node, name=node, output="screen",
                            parameters=[*files, _node_parameter_file(node, node_values[node], folder)],
                            remappings=remappings.get(node, [])))
    return actions


def generate_launch_description():
    return LaunchDescription([
        *[DeclareLaunchArgument(name, default_value=default, description=text)
          for name, (default, text) in ARGUMENTS.items()],
        RegisterEventHandler(OnProcessExit(on_exit=_on_exit)),
        OpaqueFunction(function=_graph),
    ])
