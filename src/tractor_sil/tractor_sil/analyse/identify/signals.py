"""What a log source gives the fits: the commands, the measured steering angle and wheel speed and
the odometry as arrays on one clock, and the plant's configuration (wheelbase, steering rate
limit, the simulator's servos). A new log source is a module that returns :class:`Signals`, as
:mod:`.bag` does.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Servo:
    """The simulator's PI velocity servo between the actuator and the plant (model.py's
    ServoParams): ``x' = k (u - x) + k_i z, z' = u - x``; None where the plant has none."""

    k: float  # [1/s]
    ki: float  # [1/s^2]


@dataclass
class Signals:
    """What a bag says, as arrays on the bag's clock [s from its first command]."""

    cmd_t: np.ndarray
    drive_cmd: np.ndarray  # [m/s]
    steer_cmd: np.ndarray  # [rad/s]
    joint_t: np.ndarray
    steer_angle: np.ndarray  # measured [rad]
    speed: np.ndarray  # measured rear-wheel speed [m/s]
    odom_t: np.ndarray
    yaw: np.ndarray  # [rad]
    yaw_rate: np.ndarray  # [rad/s]
    wheelbase: float  # [m] the configured one
    max_steer_rate: float  # [rad/s] the plant's configured limit
    steer_servo: Servo | None
    drive_servo: Servo | None
    notes: list[str] = field(default_factory=list)

    @property
    def duration(self) -> float:
        return float(max(self.joint_t[-1], self.cmd_t[-1]) - min(self.joint_t[0], self.cmd_t[0]))


@dataclass
class AngleSignals:
    """What a bag of an angle-commanded steering says (``/tractor/cmd/ackermann``), as arrays on
    the bag's clock [s from its first command]: the target angle, the measured one, and the
    engaged spans the servo is fitted on."""

    target_t: np.ndarray
    target: np.ndarray  # commanded steering angle [rad], positive left
    target_cap: np.ndarray  # each command's steering_angle_velocity [rad/s]; 0: none
    joint_t: np.ndarray
    steer_angle: np.ndarray  # measured [rad]
    segments: list[tuple[float, float]]  # the engaged spans [s]
    plant_servo: Servo | None = None  # this project's dynamic plant: its PI velocity servo
    plant_rate: float = float("inf")  # [rad/s] the plant's own rate limit, where known
    kind: str = "angle"  # angle | curvature (converted to angles with the wheelbase)
    notes: list[str] = field(default_factory=list)
    tractor: dict[str, float] = field(default_factory=dict)  # what an imported log states of the tractor (wheelbase [m])

    @property
    def duration(self) -> float:
        return float(max(self.joint_t[-1], self.target_t[-1]) - min(self.joint_t[0], self.target_t[0]))
