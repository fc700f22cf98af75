"""Nearest-point queries on the planned path (a dense polyline), for path-following baselines."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from tractor_common.angles import wrap_angle


def distinct_points(points: Sequence[tuple[float, float]]) -> list[tuple[float, float]]:
    """The points without repeats (consecutive points closer than 1 nm)."""
    cleaned: list[tuple[float, float]] = []
    for x, y in points:
        if not cleaned or math.hypot(x - cleaned[-1][0], y - cleaned[-1][1]) > 1e-9:
            cleaned.append((float(x), float(y)))
    return cleaned


class PolylinePath:
    """A polyline with arc length, nearest-point search and look-ahead points.

    The search is windowed around the last match (the tractor moves forward along the path),
    with a full search the first time, so a query costs microseconds on a long path.
    """

    def __init__(self, points: Sequence[tuple[float, float]], window: int = 60) -> None:
        cleaned = distinct_points(points)
        if len(cleaned) < 2:
            raise ValueError("planned path: expected at least 2 distinct points")
        self.points = cleaned
        self.stations = [0.0]
        for (ax, ay), (bx, by) in zip(cleaned, cleaned[1:]):
            self.stations.append(self.stations[-1] + math.hypot(bx - ax, by - ay))
        self.window = window
        self._last: int | None = None
        start = np.array(cleaned[:-1], dtype=np.float64)
        delta = np.diff(np.array(cleaned, dtype=np.float64), axis=0)
        self._segments = (start[:, 0], start[:, 1], delta[:, 0], delta[:, 1], (delta * delta).sum(axis=1))

    @property
    def length(self) -> float:
        return self.stations[-1]

    def nearest(self, x: float, y: float) -> tuple[float, float, float, float]:
        """(station s [m], signed lateral error [m], left positive, path yaw [rad], segment index)."""
        segments = len(self.points) - 1
        if self._last is None:
            lo, hi = 0, segments
        else:
            lo, hi = max(0, self._last - self.window), min(segments, self._last + self.window)
        # Every candidate segment's closest point at once (numpy: the same IEEE operations, so
        # the same answer as a loop over the segments, at a tenth of its cost per control step).
        ax, ay, dx, dy, length2 = (a[lo:hi] for a in self._segments)
        u = np.clip(((x - ax) * dx + (y - ay) * dy) / length2, 0.0, 1.0)
        ex, ey = x - (ax + u * dx), y - (ay + u * dy)
        offset = int(np.argmin(ex * ex + ey * ey))  # the first of equal distances
        best_index, best_u = lo + offset, float(u[offset])
        self._last = best_index
        (ax0, ay0), (bx0, by0) = self.points[best_index], self.points[best_index + 1]
        yaw = math.atan2(by0 - ay0, bx0 - ax0)
        lateral = -math.sin(yaw) * (x - ax0) + math.cos(yaw) * (y - ay0)
        station = self.stations[best_index] + best_u * (self.stations[best_index + 1] - self.stations[best_index])
        return station, lateral, yaw, best_index

    def point_at(self, station: float) -> tuple[float, float, float]:
        """(x, y, yaw) at arc length ``station`` (clamped to the path)."""
        station = min(max(station, 0.0), self.length)
        index = self._last or 0
        while index > 0 and self.stations[index] > station:
            index -= 1
        while index < len(self.points) - 2 and self.stations[index + 1] < station:
            index += 1
        (ax, ay), (bx, by) = self.points[index], self.points[index + 1]
        span = self.stations[index + 1] - self.stations[index]
        u = (station - self.stations[index]) / span if span > 0 else 0.0
        return ax + u * (bx - ax), ay + u * (by - ay), math.atan2(by - ay, bx - ax)

    def curvature_at(self, station: float, half_span: float = 0.5) -> float:
        """Signed curvature [1/m] from the change of yaw over +- ``half_span`` of arc."""
        _, _, yaw_before = self.point_at(station - half_span)
        _, _, yaw_after = self.point_at(station + half_span)
        span = min(station + half_span, self.length) - max(station - half_span, 0.0)
        return wrap_angle(yaw_after - yaw_before) / span if span > 0 else 0.0


CUSP_COSINE = -0.5  # consecutive pieces turning by more than 120 deg: a cusp, not a corner


def split_at_cusps(points: Sequence[tuple[float, float]]) -> list[list[tuple[float, float]]]:
    """The polyline cut where it folds back on itself (a cusp: the direction of travel
    reverses there), each piece ending at the cusp and the next starting from it. A path
    without cusps comes back as one piece. Planned paths turn by a few degrees between
    samples; a cusp turns by 180 deg."""
    cleaned = distinct_points(points)
    pieces, current = [], cleaned[:2]
    for k in range(2, len(cleaned)):
        (ax, ay), (bx, by), (cx, cy) = cleaned[k - 2], cleaned[k - 1], cleaned[k]
        ux, uy, wx, wy = bx - ax, by - ay, cx - bx, cy - by
        if ux * wx + uy * wy < CUSP_COSINE * math.hypot(ux, uy) * math.hypot(wx, wy):
            pieces.append(current)
            current = [(bx, by)]
        current.append((cx, cy))
    pieces.append(current)
    return pieces if len(pieces) > 1 else [list(points)]
