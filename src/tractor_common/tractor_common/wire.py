"""Each topic's payload between publisher and subscriber, by topic key (``topics.py``).

* ``ENCODE[key](sample, types)`` builds the message a node publishes from its sample.
* ``DECODE[key](msg)`` is what every subscriber of the topic makes of a message (the nodes,
  the runner and the bag tools alike): the value the node logic is handed. It raises
  :class:`~tractor_common.messages.MessageError` on a malformed message.
* ``AS_RECEIVED[key](sample)`` is, for the topics published at every step, the value
  ``DECODE[key](ENCODE[key](sample, types))`` without building the message: a message carries
  a yaw as a quaternion, and the reference's curvature as a yaw rate, so the subscriber gets
  those back rounded, and this rounds them the same way. An unrecorded run hands these
  values from node to node instead of messages (the runner's sample wire), which is what makes
  a sweep's runs fast; the tests hold it equal to the round trip and a whole run on it equal
  to the run on messages.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

from tractor_common.angles import yaw_through_quaternion
from tractor_common.driver_commands import AckermannCommand, TwistCommand
from tractor_common.messages import (
    ackermann_from_msg,
    ackermann_to_msg,
    bool_from_msg,
    bool_to_msg,
    clock_to_msg,
    command_record_from_msg,
    command_record_to_msg,
    float64_from_msg,
    float64_to_msg,
    format_status_value,
    imu_from_msg,
    imu_to_msg,
    joint_state_from_msg,
    joint_state_to_msg,
    navsatfix_from_msg,
    navsatfix_to_msg,
    odometry_from_msg,
    odometry_to_msg,
    parameters_from_msg,
    parse_status_value,
    path_points_from_msg,
    path_to_msg,
    reference_from_msgs,
    reference_to_msg,
    reference_twist_from_msg,
    reference_twist_to_msg,
    single_precision,
    status_from_msg,
    status_to_msg,
    tf_to_msg,
    twist_command_from_msg,
    twist_command_to_msg,
    wheel_odometry_from_msg,
    wheel_odometry_to_msg,
)
from tractor_common.samples import JointSample, OdometrySample, PathSample, ReferenceSample, StatusReport
from tractor_common.topics import TOPIC_BY_KEY


def odometry_as_received(sample: OdometrySample) -> OdometrySample:
    stamp_ns, x, y, yaw, speed, yaw_rate, position_variance, yaw_variance = sample  # unpacked: twice a step
    return OdometrySample(stamp_ns, float(x), float(y), yaw_through_quaternion(yaw), float(speed), float(yaw_rate),
                          float(position_variance), float(yaw_variance))


def joints_as_received(sample: JointSample) -> JointSample:
    if type(sample.steer_angle) is float and type(sample.steer_rate) is float and type(sample.wheel_speed) is float:
        return sample  # float64 arrays give back exactly these floats
    return JointSample(sample.stamp_ns, float(sample.steer_angle), float(sample.steer_rate), float(sample.wheel_speed))


def reference_pose_as_received(sample: ReferenceSample) -> ReferenceSample:
    """The pose part (``/tractor/reference``); speed and curvature travel on the twist."""
    return ReferenceSample(sample.stamp_ns, float(sample.x), float(sample.y), yaw_through_quaternion(sample.yaw))


def reference_twist_as_received(sample: ReferenceSample) -> tuple[float, float, int]:
    """``/tractor/reference_twist``: speed [m/s], yaw rate = speed x curvature [rad/s], stamp."""
    return float(sample.speed), float(sample.speed * sample.curvature), sample.stamp_ns


def ackermann_as_received(command: AckermannCommand) -> AckermannCommand:
    """AckermannDrive's fields are float32: a subscriber gets them rounded to single precision."""
    angle, velocity, speed = single_precision(command.steering_angle, command.steering_angle_velocity, command.speed)
    return AckermannCommand(command.stamp_ns, speed, angle, velocity)


def status_as_received(report: StatusReport) -> StatusReport:
    """A status after its trip through a DiagnosticArray: the values travel as text (floats in
    their exact round-trip form), so a float or an int comes back as itself and anything
    else as what its text parses to."""
    values = dict(report.values)
    for k, v in values.items():  # the words only: a copy and a loop is twice as fast as a comprehension here
        if type(v) is not float and type(v) is not int:
            values[k] = _word_as_received(v)
    return StatusReport(report.stamp_ns, report.level, str(report.message), values)


@functools.lru_cache(maxsize=256, typed=True)  # the same words (modes, controller names) every time
def _word_as_received(value: Any) -> float | int | str:
    return parse_status_value(format_status_value(value))


def path_sample_to_msg(sample: PathSample, types: Any) -> Any:
    return path_to_msg(sample.stamp_ns, [tuple(row) for row in sample.poses], types)


def path_as_received(sample: PathSample) -> list[tuple[float, float]]:
    """The path's (x, y) points: positions travel as float64, exactly."""
    import numpy as np

    return list(map(tuple, np.asarray(sample.poses, dtype=np.float64)[:, :2].tolist()))


def _float64(key: str) -> Callable[[Any], float]:
    name = TOPIC_BY_KEY[key].name
    return lambda msg: float64_from_msg(msg, name)


ENCODE: dict[str, Callable[[Any, Any], Any]] = {
    "odom": odometry_to_msg,
    "ground_truth": odometry_to_msg,
    "tf": tf_to_msg,
    "joint_states": joint_state_to_msg,
    "reference": reference_to_msg,
    "reference_twist": reference_twist_to_msg,
    "planned_path": path_sample_to_msg,
    "cmd_drive": float64_to_msg,
    "cmd_steer": float64_to_msg,
    "command_log": command_record_to_msg,
    "status": status_to_msg,
    "clock": clock_to_msg,
    "cmd_ackermann": ackermann_to_msg,
    "cmd_twist": twist_command_to_msg,
    "gps_fix": navsatfix_to_msg,
    "imu": imu_to_msg,
    "wheel_odometry": wheel_odometry_to_msg,
    "engaged": bool_to_msg,
}

DECODE: dict[str, Callable[[Any], Any]] = {
    "odom": odometry_from_msg,
    "ground_truth": odometry_from_msg,
    "joint_states": joint_state_from_msg,
    "reference": reference_from_msgs,
    "reference_twist": reference_twist_from_msg,
    "planned_path": path_points_from_msg,
    "cmd_drive": _float64("cmd_drive"),
    "cmd_steer": _float64("cmd_steer"),
    "command_log": command_record_from_msg,
    "status": status_from_msg,
    "parameters": parameters_from_msg,
    "cmd_ackermann": ackermann_from_msg,
    "cmd_twist": twist_command_from_msg,
    "gps_fix": navsatfix_from_msg,
    "imu": imu_from_msg,
    "wheel_odometry": wheel_odometry_from_msg,
    "engaged": lambda msg: bool_from_msg(msg, TOPIC_BY_KEY["engaged"].name),
}

AS_RECEIVED: dict[str, Callable[[Any], Any]] = {
    "odom": odometry_as_received,
    "ground_truth": odometry_as_received,
    "joint_states": joints_as_received,
    "reference": reference_pose_as_received,
    "reference_twist": reference_twist_as_received,
    "planned_path": path_as_received,
    "cmd_drive": float,
    "cmd_steer": float,
    "status": status_as_received,
    "cmd_ackermann": ackermann_as_received,
    "cmd_twist": lambda command: TwistCommand(command.stamp_ns, float(command.speed), float(command.yaw_rate)),
}


def encoded(samples: tuple[tuple[str, Any], ...], types: Any) -> tuple[tuple[str, Any], ...]:
    """The (topic key, message) pairs of (topic key, sample) pairs."""
    return tuple((key, ENCODE[key](sample, types)) for key, sample in samples)
