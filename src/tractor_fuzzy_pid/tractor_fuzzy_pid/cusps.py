"""The wait at a cusp, where a plan's direction of travel reverses (docs/controller.md, "Reversing").

The planner brings the reference to rest at a cusp (a dwell long enough for the steering) and
moves it off the other way. The controller knows the cusps from the planned path
(``/tractor/planned_path`` folds back on itself there): once the reference rests at the next
one and the tractor has arrived and stopped, the wait begins, and the steering turns to the
angle the next segment starts with, from the path's curvature after the cusp. Without the
path, the wait begins when the reference moves off with the opposite sign of speed. Either
way, once the reference moves the new way its own steering curvature sets the angle
(phi = atan(L kappa_ref)), and the tractor drives on (the tracker again, started afresh) once
it stands (|v| <= stop speed) and the angle is within the tolerance. A steering that does not get there within the time the
steering needs from lock to lock plus a margin makes the cusp *stuck*: the mode says so and
the run's checks fail; the wait goes on (the tractor stands), so a steering that recovers
still drives on.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from tractor_common.angles import NS_PER_S
from tractor_common.samples import OdometrySample, ReferenceSample
from tractor_fuzzy_pid.path_geometry import split_at_cusps

CUSP_STEER_TOLERANCE = 0.02  # [rad] (1.1 deg) the steering counts as at the next segment's angle
CUSP_STOP_SPEED = 0.1  # [m/s] measured |v| below which the tractor counts as stopped (above the odometry's noise)
CUSP_STEER_GAIN = 4.0  # [1/s] the steering-angle loop during the wait (slow enough for a 0.3 s actuator delay)
CUSP_STUCK_MARGIN = 3.0  # [s] beyond the steering's lock-to-lock time after the reference moved off, a wait is stuck
CUSP_MATCH_RADIUS = 0.05  # [m] a reference at rest this near a cusp of the planned path rests at that cusp
CUSP_FIT_LENGTH = 0.3  # [m] of the path after a cusp that gives its starting curvature


@dataclass(frozen=True)
class CuspLimits:
    """What the wait needs of the tractor: wheelbase L [m], steering limits [rad, rad/s]."""

    wheelbase: float
    max_steer_angle: float
    max_steer_rate: float
    arrival_radius: float = 0.25  # [m] the tractor this near a cusp has arrived (the goal tolerance)

    @property
    def stuck_after(self) -> float:
        """[s] lock to lock at the rate limit, plus the margin."""
        return 2.0 * self.max_steer_angle / self.max_steer_rate + CUSP_STUCK_MARGIN


def path_cusps(points: Sequence[tuple[float, float]]) -> list[tuple[float, float, float]]:
    """Each cusp of a planned path as (x, y, kappa): where the path folds back, and the
    curvature [1/m] of the piece after it at its start, signed along that piece's own way
    (the three-point circle over its first CUSP_FIT_LENGTH of arc)."""
    pieces = split_at_cusps(points)
    cusps = []
    for piece in pieces[1:]:
        (ax, ay), far = piece[0], None
        for k, (x, y) in enumerate(piece[1:], start=1):
            if math.hypot(x - ax, y - ay) >= CUSP_FIT_LENGTH:
                far = k
                break
        far = far if far is not None else len(piece) - 1
        if far < 2:
            cusps.append((ax, ay, 0.0))
            continue
        (bx, by), (cx, cy) = piece[far // 2], piece[far]
        cross = (bx - ax) * (cy - by) - (by - ay) * (cx - bx)
        sides = math.hypot(bx - ax, by - ay) * math.hypot(cx - bx, cy - by) * math.hypot(cx - ax, cy - ay)
        cusps.append((ax, ay, 2.0 * cross / sides if sides > 0.0 else 0.0))
    return cusps


class CuspWatch:
    """Notices cusps in the reference and commands the wait at each (see the module docstring)."""

    def __init__(self, limits: CuspLimits) -> None:
        self.limits = limits
        self.direction = 0  # of the moving reference: +1, -1; 0 before it has moved
        self.passed = 0  # cusps driven through
        self.stuck = 0  # cusps that were stuck (counted once each)
        self.wait_time = 0.0  # [s] waited at cusps in all
        self.waiting_since: float | None = None  # [s] the odometry stamp the current wait began at
        self.moved_off_at: float | None = None  # [s] when the reference moved off the current cusp
        self.target = 0.0  # [rad] the steering angle the wait turns to
        self.is_stuck = False
        self.reason = ""
        self.cusps: list[tuple[float, float, float]] = []  # of the planned path, if it has any

    def set_path(self, points: Sequence[tuple[float, float]]) -> None:
        """The planned path: its cusps let the wait start while the reference rests at one."""
        self.cusps = path_cusps(points)

    @property
    def seen(self) -> bool:
        """A cusp has been met (the status then carries the cusp figures)."""
        return self.passed > 0 or self.waiting_since is not None

    @property
    def mode(self) -> str:
        return "stuck_at_cusp" if self.is_stuck else "at_cusp"

    def _resting_at_next_cusp(self, ref: ReferenceSample, odom: OdometrySample) -> tuple[float, float, float] | None:
        if ref.speed != 0.0 or not self.direction or self.passed >= len(self.cusps):
            return None
        cusp = self.cusps[self.passed]
        near = self.limits.arrival_radius
        if math.hypot(ref.x - cusp[0], ref.y - cusp[1]) > CUSP_MATCH_RADIUS:
            return None
        if math.hypot(odom.x - cusp[0], odom.y - cusp[1]) > near or abs(odom.speed) > CUSP_STOP_SPEED:
            return None  # the tractor first finishes its approach (the tracker drives)
        return cusp

    def step(self, ref: ReferenceSample, odom: OdometrySample, steer_angle: float) -> float | None:
        """The steering rate [rad/s] to command with zero drive while waiting at a cusp, or
        ``None`` when not at one (the tracker drives)."""
        t = odom.stamp_ns / NS_PER_S
        direction = 1 if ref.speed > 0.0 else (-1 if ref.speed < 0.0 else 0)
        p = self.limits
        if self.waiting_since is None:
            resting = self._resting_at_next_cusp(ref, odom)
            if resting is not None:  # early: the planner's dwell, the next curvature from the path
                self.waiting_since, self.moved_off_at, self.is_stuck = t, None, False
                self.target = math.atan(p.wheelbase * -self.direction * resting[2])
            elif direction and self.direction and direction != self.direction:  # the reference has moved off
                self.waiting_since, self.moved_off_at, self.is_stuck = t, t, False
        if self.waiting_since is None:
            if direction:
                self.direction = direction
            return None
        if direction and direction != self.direction:  # moving the new way: its curvature is the twist's
            if self.moved_off_at is None:
                self.moved_off_at = t
            self.target = math.atan(p.wheelbase * ref.curvature)
        self.target = min(max(self.target, -p.max_steer_angle), p.max_steer_angle)
        gap = self.target - steer_angle
        waited = t - self.waiting_since
        if self.moved_off_at is not None and abs(gap) <= CUSP_STEER_TOLERANCE and abs(odom.speed) <= CUSP_STOP_SPEED:
            self.wait_time += waited
            self.passed += 1
            self.direction = direction
            self.waiting_since, self.moved_off_at, self.is_stuck = None, None, False
            return None
        if self.moved_off_at is not None and t - self.moved_off_at > p.stuck_after and not self.is_stuck:
            self.is_stuck, self.stuck = True, self.stuck + 1
        state = "stuck" if self.is_stuck else "waiting"
        self.reason = (
            f"{state} at cusp {self.passed + 1} for {waited:.1f} s: steering {math.degrees(steer_angle):+.1f} deg, "
            f"the next segment starts at {math.degrees(self.target):+.1f} deg (tolerance "
            f"{math.degrees(CUSP_STEER_TOLERANCE):.1f} deg), speed {odom.speed:+.2f} m/s"
        )
        rate = CUSP_STEER_GAIN * gap
        return min(max(rate, -p.max_steer_rate), p.max_steer_rate)

    def values(self) -> dict[str, float | int]:
        """The status figures once a cusp has been met."""
        return {"at_cusp": int(self.waiting_since is not None), "cusps_passed": self.passed,
                "cusps_stuck": self.stuck, "cusp_wait_s": self.wait_time, "cusp_steer_target": self.target}
