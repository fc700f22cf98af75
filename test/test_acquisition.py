"""Line acquisition: a start off the line (the scenario's ``start``, ``run --start-*``), the
tractor rolling at its speed from the start, and the acquisition figures of metrics.json."""

import json
import math

import numpy as np
import pytest

from tractor_common.errors import ScenarioError
from tractor_common.scenario import Pose2D, scenario_from_text
from tractor_dynamics.dynamics_logic import PARAMETERS, DynamicsConfig, DynamicsLogic
from tractor_path_planner.trajectory import SpeedProfile
from tractor_sil.analyse.acquisition import acquisition_figures, time_to_band
from tractor_sil.analyse.metrics import Trace
from tractor_sil.cli.main import main
from tractor_sil.run.session import prepare_simulation

LINE = "name: line\nv_max: 1.5\na_max: 0.5\nwaypoints: [[0, 0], [0, 40]]\n"  # along +y


def test_start_is_placed_relative_to_the_paths_first_pose():
    scenario = scenario_from_text(LINE + "start: {offset: 0.5, heading_error: 0.1, speed: 1.2}\n", "s.yaml")
    # left of a path heading +y is -x; the yaw turned CCW by the heading error
    assert scenario.initial_pose == Pose2D(pytest.approx(-0.5), pytest.approx(0.0), pytest.approx(math.pi / 2 + 0.1))
    assert scenario.start_speed == 1.2
    assert scenario_from_text(LINE, "s.yaml").start_speed == 0.0


@pytest.mark.parametrize("start, says", [
    ("{offset: 0.5}\ninitial_pose: {x: 0, y: 0, yaw: 0}", "'start' and 'initial_pose' both given"),
    ("{offset: 0.5, heading: 0.1}", "'start': expected a mapping with offset"),
    ("{offset: .nan}", "'start.offset': expected a finite number"),
    ("{heading_error: 1.6}", "'start.heading_error': expected a number in (-pi/2, pi/2)"),
    ("{speed: 2.0}", "'start.speed': expected a number in [0, 1.5]"),
])
def test_a_bad_start_is_one_line_naming_its_key(start, says):
    with pytest.raises(ScenarioError, match=None) as error:
        scenario_from_text(LINE + f"start: {start}\n", "s.yaml")
    assert says in str(error.value) and "s.yaml" in str(error.value) and "\n" not in str(error.value)


def test_a_flying_start_profile_starts_at_its_speed_and_ends_at_the_goal():
    profile = SpeedProfile(40.0, 1.5, 0.5, v_start=1.2)
    assert profile.at(0.0) == (0.0, 1.2, 0.0)
    ramp, duration = profile.ramp_time, profile.duration
    assert ramp == pytest.approx(0.6)  # 1.2 -> 1.5 m/s at 0.5 m/s^2
    for t in (ramp, duration - 1.5 / 0.5):  # continuous where the phases meet
        before, after = profile.at(t - 1e-9), profile.at(t + 1e-9)
        assert before[0] == pytest.approx(after[0], abs=1e-6) and before[1] == pytest.approx(after[1], abs=1e-6)
    assert profile.at(duration - 1e-9)[0] == pytest.approx(40.0, abs=1e-6)
    # from rest, eq. 17 as before: T = l / v + v / a
    assert SpeedProfile(40.0, 1.5, 0.5).duration == 40.0 / 1.5 + 1.5 / 0.5


def test_the_plant_keeps_rolling_until_the_first_command():
    values = {spec.name: spec.default for spec in PARAMETERS} | {"drive_lag": 0.2, "drive_dead_time": 0.05}
    dynamics = DynamicsLogic(DynamicsConfig.from_parameters(values), Pose2D(0.0, 0.0, 0.0), initial_speed=1.35)
    for _ in range(30):  # 0.3 s without a command (the localisation's latency, say)
        dynamics.step()
    assert dynamics.state[4] == pytest.approx(1.35, abs=1e-6)
    assert dynamics.state[0] == pytest.approx(1.35 * 0.3, abs=1e-4)


def synthetic_trace(error, t, steer=None):
    """A tractor along +x at cross-track ``error`` (positive left), its steering ``steer``."""
    steer = np.zeros_like(t) if steer is None else steer
    return Trace(t=t, x=t.copy(), y=error, yaw=np.zeros_like(t), ref_t=t, ref_x=t.copy(), ref_y=np.zeros_like(t),
                 path=np.array([[-1.0, 0.0], [1000.0, 0.0]]), steer_angle_t=t, steer_angle=steer,
                 steer_cmd=np.zeros_like(t), speed=np.ones_like(t), steer_rate=np.gradient(steer, t))


def test_acquisition_figures_of_a_known_approach():
    t = np.arange(0.0, 30.0, 0.02)
    error = 0.85 * np.exp(-t / 1.5) * np.cos(0.8 * t)  # swings through the line once, decaying
    steer = 0.2 * np.sin(t)
    figures = acquisition_figures(synthetic_trace(error, t, steer))
    assert figures["started_on_line"] is False and figures["initial_offset_m"] == pytest.approx(0.85)
    # the last time |e| leaves each band, from the curve itself
    for band, key in ((0.05, "time_to_5cm_s"), (0.02, "time_to_2cm_s")):
        last_out = t[np.flatnonzero(np.abs(error) > band)[-1] + 1]
        assert figures[key] == pytest.approx(last_out)
    assert figures["overshoot_m"] == pytest.approx(-error.min(), rel=1e-6)
    window = t <= figures["time_to_2cm_s"] + 1.0 + 1e-9
    assert figures["window_s"] == pytest.approx(figures["time_to_2cm_s"] + 1.0)
    assert figures["steering_travel_rad"] == pytest.approx(np.sum(np.abs(np.diff(steer[window]))), rel=1e-2)


def test_a_start_on_the_line_says_so_and_a_band_must_be_held():
    t = np.arange(0.0, 10.0, 0.02)
    figures = acquisition_figures(synthetic_trace(np.full_like(t, 0.01), t))
    assert figures["started_on_line"] is True and figures["time_to_5cm_s"] is None and figures["overshoot_m"] is None
    blip = np.where((t > 2.0) & (t < 2.5), 0.0, 0.3)  # within the band for 0.5 s only
    assert time_to_band(t, blip, 0.05, 1.0) is None and time_to_band(t, blip, 0.05, 0.4) == pytest.approx(2.02)


@pytest.mark.parametrize("controller", ["improved", "paper", "pure_pursuit", "stanley"])
def test_every_controller_is_measured_from_its_start_off_the_line(controller):
    from tractor_sil.analyse.metrics import compute_metrics

    simulation = prepare_simulation("acquire", controller=controller, start={"heading_error": 0.05})
    assert simulation.dynamics.state[4] == 1.35  # rolling, with the reference: no brake at the start
    assert simulation.planner.reference(0).speed == pytest.approx(1.35)
    trace = simulation.run(None, 15.0, status_trace=False).trace_builder.build()
    figures = acquisition_figures(trace)
    assert compute_metrics(trace)["path_error"]["max"] >= 0.85 - 1e-9
    assert figures["initial_offset_m"] == pytest.approx(0.85, abs=1e-9)
    assert figures["initial_heading_error_rad"] == pytest.approx(0.05, abs=1e-9)
    assert figures["initial_speed_m_s"] == pytest.approx(1.35, abs=1e-9)
    assert figures["started_on_line"] is False and figures["steering_travel_rad"] > 0.1


def test_run_and_report_give_the_acquisition_and_the_command_line_start(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "--scenario", "acquire", "--controller", "improved", "--start-offset", "-0.6",
                 "--duration", "12", "--no-plots", "--out", str(out)]) == 0
    assert "acquisition from start -0.600 m" in capsys.readouterr().out
    run = json.loads((out / "metrics.json").read_text())["acquisition"]
    assert run["initial_offset_m"] == pytest.approx(-0.6) and run["time_to_5cm_s"] < 8.0
    assert main(["report", str(out), "--out", str(tmp_path / "report")]) == 0
    assert json.loads((tmp_path / "report" / "metrics.json").read_text())["acquisition"] == run


def test_a_bad_start_option_exits_2_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "--scenario", "acquire", "--start-speed", "2", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "--start-speed (scenario acquire): expected a number in [0, 1.35]" in err and err.count("\n") == 1
    assert not out.exists()
    assert main(["run", "--scenario", "acquire", "--start-offset", "far", "--out", str(out), "--quiet"]) == 2
    assert "--start-offset: expected a number, got 'far'" in capsys.readouterr().err


def test_the_improved_mode_acquires_the_line_through_an_angle_servo():
    # the real log's engagement: 0.85 m off at 1.35 m/s, a 0.1 s + 0.13 s, 30 deg/s servo; the
    # controller told its delay and its rate (the servo profile's max_steer_rate)
    simulation = prepare_simulation("acquire", controller="improved", realism="servo",
                                    overrides={"/**.command_interface": "ackermann"}, seed=1)
    figures = acquisition_figures(simulation.run(None, 12.0, status_trace=False).trace_builder.build())
    assert figures["time_to_5cm_s"] <= 7.0 and figures["overshoot_m"] <= 0.05
    assert figures["max_steering_angle_rad"] < math.radians(35.0)  # short of the lock


def test_a_planned_path_starts_at_its_start_speed_too():
    from tractor_path_planner.segments import Segment
    from tractor_path_planner.timed_path import TimedPath

    swath = [Segment("swath", 0, 0.0, 0.0, 0.0, 30.0, 0.0, 0.0, 1.5)]
    path = TimedPath(swath, 0.5, "plan.yaml", v_start=1.2)
    assert path.distance_at(0.0) == (0.0, 1.2, 0.0) and path.distance_at(0.1)[1] == pytest.approx(1.25)
    assert TimedPath(swath, 0.5, "plan.yaml").distance_at(0.0) == (0.0, 0.0, 0.0)
    with pytest.raises(ScenarioError, match="'start.speed': 1.6 m/s cannot start this path"):
        TimedPath(swath, 0.5, "plan.yaml", v_start=1.6)
