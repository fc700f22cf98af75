"""Clothoid segments, continuous-curvature turns and the general timed path, against their
analytic properties."""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from tractor_path_planner.segments import Segment, chain
from tractor_path_planner.timed_path import TimedPath
from tractor_path_planner.turns import TurnLimits, extent, lane_change_pieces, turn_pieces

LIMITS = TurnLimits.for_tractor(2.0, math.radians(35.0), 1.0, 1.0)


@pytest.mark.parametrize("k0, k1, length", [(0.1, 0.6, 10.0), (-0.3, 0.2, 4.0), (0.0, -0.25, 1.5), (0.2, 0.2, 5.0), (0.0, 0.0, 7.0)])
def test_segment_position_is_the_integral_of_its_heading(k0, k1, length):
    segment = Segment("turn", 0, 1.0, 2.0, 0.3, length, k0, k1, 1.0)
    x = 1.0 + quad(lambda s: math.cos(segment.heading(s)), 0.0, length, epsabs=1e-13)[0]
    y = 2.0 + quad(lambda s: math.sin(segment.heading(s)), 0.0, length, epsabs=1e-13)[0]
    end = segment.end()
    assert end[0] == pytest.approx(x, abs=1e-9) and end[1] == pytest.approx(y, abs=1e-9)
    assert end[2] == pytest.approx(0.3 + 0.5 * (k0 + k1) * length, abs=1e-12)


def test_segment_matches_pyclothoids():
    pyclothoids = pytest.importorskip("pyclothoids")
    reference = pyclothoids.Clothoid.StandardParams(1.0, 2.0, 0.3, 0.1, 0.05, 10.0)
    segment = Segment("turn", 0, 1.0, 2.0, 0.3, 10.0, 0.1, 0.6, 1.0)
    for s in (0.0, 2.5, 7.0, 10.0):
        x, y = segment.position(s)
        assert float(x) == pytest.approx(reference.X(s), abs=1e-9) and float(y) == pytest.approx(reference.Y(s), abs=1e-9)


@pytest.mark.parametrize("d", [2.95, 5.9, 7.0, 8.85, 12.0, 30.0])
@pytest.mark.parametrize("side", [1.0, -1.0])
def test_turn_lands_on_the_next_line_with_continuous_curvature_within_limits(d, side):
    pieces, kind = turn_pieces(d, LIMITS)
    pieces = [(n, side * a, side * b) for n, a, b in pieces]
    segments = chain("turn", 0, (0.0, 0.0, 0.0), pieces, 1.0)
    x, y, yaw = segments[-1].end()
    assert abs(x) < 1e-9 and abs(y - side * d) < 1e-9 and abs(math.remainder(yaw - side * math.pi, math.tau)) < 1e-9
    assert segments[0].k0 == 0.0 and segments[-1].k1 == 0.0  # straight in, straight out
    for before, after in zip(segments, segments[1:]):
        assert after.k0 == pytest.approx(before.k1, abs=1e-12)  # curvature continuous
        end = before.end()
        assert math.hypot(after.x - end[0], after.y - end[1]) < 1e-12  # position and tangent continuous
        assert after.yaw == pytest.approx(end[2], abs=1e-12)
    for segment in segments:
        assert max(abs(segment.k0), abs(segment.k1)) <= LIMITS.kappa_max * (1 + 1e-12)
        assert abs(segment.sharpness) <= LIMITS.sharpness * (1 + 1e-9)
    if d >= 4.0 / LIMITS.kappa_max:  # next line >= 2 turning diameters away: a wide U
        assert kind == "U"
    if d < 2.0 / LIMITS.kappa_max:  # nearer than a turning diameter: a bulb
        assert kind == "omega"


def test_sharpness_is_the_steering_rate_limit_at_turn_speed():
    # dkappa/ds = dphi/dt / (L v cos^2 phi), least at phi = 0: rate_margin * 1 rad/s / (2 m * 2 m/s)
    limits = TurnLimits.for_tractor(2.0, math.radians(35.0), 1.0, 2.0, rate_margin=1.0)
    assert limits.sharpness == pytest.approx(0.25)
    assert limits.kappa_max == pytest.approx(math.tan(0.8 * math.radians(35.0)) / 2.0)


def test_lane_change_ends_parallel_at_the_offset():
    for h in (3.0, -4.5, 10.0):
        segments = chain("transition", 0, (0.0, 0.0, 0.0), lane_change_pieces(h, LIMITS), 1.0)
        x, y, yaw = segments[-1].end()
        assert y == pytest.approx(h, abs=1e-9) and abs(yaw) < 1e-9 and x > 0.0
        assert extent(lane_change_pieces(h, LIMITS)) == pytest.approx(x, abs=0.06)


def test_timed_path_speed_profile_respects_limits_and_ends_at_rest():
    segments = chain("swath", 0, (0.0, 0.0, 0.0), [(40.0, 0.0, 0.0)], 2.0)
    segments += chain("turn", 0, segments[-1].end(), turn_pieces(3.0, LIMITS)[0], 1.0)
    segments += chain("swath", 1, segments[-1].end(), [(40.0, 0.0, 0.0)], 2.0)
    path = TimedPath(segments, 0.5)
    t = np.linspace(-1.0, path.duration + 1.0, 4001)
    points = [path.reference_at(float(x)) for x in t]
    s = np.array([p.distance for p in points])
    v = np.array([p.speed for p in points])
    assert s[0] == 0.0 and s[-1] == pytest.approx(path.length) and v[-1] == 0.0
    assert np.all(np.diff(s) >= -1e-12)
    assert np.all(np.abs(np.diff(v)) <= 0.5 * (t[1] - t[0]) + 1e-9)  # |a| <= a_max
    for p in points:
        k = path.segment_at(p.distance)
        assert p.speed <= path.segments[k].speed + 1e-9
    end = path.reference_at(path.duration + 5.0)
    assert (end.x, end.y) == pytest.approx(segments[-1].end()[:2])


def test_timed_path_refuses_segments_that_do_not_join():
    a = Segment("swath", 0, 0.0, 0.0, 0.0, 10.0, 0.0, 0.0, 1.0)
    b = Segment("swath", 1, 10.0, 0.5, 0.0, 10.0, 0.0, 0.0, 1.0)
    with pytest.raises(Exception, match=r"segments\[1\].*must join"):
        TimedPath([a, b], 0.5, "plan.yaml")


@pytest.mark.parametrize("k0, k1", [(0.0, 0.0), (0.2, 0.2), (-0.1, 0.3)])
def test_scalar_point_is_the_array_position(k0, k1):
    segment = Segment("turn", 0, 3.0, -1.0, 2.0, 6.0, k0, k1, 1.0)
    for s in (0.0, 1.3, 6.0):
        x, y = segment.position(s)
        assert segment.point(s) == pytest.approx((float(x), float(y)), abs=1e-12)
