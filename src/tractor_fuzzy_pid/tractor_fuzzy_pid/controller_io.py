"""The controller node's topics, ROS-free, shared by the rclpy node and the runner.

A message that cannot be converted is counted as malformed and dropped: a bad message never
reaches the tracker and never stops the node. The odometry handler returns the command that
answers the message (event-driven control); the node publishes it with :func:`command_msgs`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from tractor_common.messages import (
    MessageError,
    MessageTypes,
    command_record_to_msg,
    float64_to_msg,
    joint_state_from_msg,
    odometry_from_msg,
    path_points_from_msg,
    reference_from_msgs,
    reference_twist_from_msg,
    status_to_msg,
)
from tractor_common.samples import CommandRecord
from tractor_fuzzy_pid.controller_logic import ControllerLogic

Handler = Callable[[ControllerLogic, Any, int], "CommandRecord | None"]


def _subscription(convert: Callable[[Any], Any], accept: Callable[[ControllerLogic, Any, int], Any]) -> Handler:
    """A callback body: convert the message, hand it to the logic; a malformed one is counted.
    Returns the command to publish, if the logic answers this message with one."""

    def handle(logic: ControllerLogic, msg: Any, now_ns: int) -> CommandRecord | None:
        try:
            value = convert(msg)
        except MessageError:
            logic.on_malformed()
            return None
        answer = accept(logic, value, now_ns)
        return answer if isinstance(answer, CommandRecord) else None

    return handle


SUBSCRIPTIONS: dict[str, Handler] = {
    "odom": _subscription(odometry_from_msg, ControllerLogic.answer_odometry),
    "joint_states": _subscription(joint_state_from_msg, ControllerLogic.on_joints),
    "reference": _subscription(reference_from_msgs, ControllerLogic.on_reference_pose),
    "reference_twist": _subscription(
        reference_twist_from_msg, lambda logic, twist, now_ns: logic.on_reference_twist(*twist, now_ns)
    ),
    "planned_path": _subscription(path_points_from_msg, lambda logic, points, now_ns: logic.on_planned_path(points)),
}


def command_msgs(record: CommandRecord, types: MessageTypes, with_log: bool = True) -> tuple[tuple[str, Any], ...]:
    """(topic key, message) of one command: /tractor/cmd/drive, /tractor/cmd/steer and its
    /tractor/controller/command_log entry, in publishing order (``with_log`` False: without
    the log entry, for an unrecorded run where nobody reads it)."""
    commands = (
        ("cmd_drive", float64_to_msg(record.command.drive, types)),
        ("cmd_steer", float64_to_msg(record.command.steer, types)),
    )
    return commands + (("command_log", command_record_to_msg(record, types)),) if with_log else commands


def status_msg(logic: ControllerLogic, now_ns: int, types: MessageTypes) -> Any:
    return status_to_msg(logic.status(now_ns), types)
