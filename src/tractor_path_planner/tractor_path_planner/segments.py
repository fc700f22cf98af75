"""Path segments whose curvature varies linearly with arc length: lines, arcs and clothoids.

One form serves all three: a segment starts at pose (x, y, yaw) and its curvature goes from
``k0`` to ``k1`` over its ``length`` (a line: k0 = k1 = 0; an arc: k0 = k1; a clothoid:
k0 != k1). Its heading is ``theta(s) = yaw + k0 s + c s^2 / 2`` with ``c = (k1 - k0) / length``
and its position the integral of ``(cos theta, sin theta)``: closed form for lines and arcs,
Fresnel integrals for clothoids (``scipy.special.fresnel``), after completing the square::

    theta(s) = theta_v + (c / 2) (s + k0 / c)^2,   theta_v = yaw - k0^2 / (2 c)
    x + i y  = x0 + i y0 + sqrt(pi / |c|) e^(i theta_v) [dC + i sign(c) dS]

where ``dC, dS`` are the Fresnel integrals between ``t = sqrt(|c| / pi) (s + k0 / c)`` at 0 and s.

**Reverse.** A segment of ``direction = -1`` is driven backwards: ``yaw`` is still the tractor's
heading, ``k0``/``k1`` still its steering curvature tan(delta)/L and ``s`` the arc length
travelled, but the tractor moves along ``-(cos yaw, sin yaw)`` and turns by ``dyaw/ds = -kappa``
(yaw' = v kappa with v < 0). The curve it traces is the forward segment from the same point
with heading ``yaw + pi`` and curvatures ``-k0, -k1`` (:attr:`Segment.travelled`): one code path
for the geometry; the heading is that curve's tangent turned back by pi.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

SEGMENT_KINDS = ("swath", "turn", "headland", "transition")
STRAIGHT_EPS = 1e-12  # [1/m] curvature below which a segment is straight
CLOTHOID_EPS = 1e-9  # [1/m^2] curvature rate below which a segment is an arc


@dataclass(frozen=True)
class Segment:
    """One piece of a planned path (see the module docstring).

    ``yaw`` is always the tractor's heading, ``k0``/``k1`` always the steering curvature
    tan(delta)/L (delta = atan(L kappa) is the feed-forward steering angle in either direction),
    ``s`` the arc length travelled (always increasing). ``direction`` is +1 (forward) or -1
    (reverse: the tractor moves along -(cos yaw, sin yaw))."""

    kind: str  # one of SEGMENT_KINDS
    index: int  # the swath's or turn's number in the plan
    x: float  # [m] start, odom frame
    y: float  # [m]
    yaw: float  # [rad] start heading
    length: float  # [m]
    k0: float  # [1/m] curvature at the start (positive: left, REP-103)
    k1: float  # [1/m] curvature at the end
    speed: float  # [m/s] the speed limit on this segment
    direction: int = 1  # +1 forward, -1 reverse

    @functools.cached_property
    def travelled(self) -> Segment:
        """The forward segment that traces this one's curve (itself when forward)."""
        if self.direction > 0:
            return self
        return replace(self, yaw=self.yaw + math.pi, k0=-self.k0, k1=-self.k1, direction=1)

    @functools.cached_property
    def sharpness(self) -> float:
        """dkappa/ds [1/m^2] (kept: the reference asks for it at every tick)."""
        return (self.k1 - self.k0) / self.length if self.length > 0.0 else 0.0

    def curvature(self, s: np.ndarray | float) -> np.ndarray | float:
        return self.k0 + self.sharpness * s

    def heading(self, s: np.ndarray | float) -> np.ndarray | float:
        """The tractor's heading at arc length ``s`` [rad] (reverse: dyaw/ds = -kappa)."""
        if self.direction < 0:
            return self.yaw - (self.k0 * s + 0.5 * self.sharpness * s * s)
        return self.yaw + self.k0 * s + 0.5 * self.sharpness * s * s

    def position(self, s: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """(x, y) at arc length ``s`` from the segment's start [m] (arrays or floats)."""
        if self.direction < 0:
            return self.travelled.position(s)
        s = np.asarray(s, dtype=np.float64)
        c = self.sharpness
        if abs(c) < CLOTHOID_EPS:
            k = 0.5 * (self.k0 + self.k1)
            if abs(k) < STRAIGHT_EPS:
                return self.x + s * math.cos(self.yaw), self.y + s * math.sin(self.yaw)
            theta = self.yaw + k * s
            return (self.x + (np.sin(theta) - math.sin(self.yaw)) / k,
                    self.y - (np.cos(theta) - math.cos(self.yaw)) / k)
        from scipy.special import fresnel  # only clothoids need it: the paper's scenarios run without scipy

        scale = math.sqrt(math.pi / abs(c))
        shift = self.k0 / c
        theta_v = self.yaw - self.k0 * self.k0 / (2.0 * c)
        s_start, c_start = fresnel((0.0 + shift) / scale)
        s_end, c_end = fresnel((s + shift) / scale)
        d_c = c_end - c_start
        d_s = math.copysign(1.0, c) * (s_end - s_start)
        cos_v, sin_v = math.cos(theta_v), math.sin(theta_v)
        return self.x + scale * (cos_v * d_c - sin_v * d_s), self.y + scale * (sin_v * d_c + cos_v * d_s)

    def point(self, s: float) -> tuple[float, float]:
        """(x, y) at one arc length ``s`` [m] as floats (the reference's every tick)."""
        if self.direction < 0:
            return self.travelled.point(s)
        k = 0.5 * (self.k0 + self.k1)
        cos_yaw, sin_yaw = self._start_direction
        if self.k0 == self.k1 == 0.0:
            return self.x + s * cos_yaw, self.y + s * sin_yaw
        if abs(self.k1 - self.k0) < CLOTHOID_EPS * self.length and abs(k) >= STRAIGHT_EPS:
            theta = self.yaw + k * s
            return self.x + (math.sin(theta) - sin_yaw) / k, self.y - (math.cos(theta) - cos_yaw) / k
        # a clothoid: position()'s arithmetic on one float, with the segment's constants kept
        scale, shift, cos_v, sin_v, s_start, c_start, sign, fresnel = self._clothoid
        s_end, c_end = fresnel((s + shift) / scale)
        d_c = c_end - c_start
        d_s = sign * (s_end - s_start)
        return float(self.x + scale * (cos_v * d_c - sin_v * d_s)), float(self.y + scale * (sin_v * d_c + cos_v * d_s))

    @functools.cached_property
    def _start_direction(self) -> tuple[float, float]:
        """(cos yaw, sin yaw) of the start heading: what :meth:`point` of a line or an arc needs."""
        return math.cos(self.yaw), math.sin(self.yaw)

    @functools.cached_property
    def _clothoid(self) -> tuple:
        """What :meth:`position` computes of a clothoid before its arc length comes in."""
        from scipy.special import fresnel  # only clothoids need it: the paper's scenarios run without scipy

        c = self.sharpness
        scale = math.sqrt(math.pi / abs(c))
        shift = self.k0 / c
        theta_v = self.yaw - self.k0 * self.k0 / (2.0 * c)
        s_start, c_start = fresnel((0.0 + shift) / scale)
        return scale, shift, math.cos(theta_v), math.sin(theta_v), s_start, c_start, math.copysign(1.0, c), fresnel

    def end(self) -> tuple[float, float, float]:
        """(x, y, yaw) at the segment's end."""
        return self._end

    @functools.cached_property
    def _end(self) -> tuple[float, float, float]:
        """The end pose, once (a plan asks each segment's end where the next one starts, and again)."""
        x, y = self.position(self.length)
        return float(x), float(y), float(self.heading(self.length))

    def sample(self, spacing: float) -> np.ndarray:
        """(N, 3) rows of x, y, yaw at most ``spacing`` apart, both ends included."""
        n = max(1, math.ceil(self.length / spacing)) if math.isfinite(spacing) else 1
        s = np.linspace(0.0, self.length, n + 1)
        x, y = self.position(s)
        return np.column_stack([x, y, self.heading(s)])


def chain(kind: str, index: int, start: tuple[float, float, float], pieces: Sequence[Sequence[float]],
          speed: float, reverse_speed: float | None = None) -> list[Segment]:
    """Segments of ``kind`` joined end to start from ``start`` (x, y, yaw): each piece is
    (length, k0, k1) forward or (length, k0, k1, direction); pieces of zero length are left out.
    Forward pieces get the speed limit ``speed`` [m/s], reverse ones ``reverse_speed`` (None: ``speed``)."""
    segments = []
    pose = start
    for piece in pieces:
        length, k0, k1 = piece[:3]
        if length <= 1e-9:
            continue
        direction = int(piece[3]) if len(piece) > 3 else 1
        limit = reverse_speed if direction < 0 and reverse_speed is not None else speed
        segment = Segment(kind, index, pose[0], pose[1], pose[2], length, k0, k1, limit, direction)
        segments.append(segment)
        pose = segment.end()
    return segments


def driven_backwards(segments: Sequence[Segment]) -> list[Segment]:
    """The same curve driven forward the other way round: the segments in reverse order, each
    from its end with the heading turned by pi and the curvatures ``-k1 .. -k0`` (the curve's
    points, |kappa| and |dkappa/ds| unchanged). Forward segments only."""
    if any(s.direction < 0 for s in segments):
        raise ValueError("driven_backwards: forward segments only")
    out = []
    for segment in reversed(segments):
        x, y, yaw = segment.end()
        out.append(replace(segment, x=x, y=y, yaw=math.remainder(yaw + math.pi, math.tau),
                           k0=-segment.k1, k1=-segment.k0))
    return out
