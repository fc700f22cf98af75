"""The timed reference of the paper: straight lines (eqs. 15-17) joined by blends (eqs. 18-21).

One time law runs along the whole waypoint polyline: the trapezoidal velocity profile of
eq. 17 (corrected, see ``docs/paper_notes.md``) gives the distance ``d(t)`` travelled along the
polyline. Away from corners the reference is the polyline point at ``d`` (eqs. 15-16). Within
``l1`` of a corner it follows the parabolic blend of eq. 18 written in the path parameter
``s = d - (D_corner - l1)`` instead of time::

    P(s) = p_cs + n12 s + s^2 / (4 l1) (n23 - n12),    s in [0, 2 l1]

which is eq. 18 exactly when the speed is constant (V1 = V2 = d', so dt = 2 l1 / V1, eq. 21)
and keeps position and velocity continuous when the blend falls in an acceleration phase.
"""

from __future__ import annotations

import bisect
import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from tractor_common.errors import ScenarioError
from tractor_common.scenario import Point, Scenario, validate_geometry

DEFAULT_FEASIBILITY_MARGIN = 0.9  # blends are sized for 90 % of the tractor's curvature limit


class TrajectoryPoint(NamedTuple):
    """The reference at one instant (a named tuple: one is made per reference message)."""

    t: float  # [s] since the start of the trajectory
    x: float  # [m]
    y: float  # [m]
    yaw: float  # path tangent [rad]
    speed: float  # [m/s]
    curvature: float  # signed path curvature [1/m]
    vx: float  # [m/s]
    vy: float  # [m/s]
    ax: float  # [m/s^2]
    ay: float  # [m/s^2]
    distance: float  # d(t) along the waypoint polyline [m]


@dataclass(frozen=True)
class Corner:
    """A blended corner (eqs. 18-21) at waypoint ``index``."""

    index: int
    point: Point
    n_in: Point  # eq. 19
    n_out: Point  # eq. 20
    turn_angle: float  # angle between n_in and n_out [rad], 0 = straight on
    half_length: float  # l1 [m]
    distance: float  # polyline distance of the corner point [m]

    @property
    def max_curvature(self) -> float:
        """Peak curvature of the blend, at its midpoint: sin(a/2) / (l1 cos^2(a/2)) [1/m]."""
        half = 0.5 * self.turn_angle
        if self.half_length <= 0.0:
            return math.inf
        cos_half = math.cos(half)
        return math.inf if cos_half < 1e-12 else math.sin(half) / (self.half_length * cos_half**2)


    @property
    def entry_curvature(self) -> float:
        """Curvature the blend starts (and ends) with: sin(a) / (2 l1) [1/m].

        The straight line before it has none, so the steering must step to this value: a
        steering-rate limit makes a large step a tracking error.
        """
        return math.inf if self.half_length <= 0.0 else math.sin(self.turn_angle) / (2.0 * self.half_length)


def required_half_length(turn_angle: float, max_curvature: float, max_curvature_step: float = math.inf) -> float:
    """The smallest l1 whose blend has peak curvature <= ``max_curvature`` and entry curvature
    <= ``max_curvature_step`` [m]."""
    half = 0.5 * turn_angle
    cos_half = math.cos(half)
    peak = math.inf if cos_half < 1e-12 else math.sin(half) / (max_curvature * cos_half**2)
    step = math.sin(turn_angle) / (2.0 * max_curvature_step) if math.isfinite(max_curvature_step) else 0.0
    return max(peak, step)


def max_curvature_step(wheelbase: float, max_steer_rate: float, entry_time: float) -> float:
    """The curvature step a steering of rate ``max_steer_rate`` [rad/s] covers in ``entry_time``
    [s] from straight ahead: tan(rate * time) / L [1/m] (inf for entry_time 0: no limit)."""
    if entry_time <= 0.0:
        return math.inf
    return math.tan(min(max_steer_rate * entry_time, 1.5)) / wheelbase


@dataclass(frozen=True)
class SpeedProfile:
    """Trapezoidal (or, for a short path, triangular) profile of eq. 17 over ``length``, from
    rest or, a flying start (a line acquisition), from ``v_start`` [m/s] (eq. 17 with the ramp
    from v_start: d = v_start t + a t^2 / 2; from rest every figure is eq. 17's, bit for bit)."""

    length: float  # l [m]
    v_max: float  # [m/s]
    a_max: float  # [m/s^2]
    v_start: float = 0.0  # [m/s], at most v_max, and stoppable within the length

    @functools.cached_property  # at() reads these at every reference
    def peak_speed(self) -> float:
        # A path too short to reach v_max: triangular profile, (p^2 - v0^2) / 2a + p^2 / 2a = l.
        return min(self.v_max, math.sqrt(self.length * self.a_max + 0.5 * self.v_start * self.v_start))

    @functools.cached_property
    def ramp_time(self) -> float:
        """T_s, the duration of the acceleration phase [s]."""
        return (self.peak_speed - self.v_start) / self.a_max

    @functools.cached_property
    def duration(self) -> float:
        """T = l / v + v / a [s] (with v the peak speed), less what the flying start saves:
        v0 (2 v - v0) / (2 a v)."""
        v, v0, a = self.peak_speed, self.v_start, self.a_max
        return self.length / v + v / a - v0 * (2.0 * v - v0) / (2.0 * a * v)

    def at(self, t: float) -> tuple[float, float, float]:
        """(d, d', d'') at time t [m, m/s, m/s^2] (eq. 17; its third line corrected)."""
        v, a, T, Ts, v0 = self.peak_speed, self.a_max, self.duration, self.ramp_time, self.v_start
        if t <= 0.0:
            return 0.0, v0, 0.0
        if t >= T:
            return self.length, 0.0, 0.0
        if t < Ts:
            return v0 * t + 0.5 * a * t * t, v0 + a * t, a  # eq. 17, line 1
        if t <= T - Ts - v0 / a:
            rise = v - v0
            return v * t - rise * rise / (2.0 * a), v, 0.0  # eq. 17, line 2
        # eq. 17, line 3 with the constant that makes d(T) = l: v T - v^2 / a (not v^2 / 2a).
        return -0.5 * a * (t - T) ** 2 + v * T - v * v / a + v0 * (2.0 * v - v0) / (2.0 * a), -a * (t - T), -a


@dataclass(frozen=True)
class FeasibilityIssue:
    """A corner the tractor cannot follow, in words and numbers."""

    corner: Corner
    min_turning_radius: float
    message: str


class Trajectory:
    """A timed reference through waypoints; build it with :func:`build_trajectory`."""

    def __init__(
        self,
        waypoints: Sequence[Point],
        v_max: float,
        a_max: float,
        half_lengths: Sequence[float],
        where: str = "<trajectory>",
        v_start: float = 0.0,
    ) -> None:
        validate_geometry(waypoints, 0.0, where)
        for name, value in (("v_max", v_max), ("a_max", a_max)):
            if not (math.isfinite(value) and value > 0.0):
                raise ScenarioError(f"{where}: '{name}': expected a number > 0, got {value!r}")
        points = [tuple(map(float, p)) for p in waypoints]
        self.points: tuple[Point, ...] = tuple(points)  # type: ignore[assignment]
        self.waypoints = np.array(points, dtype=np.float64)
        lengths = [math.dist(a, b) for a, b in zip(points, points[1:])]
        self.cumulative = [0.0]
        for length in lengths:
            self.cumulative.append(self.cumulative[-1] + length)
        self.directions = [
            ((b[0] - a[0]) / n, (b[1] - a[1]) / n) for a, b, n in zip(points, points[1:], lengths)
        ]
        if len(half_lengths) != len(points) - 2:
            raise ValueError(f"{where}: expected {len(points) - 2} blend half-lengths, got {len(half_lengths)}")
        corners = []
        for k, half in enumerate(half_lengths, start=1):
            n_in, n_out = self.directions[k - 1], self.directions[k]
            cross = n_in[0] * n_out[1] - n_in[1] * n_out[0]
            dot = n_in[0] * n_out[0] + n_in[1] * n_out[1]
            corners.append(
                Corner(k, points[k], n_in, n_out, abs(math.atan2(cross, dot)), half, self.cumulative[k])
            )
        self.corners: tuple[Corner, ...] = tuple(corners)
        self._check_blends_fit(where)
        if not 0.0 <= v_start <= v_max or v_start * v_start > 2.0 * a_max * self.cumulative[-1]:
            raise ScenarioError(f"{where}: 'start.speed': {v_start:g} m/s cannot start a path of "
                                f"{self.cumulative[-1]:g} m (at most v_max, and a_max must stop it within the path)")
        self.profile = SpeedProfile(self.cumulative[-1], v_max, a_max, v_start)

    def _check_blends_fit(self, where: str) -> None:
        previous_end = 0.0
        for corner in self.corners:
            start = corner.distance - corner.half_length
            end = corner.distance + corner.half_length
            if start < previous_end - 1e-9 or end > self.cumulative[-1] + 1e-9:
                raise ScenarioError(
                    f"{where}: 'blend_half_length': {corner.half_length:g} m at corner "
                    f"{corner.index} {corner.point} overlaps its neighbour or the path's end"
                )
            previous_end = end

    @property
    def duration(self) -> float:
        """Time from the start to the goal [s]."""
        return self.profile.duration

    @property
    def length(self) -> float:
        """Length of the waypoint polyline [m]."""
        return self.cumulative[-1]

    def _geometry(self, d: float) -> tuple[float, float, float, float, float, float]:
        """P(d), P'(d) and P''(d) along the path parameter d, as (px, py, tx, ty, cx, cy)."""
        for corner in self.corners:
            s = d - (corner.distance - corner.half_length)
            if 0.0 <= s <= 2.0 * corner.half_length and corner.half_length > 0.0:
                (ix, iy), (ox, oy) = corner.n_in, corner.n_out
                l1 = corner.half_length
                start_x = corner.point[0] - ix * l1  # p_cs
                start_y = corner.point[1] - iy * l1
                k = s * s / (4.0 * l1)
                # eq. 18 in the path parameter: P = p_cs + n12 s + s^2/(4 l1) (n23 - n12)
                px = start_x + ix * s + k * (ox - ix)
                py = start_y + iy * s + k * (oy - iy)
                w = s / (2.0 * l1)
                return (
                    px,
                    py,
                    ix + w * (ox - ix),
                    iy + w * (oy - iy),
                    (ox - ix) / (2.0 * l1),
                    (oy - iy) / (2.0 * l1),
                )
        segment = min(max(bisect.bisect_right(self.cumulative, d) - 1, 0), len(self.directions) - 1)
        nx, ny = self.directions[segment]
        along = d - self.cumulative[segment]
        origin = self.points[segment]
        # eqs. 15-16: L = p_start + s (p_final - p_start) with s = d / l
        return origin[0] + nx * along, origin[1] + ny * along, nx, ny, 0.0, 0.0

    def reference_at(self, t: float) -> TrajectoryPoint:
        """The reference at time ``t`` [s]: the start before 0, the goal after the end."""
        d, d_dot, d_ddot = self.profile.at(t)
        px, py, tx, ty, cx, cy = self._geometry(d)
        tangent = math.hypot(tx, ty)
        curvature = (tx * cy - ty * cx) / tangent**3
        return TrajectoryPoint(  # t, x, y, yaw, speed, curvature, vx, vy, ax, ay, distance
            t, px, py, math.atan2(ty, tx), tangent * d_dot, curvature, tx * d_dot, ty * d_dot,
            cx * d_dot * d_dot + tx * d_ddot, cy * d_dot * d_dot + ty * d_ddot, d,
        )

    def geometric_path(self, spacing: float = 0.5, blend_spacing: float = 0.02) -> np.ndarray:
        """The driven path as ``(N, 3)`` rows of x [m], y [m], tangent yaw [rad].

        Straight parts are sampled every ``spacing`` (they are exact between samples), blends
        every ``blend_spacing``, so the chord error of a blend is below
        ``curvature * blend_spacing^2 / 8`` (5e-5 m for the tractor's tightest blend).
        """
        if spacing <= 0.0 or blend_spacing <= 0.0:
            raise ValueError("geometric_path: spacing and blend_spacing must be > 0 m")
        stations = [np.arange(0.0, self.length, spacing), [self.length]]
        for corner in self.corners:
            stations.append(
                np.linspace(
                    corner.distance - corner.half_length,
                    corner.distance + corner.half_length,
                    max(2, math.ceil(2.0 * corner.half_length / blend_spacing) + 1),
                )
            )
        rows = []
        for d in np.unique(np.concatenate(stations)):
            px, py, tx, ty, _, _ = self._geometry(float(d))
            rows.append((px, py, math.atan2(ty, tx)))
        return np.array(rows, dtype=np.float64)

    def blend_room(self, index: int) -> float:
        """The longest half-length corner ``index`` (1-based) can have [m]: the whole first and
        last segments, half of a segment shared with another corner."""
        lengths = [b - a for a, b in zip(self.cumulative, self.cumulative[1:])]
        before = lengths[index - 1] if index == 1 else lengths[index - 1] / 2
        after = lengths[index] if index == len(lengths) - 1 else lengths[index] / 2
        return min(before, after)

    def feasibility(
        self, min_turning_radius: float, curvature_step: float = math.inf, *, after_feasible_blends: bool = False
    ) -> list[FeasibilityIssue]:
        """Every corner whose blend is sharper than a turning radius of ``min_turning_radius``,
        or starts with a curvature step larger than ``curvature_step`` [1/m]; each message says
        which limit, the blend length each limit needs, and what would fix it
        (``after_feasible_blends``: the blends were already lengthened as far as they fit)."""
        limit = 1.0 / min_turning_radius
        issues = []
        for corner in self.corners:
            problems = []
            radius_needs = required_half_length(corner.turn_angle, limit)
            step_needs = required_half_length(corner.turn_angle, math.inf, curvature_step)
            if corner.max_curvature > limit * (1.0 + 1e-9):
                problems.append(
                    f"radius {1.0 / corner.max_curvature:.2f} m < {min_turning_radius:.2f} m the tractor turns"
                )
            if corner.entry_curvature > curvature_step * (1.0 + 1e-9):
                problems.append(
                    f"entry curvature {corner.entry_curvature:.3f} > {curvature_step:.3f} 1/m the steering reaches"
                )
            if not problems:
                continue
            needed = max(radius_needs, step_needs)
            room = self.blend_room(corner.index)
            if needed > room + 1e-9:  # no length fits: advise only what can work
                fix = (
                    f"no blend fits: it needs a half-length >= {needed:.2f} m, the segments beside it leave "
                    f"{room:.2f} m; lengthen them or make the corner less sharp"
                )
            elif after_feasible_blends:
                fix = f"feasible_blends left {corner.half_length:.2f} m of the {needed:.2f} m it needs"
            else:
                fix = f"fix: --feasible-blends or blend_half_length >= {needed:.2f} m"
            issues.append(
                FeasibilityIssue(
                    corner,
                    min_turning_radius,
                    f"corner {corner.index} at ({corner.point[0]:g}, {corner.point[1]:g}): {corner.half_length:g} m "
                    f"blend too sharp ({'; '.join(problems)}); {fix}",
                )
            )
        return issues


def feasible_half_lengths(
    waypoints: Sequence[Point],
    requested: float,
    min_turning_radius: float,
    margin: float = DEFAULT_FEASIBILITY_MARGIN,
    curvature_step: float = math.inf,
) -> list[float]:
    """Blend half-lengths of at least ``requested`` that keep every blend's peak curvature
    within ``margin / min_turning_radius`` and its entry curvature within ``curvature_step``,
    as far as the segments leave room."""
    points = [tuple(map(float, p)) for p in waypoints]
    lengths = [math.dist(a, b) for a, b in zip(points, points[1:])]
    halves = []
    for k in range(1, len(points) - 1):
        a, b, c = points[k - 1], points[k], points[k + 1]
        n_in = ((b[0] - a[0]) / lengths[k - 1], (b[1] - a[1]) / lengths[k - 1])
        n_out = ((c[0] - b[0]) / lengths[k], (c[1] - b[1]) / lengths[k])
        angle = abs(
            math.atan2(n_in[0] * n_out[1] - n_in[1] * n_out[0], n_in[0] * n_out[0] + n_in[1] * n_out[1])
        )
        needed = required_half_length(angle, margin / min_turning_radius, curvature_step)
        room_before = lengths[k - 1] if k == 1 else lengths[k - 1] / 2
        room_after = lengths[k] if k == len(points) - 2 else lengths[k] / 2
        halves.append(min(max(requested, needed), room_before, room_after))
    return halves


def build_trajectory(
    scenario: Scenario,
    *,
    min_turning_radius: float | None = None,
    feasible_blends: bool = False,
    margin: float = DEFAULT_FEASIBILITY_MARGIN,
    curvature_step: float = math.inf,
) -> tuple[Trajectory, list[FeasibilityIssue]]:
    """The scenario's trajectory and, if a turning radius is given, its infeasible corners.

    With ``feasible_blends`` each blend is lengthened until the tractor can follow it (with
    ``margin`` of its curvature limit, and a curvature step at the blend's start of at most
    ``curvature_step``), where the segments leave room.
    """
    corners = len(scenario.waypoints) - 2
    halves = [scenario.blend_half_length] * corners
    if feasible_blends:
        if min_turning_radius is None:
            raise ValueError("build_trajectory: feasible_blends needs min_turning_radius")
        halves = feasible_half_lengths(
            scenario.waypoints, scenario.blend_half_length, min_turning_radius, margin, curvature_step
        )
    trajectory = Trajectory(scenario.waypoints, scenario.v_max, scenario.a_max, halves, scenario.source,
                            scenario.start_speed)
    issues = (
        trajectory.feasibility(min_turning_radius, curvature_step, after_feasible_blends=feasible_blends)
        if min_turning_radius
        else []
    )
    return trajectory, issues
