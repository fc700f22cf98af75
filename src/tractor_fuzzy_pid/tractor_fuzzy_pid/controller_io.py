"""The controller node's topics, ROS-free, shared by the rclpy node and the runner.

A message that cannot be converted is counted as malformed and dropped: a bad message never
reaches the tracker and never stops the node. The odometry handler returns the command that
answers the message (event-driven control); the node publishes it with :func:`command_msgs`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from tractor_common.driver_commands import AckermannCommand, TwistCommand, ackermann_command, twist_command
from tractor_common.messages import MessageError, MessageTypes, joint_state_from_msg, status_to_msg
from tractor_common.samples import CommandRecord
from tractor_common.wire import DECODE, encoded
from tractor_fuzzy_pid.controller_logic import ControllerLogic

Handler = Callable[[ControllerLogic, Any, int], "CommandRecord | None"]


# What the controller does with each topic's decoded value (tractor_common.wire.DECODE). The
# topics in ANSWERED are answered: the call returns the command to publish, or None.
ANSWERED = ("odom",)
ACCEPT: dict[str, Callable[[ControllerLogic, Any, int], Any]] = {
    "odom": ControllerLogic.answer_odometry,
    "joint_states": ControllerLogic.on_joints,
    "reference": ControllerLogic.on_reference_pose,
    "reference_twist": lambda logic, twist, now_ns: logic.on_reference_twist(*twist, now_ns),
    "planned_path": lambda logic, points, now_ns: logic.on_planned_path(points),
}


def _subscription(key: str) -> Handler:
    """A callback body: decode the message, hand it to the logic; a malformed one is counted.
    Returns the command to publish, if the logic answers this message with one."""
    decode, accept = DECODE[key], ACCEPT[key]
    named_joints = key == "joint_states"  # found by the names the controller is configured with

    def handle(logic: ControllerLogic, msg: Any, now_ns: int) -> CommandRecord | None:
        try:
            if named_joints:
                value = joint_state_from_msg(msg, logic.config.steering_joint, logic.config.wheel_joint)
            else:
                value = decode(msg)
        except MessageError:
            logic.on_malformed()
            return None
        result = accept(logic, value, now_ns)
        return result if isinstance(result, CommandRecord) else None

    return handle


SUBSCRIPTIONS: dict[str, Handler] = {key: _subscription(key) for key in ACCEPT}


def command_msgs(record: CommandRecord, types: MessageTypes, with_log: bool = True) -> tuple[tuple[str, Any], ...]:
    """(topic key, message) of one command: /tractor/cmd/drive, /tractor/cmd/steer and its
    /tractor/controller/command_log entry, in publishing order (``with_log`` False: without
    the log entry, for an unrecorded run where nobody reads it)."""
    return encoded(command_samples(record, with_log), types)


def command_samples(record: CommandRecord, with_log: bool = True) -> tuple[tuple[str, Any], ...]:
    """(topic key, sample) of one command, as :func:`command_msgs` publishes them."""
    commands = (("cmd_drive", record.command.drive), ("cmd_steer", record.command.steer))
    return commands + (("command_log", record),) if with_log else commands


def status_msg(logic: ControllerLogic, now_ns: int, types: MessageTypes) -> Any:
    return status_to_msg(logic.status(now_ns), types)


def identity(logic: ControllerLogic) -> dict[str, str]:
    """What the controller adds to its /tractor/parameters message: an excitation programme's
    text, so that a bag can be replayed without the file (docs/identification.md)."""
    programme = getattr(logic.tracker, "programme", None)
    return {"excitation_program_yaml": programme.text} if programme is not None else {}


def driver_command(logic: ControllerLogic, record: CommandRecord, interface: str,
                   creep_speed: float = 0.0, angle_from: str = "measured") -> tuple[str, AckermannCommand | TwistCommand] | None:
    """(topic key, sample) of the command in a driver's form (``command_interface``), published
    after the two Float64 commands; ``None`` for ``float64``. The steering-angle target is the
    rate command integrated over one control period from the latest measured angle, or
    (``angle_from`` ``commanded``, ``angle_target_from``) over half a period from the angle the
    rates sent before it ask for (the command log's ``commanded_angle``; the measured angle
    before the first): what a steering ECU with its own angle servo must be sent, since its
    wheels lag the targets and a target planned from them would ask for ever less;
    ``creep_speed`` is the twist's ``twist_creep_speed``."""
    if interface in ("float64", "isobus"):  # isobus: the guidance bridge takes the Float64 commands
        return None
    config = logic.config.improved  # the shared tractor geometry (wheelbase, limits)
    measured = logic.joints.steer_angle if logic.joints is not None else 0.0
    period = 1.0 / logic.config.control_rate
    base = None
    if angle_from == "commanded":
        base, period = (measured if record.commanded_angle is None else record.commanded_angle), 0.5 * period
    if interface == "ackermann":
        return "cmd_ackermann", ackermann_command(record.stamp_ns, record.command, measured if base is None else base,
                                                  period, config.max_steer_angle)
    if interface == "twist":
        return "cmd_twist", twist_command(record.stamp_ns, record.command, measured, period, config.max_steer_angle,
                                          config.wheelbase, creep_speed, base)
    raise ValueError(f"command_interface: expected float64, ackermann, twist or isobus, got {interface!r}")
