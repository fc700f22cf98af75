"""Position control of the paper (Fig. 8): distance error (eq. 22) and heading error (eq. 23)
into two self-tuning fuzzy PID loops, distance -> drive speed v1, heading -> steering rate v2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

from tractor_common.angles import wrap_angle
from tractor_fuzzy_pid.pid import FuzzyPidParams, SelfTuningFuzzyPid


@dataclass(frozen=True)
class VehicleState:
    """What the controller knows of the tractor: odometry plus the steering joint."""

    x: float  # [m]
    y: float  # [m]
    yaw: float  # [rad]
    speed: float = 0.0  # [m/s]
    steer_angle: float = 0.0  # [rad]


@dataclass(frozen=True)
class Reference:
    """The reference the controller tracks at this instant."""

    x: float  # [m]
    y: float  # [m]
    yaw: float  # [rad]
    speed: float = 0.0  # [m/s]
    curvature: float = 0.0  # [1/m]


@dataclass(frozen=True)
class TrackingErrors:
    """The errors of eqs. 22-23 and their path-relative decomposition."""

    distance: float  # eq. 22, >= 0 [m]
    heading: float  # eq. 23, wrapped to (-pi, pi] [rad]
    along_track: float  # reference ahead of the tractor along the reference heading [m]
    cross_track: float  # tractor left of the reference line (+) [m]
    heading_to_path: float  # reference yaw - tractor yaw, wrapped [rad]


def tracking_errors(state: VehicleState, ref: Reference) -> TrackingErrors:
    dx, dy = ref.x - state.x, ref.y - state.y
    distance = math.hypot(dx, dy)  # eq. 22
    heading = wrap_angle(math.atan2(dy, dx) - state.yaw)  # eq. 23
    c, s = math.cos(ref.yaw), math.sin(ref.yaw)
    return TrackingErrors(
        distance=distance,
        heading=heading,
        along_track=c * dx + s * dy,
        cross_track=-(-s * dx + c * dy),
        heading_to_path=wrap_angle(ref.yaw - state.yaw),
    )


@dataclass(frozen=True)
class TrackerOutput:
    """The two commands and what a status message should say about them."""

    drive: float  # v1 [m/s]
    steer: float  # v2 [rad/s]
    values: dict[str, float] = field(default_factory=dict)


class Tracker(Protocol):
    """What every controller (the paper's, the improved one, the baselines) provides."""

    name: str

    def reset(self) -> None: ...

    def step(self, state: VehicleState, ref: Reference, dt: float) -> TrackerOutput: ...


# Defaults of the paper's two loops (the paper gives no gains; these were tuned on the dynamic
# model so that its figures are met, see docs/paper_notes.md).
PAPER_DISTANCE_LOOP = FuzzyPidParams(
    kp0=0.6, ki0=0.0, kd0=0.0, kp_scale=0.18, ki_scale=0.0, kd_scale=0.0,
    error_range=3.0, error_rate_range=1.0, output_limit=2.0, integral_limit=20.0,
)
PAPER_HEADING_LOOP = FuzzyPidParams(
    kp0=4.0, ki0=0.0, kd0=3.0, kp_scale=1.2, ki_scale=0.0, kd_scale=0.9,
    error_range=math.pi / 2, error_rate_range=1.0, output_limit=1.0, integral_limit=1.0,
)


class PaperTracker:
    """The paper's controller: eq. 22 -> fuzzy PID -> v1, eq. 23 -> fuzzy PID -> v2.

    Args:
        distance_loop, heading_loop: The two loops' parameters.
        signed_distance: Eq. 22 has no sign, so the paper's tractor can only speed up. With
            ``True`` the distance is negative when the reference is behind the tractor and the
            heading error is then taken to the reversed bearing (``docs/paper_notes.md``).
        near_radius: Within this distance [m] the bearing of eq. 23 is undefined (and flips as
            the tractor passes the reference), so the heading error becomes the reference yaw
            minus the tractor yaw. 0 keeps eq. 23 everywhere.
        use_fuzzy: ``False`` freezes the gains at K0 (a plain PID, for comparison).
    """

    name = "paper"

    def __init__(
        self,
        distance_loop: FuzzyPidParams = PAPER_DISTANCE_LOOP,
        heading_loop: FuzzyPidParams = PAPER_HEADING_LOOP,
        *,
        signed_distance: bool = True,
        near_radius: float = 0.5,
        use_fuzzy: bool = True,
    ) -> None:
        self.distance_pid = SelfTuningFuzzyPid(distance_loop, use_fuzzy)
        self.heading_pid = SelfTuningFuzzyPid(heading_loop, use_fuzzy)
        self.signed_distance = signed_distance
        self.near_radius = near_radius

    def reset(self) -> None:
        self.distance_pid.reset()
        self.heading_pid.reset()

    def step(self, state: VehicleState, ref: Reference, dt: float) -> TrackerOutput:
        errors = tracking_errors(state, ref)
        distance, heading = errors.distance, errors.heading
        if self.signed_distance and abs(heading) > math.pi / 2:
            distance, heading = -distance, wrap_angle(heading + math.pi)
        if errors.distance < self.near_radius:
            heading = errors.heading_to_path
        drive = self.distance_pid.step(distance, dt)
        steer = self.heading_pid.step(heading, dt)
        return TrackerOutput(
            drive.u,
            steer.u,
            {
                "distance_error": errors.distance,
                "heading_error": errors.heading,
                "cross_track_error": errors.cross_track,
                "along_track_error": errors.along_track,
                "distance_kp": drive.kp,
                "distance_ki": drive.ki,
                "distance_kd": drive.kd,
                "heading_kp": steer.kp,
                "heading_ki": steer.ki,
                "heading_kd": steer.kd,
            },
        )
