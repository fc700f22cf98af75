"""The improved controller's view of the tractor: a pose observer that weighs each localisation
message by the covariance it reports, and predicts over the message's latency.

Between two messages the pose is predicted with the kinematic model (eq. 1) on the measured
speed and steering angle; each message then corrects it by a Kalman gain per coordinate,
K = P / (P + R), with R the variance the message reports. So a precise fix (R -> 0) is taken
as it is, bit for bit, a noisy one is averaged, and during an RTK-float episode (R of
decimetres squared) the observer dead-reckons on speed and steering instead of chasing the
jumps. The pose so estimated is that of the message's stamp; the controller acts later, at its
reference's stamp, so the pose is predicted over that latency too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from tractor_common.angles import wrap_angle


@dataclass(frozen=True)
class ObserverParams:
    """Process noise of the kinematic prediction (how far the model is trusted) [per sqrt(s)].

    Attributes:
        position_process_noise: Position uncertainty growth of the prediction [m / sqrt(s)]
            (slip, speed error).
        heading_process_noise: Heading uncertainty growth of the prediction [rad / sqrt(s)].
        max_prediction: Longest latency predicted over [s]; older messages are used as they are.
    """

    position_process_noise: float = 0.01
    heading_process_noise: float = 0.005
    max_prediction: float = 0.5


class Pose(NamedTuple):
    """A planar pose (a named tuple: several are made at every control step)."""

    x: float  # [m]
    y: float  # [m]
    yaw: float  # [rad]


def predict(pose: Pose, speed: float, curvature: float, dt: float) -> Pose:
    """Eq. 1 over ``dt`` at constant speed and curvature (midpoint heading)."""
    turn = speed * curvature * dt
    heading = pose.yaw + 0.5 * turn
    return Pose(pose.x + speed * math.cos(heading) * dt, pose.y + speed * math.sin(heading) * dt, pose.yaw + turn)


class PoseObserver:
    """One Kalman gain per coordinate (x, y share the position variance; yaw has its own)."""

    def __init__(self, params: ObserverParams = ObserverParams()) -> None:
        self.params = params
        self.reset()

    def reset(self) -> None:
        self.pose: Pose | None = None
        self.stamp = 0.0
        self.position_var = 0.0
        self.yaw_var = 0.0
        self.speed = 0.0
        self.curvature = 0.0

    def update(self, measured: Pose, stamp: float, position_var: float, yaw_var: float,
               speed: float, curvature: float) -> Pose:
        """Take a measurement of the pose at ``stamp`` [s] with its variances [m^2, rad^2]."""
        p = self.params
        if self.pose is None or stamp <= self.stamp or (position_var <= 0.0 and yaw_var <= 0.0):
            self.pose, self.position_var, self.yaw_var = measured, position_var, yaw_var
        else:
            dt = stamp - self.stamp
            prior = predict(self.pose, self.speed, self.curvature, dt)
            p_pos = self.position_var + p.position_process_noise**2 * dt
            p_yaw = self.yaw_var + p.heading_process_noise**2 * dt
            k_pos = p_pos / (p_pos + position_var) if position_var > 0.0 else 1.0
            k_yaw = p_yaw / (p_yaw + yaw_var) if yaw_var > 0.0 else 1.0
            self.pose = Pose(
                prior.x + k_pos * (measured.x - prior.x),
                prior.y + k_pos * (measured.y - prior.y),
                prior.yaw + k_yaw * wrap_angle(measured.yaw - prior.yaw),
            )
            self.position_var, self.yaw_var = (1.0 - k_pos) * p_pos, (1.0 - k_yaw) * p_yaw
        self.stamp, self.speed, self.curvature = stamp, speed, curvature
        return self.pose

    def at(self, stamp: float) -> Pose:
        """The estimate predicted to ``stamp`` [s] (the latency between sensing and acting)."""
        assert self.pose is not None
        dt = stamp - self.stamp
        if dt <= 0.0 or dt > self.params.max_prediction:
            return self.pose
        return predict(self.pose, self.speed, self.curvature, dt)
