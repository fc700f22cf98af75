"""Reverse segments and cusps in the timed path: the geometry of a reverse segment, the stop
and the steering's dwell at a cusp, signed speeds, and what the planner publishes."""

import math

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from tractor_common import messages as m
from tractor_common.errors import ScenarioError
from tractor_common.params import defaults
from tractor_common.scenario import scenario_from_text
from tractor_path_planner.planner_logic import PARAMETERS, PlannerConfig, PlannerLogic
from tractor_path_planner.segments import Segment, chain
from tractor_path_planner.timed_path import CuspSteering, TimedPath, timed_path

TYPES = get_typestore(Stores.ROS2_JAZZY).types
STEERING = CuspSteering(wheelbase=2.0, steer_rate=0.5)


def _forward_then_reverse(kappa_reverse: float = 0.2) -> TimedPath:
    """10 m straight ahead, then 8 m backwards on an arc of steering curvature ``kappa_reverse``."""
    segments = chain("turn", 0, (0.0, 0.0, 0.0), [(10.0, 0.0, 0.0), (8.0, kappa_reverse, kappa_reverse, -1)], 1.0)
    return TimedPath(segments, 0.5, "test", STEERING)


def _fine(path: TimedPath, dt: float = 1e-3) -> tuple[np.ndarray, list]:
    t = np.arange(0.0, path.duration + dt, dt)
    return t, [path.reference_at(float(x)) for x in t]


def test_reverse_straight_goes_back_with_the_heading_kept():
    segment = Segment("turn", 0, 1.0, 2.0, 0.5, 4.0, 0.0, 0.0, 1.0, -1)
    x, y, yaw = segment.end()
    assert (x, y) == pytest.approx((1.0 - 4.0 * math.cos(0.5), 2.0 - 4.0 * math.sin(0.5)), abs=1e-12)
    assert yaw == pytest.approx(0.5, abs=1e-15)


def test_reverse_arc_circles_the_same_centre_as_forward_steering_and_turns_the_other_way():
    # steering left (kappa > 0) the instantaneous centre is to the left in either direction
    k = 0.2
    segment = Segment("turn", 0, 0.0, 0.0, 0.0, 6.0, k, k, 1.0, -1)
    rows = segment.sample(0.1)
    assert np.hypot(rows[:, 0], rows[:, 1] - 1.0 / k) == pytest.approx(np.full(len(rows), 1.0 / k), abs=1e-9)
    assert rows[1, 0] < 0.0  # backwards
    assert rows[:, 2] == pytest.approx(-k * np.linspace(0.0, 6.0, len(rows)), abs=1e-12)  # dyaw/ds = -kappa


@pytest.mark.parametrize("k0, k1", [(0.2, 0.2), (-0.1, 0.25), (0.0, -0.3)])
def test_reverse_reference_derivatives_match_signed_speed_and_steering_curvature(k0, k1):
    """x' = v cos yaw, y' = v sin yaw with v < 0, yaw' = v kappa, and the published velocity and
    acceleration are the derivatives of the position and velocity."""
    path = TimedPath([Segment("turn", 0, 3.0, -1.0, 0.7, 9.0, k0, k1, 1.0, -1)], 0.5, "test", STEERING)
    t, points = _fine(path)
    x, y, yaw = (np.array([getattr(p, f) for p in points]) for f in ("x", "y", "yaw"))
    v, kappa = np.array([p.speed for p in points]), np.array([p.curvature for p in points])
    vx, vy = np.array([p.vx for p in points]), np.array([p.vy for p in points])
    ax, ay = np.array([p.ax for p in points]), np.array([p.ay for p in points])
    assert v.max() <= 0.0 and v.min() == pytest.approx(-1.0)
    dt = t[1] - t[0]
    mid = slice(1, -1)
    assert np.gradient(x, dt)[mid] == pytest.approx((v * np.cos(yaw))[mid], abs=2e-3)
    assert np.gradient(y, dt)[mid] == pytest.approx((v * np.sin(yaw))[mid], abs=2e-3)
    assert np.gradient(np.unwrap(yaw), dt)[mid] == pytest.approx((v * kappa)[mid], abs=2e-3)
    assert vx == pytest.approx(v * np.cos(yaw), abs=1e-12) and vy == pytest.approx(v * np.sin(yaw), abs=1e-12)
    inner = slice(5, -5)  # away from the kinks of the speed profile
    smooth = np.abs(np.gradient(np.gradient(v, dt), dt)) < 1.0
    assert np.gradient(vx, dt)[inner][smooth[inner]] == pytest.approx(ax[inner][smooth[inner]], abs=5e-3)
    assert np.gradient(vy, dt)[inner][smooth[inner]] == pytest.approx(ay[inner][smooth[inner]], abs=5e-3)


def test_cusp_stops_dwells_for_the_steering_and_drives_on_in_reverse():
    path = _forward_then_reverse(0.2)
    assert len(path.cusps) == 1
    cusp = path.cusps[0]
    dwell = math.atan(2.0 * 0.2) / 0.5  # steering from 0 to atan(L kappa) at the dwell's rate
    assert cusp.t_leave - cusp.t_arrive == pytest.approx(dwell, rel=1e-12)
    assert (cusp.s, cusp.x, cusp.y, cusp.yaw) == pytest.approx((10.0, 10.0, 0.0, 0.0), abs=1e-12)
    assert (cusp.kappa_before, cusp.kappa_after, cusp.direction_after, cusp.segment) == (0.0, 0.2, -1, 1)
    arrive = path.reference_at(cusp.t_arrive)
    assert arrive.speed == 0.0 and (arrive.x, arrive.y) == pytest.approx((10.0, 0.0), abs=1e-12)
    # during the dwell: at rest at the cusp, the steering angle moving linearly at the rate
    during = [path.reference_at(cusp.t_arrive + f * dwell) for f in np.linspace(0.0, 1.0, 11)]
    assert all(p.speed == 0.0 and (p.x, p.y) == pytest.approx((10.0, 0.0), abs=1e-9) for p in during)
    angles = np.array([math.atan(2.0 * p.curvature) for p in during])
    assert angles[0] == pytest.approx(0.0, abs=1e-12) and angles[-1] == pytest.approx(math.atan(0.4), abs=1e-12)
    assert np.diff(angles) == pytest.approx(np.full(10, 0.5 * dwell / 10), rel=1e-9)
    assert path.cusp_at(cusp.t_arrive + 0.5 * dwell) == cusp and path.cusp_at(cusp.t_arrive - 0.1) is None
    assert path.direction_at(cusp.t_arrive - 0.1) == 1 and path.direction_at(cusp.t_arrive) == -1
    assert path.direction_at(cusp.t_leave + 0.1) == -1
    after = path.reference_at(cusp.t_leave + 0.5)
    assert after.speed < 0.0 and after.x < 10.0


def test_a_cusp_path_is_continuous_in_position_and_heading_and_signed_in_speed():
    path = _forward_then_reverse(-0.25)
    t, points = _fine(path, 2e-3)
    xy = np.array([(p.x, p.y) for p in points])
    yaw = np.unwrap([p.yaw for p in points])
    v = np.array([p.speed for p in points])
    dt = t[1] - t[0]
    assert np.hypot(*np.diff(xy, axis=0).T).max() <= 1.0 * dt + 1e-9  # never faster than the limit: no jump
    assert np.abs(np.diff(yaw)).max() <= 0.25 * 1.0 * dt + 1e-9  # |yaw'| = |v kappa|
    assert np.abs(np.diff(v)).max() <= 0.5 * dt + 1e-9  # |a| <= a_max through the cusp
    cusp = path.cusps[0]
    assert np.all(v[t < cusp.t_arrive - 1e-9] >= 0.0) and np.all(v[t > cusp.t_leave + 1e-9] <= 0.0)
    assert v[(t > 1.0) & (t < cusp.t_arrive - 1.0)].max() > 0.5 and v[t > cusp.t_leave + 1.0].min() < -0.5
    x, y, _ = path.segments[-1].end()
    end = path.reference_at(path.duration + 1.0)
    assert (end.x, end.y, end.speed) == pytest.approx((x, y, 0.0), abs=1e-9)


def test_cusp_without_a_steering_change_stops_without_a_dwell():
    path = _forward_then_reverse(0.0)
    cusp = path.cusps[0]
    assert cusp.t_leave == cusp.t_arrive and path.reference_at(cusp.t_arrive).speed == 0.0
    forward_only = TimedPath(chain("turn", 0, (0.0, 0.0, 0.0), [(10.0, 0.0, 0.0)], 1.0), 0.5)
    assert path.cusps[0].t_arrive == pytest.approx(forward_only.duration, rel=1e-12)  # from rest to rest


def test_forward_paths_have_no_cusps_and_positive_speeds():
    path = TimedPath(chain("swath", 0, (0.0, 0.0, 0.0), [(10.0, 0.0, 0.0), (5.0, 0.2, 0.2)], 1.0), 0.5)
    assert path.cusps == () and not path.reverses
    assert all(path.reference_at(t).speed >= 0.0 and path.direction_at(t) == 1 for t in np.linspace(0, path.duration, 50))


def test_a_path_that_changes_direction_needs_its_cusp_steering():
    segments = chain("turn", 0, (0.0, 0.0, 0.0), [(10.0, 0.0, 0.0), (5.0, 0.0, 0.0, -1)], 1.0)
    with pytest.raises(ScenarioError, match=r"^plan\.yaml: 'cusp_steering': expected .* \(segment 1\)$"):
        TimedPath(segments, 0.5, "plan.yaml")


REVERSE_SCENARIO = """
name: back
v_max: 1.0
a_max: 0.5
waypoints: [[0, 0], [6, 0]]
cusp_steering: {wheelbase: 2.0, steer_rate: 0.5}
segments:
  - [turn, 0, 0.0, 0.0, 0.0, 10.0, 0.0, 0.0, 1.0, 1]
  - [turn, 0, 10.0, 0.0, 0.0, 4.0, 0.1, 0.1, 1.0, -1]
"""


def test_planner_publishes_negative_speed_in_reverse_and_the_heading_as_orientation():
    scenario = scenario_from_text(REVERSE_SCENARIO, "back.yaml")
    assert scenario.segments[1][9] == -1 and scenario.cusp_steering == (2.0, 0.5)
    logic = PlannerLogic(scenario, PlannerConfig.from_parameters(dict(defaults(PARAMETERS), scenario_file="back.yaml")))
    cusp = timed_path(scenario).cusps[0]
    assert logic.reference(0).speed == 0.0  # the first tick starts the reference's clock
    sample = logic.reference(int((cusp.t_leave + 2.0) * 1e9))
    travelled = sample.x - 10.0  # < 0: backwards; the heading turns by -kappa per metre travelled
    assert sample.speed < 0.0 and 6.0 < sample.x < 10.0 and -0.4 < sample.yaw < 0.0 and sample.curvature == 0.1
    twist = m.reference_twist_to_msg(sample, TYPES)
    pose = m.reference_to_msg(sample, TYPES)
    assert twist.twist.linear.x < 0.0  # REP-103: x forward, so reversing is negative
    assert twist.twist.angular.z == pytest.approx(sample.speed * 0.1) and twist.twist.angular.z < 0.0  # yaw' = v kappa
    back = m.reference_from_msgs(pose, twist)
    assert back.yaw == pytest.approx(sample.yaw, abs=1e-12)  # the heading, not the direction of travel (yaw + pi)
    assert back.curvature == pytest.approx(0.1) and travelled < 0.0
    path = logic.planned_path()
    end = Segment(*scenario.segments[1]).end()
    assert path[-1] == pytest.approx(end, abs=1e-12)  # the planned path's poses carry the heading
    assert end[2] == pytest.approx(-0.4) and end[0] < 10.0


@pytest.mark.parametrize("row, message", [
    ("[turn, 0, 10.0, 0.0, 0.0, 4.0, 0.0, 0.0, 1.0, 0]", r"'segments\[1\]\[9\]': direction: expected 1 \(forward\) or -1"),
    ("[turn, 0, 10.0, 0.0, 0.0, 4.0, 0.0, 0.0, 1.0, back]", r"'segments\[1\]\[9\]': direction"),
    ("[turn, 0, 10.0, 0.0, 0.0, 4.0, 0.0, 0.0, 1.0, -1, 3]", r"'segments\[1\]': expected \[kind"),
])
def test_bad_direction_column_is_one_line_naming_file_and_key(row, message):
    text = REVERSE_SCENARIO.replace("[turn, 0, 10.0, 0.0, 0.0, 4.0, 0.1, 0.1, 1.0, -1]", row)
    assert text != REVERSE_SCENARIO
    with pytest.raises(ScenarioError, match=r"^back\.yaml: " + message) as error:
        scenario_from_text(text, "back.yaml")
    assert "\n" not in str(error.value)


def test_bad_cusp_steering_is_one_line():
    with pytest.raises(ScenarioError, match=r"^back\.yaml: 'cusp_steering\.steer_rate': expected a number > 0"):
        scenario_from_text(REVERSE_SCENARIO.replace("steer_rate: 0.5", "steer_rate: 0"), "back.yaml")
    with pytest.raises(ScenarioError, match=r"^back\.yaml: 'cusp_steering': expected a mapping"):
        scenario_from_text(REVERSE_SCENARIO.replace("{wheelbase: 2.0, steer_rate: 0.5}", "3"), "back.yaml")
    with pytest.raises(ScenarioError, match=r"^back\.yaml: 'cusp_steering': expected \{wheelbase"):
        timed_path(scenario_from_text(REVERSE_SCENARIO.replace("cusp_steering: {wheelbase: 2.0, steer_rate: 0.5}\n", ""),
                                      "back.yaml"))
