"""The closed loop in a realistic world: metrics of the true tractor (ground truth), the improved
mode's targets under the rtk and field profiles, an RTK-float episode tracked through, and the
ideal profile identical to the perfect world of a run without --realism."""

import json
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import Reader

from tractor_common.scenario import load_scenario
from tractor_sil.analyse.metrics import compute_metrics
from tractor_sil.cli.main import main
from tractor_sil.config.files import scenario_path
from tractor_sil.run.runner import Simulation
from tractor_sil.run.session import prepare_parameters

# Targets of the improved mode (dynamic model, feasible blends, after the first 10 s, ground truth).
RTK_MAX, RTK_RMS = 0.05, 0.02
FIELD_MAX, FIELD_RMS = 0.15, 0.05


def run(scenario, controller, realism, seed=1):
    path = scenario_path(scenario) if not str(scenario).endswith(".yaml") else Path(scenario)
    parameters = prepare_parameters(None, path, controller=controller, feasible_blends=True, realism=realism, seed=seed)
    loaded = load_scenario(path)
    simulation = Simulation(parameters, loaded)
    builder = simulation.run().trace_builder
    trace = builder.build()
    return compute_metrics(trace, goal=loaded.waypoints[-1]), trace, simulation


def messages(bag: Path) -> dict[str, list[bytes]]:
    out: dict[str, list[bytes]] = {}
    with Reader(bag) as reader:
        for connection, _, raw in reader.messages():
            out.setdefault(connection.topic, []).append(bytes(raw))
    return out


def test_the_ideal_profile_gives_the_same_bag_as_no_profile(tmp_path):
    for name, extra in (("plain", []), ("ideal", ["--realism", "ideal"])):
        assert main(["run", "--scenario", "curve", "--duration", "30", "--quiet", "--no-plots",
                     "--out", str(tmp_path / name), *extra]) == 0
    plain, ideal = messages(tmp_path / "plain" / "bag"), messages(tmp_path / "ideal" / "bag")
    assert plain.keys() == ideal.keys() and "/tractor/ground_truth/odom" in plain
    for topic in plain:
        assert plain[topic] == ideal[topic], topic
    # In a perfect world what the localisation says is the truth.
    assert plain["/tractor/odom"] == plain["/tractor/ground_truth/odom"]


def test_metrics_measure_the_true_tractor_and_keep_what_the_sensor_said(tmp_path):
    assert main(["run", "--scenario", "curve", "--feasible-blends", "--controller", "improved", "--realism", "rtk",
                 "--quiet", "--no-plots", "--out", str(tmp_path / "a")]) == 0
    metrics = json.loads((tmp_path / "a" / "metrics.json").read_text())
    assert metrics["measured_against"] == "ground_truth" and metrics["realism"] == "rtk"
    sensed = metrics["sensed"]["path_error"]["rms_after_10s"]
    true = metrics["path_error"]["rms_after_10s"]
    assert sensed > true  # the sensed figure carries the sensor's noise; the true one does not
    report = tmp_path / "r"
    assert main(["report", str(tmp_path / "a"), "--out", str(report)]) == 0
    assert json.loads((report / "metrics.json").read_text())["path_error"] == metrics["path_error"]


@pytest.mark.parametrize("scenario", ["straight", "curve", "n_shape"])
def test_improved_mode_under_rtk_beats_the_baselines_and_holds_its_rms_target(scenario):
    improved, _, _ = run(scenario, "improved", "rtk")
    error = improved["path_error"]
    print(f"rtk {scenario}: improved max {error['max_after_10s']:.4f} rms {error['rms_after_10s']:.4f} m")
    assert improved["reached_goal"]
    assert error["rms_after_10s"] <= RTK_RMS
    assert error["max_after_10s"] <= RTK_MAX
    for baseline in ("pure_pursuit", "stanley"):
        other, _, _ = run(scenario, baseline, "rtk")
        assert error["rms_after_10s"] < other["path_error"]["rms_after_10s"], baseline


def test_improved_mode_under_rtk_on_a_scenario_it_was_not_tuned_on(tmp_path):
    path = tmp_path / "headland.yaml"
    path.write_text("name: headland\nwaypoints: [[0, 0], [0, 50], [30, 80], [70, 80], [90, 40]]\n"
                    "v_max: 1.5\na_max: 0.5\nblend_half_length: 6.0\n")
    metrics, _, _ = run(str(path), "improved", "rtk")
    assert metrics["reached_goal"]
    assert metrics["path_error"]["max_after_10s"] <= RTK_MAX
    assert metrics["path_error"]["rms_after_10s"] <= RTK_RMS


@pytest.mark.parametrize("scenario", ["straight", "curve", "n_shape"])
def test_improved_mode_holds_the_field_targets_and_tracks_through_the_rtk_float(scenario):
    metrics, trace, simulation = run(scenario, "improved", "field")
    error = metrics["path_error"]
    print(f"field {scenario}: improved max {error['max_after_10s']:.4f} rms {error['rms_after_10s']:.4f} m")
    assert metrics["reached_goal"]
    assert error["max_after_10s"] <= FIELD_MAX and error["rms_after_10s"] <= FIELD_RMS
    assert simulation.controller.stale_events == 0  # it never stopped
    floating = (trace.status_t >= 30.5) & (trace.status_t < 35.0)
    assert np.all(trace.status["localisation_degraded"][floating] == 1)  # and said so
    assert np.all(trace.status["localisation_degraded"][trace.status_t > 36.0] == 0)
    moving = (trace.t >= 30.5) & (trace.t < 35.0)
    assert trace.speed[moving].min() > 0.5


def lateral_offsets(trace, sensed, start, end):
    """Mean signed offset left of the (straight) path of the true tractor and of what its
    localisation said, over [start, end) without the RTK-float episode (30-35 s, and its
    recovery) [m]."""
    p0, p1 = trace.path[0], trace.path[-1]
    d = (p1 - p0) / np.linalg.norm(p1 - p0)
    window = (trace.t >= start) & (trace.t < end) & ~((trace.t >= 29.0) & (trace.t < 40.0))
    true = (trace.x - p0[0]) * -d[1] + (trace.y - p0[1]) * d[0]
    said = np.interp(trace.t, sensed.t, (sensed.x - p0[0]) * -d[1] + (sensed.y - p0[1]) * d[0])
    return float(true[window].mean()), float(said[window].mean())


@pytest.mark.parametrize("scenario", ["straight", "straight_fast"])  # 1 and 2 m/s on the field's 8 deg slope
def test_on_a_side_slope_the_true_tractor_holds_no_offset_beyond_the_localisation_bias(scenario):
    path = scenario_path(scenario)
    parameters = prepare_parameters(None, path, controller="improved", feasible_blends=True, realism="field", seed=1)
    simulation = Simulation(parameters, load_scenario(path))
    builder = simulation.run().trace_builder
    trace, sensed = builder.build(), builder.build("odom")
    end = simulation.planner.trajectory.duration
    true, said = lateral_offsets(trace, sensed, 15.0, end)
    bias = true - said  # the localisation's own (a 1 cm Gauss-Markov walk)
    print(f"field {scenario}: true offset {true:+.4f} m, sensed {said:+.4f} m, localisation bias {bias:+.4f} m")
    assert abs(said) <= 0.003  # what the controller can see of the offset, it removes
    assert abs(true) <= abs(bias) + 0.003


@pytest.mark.parametrize(("scenario", "controller", "realism"), [
    ("curve", "improved", "field"), ("straight", "improved", "rtk"), ("straight", "paper", "rtk"),
    ("straight", "pure_pursuit", "rtk"), ("straight", "stanley", "rtk"),
])
def test_at_the_goal_the_tractor_stops_and_its_steering_holds_still(scenario, controller, realism):
    path = scenario_path(scenario)
    parameters = prepare_parameters(None, path, controller=controller, feasible_blends=True, realism=realism, seed=1)
    simulation = Simulation(parameters, load_scenario(path))
    end = simulation.planner.trajectory.duration
    settled = end + 10.0  # the drive has finished its approach (the paper's lags 2 m behind)
    # The plant's true steering angle at every physics step: /tractor/joint_states carries what
    # the angle sensor reads (its noise and resolution), which moves while the wheels do not.
    true_angles: list[float] = []

    def sample_true_angle() -> bool:
        if simulation.dynamics.time_ns > settled * 1e9:
            true_angles.append(float(simulation.dynamics.state[3]))
        return False

    trace = simulation.run(None, end + 20.0, stop_requested=sample_true_angle).trace_builder.build()
    steer_rate = trace.steer_cmd[-int(np.count_nonzero(trace.steer_angle_t > settled)):]
    after = trace.t > settled
    x, y = trace.x[after], trace.y[after]
    travelled = float(np.hypot(x - x[0], y - y[0]).max())
    angles = np.degrees(np.array(true_angles))
    print(f"{realism} {scenario} {controller}: steering {angles.min():+.2f}..{angles.max():+.2f} deg, "
          f"|steer command| max {np.abs(steer_rate).max():.4f} rad/s, moved {travelled:.4f} m, |v| max {np.abs(trace.speed[after]).max():.4f}")
    assert np.abs(steer_rate).max() == 0.0 and np.ptp(angles) < 0.01
    assert travelled < 0.005 and np.abs(trace.speed[after]).max() < 0.005
    assert np.hypot(x[-1] - trace.path[-1][0], y[-1] - trace.path[-1][1]) < 0.25


def test_the_status_heading_error_is_the_improved_modes_own():
    _, trace, _ = run("straight", "improved", "rtk")
    heading = trace.status["heading_error"][trace.status_t > 15.0]
    assert np.abs(heading).max() < 0.05  # radians: it tracks; eq. 23's bearing would swing by +-pi
