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


def test_split_at_cusps_cuts_where_the_path_folds_back_and_nowhere_else():
    from tractor_fuzzy_pid.path_geometry import split_at_cusps

    forward = [(0.1 * k, 0.0) for k in range(50)]  # 4.9 m along +x
    back = [(4.9 - 0.1 * k, 0.01 * k * k / 10.0) for k in range(1, 30)]  # folds back, curving
    again = [(back[-1][0] + 0.1 * k, back[-1][1]) for k in range(1, 20)]
    pieces = split_at_cusps(forward + back + again)
    assert len(pieces) == 3
    assert pieces[0][-1] == forward[-1] and pieces[1][0] == forward[-1]  # each piece ends at the cusp the next starts from
    assert pieces[1][-1] == back[-1] and pieces[2][0] == back[-1]
    # A right-angle corner and a 120 deg hairpin-ish bend are no cusps; repeated points are ignored.
    corner = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (1.0, 1.0), (0.6, 1.6)]
    assert split_at_cusps(corner) == [corner]


def test_pure_pursuit_moves_to_the_next_section_when_the_reference_turns_back():
    from tractor_fuzzy_pid.baselines import PurePursuit
    from tractor_fuzzy_pid.tracking import Reference, VehicleState

    tracker = PurePursuit()
    tracker.set_path([(0.5 * k, 0.0) for k in range(21)] + [(10.0 - 0.5 * k, 0.0) for k in range(1, 11)])
    assert len(tracker.sections) == 2
    at_cusp = VehicleState(9.9, 0.0, 0.0, 0.0)
    tracker.step(at_cusp, Reference(9.9, 0.0, 0.0, 1.0), 0.02)
    assert tracker.section == 0
    tracker.step(at_cusp, Reference(10.0, 0.0, 0.0, 0.0), 0.02)  # at rest: no change
    assert tracker.section == 0
    out = tracker.step(at_cusp, Reference(9.99, 0.0, 0.0, -0.1), 0.02)  # moving off backwards
    assert tracker.section == 1 and tracker.path is tracker.sections[1]
    assert out.drive < 0.0  # the reference's signed speed drives it backwards
    # Reversing with the tractor 0.2 m left of the line (heading +x, moving -x): the goal point
    # is behind it, to its right; steering right (phi < 0) makes yaw' = v tan(phi) / L > 0, so
    # the tail swings right, back to the line.
    left = tracker.step(VehicleState(8.0, 0.2, 0.0, -1.0), Reference(8.0, 0.0, 0.0, -1.0), 0.02)
    assert left.values["steer_target"] < -0.05
    # Forwards in the same spot, on the first section (heading +x, moving +x), it steers right too:
    # the goal point is ahead and to the right.
    ahead = PurePursuit()
    ahead.set_path([(0.5 * k, 0.0) for k in range(21)])
    assert ahead.step(VehicleState(8.0, 0.2, 0.0, 1.0), Reference(8.0, 0.0, 0.0, 1.0), 0.02).values["steer_target"] < -0.05
