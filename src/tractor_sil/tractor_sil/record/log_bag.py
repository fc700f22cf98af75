"""An imported log's rows as the messages of the topic contract, written to a new bag.

One message per row and topic, at the row's log time (the header stamps the same), in time
order; ``/tractor/engaged`` at the first row and at every change; ``/tractor/parameters`` once,
first. What a log lacks stays out: a topic none of whose signals is logged is not written, and
within a message a field the log lacks is 0 with its covariance saying it is unknown (the
identity lists the signals missing).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from tractor_common.driver_commands import AckermannCommand
from tractor_common.messages import (
    ackermann_to_msg,
    bool_to_msg,
    float64_to_msg,
    header_to_msg,
    odometry_to_msg,
    parameters_to_msg,
)
from tractor_common.samples import OdometrySample
from tractor_common.topics import STEER_JOINT, TOPIC_BY_KEY, WHEEL_JOINT
from tractor_sil.record.bag import BagRecorder, typestore
from tractor_sil.record.column_map import ColumnMap
from tractor_sil.record.log_table import LOG_NODE, LogTable

UNKNOWN_VARIANCE = 1e6  # [m^2], [rad^2] a pose field the log does not hold
IMU_FRAME = "imu_link"


def command_angle(table: LogTable, cmap: ColumnMap) -> np.ndarray:
    """The commanded steering angle [rad]: the angle, or atan(kappa * L) of a curvature."""
    command = table.values["steering_command"]
    return np.arctan(command * cmap.wheelbase) if cmap.command_kind == "curvature" else command


def _quaternion(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of the ZYX (yaw, pitch, roll) rotation, REP-103."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy)


def _diagonal(values: tuple[float, float, float]) -> np.ndarray:
    matrix = np.zeros(9)
    matrix[[0, 4, 8]] = values
    return matrix


def imu_message(stamp_ns: int, roll: float | None, pitch: float | None, yaw: float | None, yaw_rate: float | None,
                types: Any) -> Any:
    """sensor_msgs/Imu (frame ``imu_link``): the attitude from roll, pitch and the heading, the
    yaw rate; a covariance of -1 (REP-145: not given) for what the log lacks."""
    known = [v is not None for v in (roll, pitch, yaw)]
    qx, qy, qz, qw = _quaternion(roll or 0.0, pitch or 0.0, yaw or 0.0)
    orientation_cov = (_diagonal(tuple(1e-4 if k else UNKNOWN_VARIANCE for k in known))  # type: ignore[arg-type]
                       if any(known) else np.array([-1.0] + [0.0] * 8))
    rate_cov = _diagonal((UNKNOWN_VARIANCE, UNKNOWN_VARIANCE, 1e-4)) if yaw_rate is not None else np.array([-1.0] + [0.0] * 8)
    vector = types["geometry_msgs/msg/Vector3"]
    return types["sensor_msgs/msg/Imu"](
        header=header_to_msg(stamp_ns, IMU_FRAME, types),
        orientation=types["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw),
        orientation_covariance=orientation_cov,
        angular_velocity=vector(x=0.0, y=0.0, z=float(yaw_rate or 0.0)), angular_velocity_covariance=rate_cov,
        linear_acceleration=vector(x=0.0, y=0.0, z=0.0), linear_acceleration_covariance=np.array([-1.0] + [0.0] * 8),
    )


def joint_message(stamp_ns: int, steer: float | None, wheel: float | None, types: Any) -> Any:
    """sensor_msgs/JointState: ``front_steer`` at the measured angle, ``rear_wheel`` with its speed
    only when logged (no velocity of the steering: the log does not hold it)."""
    names = ([STEER_JOINT] if steer is not None else []) + ([WHEEL_JOINT] if wheel is not None else [])
    position = ([steer] if steer is not None else []) + ([0.0] if wheel is not None else [])
    velocity = (([0.0] if steer is not None else []) + [wheel]) if wheel is not None else []
    return types["sensor_msgs/msg/JointState"](
        header=header_to_msg(stamp_ns, "base_link", types), name=names,
        position=np.array(position, dtype=np.float64), velocity=np.array(velocity, dtype=np.float64),
        effort=np.zeros(0, dtype=np.float64))


def write_log_bag(table: LogTable, cmap: ColumnMap, identity: dict[str, Any], path: Path) -> dict[str, int]:
    """Write ``table`` as the bag ``path`` (which must not exist); the messages per topic."""
    store = typestore()
    types = store.types
    v = table.values
    has = v.__contains__
    odom = any(has(k) for k in ("east", "heading", "speed", "yaw_rate"))
    joints = has("steering_angle") or has("wheel_speed")
    imu = any(has(k) for k in ("roll", "pitch", "yaw_rate"))
    command = has("steering_command")
    rate_command = command and cmap.command_kind == "rate"
    keys = (["parameters"] + (["odom"] if odom else []) + (["joint_states"] if joints else [])
            + ((["cmd_steer", "cmd_drive"] if rate_command else ["cmd_ackermann"]) if command else [])
            + (["imu"] if imu else [])
            + (["engaged"] if has("engaged") else []))
    topics = {key: TOPIC_BY_KEY[key] for key in keys}
    n = len(table.time_ns)
    zeros = np.zeros(n)

    def column(key: str) -> list[Any]:
        return v[key].tolist() if key in v else [None] * n

    stamps = table.time_ns.tolist()
    east, north = (v["east"].tolist(), v["north"].tolist()) if has("east") else (zeros.tolist(), zeros.tolist())
    heading, speed, yaw_rate = column("heading"), column("speed"), column("yaw_rate")
    attitude_yaw = heading if "heading" in table.present else [None] * n  # a yaw from the track is no attitude
    steer, wheel, roll, pitch = column("steering_angle"), column("wheel_speed"), column("roll"), column("pitch")
    angle = command_angle(table, cmap).tolist() if command and not rate_command else None
    rate = v["steering_command"].tolist() if rate_command else None
    command_speed = column("speed_command") if has("speed_command") else speed
    engaged = (v["engaged"] > 0.5).tolist() if has("engaged") else None
    position_variance = 0.0 if has("east") else UNKNOWN_VARIANCE
    yaw_variance = 0.0 if has("heading") else UNKNOWN_VARIANCE
    with BagRecorder(path, store, topics.values()) as recorder:
        recorder.set_custom_data("tractor_sil.parameters", json.dumps({LOG_NODE: identity}, sort_keys=True))
        recorder.set_custom_data("tractor_sil.scenario", f"log {table.source.name}")
        recorder.write(topics["parameters"], stamps[0], parameters_to_msg(LOG_NODE, identity, types))
        last_engaged = None
        for i, stamp in enumerate(stamps):
            if odom:
                sample = OdometrySample(stamp, east[i], north[i], heading[i] or 0.0, speed[i] or 0.0,
                                        yaw_rate[i] or 0.0, position_variance, yaw_variance)
                recorder.write(topics["odom"], stamp, odometry_to_msg(sample, types))
            if joints:
                recorder.write(topics["joint_states"], stamp, joint_message(stamp, steer[i], wheel[i], types))
            if angle is not None:
                recorder.write(topics["cmd_ackermann"], stamp,
                               ackermann_to_msg(AckermannCommand(stamp, command_speed[i] or 0.0, angle[i], 0.0), types))
            if rate is not None:  # this project's own pair of commands
                recorder.write(topics["cmd_steer"], stamp, float64_to_msg(rate[i], types))
                recorder.write(topics["cmd_drive"], stamp, float64_to_msg(command_speed[i] or 0.0, types))
            if imu:
                recorder.write(topics["imu"], stamp, imu_message(stamp, roll[i], pitch[i], attitude_yaw[i], yaw_rate[i],
                                                                 types))
            if engaged is not None and engaged[i] != last_engaged:
                recorder.write(topics["engaged"], stamp, bool_to_msg(engaged[i], types))
                last_engaged = engaged[i]
        counts = {topics[key].name: recorder.counts[topics[key].name] for key in keys}
    return counts
