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


def ros_message_types() -> dict[str, Any]:
    """The contract's message classes from a ROS 2 install (imports the ``*_msgs`` packages)."""
    import importlib

    names = {topic.msgtype for topic in TOPICS} | {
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


def joint_state_from_msg(msg: Any) -> JointSample:
    try:
        names = list(msg.name)
        steer, wheel = names.index(STEER_JOINT), names.index(WHEEL_JOINT)
        position, velocity = list(msg.position), list(msg.velocity)
        return JointSample(
            stamp_ns=stamp_from_msg(msg.header.stamp),
            steer_angle=float(position[steer]),
            steer_rate=float(velocity[steer]) if len(velocity) > steer else 0.0,
            wheel_speed=float(velocity[wheel]) if len(velocity) > wheel else 0.0,
        )
    except (AttributeError, TypeError, ValueError, IndexError) as exc:
        raise MessageError(
            f"/tractor/joint_states: expected joints '{STEER_JOINT}' and '{WHEEL_JOINT}' "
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
        values: dict[str, float | int | str] = {}
        for item in status.values:
            values[item.key] = parse_status_value(item.value)
        return StatusReport(
            stamp_ns=stamp_from_msg(msg.header.stamp),
            level=_LEVELS[min(level_index, 2)],
            message=str(status.message),
            values=values,
        )
    except (AttributeError, TypeError, ValueError, IndexError) as exc:
        raise MessageError(f"{topic}: not a diagnostic_msgs/msg/DiagnosticArray: {exc}") from exc


# --- /tractor/controller/command_log (extension) --------------------------------------------

_RECORD_STAMPS = ("receive_ns", "odom_stamp_ns", "joints_stamp_ns", "reference_stamp_ns", "twist_stamp_ns")


def command_record_to_msg(record: CommandRecord, types: MessageTypes) -> Any:
    """One command and the stamps of its inputs; floats in their exact round-trip form."""
    values: dict[str, float | int | str] = {"drive": float(record.command.drive), "steer": float(record.command.steer)}
    values.update((key, int(getattr(record, key))) for key in _RECORD_STAMPS)
    values["sequence"] = int(record.sequence)
    return status_to_msg(StatusReport(record.stamp_ns, "ok", record.source, values), types, COMMAND_NAME)


def command_record_from_msg(msg: Any) -> CommandRecord:
    topic = "/tractor/controller/command_log"
    report = status_from_msg(msg, topic)
    try:
        command = DriveCommand(float(report.values["drive"]), float(report.values["steer"]))
        stamps = {key: int(report.values[key]) for key in _RECORD_STAMPS}
        sequence = int(report.values.get("sequence", -1))  # absent from logs written before it
    except (KeyError, TypeError, ValueError) as exc:
        raise MessageError(f"{topic}: expected keys drive, steer, {', '.join(_RECORD_STAMPS)}: {exc}") from exc
    if report.message not in ("odometry", "watchdog"):
        raise MessageError(f"{topic}: expected message 'odometry' or 'watchdog', got {report.message!r}")
    return CommandRecord(command, report.message, **stamps, sequence=sequence)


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


def parse_status_value(text: str) -> float | int | str:
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


# --- /clock ---------------------------------------------------------------------------------


def clock_to_msg(stamp_ns: int, types: MessageTypes) -> Any:
    return types["rosgraph_msgs/msg/Clock"](clock=stamp_to_msg(stamp_ns, types))


def is_finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)
