"""Two classical path-tracking baselines on the same plant: pure pursuit and Stanley.

Both steer along the planned path (``/tractor/planned_path``) and take their speed from the
timed reference: v1 = v_ref + k_s e_s (along-track feedback), so that time error is comparable
with the fuzzy PID modes. Both command the steering *rate* the plant takes, through the same
steering-angle loop v2 = k (phi_target - phi). Tuning: docs/controller.md.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from tractor_common.angles import wrap_angle
from tractor_fuzzy_pid.path_geometry import PolylinePath, split_at_cusps
from tractor_fuzzy_pid.tracking import Reference, TrackerOutput, VehicleState, tracking_errors


@dataclass(frozen=True)
class BaselineParams:
    """Shared by both baselines.

    Attributes:
        wheelbase: L [m].
        max_steer_angle: [rad]. max_steer_rate: [rad/s].
        steer_gain: Steering-angle loop gain [1/s].
        speed_gain: Along-track feedback k_s [1/s].
        lookahead_min: Pure pursuit look-ahead at standstill [m].
        lookahead_gain: Pure pursuit look-ahead growth with speed [s].
        stanley_gain: Stanley cross-track gain k [1/s].
        stanley_softening: Stanley speed softening [m/s].
    """

    wheelbase: float = 2.0
    max_steer_angle: float = math.radians(35.0)
    max_steer_rate: float = 1.0
    steer_gain: float = 20.0
    speed_gain: float = 1.0
    lookahead_min: float = 1.0
    lookahead_gain: float = 0.5
    stanley_gain: float = 6.0
    stanley_softening: float = 0.5


class _PathBaseline:
    name = "baseline"
    needs_path = True
    needs_joints = True
    reverses = False

    def __init__(self, params: BaselineParams = BaselineParams()) -> None:
        self.params = params
        self.path: PolylinePath | None = None

    def reset(self) -> None:
        pass

    def set_path(self, points: Sequence[tuple[float, float]]) -> None:
        self.path = PolylinePath(points)

    def _steering_angle(self, state: VehicleState) -> float:
        raise NotImplementedError

    def step(self, state: VehicleState, ref: Reference, dt: float) -> TrackerOutput:
        p = self.params
        errors = tracking_errors(state, ref)
        drive = ref.speed + p.speed_gain * errors.along_track
        if self.path is None:  # no planned path yet: hold still, as when waiting
            return TrackerOutput(0.0, 0.0, {"cross_track_error": errors.cross_track})
        phi_target = min(max(self._steering_angle(state), -p.max_steer_angle), p.max_steer_angle)
        steer = min(max(p.steer_gain * (phi_target - state.steer_angle), -p.max_steer_rate), p.max_steer_rate)
        return TrackerOutput(
            drive,
            steer,
            {
                "distance_error": errors.distance,
                "heading_error": errors.heading_to_path,  # reference yaw - yaw, wrapped
                "cross_track_error": errors.cross_track,
                "along_track_error": errors.along_track,
                "steer_target": phi_target,
            },
        )


class PurePursuit(_PathBaseline):
    """Steer onto the circle through the rear axle and a look-ahead point on the path:
    kappa = 2 sin(alpha) / l_d, l_d = l_min + k |v| (Coulter 1992).

    Reversing (docs/controller.md, "Reversing"): the path is cut at its cusps into sections
    (:func:`~tractor_fuzzy_pid.path_geometry.split_at_cusps`), each driven one way; the tractor
    follows the section it is on, and moves to the next one when the reference's direction of
    travel changes. Stations grow along the direction of travel, so the look-ahead point is
    behind the tractor in reverse and never past the section's cusp. The control point stays
    the rear axle and the law is the same expression: with alpha measured from the heading
    (not from the direction of travel) sin(alpha) already has the sign reversing needs.
    """

    name = "pure_pursuit"
    reverses = True

    def __init__(self, params: BaselineParams = BaselineParams()) -> None:
        super().__init__(params)
        self.sections: list[PolylinePath] = []
        self.section = 0
        self.direction = 0  # of travel on the section being followed (0: not known yet)

    def set_path(self, points: Sequence[tuple[float, float]]) -> None:
        pieces = split_at_cusps(points)
        if len(pieces) == 1:
            self.sections, self.path = [], PolylinePath(points)  # no cusp: the path as it was
            return
        self.sections = [PolylinePath(piece) for piece in pieces]
        self.section, self.direction, self.path = 0, 0, self.sections[0]

    def step(self, state: VehicleState, ref: Reference, dt: float) -> TrackerOutput:
        if self.sections and ref.speed != 0.0:
            direction = 1 if ref.speed > 0.0 else -1
            if self.direction and direction != self.direction and self.section + 1 < len(self.sections):
                self.section += 1  # the reference has passed a cusp: the next section
                self.path = self.sections[self.section]
            self.direction = direction
        return super().step(state, ref, dt)

    def _steering_angle(self, state: VehicleState) -> float:
        p, path = self.params, self.path
        assert path is not None
        station, _, _, _ = path.nearest(state.x, state.y)
        lookahead = p.lookahead_min + p.lookahead_gain * abs(state.speed)
        gx, gy, _ = path.point_at(station + lookahead)
        alpha = wrap_angle(math.atan2(gy - state.y, gx - state.x) - state.yaw)
        distance = max(math.hypot(gx - state.x, gy - state.y), 1e-6)
        return math.atan(2.0 * p.wheelbase * math.sin(alpha) / distance)


class Stanley(_PathBaseline):
    """Stanley (Hoffmann et al. 2007): phi = heading error + atan(k e_front / (v_s + v)),
    with the front-axle cross-track error, plus the path-curvature feedforward atan(L kappa).
    Forward only: its control point, the steered front axle, trails when reversing, so a plan
    that reverses is refused (docs/controller.md)."""

    name = "stanley"

    def _steering_angle(self, state: VehicleState) -> float:
        p, path = self.params, self.path
        assert path is not None
        fx = state.x + p.wheelbase * math.cos(state.yaw)
        fy = state.y + p.wheelbase * math.sin(state.yaw)
        station, lateral, path_yaw, _ = path.nearest(fx, fy)
        heading_error = wrap_angle(path_yaw - state.yaw)
        feedforward = math.atan(p.wheelbase * path.curvature_at(station))
        correction = math.atan2(-p.stanley_gain * lateral, p.stanley_softening + abs(state.speed))
        return heading_error + correction + feedforward
