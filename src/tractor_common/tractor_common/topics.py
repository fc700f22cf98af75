"""The topic contract of ``docs/interfaces.md`` in one table, for nodes, runner and bag tools."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class TopicSpec:
    """One topic of the contract."""

    key: str  # short name used in code and metrics.json
    name: str  # full topic name with the default namespace
    msgtype: str  # ROS 2 type name
    publisher: str  # node that publishes it
    rate_hz: float | None  # default rate, None for latched or per-step topics
    latched: bool = False
    extension: bool = False  # added by this project to the paper's contract


TOPICS: tuple[TopicSpec, ...] = (
    TopicSpec("odom", "/tractor/odom", "nav_msgs/msg/Odometry", "dynamics_node", 50.0),
    # Extension: the plant's true state, apart from what the localisation says (/tractor/odom);
    # the metrics measure against it. A real tractor's bag simply lacks it.
    TopicSpec("ground_truth", "/tractor/ground_truth/odom", "nav_msgs/msg/Odometry", "dynamics_node", 50.0, extension=True),
    TopicSpec("joint_states", "/tractor/joint_states", "sensor_msgs/msg/JointState", "dynamics_node", 50.0),
    TopicSpec("reference", "/tractor/reference", "geometry_msgs/msg/PoseStamped", "planner_node", 50.0),
    # Extension of the contract: reference speed (linear.x) and yaw rate (angular.z) at the same
    # stamps as /tractor/reference, so a controller can feed forward without differentiating.
    TopicSpec("reference_twist", "/tractor/reference_twist", "geometry_msgs/msg/TwistStamped", "planner_node", 50.0, extension=True),
    TopicSpec("planned_path", "/tractor/planned_path", "nav_msgs/msg/Path", "planner_node", None, latched=True),
    TopicSpec("cmd_drive", "/tractor/cmd/drive", "std_msgs/msg/Float64", "controller_node", 50.0),
    TopicSpec("cmd_steer", "/tractor/cmd/steer", "std_msgs/msg/Float64", "controller_node", 50.0),
    TopicSpec("status", "/tractor/controller/status", "diagnostic_msgs/msg/DiagnosticArray", "controller_node", 10.0),
    TopicSpec("clock", "/clock", "rosgraph_msgs/msg/Clock", "dynamics_node", None),
    # Extension: the odom -> base_link transform, as every ROS odometry source publishes it.
    TopicSpec("tf", "/tf", "tf2_msgs/msg/TFMessage", "dynamics_node", 50.0, extension=True),
    # Extension: every command with the stamps of the inputs it was computed from (one
    # DiagnosticArray per command), so that `tractor-sil replay` recomputes it exactly.
    TopicSpec("command_log", "/tractor/controller/command_log", "diagnostic_msgs/msg/DiagnosticArray",
              "controller_node", 50.0, extension=True),
    # Extension: each node's parameters (and the planner's scenario) as JSON, latched, so a bag
    # says what run it is, whoever recorded it.
    TopicSpec("parameters", "/tractor/parameters", "std_msgs/msg/String", "every node", None, latched=True,
              extension=True),
    # Extension: whether the controller is engaged (tracking) or disengaged (zero commands), at
    # its start and at every engage / disengage; the planner starts the reference's clock on it.
    TopicSpec("engaged", "/tractor/engaged", "std_msgs/msg/Bool", "controller_node", None, latched=True,
              extension=True),
)

# Extension: std_srvs/srv/SetBool of the controller; true engages (tracking), false disengages
# (zero commands). Published back on /tractor/engaged.
ENGAGE_SERVICE = "/tractor/controller/engage"

# Extension: topics of a real tractor's driver, used only when a run selects them (so the
# default graph and its bags hold exactly TOPICS): the command interfaces beside the two
# Float64 commands (``command_interface``, docs/interfaces.md).
DRIVER_TOPICS: tuple[TopicSpec, ...] = (
    TopicSpec("cmd_ackermann", "/tractor/cmd/ackermann", "ackermann_msgs/msg/AckermannDriveStamped", "controller_node",
              50.0, extension=True),
    TopicSpec("cmd_twist", "/tractor/cmd/twist", "geometry_msgs/msg/TwistStamped", "controller_node", 50.0,
              extension=True),
    # A real tractor's raw sensors (dynamics_node's ``driver_sensors``), under robot_localization's
    # and nmea_navsat_driver's default names in the /tractor namespace.
    TopicSpec("gps_fix", "/tractor/gps/fix", "sensor_msgs/msg/NavSatFix", "dynamics_node", 10.0, extension=True),
    TopicSpec("imu", "/tractor/imu/data", "sensor_msgs/msg/Imu", "dynamics_node", 50.0, extension=True),
    TopicSpec("wheel_odometry", "/tractor/wheel/odometry", "nav_msgs/msg/Odometry", "dynamics_node", 50.0, extension=True),
    TopicSpec("tf_static", "/tf_static", "tf2_msgs/msg/TFMessage", "dynamics_node", None, latched=True, extension=True),
)

TOPIC_BY_KEY = {topic.key: topic for topic in TOPICS + DRIVER_TOPICS}
TOPIC_BY_NAME = {topic.name: topic for topic in TOPICS}  # the contract a report checks a bag against

# The topics a bag must hold for `tractor-sil report` (the others are welcome, not required).
REQUIRED_FOR_REPORT = ("odom", "reference")

ODOM_FRAME = "odom"
BASE_FRAME = "base_link"
STEER_JOINT = "front_steer"
WHEEL_JOINT = "rear_wheel"


@dataclass(frozen=True)
class QosSpec:
    """The QoS a topic is offered with (mapped to rclpy's QoSProfile and to the bag metadata).

    All contract topics are reliable with keep-last history, so that ``ros2 topic echo``,
    ``ros2 bag record`` and a real driver's default subscriptions all match; the planned path
    is transient-local (latched) so a late subscriber still gets it.
    """

    depth: int
    reliable: bool = True
    transient_local: bool = False


DEFAULT_QOS = QosSpec(depth=10)
LATCHED_QOS = QosSpec(depth=1, transient_local=True)


PARAMETERS_QOS = QosSpec(depth=4, transient_local=True)  # one message per node (and the runner's)
# A reliable keep-last writer drops what a slow reader has not yet taken once it holds more than
# its depth: a recorder on a loaded machine at 5x real time fell 10 messages behind and the bag
# lost a command. Publishers and the recorder keep this many (5 s at 100 messages per second).
RECORDER_DEPTH = 500


def qos_of(topic: TopicSpec) -> QosSpec:
    if topic.key == "parameters":
        return PARAMETERS_QOS
    return LATCHED_QOS if topic.latched else DEFAULT_QOS
