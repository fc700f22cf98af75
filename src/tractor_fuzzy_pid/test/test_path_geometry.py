"""The path-following baselines' nearest-point search on the planned path."""

import math
import random

import pytest

from tractor_fuzzy_pid.path_geometry import PolylinePath


def nearest_by_loop(path, x, y, last):
    """The search written as a loop over the window's segments: the oracle."""
    segments = len(path.points) - 1
    candidates = range(segments) if last is None else range(max(0, last - path.window), min(segments, last + path.window))
    best, best_index, best_u = math.inf, 0, 0.0
    for index in candidates:
        (ax, ay), (bx, by) = path.points[index], path.points[index + 1]
        dx, dy = bx - ax, by - ay
        u = min(max(((x - ax) * dx + (y - ay) * dy) / (dx * dx + dy * dy), 0.0), 1.0)
        d2 = (x - (ax + u * dx)) ** 2 + (y - (ay + u * dy)) ** 2
        if d2 < best:
            best, best_index, best_u = d2, index, u
    (ax, ay), (bx, by) = path.points[best_index], path.points[best_index + 1]
    yaw = math.atan2(by - ay, bx - ax)
    lateral = -math.sin(yaw) * (x - ax) + math.cos(yaw) * (y - ay)
    station = path.stations[best_index] + best_u * (path.stations[best_index + 1] - path.stations[best_index])
    return station, lateral, yaw, best_index


def test_nearest_is_the_loop_over_the_window_exactly():
    rng = random.Random(2)
    # An N with dense blends, as the planner samples it: straights every 0.5 m, corners every 0.02 m.
    points = [(0.0, 0.5 * k) for k in range(200)] + [(0.02 * k, 100.0 - 0.02 * k * 100 / 180) for k in range(9000)]
    path = PolylinePath(points)
    last = None
    for k in range(3000):  # a tractor moving along the path, with noise, and some jumps
        s = 0.05 * k if k % 500 else rng.uniform(0, 250)
        x, y, _ = path.point_at(s)
        x, y = x + rng.gauss(0, 0.3), y + rng.gauss(0, 0.3)
        expected = nearest_by_loop(path, x, y, last)
        got = path.nearest(x, y)
        assert got == expected
        last = got[3]


def test_a_path_needs_two_distinct_points():
    with pytest.raises(ValueError, match="at least 2 distinct points"):
        PolylinePath([(1.0, 1.0), (1.0, 1.0)])
