"""A general timed path: segments (lines, arcs, clothoids) and a speed profile over arc length.

The paper's trapezoid and blends (eqs. 15-21, :mod:`tractor_path_planner.trajectory`) are one
way to build a timed reference; a field plan is another. This one gives each segment a speed
limit (working speed on swaths, turn speed in turns) and limits the acceleration to ``a_max``:
consecutive segments of the same limit form a *run*; the speed at the joints between runs is
the lower of the two limits, cut by what ``a_max`` allows from the path's start (at rest) and
towards its end (at rest) -- the forward/backward pass of a time-optimal profile -- and within
a run the speed accelerates, cruises and decelerates at ``a_max``. Every phase has constant
acceleration, so ``s(t)`` is exact.

:class:`TimedPath` answers like :class:`~tractor_path_planner.trajectory.Trajectory`
(``reference_at``, ``geometric_path``, ``duration``, ``length``), so the planner publishes it
exactly as it publishes the paper's reference.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from tractor_common.errors import ScenarioError
from tractor_common.scenario import Scenario
from tractor_path_planner.segments import Segment
from tractor_path_planner.trajectory import TrajectoryPoint

JOIN_TOLERANCE = 1e-6  # [m], [rad] a segment must start where the previous one ends


@dataclass(frozen=True)
class Phase:
    """A stretch of constant acceleration: from ``s0`` at ``t0`` with speed ``v0``."""

    t0: float  # [s]
    s0: float  # [m]
    v0: float  # [m/s]
    a: float  # [m/s^2]
    duration: float  # [s]

    def at(self, t: float) -> tuple[float, float, float]:
        tau = min(max(t - self.t0, 0.0), self.duration)
        return self.s0 + self.v0 * tau + 0.5 * self.a * tau * tau, self.v0 + self.a * tau, self.a


def speed_phases(lengths: Sequence[float], limits: Sequence[float], a_max: float) -> list[Phase]:
    """The time-optimal profile over runs of ``lengths`` [m] with speed ``limits`` [m/s], from
    rest to rest, accelerations within ``a_max`` [m/s^2]."""
    n = len(lengths)
    joint = [0.0] + [min(limits[k], limits[k + 1]) for k in range(n - 1)] + [0.0]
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
    return phases


class TimedPath:
    """Segments joined end to start, driven with the speed profile of :func:`speed_phases`."""

    corners: tuple = ()  # no blended corners: the planner reports none

    def __init__(self, segments: Sequence[Segment], a_max: float, where: str = "<timed path>") -> None:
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
        runs: list[tuple[float, float]] = []
        for segment in self.segments:
            if runs and runs[-1][1] == segment.speed:
                runs[-1] = (runs[-1][0] + segment.length, segment.speed)
            else:
                runs.append((segment.length, segment.speed))
        self.phases = speed_phases([r[0] for r in runs], [r[1] for r in runs], a_max)
        self._phase_starts = [p.t0 for p in self.phases]
        # The reference is asked for at every tick, mostly on the phase and segment of the
        # last tick: those are tried before the bisection (the same index either way).
        self._last_phase = 0
        self._last_segment = 0

    @property
    def length(self) -> float:
        return self.starts[-1]

    @property
    def duration(self) -> float:
        last = self.phases[-1]
        return last.t0 + last.duration

    def distance_at(self, t: float) -> tuple[float, float, float]:
        """(s, s', s'') at time ``t`` [m, m/s, m/s^2]: the start before 0, the end after."""
        if t <= 0.0:
            return 0.0, 0.0, 0.0
        if t >= self.duration:
            return self.length, 0.0, 0.0
        k, starts = self._last_phase, self._phase_starts
        if not (starts[k] <= t and (k + 1 == len(starts) or t < starts[k + 1])):
            k = self._last_phase = max(bisect.bisect_right(starts, t) - 1, 0)
        return self.phases[k].at(t)

    def segment_at(self, s: float) -> int:
        """Index of the segment that holds arc length ``s``."""
        k, starts = self._last_segment, self.starts
        if starts[k] <= s < starts[k + 1]:
            return k
        k = self._last_segment = min(max(bisect.bisect_right(starts, s) - 1, 0), len(self.segments) - 1)
        return k

    def reference_at(self, t: float) -> TrajectoryPoint:
        s, v, a = self.distance_at(t)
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

    def geometric_path(self, spacing: float = 0.5, blend_spacing: float = 0.02) -> np.ndarray:
        """(N, 3) rows of x, y, yaw: lines every ``spacing``, curved segments every
        ``blend_spacing`` [m] (each joint once)."""
        if spacing <= 0.0 or blend_spacing <= 0.0:
            raise ValueError("geometric_path: spacing and blend_spacing must be > 0 m")
        pieces = []
        for k, segment in enumerate(self.segments):
            straight = segment.k0 == 0.0 and segment.k1 == 0.0
            rows = segment.sample(spacing if straight else blend_spacing)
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
    return TimedPath(segments, scenario.a_max, scenario.source)


def plan_structure(path: TimedPath, field: dict | None) -> dict:
    """What the planner adds to the bag's identity for a planned field: each span's kind,
    index and arc length [m], and the implement and origin of the field."""
    field = field or {}
    return {
        "spans": [[kind, index, round(s0, 6), round(s1, 6)] for kind, index, s0, s1 in path.spans()],
        "implement_width": field.get("implement_width"),
        "overlap": field.get("overlap"),
        "headland_width": field.get("headland_width"),
        "origin": field.get("origin"),
    }
