"""Tests of the timed reference (eqs. 15-21) and of scenario validation."""

import math
from pathlib import Path

import numpy as np
import pytest

from tractor_common.errors import ScenarioError
from tractor_common.scenario import Scenario, load_scenario
from tractor_path_planner.trajectory import SpeedProfile, Trajectory, build_trajectory, required_half_length

SCENARIO_DIR = Path(__file__).resolve().parents[3] / "config" / "scenarios"
MIN_RADIUS = 2.0 / math.tan(math.radians(35.0))
DT = 1e-3
# Numerical tolerance of the finite-difference checks below: the sampled speed and
# acceleration may exceed the analytic bound by O(dt) only.
TOL = 1e-6


def scenario(name: str) -> Scenario:
    return load_scenario(SCENARIO_DIR / f"{name}.yaml")


def sample(trajectory: Trajectory, dt: float = DT) -> tuple[np.ndarray, np.ndarray]:
    times = np.arange(-1.0, trajectory.duration + 1.0, dt)
    points = [trajectory.reference_at(float(t)) for t in times]
    return times, np.array([(p.x, p.y, p.vx, p.vy, p.distance, p.speed) for p in points])


def test_the_paper_scenarios_are_the_contract():
    assert scenario("straight").waypoints == ((0.0, 0.0), (100.0, 100.0))
    assert scenario("curve").waypoints == ((0.0, 0.0), (30.0, 20.0), (60.0, 0.0))
    assert scenario("n_shape").waypoints == ((0.0, 0.0), (0.0, 100.0), (180.0, 0.0), (180.0, 100.0))
    for name in ("straight", "curve", "n_shape"):
        s = scenario(name)
        assert (s.v_max, s.a_max) == (1.0, 1.0)
        assert (s.initial_pose.x, s.initial_pose.y, s.initial_pose.yaw) == (0.0, 0.0, pytest.approx(math.pi / 2))


def test_straight_line_endpoints_and_duration():
    s = scenario("straight")
    trajectory, _ = build_trajectory(s)
    length = math.hypot(100.0, 100.0)
    assert trajectory.duration == pytest.approx(length / 1.0 + 1.0 / 1.0)  # T = l/v_max + v_max/a_max
    start, end = trajectory.reference_at(0.0), trajectory.reference_at(trajectory.duration)
    assert (start.x, start.y, start.speed) == (0.0, 0.0, 0.0)
    assert (end.x, end.y) == (pytest.approx(100.0), pytest.approx(100.0))
    assert end.speed == pytest.approx(0.0)
    before, after = trajectory.reference_at(-5.0), trajectory.reference_at(trajectory.duration + 5.0)
    assert (before.x, before.y, before.speed) == (0.0, 0.0, 0.0)
    assert (after.x, after.y, after.speed) == (pytest.approx(100.0), pytest.approx(100.0), 0.0)


def test_eq_17_corrected_third_line_reaches_the_path_length():
    profile = SpeedProfile(length=50.0, v_max=2.0, a_max=0.5)
    d_end, v_end, _ = profile.at(profile.duration - 1e-12)
    assert d_end == pytest.approx(50.0)
    assert v_end == pytest.approx(0.0, abs=1e-9)
    # The third line as printed (constant v T - v^2 / 2a) would overshoot by v^2 / 2a:
    v, a, T = 2.0, 0.5, profile.duration
    printed = v * T - v * v / (2 * a)
    assert printed - 50.0 == pytest.approx(v * v / (2 * a))


def test_short_path_gives_a_triangular_profile():
    profile = SpeedProfile(length=0.5, v_max=1.0, a_max=1.0)
    assert profile.peak_speed == pytest.approx(math.sqrt(0.5))
    assert profile.duration == pytest.approx(2 * math.sqrt(0.5))
    speeds = [profile.at(t)[1] for t in np.linspace(0, profile.duration, 1001)]
    assert max(speeds) <= profile.peak_speed + 1e-12


@pytest.mark.parametrize("name", ["straight", "curve", "n_shape"])
@pytest.mark.parametrize("feasible", [False, True])
def test_continuity_limits_and_progress(name, feasible):
    s = scenario(name)
    trajectory, _ = build_trajectory(s, min_turning_radius=MIN_RADIUS, feasible_blends=feasible)
    times, rows = sample(trajectory)
    position, velocity, distance, speed = rows[:, 0:2], rows[:, 2:4], rows[:, 4], rows[:, 5]
    step = np.hypot(*np.diff(position, axis=0).T)
    assert step.max() <= s.v_max * DT * (1 + TOL)  # position continuous, speed bounded
    assert speed.max() <= s.v_max * (1 + TOL)
    accel = np.hypot(*np.diff(velocity, axis=0).T) / DT  # velocity continuous (no jumps)
    assert accel.max() <= s.a_max * (1 + 1e-3)
    assert np.all(np.diff(distance) >= 0.0)  # monotone progress along the path
    # The finite-difference velocity agrees with the analytic one.
    fd = np.diff(position, axis=0) / DT
    mid = 0.5 * (velocity[1:] + velocity[:-1])
    assert np.abs(fd - mid).max() < 1e-3


def test_blend_is_eq_18_at_constant_speed():
    s = Scenario("corner", ((0.0, 0.0), (50.0, 0.0), (50.0, 50.0)), v_max=1.0, a_max=1.0, blend_half_length=5.0)
    trajectory, _ = build_trajectory(s)
    n12, n23 = np.array([1.0, 0.0]), np.array([0.0, 1.0])
    p_cs = np.array([45.0, 0.0])
    V, l1 = 1.0, 5.0
    dt_blend = 2 * l1 / V  # eq. 21
    t_cs = (50.0 - l1) / V + V / (2 * 1.0)  # reaches p_cs at constant speed after the ramp
    for tau in np.linspace(0.0, dt_blend, 11):
        expected = p_cs + V * n12 * tau + tau**2 / (2 * dt_blend) * (V * n23 - V * n12)  # eq. 18
        point = trajectory.reference_at(t_cs + tau)
        assert (point.x, point.y) == (pytest.approx(expected[0]), pytest.approx(expected[1]))
    end = trajectory.reference_at(t_cs + dt_blend)
    assert (end.x, end.y) == (pytest.approx(50.0), pytest.approx(l1))  # p_cf


def test_blend_peak_curvature_formula():
    s = Scenario("corner", ((0.0, 0.0), (50.0, 0.0), (50.0, 50.0)), v_max=1.0, a_max=1.0, blend_half_length=5.0)
    trajectory, _ = build_trajectory(s)
    peak = max(abs(trajectory.reference_at(t).curvature) for t in np.linspace(40, 70, 3001))
    assert peak == pytest.approx(trajectory.corners[0].max_curvature, rel=1e-4)
    assert required_half_length(math.pi / 2, peak) == pytest.approx(5.0, rel=1e-4)


def test_infeasible_corners_are_named_and_feasible_mode_fixes_them():
    s = scenario("n_shape")
    _, issues = build_trajectory(s, min_turning_radius=MIN_RADIUS)
    assert [issue.corner.index for issue in issues] == [1, 2]
    assert "corner 1 at (0, 100)" in issues[0].message and "2.86 m" in issues[0].message
    trajectory, issues = build_trajectory(s, min_turning_radius=MIN_RADIUS, feasible_blends=True)
    assert issues == []
    for corner in trajectory.corners:
        assert corner.max_curvature <= 0.9 / MIN_RADIUS * (1 + 1e-9)


def test_geometric_path_is_dense_and_on_the_reference():
    trajectory, _ = build_trajectory(scenario("curve"))
    path = trajectory.geometric_path()
    assert np.hypot(*np.diff(path[:, :2], axis=0).T).max() <= 0.5 + 1e-9
    assert tuple(path[0, :2]) == (0.0, 0.0) and tuple(path[-1, :2]) == (pytest.approx(60.0), pytest.approx(0.0))


BAD_SCENARIOS = {
    "one_waypoint": ("waypoints: [[0, 0]]\nv_max: 1.0\na_max: 1.0\n", "'waypoints': expected at least 2 points"),
    "repeated": ("waypoints: [[0, 0], [5, 5], [5, 5]]\nv_max: 1.0\na_max: 1.0\n", "'waypoints[2]': repeats waypoint 1"),
    "nan": ("waypoints: [[0, 0], [.nan, 5]]\nv_max: 1.0\na_max: 1.0\n", "'waypoints[1]': expected [x, y] with finite numbers"),
    "v_max_zero": ("waypoints: [[0, 0], [5, 5]]\nv_max: 0.0\na_max: 1.0\n", "'v_max': expected a number > 0"),
    "a_max_negative": ("waypoints: [[0, 0], [5, 5]]\nv_max: 1.0\na_max: -1.0\n", "'a_max': expected a number > 0"),
    "blend_too_long": (
        "waypoints: [[0, 0], [10, 0], [10, 3], [20, 3]]\nv_max: 1.0\na_max: 1.0\nblend_half_length: 2.0\n",
        "'blend_half_length': 2 m is longer than corner 1",
    ),
    "missing_key": ("waypoints: [[0, 0], [5, 5]]\nv_max: 1.0\n", "missing key 'a_max'"),
    "unknown_key": ("waypoints: [[0, 0], [5, 5]]\nv_max: 1.0\na_max: 1.0\nvmax: 2\n", "unknown key 'vmax'"),
    "u_turn": ("waypoints: [[0, 0], [10, 0], [0, 0]]\nv_max: 1.0\na_max: 1.0\n", "'waypoints[1]': the path turns back on itself"),
    "not_yaml": ("waypoints: [[0, 0\n", "not valid YAML"),
}


@pytest.mark.parametrize("case", sorted(BAD_SCENARIOS))
def test_bad_scenarios_name_the_file_and_field(tmp_path, case):
    text, expected = BAD_SCENARIOS[case]
    path = tmp_path / f"{case}.yaml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as error:
        load_scenario(path)
    assert str(path) in str(error.value)
    assert expected in str(error.value)


def _planner(waypoints, blend, feasible):
    import math as _math

    from tractor_common.params import defaults
    from tractor_common.scenario import Pose2D, Scenario
    from tractor_path_planner.planner_logic import PARAMETERS, PlannerConfig, PlannerLogic

    scenario = Scenario(name="t", waypoints=tuple(waypoints), v_max=1.0, a_max=1.0, blend_half_length=blend,
                        initial_pose=Pose2D(0.0, 0.0, _math.pi / 2), description="", source="t.yaml")
    values = defaults(PARAMETERS)
    values["feasible_blends"] = feasible
    return PlannerLogic(scenario, PlannerConfig.from_parameters(values))


def test_a_corner_warning_names_the_limit_that_asks_for_the_length():
    # A gentle 90 deg corner with 6 m blends: round enough for the turning radius (needs 4.04 m),
    # too abrupt for the steering rate to reach its entry curvature in blend_entry_time.
    (warning,) = _planner([(0, 0), (0, 30), (30, 30)], 6.0, False).warnings
    assert "turning radius" not in warning
    assert "entry curvature 0.083 > 0.050 1/m the steering reaches" in warning
    assert "fix: --feasible-blends or blend_half_length >= 9.97 m" in warning


def test_a_corner_feasible_blends_cannot_fix_says_so_and_what_would():
    warnings = _planner([(0, 0), (0, 20), (6, 20), (6, 0)], 2.0, True).warnings  # a 6 m U-turn
    assert len(warnings) == 2
    assert all("no blend fits: it needs a half-length >= 9.97 m, the segments beside it leave 3.00 m" in w
               and "lengthen them or make the corner less sharp" in w for w in warnings)
    assert _planner([(0, 0), (0, 30), (30, 30)], 6.0, True).warnings == []


def test_advice_is_only_what_can_work():
    """6 m-spaced passes: no blend_half_length can fit the U-turn's 9.97 m (3 m of room), so the
    warning does not advise one (it would then be refused as overlapping its neighbour)."""
    u_turn = [(0, 0), (0, 20), (6, 20), (6, 0)]
    for warning in _planner(u_turn, 2.0, False).warnings:
        assert "set blend_half_length" not in warning and "--feasible-blends" not in warning
        assert "no blend fits: it needs a half-length >= 9.97 m, the segments beside it leave 3.00 m" in warning
    with pytest.raises(ScenarioError, match=r"longer than corner 1 at \(0, 20\) allows \(3 m\)"):
        _planner(u_turn, 9.97, False)  # what the old advice said
    # Where a length fits, the advice is one that works: following it leaves no warning.
    (warning,) = _planner([(0, 0), (0, 30), (30, 30)], 6.0, False).warnings
    assert "blend_half_length >= 9.97 m" in warning
    assert _planner([(0, 0), (0, 30), (30, 30)], 9.97, False).warnings == []


def test_one_line_warnings_are_short():
    """The N's warnings (the main job prints them) stay readable: well under 300 characters."""
    n_shape = [(0, 0), (0, 100), (180, 0), (180, 100)]
    warnings = _planner(n_shape, 2.0, False).warnings
    assert len(warnings) == 2 and all(len(w) < 8 + 200 and "\n" not in w for w in warnings)


def test_a_scenario_faster_than_the_tractor_is_refused():
    from tractor_common.errors import ScenarioError
    from tractor_common.params import defaults
    from tractor_common.scenario import Pose2D, Scenario
    from tractor_path_planner.planner_logic import PARAMETERS, PlannerConfig, PlannerLogic

    scenario = Scenario(name="fast", waypoints=((0.0, 0.0), (50.0, 0.0)), v_max=5.0, a_max=1.0, blend_half_length=2.0,
                        initial_pose=Pose2D(0.0, 0.0, 0.0), description="", source="fast.yaml")
    with pytest.raises(ScenarioError, match="'v_max': 5 m/s is faster than the tractor's max_speed 3 m/s"):
        PlannerLogic(scenario, PlannerConfig.from_parameters(defaults(PARAMETERS)))
