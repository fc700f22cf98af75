"""The improved controller's view of the tractor: a pose observer that weighs each localisation
message by the covariance it reports, and predicts over the message's latency.

Between two messages the pose is predicted with the kinematic model (eq. 1) on the measured
speed and steering angle; each message then corrects it by a Kalman gain per coordinate,
K = P / (P + R), with R the variance the message reports. So a precise fix (R -> 0) is taken
as it is, bit for bit, a noisy one is averaged, and during an RTK-float episode (R of
decimetres squared) the observer dead-reckons on speed and steering instead of chasing the
jumps. The pose so estimated is that of the message's stamp; the controller acts later, at its
reference's stamp, so the pose is predicted over that latency too.

On a side slope and in turns on soft ground the tyres slip (docs/plant.md: the extended
kinematic model of Lenain et al. 2006): the tractor crabs, moving along its heading plus the
rear sideslip angle, and turns at a curvature other than tan(phi) / L. A kinematic prediction
that ignores this lags behind every message by the same amount. So the filter carries the two
slip effects as slowly varying states (random walks), estimated from the messages like the
pose: the crab angle ``beta`` (course over ground minus heading), with the lateral position in
one two-state Kalman filter, and the curvature offset ``dkappa`` (true minus kinematic), with
the heading in another. A heading bias of the localisation appears in ``beta`` too, so that the
course, heading plus crab, is what the positions say it is.
"""

from __future__ import annotations

import functools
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
        crab_process_noise: How fast the crab angle may change [rad / sqrt(s)]; 0: not estimated.
        curvature_process_noise: How fast the curvature offset may change [1/m / sqrt(s)];
            0: not estimated.
        max_prediction: Longest latency predicted over [s]; older messages are used as they are.
    """

    position_process_noise: float = 0.01
    heading_process_noise: float = 0.005
    crab_process_noise: float = 0.0
    curvature_process_noise: float = 0.0
    max_prediction: float = 0.5

    @functools.cached_property
    def variance_rates(self) -> tuple[float, float, float, float]:
        """The process noises squared: the variance each adds per second of prediction, of the
        position, heading, crab angle and curvature offset [m^2/s, rad^2/s, rad^2/s, 1/m^2/s]."""
        return (self.position_process_noise**2, self.heading_process_noise**2, self.crab_process_noise**2,
                self.curvature_process_noise**2)


class Pose(NamedTuple):
    """A planar pose (a named tuple: several are made at every control step)."""

    x: float  # [m]
    y: float  # [m]
    yaw: float  # [rad]


def predict(pose: Pose, speed: float, curvature: float, dt: float, crab: float = 0.0) -> Pose:
    """Eq. 1 over ``dt`` at constant speed and curvature (midpoint heading), moving along the
    heading plus the crab angle [rad]."""
    turn = speed * curvature * dt
    heading = pose.yaw + 0.5 * turn + crab
    return Pose(pose.x + speed * math.cos(heading) * dt, pose.y + speed * math.sin(heading) * dt, pose.yaw + turn)


def _two_state_update(
    p: tuple[float, float, float], transition: float, q_value: float, q_rate: float, r: float,
) -> tuple[tuple[float, float, float], float, float]:
    """One Kalman step of a value and the rate-like state that drives it (value' = transition *
    rate): covariance ``p`` = (P_vv, P_vr, P_rr) predicted with the process noises, then the
    value measured with variance ``r``. Returns the new covariance and the two gains."""
    p_vv, p_vr, p_rr = p
    f = transition
    p_vv, p_vr, p_rr = p_vv + 2.0 * f * p_vr + f * f * p_rr + q_value, p_vr + f * p_rr, p_rr + q_rate
    s = p_vv + r
    k_v, k_r = p_vv / s, p_vr / s
    return (p_vv - k_v * p_vv, p_vr - k_v * p_vr, p_rr - k_r * p_vr), k_v, k_r


class PoseObserver:
    """Along the heading one Kalman gain for the position; across it the lateral position and
    the crab angle, and the heading and the curvature offset, in two-state filters."""

    def __init__(self, params: ObserverParams = ObserverParams()) -> None:
        self.params = params
        self.reset()

    def reset(self) -> None:
        self.pose: Pose | None = None
        self.stamp = 0.0
        self.position_var = 0.0  # along the heading [m^2]
        self.lateral = (0.0, 0.0, 0.0)  # covariance of (lateral position, crab) [m^2, m rad, rad^2]
        self.heading = (0.0, 0.0, 0.0)  # covariance of (yaw, curvature offset) [rad^2, rad/m, 1/m^2]
        self.speed = 0.0
        self.curvature = 0.0
        self.crab = 0.0  # [rad] course over ground minus heading
        self.curvature_offset = 0.0  # [1/m] true minus kinematic curvature

    def update(self, measured: Pose, stamp: float, position_var: float, yaw_var: float,
               speed: float, curvature: float) -> Pose:
        """Take a measurement of the pose at ``stamp`` [s] with its variances [m^2, rad^2]."""
        q_position, q_heading, q_crab, q_curvature = self.params.variance_rates
        if self.pose is None or stamp <= self.stamp or (position_var <= 0.0 and yaw_var <= 0.0):
            self.pose, self.position_var = measured, position_var
            self.lateral = (position_var, 0.0, q_crab)
            self.heading = (yaw_var, 0.0, q_curvature)
        else:
            dt = stamp - self.stamp
            prior = predict(self.pose, self.speed, self.curvature + self.curvature_offset, dt, self.crab)
            p_pos = self.position_var + q_position * dt
            k_pos = p_pos / (p_pos + position_var) if position_var > 0.0 else 1.0
            # Across the course: lateral position and crab (lateral' = v crab).
            self.lateral, k_lat, k_crab = _two_state_update(
                self.lateral, self.speed * dt, q_position * dt, q_crab * dt, position_var)
            self.heading, k_yaw, k_offset = _two_state_update(
                self.heading, self.speed * dt, q_heading * dt, q_curvature * dt, yaw_var)
            course = prior.yaw + self.crab
            c, s = math.cos(course), math.sin(course)
            dx, dy = measured.x - prior.x, measured.y - prior.y
            along, across = c * dx + s * dy, -s * dx + c * dy
            along, across_pos = k_pos * along, k_lat * across
            yaw_innovation = wrap_angle(measured.yaw - prior.yaw)
            self.pose = Pose(
                prior.x + c * along - s * across_pos,
                prior.y + s * along + c * across_pos,
                prior.yaw + k_yaw * yaw_innovation,
            )
            self.crab += k_crab * across
            self.curvature_offset += k_offset * yaw_innovation
            self.position_var = (1.0 - k_pos) * p_pos
        self.stamp, self.speed, self.curvature = stamp, speed, curvature
        return self.pose

    def at(self, stamp: float) -> Pose:
        """The estimate predicted to ``stamp`` [s] (the latency between sensing and acting)."""
        assert self.pose is not None
        dt = stamp - self.stamp
        if dt <= 0.0 or dt > self.params.max_prediction:
            return self.pose
        return predict(self.pose, self.speed, self.curvature + self.curvature_offset, dt, self.crab)
