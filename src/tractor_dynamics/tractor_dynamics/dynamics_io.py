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


def truth_msgs(logic: DynamicsLogic, types: MessageTypes) -> tuple[tuple[str, Any], ...]:
    """(topic key, message) at each publish tick, in publishing order: the joints (the steering
    encoder is read at once) and the plant's true state; the true state is handed to the
    localisation sensor, whose output :func:`localisation_msgs` publishes when it is due."""
    truth = logic.sample_localisation()
    return (
        ("joint_states", joint_state_to_msg(logic.joints(), types)),
        ("ground_truth", odometry_to_msg(truth, types)),
    )


def localisation_msgs(sample: OdometrySample, types: MessageTypes, with_tf: bool = True) -> tuple[tuple[str, Any], ...]:
    """/tf and /tractor/odom of one localisation output, odometry last (each odometry message
    triggers a command). ``with_tf`` False leaves out /tf (an unrecorded run: nobody reads it)."""
    odom = ("odom", odometry_to_msg(sample, types))
    return (("tf", tf_to_msg(sample, types)), odom) if with_tf else (odom,)
