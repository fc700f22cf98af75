"""A general timed path: segments (lines, arcs, clothoids) and a speed profile over arc length.

The paper's trapezoid and blends (eqs. 15-21, :mod:`tractor_path_planner.trajectory`) are one
way to build a timed reference; a field plan is another. This one gives each segment a speed
limit (working speed on swaths, turn speed in turns) and limits the acceleration to ``a_max``:
consecutive segments of the same limit form a *run*; the speed at the joints between runs is
the lower of the two limits, cut by what ``a_max`` allows from the path's start (at rest) and
towards its end (at rest) -- the forward/backward pass of a time-optimal profile -- and within
a run the speed accelerates, cruises and decelerates at ``a_max``. Every phase has constant
acceleration, so ``s(t)`` is exact.

**Cusps.** Where the direction changes (:attr:`Segment.direction`, a reverse segment) the path
has a *cusp*: the runs split there, the speed goes to rest at the cusp (a joint speed of 0 in
both passes) and the reference then *dwells*, at rest, while the steering turns from the
previous segment's end angle to the next one's start angle (delta = atan(L kappa)) at the
rate ``steer_rate`` of :class:`CuspSteering` (the tractor's ``max_steer_rate`` times the margin
the turns are sized with, :class:`~tractor_path_planner.turns.TurnLimits`)::

    dwell = |atan(L kappa_after) - atan(L kappa_before)| / steer_rate

During the dwell the reference's steering angle moves linearly from the one to the other (its
curvature is tan(delta)/L). In reverse the reference's speed, velocity and acceleration are
signed (v < 0: the point moves along -(cos yaw, sin yaw)); its yaw is the tractor's heading
and its curvature the steering curvature, so yaw' = v kappa in both directions.

:class:`TimedPath` answers like :class:`~tractor_path_planner.trajectory.Trajectory`
(``reference_at``, ``geometric_path``, ``duration``, ``length``), so the planner publishes it
exactly as it publishes the paper's reference.
"""

from __future__ import annotations

import bisect
import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from tractor_common.errors import ScenarioError
from tractor_common.scenario import Scenario
from tractor_path_planner.segments import Segment
from tractor_path_planner.trajectory import TrajectoryPoint

JOIN_TOLERANCE = 1e-6  # [m], [rad] a segment must start where the previous one ends
SWATH_SAG = 1e-4  # [m] the planned path's chords of a curved swath stay this close to it (chord c: c^2 kappa / 8)


@dataclass(frozen=True)
class Phase:
    """A stretch of constant acceleration: from ``s0`` at ``t0`` with speed ``v0``."""

    t0: float  # [s]
    s0: float  # [m]
    v0: float  # [m/s]
    a: float  # [m/s^2]
    duration: float  # [s]

    def at(self, t: float) -> tuple[float, float, float]:
        tau = t - self.t0
        tau = 0.0 if 0.0 > tau else tau  # min(max(tau, 0), duration), without the builtins' calls
        tau = self.duration if self.duration < tau else tau
        return self.s0 + self.v0 * tau + 0.5 * self.a * tau * tau, self.v0 + self.a * tau, self.a


@dataclass(frozen=True)
class CuspSteering:
    """What sizes the dwell at a cusp (module docstring)."""

    wheelbase: float  # [m] L
    steer_rate: float  # [rad/s] the steering rate the dwell allows

    def dwell(self, kappa_before: float, kappa_after: float) -> float:
        """[s] the steering's travel from atan(L kappa_before) to atan(L kappa_after)."""
        return abs(self.angle(kappa_after) - self.angle(kappa_before)) / self.steer_rate

    def angle(self, kappa: float) -> float:
        return math.atan(self.wheelbase * kappa)


@dataclass(frozen=True)
class Cusp:
    """A change of direction: the reference arrives at rest at ``t_arrive`` and leaves at
    ``t_leave``; the steering turns from ``kappa_before`` to ``kappa_after`` in between."""

    t_arrive: float  # [s]
    t_leave: float  # [s]
    s: float  # [m] arc length of the cusp
    x: float  # [m]
    y: float  # [m]
    yaw: float  # [rad] the tractor's heading
    kappa_before: float  # [1/m] steering curvature at the end of the segment before
    kappa_after: float  # [1/m] and at the start of the next
    direction_after: int  # +1 / -1: the direction driven from the cusp
    segment: int  # index of the segment that starts at the cusp


def speed_phases(lengths: Sequence[float], limits: Sequence[float], a_max: float,
                 stops: Sequence[float | None] | None = None, v_start: float = 0.0,
                 v_end: float = 0.0) -> list[Phase]:
    """The time-optimal profile over runs of ``lengths`` [m] with speed ``limits`` [m/s], from
    rest to rest (or from ``v_start`` to ``v_end`` [m/s], as far as ``a_max`` allows: a piece
    of a longer path), accelerations within ``a_max`` [m/s^2]. ``stops[k]`` (if given and not
    None) makes the joint after run k a stop: at rest, for that dwell [s]."""
    n = len(lengths)
    joint = [v_start] + [min(limits[k], limits[k + 1]) for k in range(n - 1)] + [v_end]
    if stops is not None:
        for k, dwell in enumerate(stops):
            if dwell is not None:
                joint[k + 1] = 0.0
    for k in range(n):  # forward: what the acceleration allows from the start
        joint[k + 1] = min(joint[k + 1], math.sqrt(joint[k] ** 2 + 2.0 * a_max * lengths[k]))
    for k in range(n - 1, -1, -1):  # backward: what braking allows towards the end
        joint[k] = min(joint[k], math.sqrt(joint[k + 1] ** 2 + 2.0 * a_max * lengths[k]))
    phases: list[Phase] = []
    t = s = 0.0
    for k in range(n):
        v_in, v_out, length = joint[k], joint[k + 1], lengths[k]
        # The peak where accelerating from v_in and braking to v_out meet, capped by the limit.
        peak = min(limits[k], math.sqrt(max(a_max * length + 0.5 * (v_in**2 + v_out**2), 0.0)))
        up = max(peak**2 - v_in**2, 0.0) / (2.0 * a_max)
        down = max(peak**2 - v_out**2, 0.0) / (2.0 * a_max)
        cruise = max(length - up - down, 0.0)
        for distance, v0, v1 in ((up, v_in, peak), (cruise, peak, peak), (down, peak, v_out)):
            if distance <= 1e-12:
                continue
            duration = 2.0 * distance / (v0 + v1)  # constant acceleration
            phases.append(Phase(t, s, v0, (v1 - v0) / duration, duration))
            t += duration
            s += distance
        dwell = stops[k] if stops is not None and k < len(stops) else None
        if dwell is not None and dwell > 0.0:
            phases.append(Phase(t, s, 0.0, 0.0, dwell))
            t += dwell
    return phases


def cusps_of(segments: Sequence[Segment]) -> list[int]:
    """Indices of the segments that start at a cusp (the direction changes there)."""
    return [k for k in range(1, len(segments)) if segments[k].direction != segments[k - 1].direction]


def speed_runs(segments: Sequence[Segment], cusp_steering: CuspSteering | None
               ) -> tuple[list[float], list[float], list[float | None] | None]:
    """(lengths, limits, stops) of :func:`speed_phases` for ``segments``: consecutive segments
    of one speed limit form a run; a cusp splits them and is a stop for its dwell (stops is
    None on a path without cusps)."""
    cusp_at = cusps_of(segments)
    runs: list[tuple[float, float]] = []
    stops: list[float | None] = []  # per joint between runs: the dwell of a cusp, None if none
    for k, segment in enumerate(segments):
        if runs and k in cusp_at:
            if cusp_steering is None:
                raise ValueError(f"speed_runs: segment {k} starts at a cusp; the dwell needs the cusp steering")
            stops.append(cusp_steering.dwell(segments[k - 1].k1, segment.k0))
            runs.append((segment.length, segment.speed))
        elif runs and runs[-1][1] == segment.speed:
            runs[-1] = (runs[-1][0] + segment.length, segment.speed)
        else:
            if runs:
                stops.append(None)
            runs.append((segment.length, segment.speed))
    return [r[0] for r in runs], [r[1] for r in runs], (stops if cusp_at else None)


def drive_time(segments: Sequence[Segment], a_max: float, cusp_steering: CuspSteering | None,
               v_start: float, v_end: float) -> float:
    """[s] how long :class:`TimedPath`'s profile takes over ``segments`` entered at ``v_start``
    and left at ``v_end`` [m/s] (a piece of a longer path: a headland turn between two swaths),
    the cusps' stops and dwells included."""
    lengths, limits, stops = speed_runs(segments, cusp_steering)
    last = speed_phases(lengths, limits, a_max, stops, v_start, v_end)[-1]
    return last.t0 + last.duration


class TimedPath:
    """Segments joined end to start, driven with the speed profile of :func:`speed_phases`."""

    corners: tuple = ()  # no blended corners: the planner reports none

    def __init__(self, segments: Sequence[Segment], a_max: float, where: str = "<timed path>",
                 cusp_steering: CuspSteering | None = None, v_start: float = 0.0) -> None:
        if not segments:
            raise ScenarioError(f"{where}: 'segments': expected at least one segment")
        if not (math.isfinite(a_max) and a_max > 0.0):
            raise ScenarioError(f"{where}: 'a_max': expected a number > 0, got {a_max!r}")
        for k, (before, after) in enumerate(zip(segments, segments[1:]), start=1):
            x, y, yaw = before.end()
            gap = math.hypot(after.x - x, after.y - y)
            turn = abs(math.remainder(after.yaw - yaw, math.tau))
            if gap > JOIN_TOLERANCE or turn > JOIN_TOLERANCE:
                raise ScenarioError(
                    f"{where}: 'segments[{k}]': starts {gap:.3g} m and {turn:.3g} rad away from where segment "
                    f"{k - 1} ends; segments must join"
                )
        self.segments = tuple(segments)
        self.starts = [0.0]
        for segment in self.segments:
            self.starts.append(self.starts[-1] + segment.length)
        cusp_at = cusps_of(self.segments)
        if cusp_at and cusp_steering is None:
            raise ScenarioError(f"{where}: 'cusp_steering': expected {{wheelbase: m, steer_rate: rad/s}} for a path "
                                f"that changes direction (segment {cusp_at[0]})")
        self.cusp_steering = cusp_steering
        self.reverses = any(segment.direction < 0 for segment in self.segments)  # signed references
        lengths, limits, stops = speed_runs(self.segments, cusp_steering)
        # A flying start (a line acquisition) within the first run's limit, and stoppable before its end.
        if not 0.0 <= v_start <= limits[0] or v_start * v_start > 2.0 * a_max * lengths[0]:
            raise ScenarioError(f"{where}: 'start.speed': {v_start:g} m/s cannot start this path (at most its first "
                                f"segment's speed {limits[0]:g} m/s, and a_max must stop it within {lengths[0]:g} m)")
        self.phases = speed_phases(lengths, limits, a_max, stops, v_start)
        self._phase_starts = [p.t0 for p in self.phases]
        # The reference is asked for at every tick, mostly on the phase and segment of the
        # last tick: those are tried before the bisection (the same index either way).
        self._last_phase = 0
        self._last_segment = 0
        self.cusps = tuple(self._cusp(k) for k in cusp_at)
        self._cusp_arrivals = [c.t_arrive for c in self.cusps]

    @property
    def length(self) -> float:
        return self.starts[-1]

    @functools.cached_property
    def duration(self) -> float:
        last = self.phases[-1]
        return last.t0 + last.duration

    def distance_at(self, t: float) -> tuple[float, float, float]:
        """(s, s', s'') at time ``t`` [m, m/s, m/s^2]: the start (at its speed) before 0, the end after."""
        if t <= 0.0:
            return 0.0, self.phases[0].v0, 0.0
        if t >= self.duration:
            return self.length, 0.0, 0.0
        k, starts = self._last_phase, self._phase_starts
        if not (starts[k] <= t and (k + 1 == len(starts) or t < starts[k + 1])):
            k = self._last_phase = max(bisect.bisect_right(starts, t) - 1, 0)
        return self.phases[k].at(t)

    def time_at(self, s: float) -> float:
        """The first time [s] the reference reaches arc length ``s`` [m] (a cusp: its arrival)."""
        if s <= 0.0:
            return 0.0
        for p in self.phases:
            if p.v0 == 0.0 and p.a == 0.0:  # a dwell at a cusp: reached at its start
                continue
            if p.s0 + p.v0 * p.duration + 0.5 * p.a * p.duration * p.duration < s - 1e-12:
                continue
            if p.a == 0.0:
                tau = (s - p.s0) / p.v0
            else:  # s0 + v0 tau + a tau^2 / 2 = s, the root in [0, duration]
                tau = (-p.v0 + math.sqrt(max(p.v0 * p.v0 + 2.0 * p.a * (s - p.s0), 0.0))) / p.a
            return p.t0 + min(max(tau, 0.0), p.duration)
        return self.duration

    def segment_at(self, s: float) -> int:
        """Index of the segment that holds arc length ``s`` (at a joint: the one that starts there)."""
        k, starts = self._last_segment, self.starts
        if starts[k] <= s < starts[k + 1]:
            return k
        k = self._last_segment = min(max(bisect.bisect_right(starts, s) - 1, 0), len(self.segments) - 1)
        return k

    def _cusp(self, k: int) -> Cusp:
        """The cusp where segment ``k`` starts: it arrives where the phases reach its arc length
        and leaves after the dwell (a phase at rest) that follows, if any."""
        s = self.starts[k]
        before, after = self.segments[k - 1], self.segments[k]
        first = next(p for p in self.phases if p.s0 >= s - 1e-9)
        leave = first.t0 + first.duration if first.v0 == 0.0 and first.a == 0.0 else first.t0
        return Cusp(first.t0, leave, s, after.x, after.y, after.yaw, before.k1, after.k0, after.direction, k)

    def cusp_at(self, t: float) -> Cusp | None:
        """The cusp whose stop holds ``t`` (arrival to leaving, both included), else None."""
        k = bisect.bisect_right(self._cusp_arrivals, t) - 1
        if k >= 0 and t <= self.cusps[k].t_leave:
            return self.cusps[k]
        return None

    def _place(self, t: float, s: float) -> tuple[int, float]:
        """(segment index, arc length into it) of the reference at ``t``, ``s``: at a cusp the
        segment that starts there."""
        cusp = self.cusp_at(t) if self.cusps else None
        if cusp is not None:
            return cusp.segment, 0.0
        k = self.segment_at(s)
        return k, s - self.starts[k]

    def direction_at(self, t: float) -> int:
        """+1 / -1: the direction of the segment the reference is on at ``t``; from a cusp's
        arrival on, the direction driven after it."""
        return self.segments[self._place(t, self.distance_at(t)[0])[0]].direction

    def reference_at(self, t: float) -> TrajectoryPoint:
        s, v, a = self.distance_at(t)
        if self.reverses:
            return self._signed_reference(t, s, v, a)
        k = self.segment_at(s)
        segment = self.segments[k]
        local = s - self.starts[k]
        x, y = segment.point(local)
        yaw = segment.yaw + segment.k0 * local + 0.5 * segment.sharpness * local * local
        kappa = segment.k0 + segment.sharpness * local
        c, sn = math.cos(yaw), math.sin(yaw)
        # acceleration: tangential a, normal kappa v^2
        return TrajectoryPoint(
            t, x, y, math.atan2(sn, c), v, kappa, c * v, sn * v,
            c * a - sn * kappa * v * v, sn * a + c * kappa * v * v, s,
        )

    def _signed_reference(self, t: float, s: float, v: float, a: float) -> TrajectoryPoint:
        """The reference on a path with cusps: v and a signed by the direction (v < 0 in
        reverse), yaw the heading, kappa the steering curvature (ramped during a dwell)."""
        k, local = self._place(t, s)
        segment = self.segments[k]
        x, y = segment.point(local)
        yaw = float(segment.heading(local))
        kappa = segment.k0 + segment.sharpness * local
        cusp = self.cusp_at(t)
        if cusp is not None and cusp.t_leave > cusp.t_arrive:
            assert self.cusp_steering is not None
            share = (t - cusp.t_arrive) / (cusp.t_leave - cusp.t_arrive)
            start, end = self.cusp_steering.angle(cusp.kappa_before), self.cusp_steering.angle(cusp.kappa_after)
            kappa = math.tan(start + share * (end - start)) / self.cusp_steering.wheelbase
        v, a = segment.direction * v, segment.direction * a
        c, sn = math.cos(yaw), math.sin(yaw)
        # (x', y') = v (cos yaw, sin yaw), yaw' = v kappa: x'' = a cos yaw - v^2 kappa sin yaw
        return TrajectoryPoint(
            t, x, y, math.atan2(sn, c), v, kappa, c * v, sn * v,
            c * a - sn * kappa * v * v, sn * a + c * kappa * v * v, s,
        )

    def geometric_path(self, spacing: float = 0.5, blend_spacing: float = 0.02) -> np.ndarray:
        """(N, 3) rows of x, y, yaw: lines every ``spacing``, curved segments every
        ``blend_spacing`` [m] (each joint once)."""
        if spacing <= 0.0 or blend_spacing <= 0.0:
            raise ValueError("geometric_path: spacing and blend_spacing must be > 0 m")
        pieces = []
        for k, segment in enumerate(self.segments):
            straight = segment.k0 == 0.0 and segment.k1 == 0.0
            step = spacing if straight else blend_spacing
            if segment.kind == "swath" and not straight:  # a curved swath: chords within SWATH_SAG of the curve
                step = max(blend_spacing, min(spacing, math.sqrt(8.0 * SWATH_SAG / max(abs(segment.k0), abs(segment.k1)))))
            rows = segment.sample(step)
            pieces.append(rows if k == 0 else rows[1:])
        return np.concatenate(pieces)

    def spans(self) -> list[tuple[str, int, float, float]]:
        """(kind, index, s start, s end) of each run of segments of one kind and index."""
        out: list[tuple[str, int, float, float]] = []
        for segment, s0, s1 in zip(self.segments, self.starts, self.starts[1:]):
            if out and out[-1][0] == segment.kind and out[-1][1] == segment.index:
                out[-1] = (segment.kind, segment.index, out[-1][2], s1)
            else:
                out.append((segment.kind, segment.index, s0, s1))
        return out


def timed_path(scenario: Scenario) -> TimedPath:
    """The timed path of a planned scenario's segments (``tractor-sil plan``)."""
    segments = [Segment(*row) for row in scenario.segments]
    steering = None if scenario.cusp_steering is None else CuspSteering(*scenario.cusp_steering)
    return TimedPath(segments, scenario.a_max, scenario.source, steering, scenario.start_speed)


def plan_structure(path: TimedPath, field: dict | None) -> dict:
    """What the planner adds to the bag's identity for a planned field: each span's kind,
    index and arc length [m], and the implement and origin of the field; with cusps, each
    cusp's [t_arrive s, t_leave s, s m, direction after, kappa before 1/m, kappa after 1/m]."""
    field = field or {}
    structure = {
        "spans": [[kind, index, round(s0, 6), round(s1, 6)] for kind, index, s0, s1 in path.spans()],
        "implement_width": field.get("implement_width"),
        "overlap": field.get("overlap"),
        "headland_width": field.get("headland_width"),
        "origin": field.get("origin"),
    }
    if path.cusps:  # only a plan that reverses: forward plans keep their identity
        structure["cusps"] = [[round(c.t_arrive, 6), round(c.t_leave, 6), round(c.s, 6), c.direction_after,
                               round(c.kappa_before, 9), round(c.kappa_after, 9)] for c in path.cusps]
    return structure
