"""The controller node's topics, ROS-free, shared by the rclpy node and the runner.

A message that cannot be converted is counted as malformed and dropped: a bad message never
reaches the tracker and never stops the node.
"""

from __future__ import annotations

from typing import Any

from tractor_common.messages import (
    MessageError,
    MessageTypes,
    float64_to_msg,
    joint_state_from_msg,
    odometry_from_msg,
    path_from_msg,
    reference_from_msgs,
    stamp_from_msg,
    status_to_msg,
)
from tractor_common.samples import DriveCommand
from tractor_fuzzy_pid.controller_logic import ControllerLogic


def on_odometry_msg(logic: ControllerLogic, msg: Any, now_ns: int) -> None:
    try:
        sample = odometry_from_msg(msg)
    except MessageError:
        logic.on_malformed()
        return
    logic.on_odometry(sample, now_ns)


def on_joint_state_msg(logic: ControllerLogic, msg: Any, now_ns: int) -> None:
    try:
        sample = joint_state_from_msg(msg)
    except MessageError:
        logic.on_malformed()
        return
    logic.on_joints(sample, now_ns)


def on_reference_msg(logic: ControllerLogic, msg: Any, now_ns: int) -> None:
    try:
        sample = reference_from_msgs(msg)
    except MessageError:
        logic.on_malformed()
        return
    logic.on_reference_pose(sample, now_ns)


def on_reference_twist_msg(logic: ControllerLogic, msg: Any, now_ns: int) -> None:
    try:
        speed, yaw_rate = float(msg.twist.linear.x), float(msg.twist.angular.z)
        stamp = stamp_from_msg(msg.header.stamp)
    except (AttributeError, TypeError, ValueError):
        logic.on_malformed()
        return
    logic.on_reference_twist(speed, yaw_rate, stamp, now_ns)


def on_planned_path_msg(logic: ControllerLogic, msg: Any, now_ns: int) -> None:
    try:
        points = path_from_msg(msg)
    except MessageError:
        logic.on_malformed()
        return
    logic.on_planned_path([(float(x), float(y)) for x, y in points])


SUBSCRIPTIONS = {
    "odom": on_odometry_msg,
    "joint_states": on_joint_state_msg,
    "reference": on_reference_msg,
    "reference_twist": on_reference_twist_msg,
    "planned_path": on_planned_path_msg,
}


def command_msgs(command: DriveCommand, types: MessageTypes) -> tuple[Any, Any]:
    """/tractor/cmd/drive and /tractor/cmd/steer."""
    return float64_to_msg(command.drive, types), float64_to_msg(command.steer, types)


def status_msg(logic: ControllerLogic, now_ns: int, types: MessageTypes) -> Any:
    return status_to_msg(logic.status(now_ns), types)
