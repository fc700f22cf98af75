"""Nearest-point queries on the planned path (a dense polyline), for path-following baselines."""

from __future__ import annotations

import math
from collections.abc import Sequence

from tractor_common.angles import wrap_angle


class PolylinePath:
    """A polyline with arc length, nearest-point search and look-ahead points.

    The search is windowed around the last match (the tractor moves forward along the path),
    with a full search the first time, so a query costs microseconds on a long path.
    """

    def __init__(self, points: Sequence[tuple[float, float]], window: int = 60) -> None:
        cleaned: list[tuple[float, float]] = []
        for x, y in points:
            if not cleaned or math.hypot(x - cleaned[-1][0], y - cleaned[-1][1]) > 1e-9:
                cleaned.append((float(x), float(y)))
        if len(cleaned) < 2:
            raise ValueError("planned path: expected at least 2 distinct points")
        self.points = cleaned
        self.stations = [0.0]
        for (ax, ay), (bx, by) in zip(cleaned, cleaned[1:]):
            self.stations.append(self.stations[-1] + math.hypot(bx - ax, by - ay))
        self.window = window
        self._last: int | None = None

    @property
    def length(self) -> float:
        return self.stations[-1]

    def _project(self, index: int, x: float, y: float) -> tuple[float, float, float, float]:
        (ax, ay), (bx, by) = self.points[index], self.points[index + 1]
        dx, dy = bx - ax, by - ay
        length2 = dx * dx + dy * dy
        u = min(max(((x - ax) * dx + (y - ay) * dy) / length2, 0.0), 1.0)
        px, py = ax + u * dx, ay + u * dy
        return (x - px) ** 2 + (y - py) ** 2, u, px, py

    def nearest(self, x: float, y: float) -> tuple[float, float, float, float]:
        """(station s [m], signed lateral error [m], left positive, path yaw [rad], segment index)."""
        segments = len(self.points) - 1
        if self._last is None:
            candidates = range(segments)
        else:
            candidates = range(max(0, self._last - self.window), min(segments, self._last + self.window))
        best, best_index, best_u = math.inf, 0, 0.0
        for index in candidates:
            d2, u, _, _ = self._project(index, x, y)
            if d2 < best:
                best, best_index, best_u = d2, index, u
        self._last = best_index
        (ax, ay), (bx, by) = self.points[best_index], self.points[best_index + 1]
        yaw = math.atan2(by - ay, bx - ax)
        lateral = -math.sin(yaw) * (x - ax) + math.cos(yaw) * (y - ay)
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
