"""The dynamics node's topics: message in -> logic call, logic state -> messages out.

ROS-free (messages are read by attribute and built from ``types``), shared by the rclpy node
and the runner so that both feed the logic the same way.
"""

from __future__ import annotations

import random
from dataclasses import replace
from typing import Any

from tractor_common.messages import (
    MessageError,
    MessageTypes,
    float64_from_msg,
    joint_state_to_msg,
    odometry_to_msg,
    tf_to_msg,
)
from tractor_common.samples import OdometrySample
from tractor_dynamics.dynamics_logic import DynamicsLogic


def on_drive_msg(logic: DynamicsLogic, msg: Any, now_ns: int) -> None:
    try:
        logic.on_drive(float64_from_msg(msg, "/tractor/cmd/drive"), now_ns)
    except MessageError:
        logic.rejected += 1


def on_steer_msg(logic: DynamicsLogic, msg: Any, now_ns: int) -> None:
    try:
        logic.on_steer(float64_from_msg(msg, "/tractor/cmd/steer"), now_ns)
    except MessageError:
        logic.rejected += 1


SUBSCRIPTIONS = {"cmd_drive": on_drive_msg, "cmd_steer": on_steer_msg}


def noisy_odometry(sample: OdometrySample, rng: random.Random, position_sigma: float, yaw_sigma: float) -> OdometrySample:
    """The sample with Gaussian noise on x, y [m] and yaw [rad] (fault injection)."""
    return replace(
        sample,
        x=sample.x + rng.gauss(0.0, position_sigma),
        y=sample.y + rng.gauss(0.0, position_sigma),
        yaw=sample.yaw + rng.gauss(0.0, yaw_sigma),
    )


def state_msgs(
    logic: DynamicsLogic, types: MessageTypes, odometry: OdometrySample | None = None, with_tf: bool = True
) -> tuple[tuple[str, Any], ...]:
    """(topic key, message) of the current state, in publishing order: joints and /tf first,
    odometry last, because each odometry message triggers a command that uses the joints.
    ``odometry`` replaces the true odometry (e.g. with noise); ``with_tf`` False leaves out
    /tf (an unrecorded run, where nobody listens to it)."""
    sample = odometry or logic.odometry()
    joints = ("joint_states", joint_state_to_msg(logic.joints(), types))
    odom = ("odom", odometry_to_msg(sample, types))
    return (joints, ("tf", tf_to_msg(sample, types)), odom) if with_tf else (joints, odom)
