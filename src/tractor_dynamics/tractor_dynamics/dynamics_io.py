"""The dynamics node's topics: message in -> logic call, logic state -> messages out.

ROS-free (messages are read by attribute and built from ``types``), shared by the rclpy node
and the runner so that both feed the logic the same way.
"""

from __future__ import annotations

import random
from collections.abc import Callable
from typing import Any

from tractor_common.messages import MessageError
from tractor_common.samples import OdometrySample
from tractor_common.wire import DECODE
from tractor_dynamics.dynamics_logic import DynamicsLogic

# What the dynamics does with each topic's decoded value (tractor_common.wire.DECODE), by
# command interface (``command_interface``: the topics it obeys; the others it ignores).
ACCEPT_BY_INTERFACE: dict[str, dict[str, Callable[[DynamicsLogic, Any, int], bool]]] = {
    "float64": {"cmd_drive": DynamicsLogic.on_drive, "cmd_steer": DynamicsLogic.on_steer},
    "ackermann": {"cmd_ackermann": DynamicsLogic.on_ackermann},
    "twist": {"cmd_twist": DynamicsLogic.on_twist},
    # ISOBUS: the speed as a Float64, the steering from the steering ECU (tractor_driver)
    "isobus": {"cmd_drive": DynamicsLogic.on_drive},
}
ACCEPT = ACCEPT_BY_INTERFACE["float64"]


def _subscription(key: str, interface: str = "float64") -> Callable[[DynamicsLogic, Any, int], None]:
    decode, accept = DECODE[key], ACCEPT_BY_INTERFACE[interface][key]

    def handle(logic: DynamicsLogic, msg: Any, now_ns: int) -> None:
        try:
            value = decode(msg)
        except MessageError:
            logic.rejected += 1
            return
        accept(logic, value, now_ns)

    return handle


SUBSCRIPTIONS_BY_INTERFACE = {
    interface: {key: _subscription(key, interface) for key in accept} for interface, accept in ACCEPT_BY_INTERFACE.items()
}
SUBSCRIPTIONS = SUBSCRIPTIONS_BY_INTERFACE["float64"]


def noisy_odometry(sample: OdometrySample, rng: random.Random, position_sigma: float, yaw_sigma: float) -> OdometrySample:
    """The sample with Gaussian noise on x, y [m] and yaw [rad] (fault injection)."""
    return sample._replace(
        x=sample.x + rng.gauss(0.0, position_sigma),
        y=sample.y + rng.gauss(0.0, position_sigma),
        yaw=sample.yaw + rng.gauss(0.0, yaw_sigma),
    )


def truth_samples(logic: DynamicsLogic) -> tuple[tuple[str, Any], ...]:
    """(topic key, sample) at each publish tick, in publishing order: the joints (the steering
    encoder is read at once) and the plant's true state; the true state is handed to the
    localisation sensor, whose output :func:`localisation_samples` publishes when it is due."""
    truth = logic.sample_localisation()
    return (("joint_states", logic.joints()), ("ground_truth", truth))


def localisation_samples(sample: OdometrySample, with_tf: bool = True) -> tuple[tuple[str, Any], ...]:
    """/tf and /tractor/odom of one localisation output, odometry last (each odometry message
    triggers a command). ``with_tf`` False leaves out /tf (an unrecorded run: nobody reads it)."""
    return (("tf", sample), ("odom", sample)) if with_tf else (("odom", sample),)

