"""Message conversion, written once against keyword construction.

Every ``*_to_msg`` function takes ``types``: a mapping from ROS type name
(``"nav_msgs/msg/Odometry"``) to message class. rosbags' ``typestore.types`` is such a
mapping; :func:`ros_message_types` builds the same mapping from rclpy's generated classes.
Both families accept keyword construction, so the same code serves the rclpy nodes, the
ROS-free runner and the tests. rosbags' classes have no field defaults and need ``float64[]``
sequences as numpy arrays, so every field is passed and arrays are numpy ``float64``.

Every ``*_from_msg`` function reads fields by attribute, which both families share, and
raises :class:`MessageError` on a message that lacks what the contract says it carries.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from tractor_common.angles import quaternion_to_yaw, split_ns, yaw_to_quaternion
from tractor_common.errors import TractorSilError
from tractor_common.samples import (
    CommandRecord,
    DriveCommand,
    JointSample,
    OdometrySample,
    ReferenceSample,
    StatusReport,
)
from tractor_common.topics import BASE_FRAME, ODOM_FRAME, STEER_JOINT, TOPICS, WHEEL_JOINT

MessageTypes = Mapping[str, Any]

_ZERO_COVARIANCE = np.zeros(36, dtype=np.float64)
STATUS_NAME = "tractor_fuzzy_pid: tracking"
COMMAND_NAME = "tractor_fuzzy_pid: command"
_LEVELS = ("ok", "warn", "error")


class MessageError(TractorSilError):
    """A message does not carry what the topic contract says (wrong fields, joints or frame)."""


def ros_message_types(extra: Sequence[str] = ()) -> dict[str, Any]:
    """The contract's message classes from a ROS 2 install (imports the ``*_msgs`` packages),
    and the ``extra`` type names a node needs beyond them (e.g. :data:`ACKERMANN_TYPES`)."""
    import importlib

    names = set(extra) | {topic.msgtype for topic in TOPICS} | {
        "builtin_interfaces/msg/Time",
        "std_msgs/msg/Header",
        "geometry_msgs/msg/Point",
        "geometry_msgs/msg/Quaternion",
        "geometry_msgs/msg/Pose",
        "geometry_msgs/msg/PoseWithCovariance",
        "geometry_msgs/msg/Vector3",
        "geometry_msgs/msg/Twist",
        "geometry_msgs/msg/TwistWithCovariance",
        "diagnostic_msgs/msg/DiagnosticStatus",
        "diagnostic_msgs/msg/KeyValue",
        "geometry_msgs/msg/TransformStamped",
        "geometry_msgs/msg/Transform",
    }
    types = {}
    for name in names:
        package, _, cls = name.split("/")
        types[name] = getattr(importlib.import_module(f"{package}.msg"), cls)
    return types


def stamp_to_msg(stamp_ns: int, types: MessageTypes) -> Any:
    sec, nanosec = split_ns(stamp_ns)
    return types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)


def stamp_from_msg(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def header_to_msg(stamp_ns: int, frame_id: str, types: MessageTypes) -> Any:
    return types["std_msgs/msg/Header"](stamp=stamp_to_msg(stamp_ns, types), frame_id=frame_id)


def _pose(x: float, y: float, yaw: float, types: MessageTypes) -> Any:
    qx, qy, qz, qw = yaw_to_quaternion(yaw)
    return types["geometry_msgs/msg/Pose"](
        position=types["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=0.0),
        orientation=types["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw),
    )


def _yaw_of(orientation: Any) -> float:
    return quaternion_to_yaw(orientation.x, orientation.y, orientation.z, orientation.w)


def _vector3(x: float, y: float, z: float, types: MessageTypes) -> Any:
    return types["geometry_msgs/msg/Vector3"](x=float(x), y=float(y), z=float(z))


def _twist(linear_x: float, angular_z: float, types: MessageTypes) -> Any:
    return types["geometry_msgs/msg/Twist"](
        linear=_vector3(linear_x, 0.0, 0.0, types), angular=_vector3(0.0, 0.0, angular_z, types)
    )


# --- /tractor/odom --------------------------------------------------------------------------


def _pose_covariance(sample: OdometrySample) -> np.ndarray:
    """Row-major 6x6 (x, y, z, roll, pitch, yaw): the reported x, y and yaw variances."""
    covariance = _ZERO_COVARIANCE.copy()
    if sample.position_variance or sample.yaw_variance:
        covariance[0] = covariance[7] = sample.position_variance
        covariance[35] = sample.yaw_variance
    return covariance


def odometry_to_msg(sample: OdometrySample, types: MessageTypes) -> Any:
    return types["nav_msgs/msg/Odometry"](
        header=header_to_msg(sample.stamp_ns, ODOM_FRAME, types),
        child_frame_id=BASE_FRAME,
        pose=types["geometry_msgs/msg/PoseWithCovariance"](
            pose=_pose(sample.x, sample.y, sample.yaw, types), covariance=_pose_covariance(sample)
        ),
        twist=types["geometry_msgs/msg/TwistWithCovariance"](
            twist=_twist(sample.speed, sample.yaw_rate, types), covariance=_ZERO_COVARIANCE.copy()
        ),
    )


def odometry_from_msg(msg: Any) -> OdometrySample:
    try:
        pose = msg.pose.pose
        twist = msg.twist.twist
        covariance = msg.pose.covariance
        return OdometrySample(
            stamp_ns=stamp_from_msg(msg.header.stamp),
            x=float(pose.position.x),
            y=float(pose.position.y),
            yaw=_yaw_of(pose.orientation),
            speed=float(twist.linear.x),
            yaw_rate=float(twist.angular.z),
            position_variance=float(covariance[0]) if len(covariance) == 36 else 0.0,
            yaw_variance=float(covariance[35]) if len(covariance) == 36 else 0.0,
        )
    except (AttributeError, TypeError, ValueError) as exc:
        raise MessageError(f"/tractor/odom: not a nav_msgs/msg/Odometry: {exc}") from exc


def tf_to_msg(sample: OdometrySample, types: MessageTypes) -> Any:
    """/tf: the odom -> base_link transform of an odometry sample (REP-105)."""
    qx, qy, qz, qw = yaw_to_quaternion(sample.yaw)
    transform = types["geometry_msgs/msg/TransformStamped"](
        header=header_to_msg(sample.stamp_ns, ODOM_FRAME, types),
        child_frame_id=BASE_FRAME,
        transform=types["geometry_msgs/msg/Transform"](
            translation=_vector3(sample.x, sample.y, 0.0, types),
            rotation=types["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw),
        ),
    )
    return types["tf2_msgs/msg/TFMessage"](transforms=[transform])


# --- /tractor/joint_states ------------------------------------------------------------------


def joint_state_to_msg(sample: JointSample, types: MessageTypes) -> Any:
    return types["sensor_msgs/msg/JointState"](
        header=header_to_msg(sample.stamp_ns, BASE_FRAME, types),
        name=[STEER_JOINT, WHEEL_JOINT],
        position=np.array([sample.steer_angle, 0.0], dtype=np.float64),
        velocity=np.array([sample.steer_rate, sample.wheel_speed], dtype=np.float64),
        effort=np.zeros(0, dtype=np.float64),
    )


def joint_names(controller_parameters: Mapping[str, Any]) -> tuple[str, str]:
    """The steering and wheel joints' names in a controller's parameters (a bag's identity),
    the contract's where they are absent."""
    return (str(controller_parameters.get("steering_joint", STEER_JOINT)),
            str(controller_parameters.get("wheel_joint", WHEEL_JOINT)))


def joint_state_from_msg(msg: Any, steering_joint: str = STEER_JOINT, wheel_joint: str = WHEEL_JOINT) -> JointSample:
    """The steering joint's angle and rate and the wheel joint's speed, found by their names
    (a driver names its joints as it likes: the controller's ``steering_joint``, ``wheel_joint``)."""
    try:
        return joint_sample_from_fields(stamp_from_msg(msg.header.stamp), list(msg.name), list(msg.position),
                                        list(msg.velocity), steering_joint, wheel_joint)
    except (AttributeError, TypeError, ValueError) as exc:
        raise MessageError(
            f"/tractor/joint_states: expected joints '{steering_joint}' and '{wheel_joint}' "
            f"with positions: {exc}"
        ) from exc


def joint_sample_from_fields(stamp_ns: int, names: Sequence[str], position: Sequence[float], velocity: Sequence[float],
                             steering_joint: str = STEER_JOINT, wheel_joint: str = WHEEL_JOINT) -> JointSample:
    """:func:`joint_state_from_msg` of a JointState's fields (a bag's raw CDR read without the message)."""
    try:
        steer, wheel = names.index(steering_joint), names.index(wheel_joint)
        return JointSample(
            stamp_ns=stamp_ns,
            steer_angle=float(position[steer]),
            steer_rate=float(velocity[steer]) if len(velocity) > steer else 0.0,
            wheel_speed=float(velocity[wheel]) if len(velocity) > wheel else 0.0,
        )
    except (TypeError, ValueError, IndexError) as exc:
        raise MessageError(
            f"/tractor/joint_states: expected joints '{steering_joint}' and '{wheel_joint}' "
            f"with positions: {exc}"
        ) from exc


# --- /tractor/reference and /tractor/reference_twist ----------------------------------------


def reference_to_msg(sample: ReferenceSample, types: MessageTypes) -> Any:
    return types["geometry_msgs/msg/PoseStamped"](
        header=header_to_msg(sample.stamp_ns, ODOM_FRAME, types),
        pose=_pose(sample.x, sample.y, sample.yaw, types),
    )


def reference_twist_to_msg(sample: ReferenceSample, types: MessageTypes) -> Any:
    return types["geometry_msgs/msg/TwistStamped"](
        header=header_to_msg(sample.stamp_ns, BASE_FRAME, types),
        twist=_twist(sample.speed, sample.speed * sample.curvature, types),
    )


def reference_from_msgs(pose_msg: Any, twist_msg: Any | None = None) -> ReferenceSample:
    """A reference sample from ``/tractor/reference`` and, if given, its twist of the same stamp."""
    try:
        pose = pose_msg.pose
        speed = curvature = 0.0
        if twist_msg is not None:
            speed = float(twist_msg.twist.linear.x)
            yaw_rate = float(twist_msg.twist.angular.z)
            curvature = yaw_rate / speed if abs(speed) > 1e-9 else 0.0
        return ReferenceSample(
            stamp_ns=stamp_from_msg(pose_msg.header.stamp),
            x=float(pose.position.x),
            y=float(pose.position.y),
            yaw=_yaw_of(pose.orientation),
            speed=speed,
            curvature=curvature,
        )
    except (AttributeError, TypeError, ValueError) as exc:
        raise MessageError(f"/tractor/reference: not a geometry_msgs/msg/PoseStamped: {exc}") from exc


def reference_twist_from_msg(msg: Any) -> tuple[float, float, int]:
    """``/tractor/reference_twist``: speed [m/s], yaw rate [rad/s] and the stamp [ns]."""
    try:
        return float(msg.twist.linear.x), float(msg.twist.angular.z), stamp_from_msg(msg.header.stamp)
    except (AttributeError, TypeError, ValueError) as exc:
        raise MessageError(f"/tractor/reference_twist: not a geometry_msgs/msg/TwistStamped: {exc}") from exc


# --- /tractor/planned_path ------------------------------------------------------------------


def path_to_msg(stamp_ns: int, poses: Sequence[tuple[float, float, float]], types: MessageTypes) -> Any:
    """A ``nav_msgs/Path`` from ``(x, y, yaw)`` rows."""
    header = header_to_msg(stamp_ns, ODOM_FRAME, types)
    stamped = types["geometry_msgs/msg/PoseStamped"]
    return types["nav_msgs/msg/Path"](
        header=header,
        poses=[stamped(header=header, pose=_pose(x, y, yaw, types)) for x, y, yaw in poses],
    )


def path_points_from_msg(msg: Any) -> list[tuple[float, float]]:
    """``/tractor/planned_path`` as (x, y) points [m]."""
    return [(float(x), float(y)) for x, y in path_from_msg(msg)]


def path_from_msg(msg: Any) -> np.ndarray:
    """The ``(N, 2)`` array of path positions [m]."""
    try:
        return np.array(
            [(p.pose.position.x, p.pose.position.y) for p in msg.poses], dtype=np.float64
        ).reshape(-1, 2)
    except (AttributeError, TypeError) as exc:
        raise MessageError(f"/tractor/planned_path: not a nav_msgs/msg/Path: {exc}") from exc


# --- /tractor/cmd/drive, /tractor/cmd/steer -------------------------------------------------


def float64_to_msg(value: float, types: MessageTypes) -> Any:
    return types["std_msgs/msg/Float64"](data=float(value))


def float64_from_msg(msg: Any, topic: str) -> float:
    try:
        return float(msg.data)
    except (AttributeError, TypeError, ValueError) as exc:
        raise MessageError(f"{topic}: not a std_msgs/msg/Float64: {exc}") from exc


# --- /tractor/controller/status -------------------------------------------------------------


def format_status_value(value: float | int | str) -> str:
    if isinstance(value, float):
        return repr(value)  # shortest round-trip form: deterministic and lossless
    return str(value)


def status_to_msg(report: StatusReport, types: MessageTypes, name: str = STATUS_NAME) -> Any:
    status_cls = types["diagnostic_msgs/msg/DiagnosticStatus"]
    # rclpy's byte fields take bytes, rosbags' take int: the class constants are right for each.
    level = (status_cls.OK, status_cls.WARN, status_cls.ERROR)[_LEVELS.index(report.level)]
    key_value = types["diagnostic_msgs/msg/KeyValue"]
    status = status_cls(
        level=level,
        name=name,
        message=report.message,
        hardware_id="tractor",
        values=[key_value(key=k, value=format_status_value(v)) for k, v in report.values.items()],
    )
    return types["diagnostic_msgs/msg/DiagnosticArray"](
        header=header_to_msg(report.stamp_ns, "", types), status=[status]
    )


def status_from_msg(msg: Any, topic: str = "/tractor/controller/status") -> StatusReport:
    try:
        status = msg.status[0]
        level = status.level
        level_index = level[0] if isinstance(level, (bytes, bytearray)) else int(level)
        return status_report_from_fields(stamp_from_msg(msg.header.stamp), level_index, str(status.message),
                                         [(item.key, item.value) for item in status.values])
    except (AttributeError, TypeError, ValueError, IndexError) as exc:
        raise MessageError(f"{topic}: not a diagnostic_msgs/msg/DiagnosticArray: {exc}") from exc


def status_report_from_fields(stamp_ns: int, level_index: int, message: str,
                              pairs: Sequence[tuple[str, str]]) -> StatusReport:
    """The report of a DiagnosticArray's first status from its fields: its level (0 ok, 1 warn,
    2 error and above), its sentence and its (key, value text) pairs, the values parsed."""
    values: dict[str, float | int | str] = {}
    for key, text in pairs:
        values[key] = parse_status_value(text)
    return StatusReport(stamp_ns=stamp_ns, level=_LEVELS[min(level_index, 2)], message=message, values=values)


# --- /tractor/controller/command_log (extension) --------------------------------------------

_RECORD_STAMPS = ("receive_ns", "odom_stamp_ns", "joints_stamp_ns", "reference_stamp_ns", "twist_stamp_ns")


def command_record_to_msg(record: CommandRecord, types: MessageTypes) -> Any:
    """One command and the stamps of its inputs; floats in their exact round-trip form."""
    values: dict[str, float | int | str] = {"drive": float(record.command.drive), "steer": float(record.command.steer)}
    values.update((key, int(getattr(record, key))) for key in _RECORD_STAMPS)
    values["sequence"] = int(record.sequence)
    # Only when they differ from the defaults, so an engaged controller on its start-up values
    # logs what it always logged.
    if not record.engaged:
        values["engaged"] = 0
    if record.parameters_revision:
        values["parameters_revision"] = int(record.parameters_revision)
    if record.commanded_angle is not None:
        values["commanded_angle"] = float(record.commanded_angle)
    return status_to_msg(StatusReport(record.stamp_ns, "ok", record.source, values), types, COMMAND_NAME)


def command_record_from_msg(msg: Any) -> CommandRecord:
    return command_record_from_report(status_from_msg(msg, "/tractor/controller/command_log"))


def command_record_from_report(report: StatusReport) -> CommandRecord:
    """The command record a command log's status report carries."""
    topic = "/tractor/controller/command_log"
    try:
        command = DriveCommand(float(report.values["drive"]), float(report.values["steer"]))
        stamps = {key: int(report.values[key]) for key in _RECORD_STAMPS}
        sequence = int(report.values.get("sequence", -1))  # absent from logs written before it
        engaged = bool(int(report.values.get("engaged", 1)))
        revision = int(report.values.get("parameters_revision", 0))
        angle = report.values.get("commanded_angle")  # absent from logs written before it
        commanded_angle = None if angle is None else float(angle)
    except (KeyError, TypeError, ValueError) as exc:
        raise MessageError(f"{topic}: expected keys drive, steer, {', '.join(_RECORD_STAMPS)}: {exc}") from exc
    if report.message not in ("odometry", "watchdog"):
        raise MessageError(f"{topic}: expected message 'odometry' or 'watchdog', got {report.message!r}")
    return CommandRecord(command, report.message, **stamps, sequence=sequence, engaged=engaged,
                         parameters_revision=revision, commanded_angle=commanded_angle)


# --- /tractor/parameters (extension) --------------------------------------------------------


def parameters_to_msg(node: str, parameters: Mapping[str, Any], types: MessageTypes, **extra: Any) -> Any:
    """A node's parameters as one JSON document: ``{"node": ..., "parameters": {...}, ...}``."""
    import json

    document = {"node": node, "parameters": dict(parameters), **extra}
    return types["std_msgs/msg/String"](data=json.dumps(document, sort_keys=True))


def parameters_from_msg(msg: Any) -> dict[str, Any]:
    import json

    try:
        document = json.loads(str(msg.data))
    except (AttributeError, TypeError, ValueError) as exc:
        raise MessageError(f"/tractor/parameters: not a std_msgs/msg/String with JSON: {exc}") from exc
    if not isinstance(document, dict) or not isinstance(document.get("node"), str) or not isinstance(document.get("parameters"), dict):
        raise MessageError("/tractor/parameters: expected JSON with 'node' and 'parameters'")
    return document


# --- /tractor/engaged (extension) -----------------------------------------------------------


def bool_to_msg(value: bool, types: MessageTypes) -> Any:
    return types["std_msgs/msg/Bool"](data=bool(value))


def bool_from_msg(msg: Any, topic: str) -> bool:
    try:
        data = msg.data
    except AttributeError as exc:
        raise MessageError(f"{topic}: not a std_msgs/msg/Bool: {exc}") from exc
    if not isinstance(data, (bool, int)):
        raise MessageError(f"{topic}: not a std_msgs/msg/Bool: data is {type(data).__name__}")
    return bool(data)


def parse_status_value(text: str) -> float | int | str:
    """A status value's text as the int, else the float, it spells, else the text itself."""
    if "." in text:  # never an int (int() reads no '.'): straight to float, one conversion
        try:
            return float(text)
        except ValueError:
            return text
    try:
        return int(text)
    except ValueError:
        return _float_or_word(text)


@functools.lru_cache(maxsize=256)  # the same words every time (modes, controller names)
def _float_or_word(text: str) -> float | str:
    try:
        return float(text)
    except ValueError:
        return text


# --- /clock ---------------------------------------------------------------------------------


def clock_to_msg(stamp_ns: int, types: MessageTypes) -> Any:
    return types["rosgraph_msgs/msg/Clock"](clock=stamp_to_msg(stamp_ns, types))


def is_finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


# --- /tractor/cmd/ackermann, /tractor/cmd/twist (extension: driver command interfaces) -----

ACKERMANN_TYPES = ("ackermann_msgs/msg/AckermannDriveStamped", "ackermann_msgs/msg/AckermannDrive")


def single_precision(*values: float) -> tuple[float, ...]:
    """``float32`` fields hold these: each value rounded to single precision."""
    return tuple(float(v) for v in np.array(values, dtype=np.float32))


def ackermann_to_msg(command: Any, types: MessageTypes) -> Any:
    """An :class:`~tractor_common.driver_commands.AckermannCommand` as AckermannDriveStamped
    (frame ``base_link``; acceleration and jerk 0: as the driver can). Its fields are float32:
    the message holds the rounded values, as every subscriber gets them."""
    angle, velocity, speed = single_precision(command.steering_angle, command.steering_angle_velocity, command.speed)
    drive = types["ackermann_msgs/msg/AckermannDrive"](
        steering_angle=angle, steering_angle_velocity=velocity, speed=speed, acceleration=0.0, jerk=0.0,
    )
    return types["ackermann_msgs/msg/AckermannDriveStamped"](
        header=header_to_msg(command.stamp_ns, BASE_FRAME, types), drive=drive)


def ackermann_from_msg(msg: Any) -> Any:
    from tractor_common.driver_commands import AckermannCommand

    try:
        drive = msg.drive
        return AckermannCommand(stamp_from_msg(msg.header.stamp), float(drive.speed), float(drive.steering_angle),
                                float(drive.steering_angle_velocity))
    except (AttributeError, TypeError, ValueError) as exc:
        raise MessageError(f"/tractor/cmd/ackermann: not an ackermann_msgs/msg/AckermannDriveStamped: {exc}") from exc


def twist_command_to_msg(command: Any, types: MessageTypes) -> Any:
    """A :class:`~tractor_common.driver_commands.TwistCommand` as TwistStamped in ``base_link``."""
    return types["geometry_msgs/msg/TwistStamped"](
        header=header_to_msg(command.stamp_ns, BASE_FRAME, types), twist=_twist(command.speed, command.yaw_rate, types))


def twist_command_from_msg(msg: Any) -> Any:
    from tractor_common.driver_commands import TwistCommand

    try:
        return TwistCommand(stamp_from_msg(msg.header.stamp), float(msg.twist.linear.x), float(msg.twist.angular.z))
    except (AttributeError, TypeError, ValueError) as exc:
        raise MessageError(f"/tractor/cmd/twist: not a geometry_msgs/msg/TwistStamped: {exc}") from exc


# --- /tractor/gps/fix, /tractor/imu/data, /tractor/wheel/odometry, /tf_static (extension:
# a real tractor's raw sensors, tractor_dynamics.driver_sensors) ----------------------------

GPS_FRAME, IMU_FRAME = "gps_link", "imu_link"
SENSOR_TYPES = ("sensor_msgs/msg/NavSatFix", "sensor_msgs/msg/NavSatStatus", "sensor_msgs/msg/Imu")


def _diagonal(*values: float) -> np.ndarray:
    matrix = np.zeros((len(values), len(values)), dtype=np.float64)
    np.fill_diagonal(matrix, values)
    return matrix.reshape(-1)


def navsatfix_to_msg(sample: Any, types: MessageTypes) -> Any:
    """A :class:`~tractor_dynamics.driver_sensors.NavSatSample` (frame ``gps_link``, the antenna)."""
    status = types["sensor_msgs/msg/NavSatStatus"](status=int(sample.status), service=1)  # SERVICE_GPS
    fix = types["sensor_msgs/msg/NavSatFix"]
    return fix(
        header=header_to_msg(sample.stamp_ns, GPS_FRAME, types), status=status,
        latitude=float(sample.latitude), longitude=float(sample.longitude), altitude=float(sample.altitude),
        position_covariance=_diagonal(sample.horizontal_variance, sample.horizontal_variance, sample.vertical_variance),
        position_covariance_type=fix.COVARIANCE_TYPE_DIAGONAL_KNOWN,
    )


def navsatfix_from_msg(msg: Any) -> tuple[int, float, float, float, int, float]:
    """(stamp [ns], latitude, longitude [deg], altitude [m], status, east variance [m^2])."""
    try:
        return (stamp_from_msg(msg.header.stamp), float(msg.latitude), float(msg.longitude), float(msg.altitude),
                int(msg.status.status), float(msg.position_covariance[0]))
    except (AttributeError, TypeError, ValueError, IndexError) as exc:
        raise MessageError(f"/tractor/gps/fix: not a sensor_msgs/msg/NavSatFix: {exc}") from exc


def imu_to_msg(sample: Any, types: MessageTypes) -> Any:
    """An :class:`~tractor_dynamics.driver_sensors.ImuSample`: ENU yaw, yaw rate, gravity up
    (frame ``imu_link``, aligned with ``base_link``)."""
    qx, qy, qz, qw = yaw_to_quaternion(sample.yaw)
    return types["sensor_msgs/msg/Imu"](
        header=header_to_msg(sample.stamp_ns, IMU_FRAME, types),
        orientation=types["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw),
        orientation_covariance=_diagonal(1e-4, 1e-4, sample.yaw_variance),
        angular_velocity=_vector3(0.0, 0.0, sample.yaw_rate, types),
        angular_velocity_covariance=_diagonal(1e-4, 1e-4, sample.yaw_rate_variance),
        linear_acceleration=_vector3(0.0, 0.0, 9.80665, types),
        linear_acceleration_covariance=_diagonal(1e-2, 1e-2, 1e-2),
    )


def imu_from_msg(msg: Any) -> tuple[int, float, float]:
    """(stamp [ns], ENU yaw [rad], yaw rate [rad/s])."""
    try:
        return stamp_from_msg(msg.header.stamp), _yaw_of(msg.orientation), float(msg.angular_velocity.z)
    except (AttributeError, TypeError, ValueError) as exc:
        raise MessageError(f"/tractor/imu/data: not a sensor_msgs/msg/Imu: {exc}") from exc


def wheel_odometry_to_msg(sample: Any, types: MessageTypes) -> Any:
    """A :class:`~tractor_dynamics.driver_sensors.WheelOdometrySample`: twist only (the pose is
    unknown: its covariance is huge), odom -> base_link."""
    pose_covariance = _diagonal(1e6, 1e6, 1e6, 1e6, 1e6, 1e6)
    twist_covariance = _diagonal(sample.speed_variance, 1e-4, 1e6, 1e6, 1e6, sample.yaw_rate_variance)
    return types["nav_msgs/msg/Odometry"](
        header=header_to_msg(sample.stamp_ns, ODOM_FRAME, types), child_frame_id=BASE_FRAME,
        pose=types["geometry_msgs/msg/PoseWithCovariance"](pose=_pose(0.0, 0.0, 0.0, types), covariance=pose_covariance),
        twist=types["geometry_msgs/msg/TwistWithCovariance"](twist=_twist(sample.speed, sample.yaw_rate, types),
                                                              covariance=twist_covariance),
    )


def wheel_odometry_from_msg(msg: Any) -> tuple[int, float, float]:
    """(stamp [ns], speed [m/s], yaw rate [rad/s])."""
    try:
        return stamp_from_msg(msg.header.stamp), float(msg.twist.twist.linear.x), float(msg.twist.twist.angular.z)
    except (AttributeError, TypeError, ValueError) as exc:
        raise MessageError(f"/tractor/wheel/odometry: not a nav_msgs/msg/Odometry: {exc}") from exc


def static_transforms_to_msg(stamp_ns: int, offsets: Mapping[str, tuple[float, float, float]], types: MessageTypes) -> Any:
    """/tf_static: base_link -> each sensor frame at its offset (no rotation)."""
    identity = types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)
    transforms = [
        types["geometry_msgs/msg/TransformStamped"](
            header=header_to_msg(stamp_ns, BASE_FRAME, types), child_frame_id=frame,
            transform=types["geometry_msgs/msg/Transform"](translation=_vector3(*offset, types), rotation=identity))
        for frame, offset in offsets.items()
    ]
    return types["tf2_msgs/msg/TFMessage"](transforms=transforms)
