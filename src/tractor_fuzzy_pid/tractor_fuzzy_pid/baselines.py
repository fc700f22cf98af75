"""Two classical path-tracking baselines on the same plant: pure pursuit and Stanley.

Both steer along the planned path (``/tractor/planned_path``) and take their speed from the
timed reference: v1 = v_ref + k_s e_s (along-track feedback), so that time error is comparable
with the fuzzy PID modes. Both command the steering *rate* the plant takes, through the same
steering-angle loop v2 = k (phi_target - phi). Tuning: docs/controller.md.

Pure pursuit may add an integral of the cross-track error to its look-ahead angle (off by
default), which a constant side pull (a slope, a steering offset) otherwise leaves as a steady
offset; docs/controller.md, "Baselines".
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
        stanley_heading_gain: Stanley's weight of the heading error (1: Hoffmann's).
        stanley_feedforward_gain: Stanley's weight of the curvature feedforward atan(L kappa) (1: all of it).
        integral_gain: Pure pursuit's integral gain k_i on the rear axle's cross-track error, a
            heading offset [rad/(m s)] (0: none, the classic law).
        integral_offset_limit: The clamp of that heading offset [rad] (anti-windup).
        integral_zone: The integral learns only while the cross-track error is within this [m].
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
    stanley_heading_gain: float = 1.0
    stanley_feedforward_gain: float = 1.0
    integral_gain: float = 0.0
    integral_offset_limit: float = 0.1
    integral_zone: float = 0.3


# Pure pursuit's integral learns only while the tractor drives forwards at least this fast, and
# starts afresh once the path's heading has turned this far from the line it learnt on (the
# side pull of a slope depends on the heading: a new line needs its own correction).
INTEGRAL_MIN_SPEED = 0.1  # [m/s]
INTEGRAL_LINE_CHANGE = math.radians(20.0)  # [rad]
# ... and only while the localisation reports a position sigma within this (an RTK fix, not
# float: its decimetre noise would only make the integral wander).
INTEGRAL_MAX_POSITION_SIGMA = 0.05  # [m]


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

    def _steering_angle(self, state: VehicleState, dt: float) -> float:
        raise NotImplementedError

    def step(self, state: VehicleState, ref: Reference, dt: float) -> TrackerOutput:
        p = self.params
        errors = tracking_errors(state, ref)
        drive = ref.speed + p.speed_gain * errors.along_track
        if self.path is None:  # no planned path yet: hold still, as when waiting
            return TrackerOutput(0.0, 0.0, {"cross_track_error": errors.cross_track})
        phi_target = min(max(self._steering_angle(state, dt), -p.max_steer_angle), p.max_steer_angle)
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

    The integral correction (``integral_gain`` k_i > 0; docs/controller.md): the look-ahead
    angle becomes alpha + psi_i with psi_i' = -k_i e_y (e_y the rear axle's cross-track error,
    left positive), so the tractor aims off the path by the angle a constant side pull needs
    (on a slope: its crab angle) and the steady offset e_y = l_d (crab + psi_i) goes to zero.
    As in the integral of AgOpenGPS's pure pursuit, it learns only near the line
    (|e_y| <= ``integral_zone``), forwards (v >= 0.1 m/s) and on a good fix (a reported position
    sigma <= 0.05 m), holds otherwise, is clamped to
    +-``integral_offset_limit`` and does not wind on while the steering target is at its lock; it
    starts afresh with a new path, at a cusp (each section) and on a new line (the path's
    heading 20 deg from the line it learnt on).
    """

    name = "pure_pursuit"
    reverses = True

    def __init__(self, params: BaselineParams = BaselineParams()) -> None:
        super().__init__(params)
        self.sections: list[PolylinePath] = []
        self.section = 0
        self.direction = 0  # of travel on the section being followed (0: not known yet)
        self.heading_offset = 0.0  # psi_i [rad], the integral correction
        self.line_yaw: float | None = None  # [rad] the path's heading where psi_i began to learn

    def reset(self) -> None:
        self.heading_offset, self.line_yaw = 0.0, None

    def set_path(self, points: Sequence[tuple[float, float]]) -> None:
        self.reset()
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
                self.reset()
            self.direction = direction
        out = super().step(state, ref, dt)
        if self.params.integral_gain > 0.0:
            out.values["integral_heading_offset"] = self.heading_offset
        return out

    def _steering_angle(self, state: VehicleState, dt: float) -> float:
        p, path = self.params, self.path
        assert path is not None
        station, lateral, path_yaw, _ = path.nearest(state.x, state.y)
        lookahead = p.lookahead_min + p.lookahead_gain * abs(state.speed)
        gx, gy, _ = path.point_at(station + lookahead)
        alpha = wrap_angle(math.atan2(gy - state.y, gx - state.x) - state.yaw)
        distance = max(math.hypot(gx - state.x, gy - state.y), 1e-6)
        if p.integral_gain <= 0.0:  # the classic law, bit for bit
            return math.atan(2.0 * p.wheelbase * math.sin(alpha) / distance)
        phi_target = math.atan(2.0 * p.wheelbase * math.sin(alpha + self.heading_offset) / distance)
        self._learn(lateral, path_yaw, state, phi_target, dt)  # psi_i for the next step
        return phi_target

    def _learn(self, lateral: float, path_yaw: float, state: VehicleState, phi_target: float, dt: float) -> None:
        """One step of psi_i' = -k_i e_y, gated and clamped (class docstring)."""
        p = self.params
        if self.line_yaw is None or abs(wrap_angle(path_yaw - self.line_yaw)) > INTEGRAL_LINE_CHANGE:
            self.heading_offset, self.line_yaw = 0.0, path_yaw  # a new line: learn afresh
        if (state.speed < INTEGRAL_MIN_SPEED or abs(lateral) > p.integral_zone
                or state.position_variance > INTEGRAL_MAX_POSITION_SIGMA ** 2):
            return  # standing, reversing, far off the line (a start, a turn's entry), RTK float: hold
        change = -p.integral_gain * lateral * dt
        if abs(phi_target) >= p.max_steer_angle and change * phi_target > 0.0:
            return  # the steering target is at its lock: winding on would only wind up
        self.heading_offset = min(max(self.heading_offset + change, -p.integral_offset_limit), p.integral_offset_limit)


class Stanley(_PathBaseline):
    """Stanley (Hoffmann et al. 2007): phi = k_psi heading error + atan(k e_front / (v_s + v)),
    with the front-axle cross-track error, plus the path-curvature feedforward k_ff atan(L kappa).

    k_psi = k_ff = 1 is Hoffmann's law, which holds the *front* axle on the path: in a turn of
    radius R the rear axle runs about L^2 / 2R inside it. With the rear axle on the path the
    heading error is about L/R and the front axle L^2 / 2R outside, so that rear axle is the
    steady state when k_psi + k_ff + k L / 2 (v_s + v) = 1 (small angles): weights below 1
    trade the heading's damping for less off-tracking (docs/controller.md). Forward only: its
    control point, the steered front axle, trails when reversing, so a plan that reverses is
    refused (docs/controller.md)."""

    name = "stanley"

    def _steering_angle(self, state: VehicleState, dt: float) -> float:
        p, path = self.params, self.path
        assert path is not None
        fx = state.x + p.wheelbase * math.cos(state.yaw)
        fy = state.y + p.wheelbase * math.sin(state.yaw)
        station, lateral, path_yaw, _ = path.nearest(fx, fy)
        heading_error = wrap_angle(path_yaw - state.yaw)
        feedforward = math.atan(p.wheelbase * path.curvature_at(station))
        correction = math.atan2(-p.stanley_gain * lateral, p.stanley_softening + abs(state.speed))
        return p.stanley_heading_gain * heading_error + correction + p.stanley_feedforward_gain * feedforward
