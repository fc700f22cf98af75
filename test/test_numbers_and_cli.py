"""Numbers a user can trust and a CLI that helps: actuator limits never exceeded, no surge on a
straight cruise, failed checks exit 1, warnings said before the run, figures for every bag."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tractor_common.scenario import load_scenario
from tractor_fuzzy_pid.controller_logic import CONTROLLERS
from tractor_sil.analyse.metrics import signed_cross_track
from tractor_sil.cli.common import ProgressBar
from tractor_sil.cli.main import main
from tractor_sil.config.files import scenario_path
from tractor_sil.run.runner import Simulation
from tractor_sil.run.session import prepare_parameters

ROOT = Path(__file__).resolve().parents[1]


def simulate(scenario: str, controller: str, feasible: bool = False, duration: float | None = None, **overrides):
    path = scenario_path(scenario)
    parameters = prepare_parameters(None, path, controller=controller, feasible_blends=feasible)
    for key, value in overrides.items():
        parameters["controller_node"][key] = value
    simulation = Simulation(parameters, load_scenario(path))
    return simulation, simulation.run(None, duration).trace_builder.build()


@pytest.mark.parametrize("controller", CONTROLLERS)
@pytest.mark.parametrize("scenario", ["straight", "curve", "n_shape"])
def test_the_plant_never_exceeds_its_steering_rate_and_angle_limits(scenario, controller):
    """The 2 m corners of the N are tighter than the tractor can turn: the hardest test."""
    simulation, trace = simulate(scenario, controller, duration=None if scenario != "n_shape" else 200.0)
    tractor = simulation.dynamics_config.plant.tractor
    assert np.abs(trace.steer_rate).max() <= tractor.max_steer_rate + 1e-12
    used = np.abs(np.diff(trace.steer_angle) / np.diff(trace.steer_angle_t))
    assert used.max() <= tractor.max_steer_rate * (1 + 1e-9)
    assert np.abs(trace.steer_angle).max() <= tractor.max_steer_angle + 1e-12


def test_the_paper_controller_cruises_without_a_surge_on_a_straight_line():
    """At 1 m/s on a straight line nothing drives the loop: the speed stays at the reference.
    With the distance loop's former error-rate range (1 m/s) Table 1's gain schedule made the
    cruise unstable and the tractor surged to 1.37 m/s at about 70 s."""
    _, trace = simulate("straight", "paper")
    cruise = (trace.t > 20.0) & (trace.t < 140.0)
    assert np.abs(trace.speed[cruise] - 1.0).max() < 0.01
    gains = trace.status["distance_kp"][(trace.status_t > 20.0) & (trace.status_t < 140.0)]
    assert gains.max() - gains.min() < 0.01
    _, unstable = simulate("straight", "paper", duration=90.0, distance_error_rate_range=1.0)
    assert unstable.speed[unstable.t > 20.0].max() > 1.2  # the defect this guards against


def test_a_missed_goal_and_a_threshold_are_failed_checks_with_exit_1(tmp_path, capsys):
    # Twice the reference speed it can reach: v_max is 3 m/s, the tractor's max_speed too, but a
    # 1 s time limit on the scenario's end is not the point here; an unreachable error limit is.
    code = main(["run", "--scenario", "straight", "--no-bag", "--no-plots", "--quiet", "--out", str(tmp_path / "a"),
                 "--max-path-error", "0.001"])
    err = capsys.readouterr().err
    assert code == 1 and "check failed: max path error after 10 s is" in err and "above --max-path-error 0.001 m" in err
    params = tmp_path / "slow.yaml"
    params.write_text("controller_node:\n  ros__parameters:\n    distance_kp0: 0.01\n    distance_kp_scale: 0.0\n")
    code = main(["run", "--scenario", "straight", "--config", str(params), "--no-bag", "--no-plots", "--quiet",
                 "--out", str(tmp_path / "b")])
    err = capsys.readouterr().err
    assert code == 1 and "check failed: did not reach the goal: ended" in err
    metrics = json.loads((tmp_path / "b" / "metrics.json").read_text())
    assert metrics["failed_checks"] and metrics["reached_goal"] is False


def test_a_short_duration_does_not_fail_the_goal_check(tmp_path):
    assert main(["run", "--scenario", "straight", "--duration", "5", "--no-bag", "--no-plots", "--quiet",
                 "--out", str(tmp_path / "a")]) == 0


def test_warnings_come_before_the_run_and_feasible_blends_say_their_lengths(tmp_path):
    result = subprocess.run([sys.executable, "-m", "tractor_sil.cli", "run", "--scenario", "n_shape", "--duration", "2",
                             "--no-bag", "--no-plots", "--out", str(tmp_path / "a")],
                            capture_output=True, text=True, check=False, cwd=ROOT, env={"PYTHONUNBUFFERED": "1", **_env()})
    assert result.returncode == 0, result.stderr
    assert "corner 1 at (0, 100): 2 m blend too sharp (radius 0.60 m" in result.stderr
    result = subprocess.run([sys.executable, "-m", "tractor_sil.cli", "run", "--scenario", "n_shape", "--duration", "2",
                             "--feasible-blends", "--no-bag", "--no-plots", "--out", str(tmp_path / "b")],
                            capture_output=True, text=True, check=False, cwd=ROOT, env=_env())
    assert "feasible blends: half-lengths 10.64, 10.64 m" in result.stderr
    assert "warning" not in result.stderr


def _env():
    import os

    return dict(os.environ)


def test_the_warning_is_printed_before_the_loop_starts(monkeypatch, tmp_path, capsys):
    said_before_the_run = []

    def run(self, *args, **kwargs):
        said_before_the_run.append(capsys.readouterr().err)
        return _empty_result(self)

    monkeypatch.setattr(Simulation, "run", run)
    main(["run", "--scenario", "n_shape", "--no-bag", "--no-plots", "--out", str(tmp_path / "a")])
    assert said_before_the_run[0].count("tractor-sil: warning: ") == 2
    assert "warning" not in capsys.readouterr().err  # and not again afterwards


def _empty_result(simulation):
    from tractor_sil.analyse.metrics import TraceBuilder
    from tractor_sil.run.runner import RunResult

    return RunResult(TraceBuilder(), 0.0, 0.01, False, simulation.planner.warnings)


def test_an_interrupted_run_says_so_in_its_summary(monkeypatch, tmp_path, capsys):
    from tractor_sil.analyse.metrics import TraceBuilder
    from tractor_sil.run.runner import RunResult

    monkeypatch.setattr(Simulation, "run", lambda self, *a, **k: RunResult(TraceBuilder(), 1.0, 0.1, True, []))
    assert main(["run", "--scenario", "straight", "--no-bag", "--no-plots", "--out", str(tmp_path / "a")]) == 130
    assert "interrupted: wrote" in capsys.readouterr().out


def test_no_progress_bar_when_stderr_is_not_a_terminal(capsys):
    bar = ProgressBar("straight", enabled=True)
    bar.start(100.0)
    bar(0.5)
    bar.close()
    assert capsys.readouterr().err == ""


def test_off_a_terminal_a_long_run_and_each_later_stage_say_where_they_are_once_a_quiet_while(monkeypatch, capsys):
    """A line a minute (here a line every 50 ms) off a terminal: never silent for long, and a
    run shorter than that prints nothing (the test above)."""
    import time

    monkeypatch.setattr(ProgressBar, "QUIET_S", 0.05)
    bar = ProgressBar("field", enabled=True)
    bar.start(9000.0)
    bar(0.25)
    seen = ""
    deadline = time.monotonic() + 30.0
    while "simulated 2250 of 9000 s (25 %)" not in seen and time.monotonic() < deadline:
        time.sleep(0.01)
        seen += capsys.readouterr().err
    bar.stage("field figures (swaths, turns, coverage)")
    while "field figures (swaths, turns, coverage) (" not in seen and time.monotonic() < deadline:
        time.sleep(0.01)
        seen += capsys.readouterr().err
    bar.close()
    assert "tractor-sil: field: simulated 2250 of 9000 s (25 %)" in seen
    assert "tractor-sil: field: field figures (swaths, turns, coverage) (" in seen


def test_params_checks_a_file_and_prints_every_nodes_values(tmp_path, capsys):
    params = tmp_path / "p.yaml"
    params.write_text("/**:\n  ros__parameters:\n    wheelbase: 2.5\n/controller_node:\n  ros__parameters:\n    control_rate: 50\n")
    assert main(["params", "--config", str(params)]) == 0
    out = capsys.readouterr().out
    assert "accepted" in out and "control_rate: 50.0" in out and out.count("wheelbase: 2.5") == 3


def test_signed_cross_track_is_positive_left_of_the_path():
    path = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]])
    points = np.array([[5.0, 0.003], [5.0, -2.0], [9.0, 5.0], [11.0, 5.0]])
    assert signed_cross_track(points, path) == pytest.approx([0.003, -2.0, 1.0, -1.0])


def test_every_run_draws_the_paths_the_errors_and_the_self_tuned_gains(main_job_run, tmp_path):
    for name in ("path.png", "errors.png", "gains.png"):
        assert (main_job_run / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    assert main(["report", str(main_job_run / "bag"), "--out", str(tmp_path / "r")]) == 0
    assert (tmp_path / "r" / "gains.png").is_file()


def test_bench_quick_never_writes_the_docs_and_check_fails_on_a_missed_target(monkeypatch, tmp_path, capsys):
    from tractor_sil.study.bench import run as bench

    result = {"targets": [{"name": "a", "value": 1.0, "limit": "<= 2", "met": True},
                          {"name": "b", "value": 3.0, "limit": "<= 2", "met": False}], "accuracy": [], "speed": {}}
    monkeypatch.setattr(bench, "run_bench", lambda quick=False: result)
    monkeypatch.setattr(bench, "markdown", lambda result: "table\n")
    docs = ROOT / "docs" / "benchmarks.md"
    before = docs.read_text()
    assert main(["bench", "--quick"]) == 0
    assert docs.read_text() == before
    assert main(["bench", "--quick", "--write-docs"]) == 2
    assert "only a full bench may rewrite docs/benchmarks.md" in capsys.readouterr().err
    assert main(["bench", "--quick", "--check"]) == 1
    assert "1 of 2 targets not met" in capsys.readouterr().err
    assert main(["bench", "--markdown", str(tmp_path / "t.md")]) == 0
    assert (tmp_path / "t.md").read_text() == "table\n" and docs.read_text() == before


def test_bench_without_scikit_fuzzy_says_how_to_get_it(monkeypatch):
    import importlib.util

    from tractor_sil.study.bench import speed as bench

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "skfuzzy" else real(name, *a))
    ours, theirs, note = bench.fuzzy_cost(200)
    assert theirs is None and ours > 0 and "pip install -r requirements-test.txt" in note
    assert not math.isnan(ours)


def test_gains_png_draws_the_heading_error_the_controller_uses_in_degrees(monkeypatch, tmp_path):
    from matplotlib.figure import Figure

    from tractor_sil.analyse.plots import plot_gains

    simulation = Simulation(prepare_parameters(None, scenario_path("straight"), controller="improved"),
                            load_scenario(scenario_path("straight")))
    trace = simulation.run(None, 20.0).trace_builder.build()
    drawn = []
    monkeypatch.setattr(Figure, "savefig", lambda self, *args, **kwargs: drawn.append(self))
    assert plot_gains(trace, tmp_path / "gains.png", "straight")
    labels = [ax.get_ylabel() for ax in drawn[0].axes]
    assert "heading error [deg]" in labels and "speed v1 [m/s]" in labels and not any("10 deg" in x for x in labels)
    heading_ax = drawn[0].axes[labels.index("heading error [deg]")]
    line = heading_ax.get_lines()[0]
    late = line.get_xdata() > 15.0
    assert np.abs(line.get_ydata()[late]).max() < 0.5  # degrees: it tracks within millimetres


def test_gains_png_without_joint_states_draws_no_empty_legend(monkeypatch, tmp_path):
    """All of /tractor/joint_states dropped: the steering axes say so, and no "No artists with
    labels" warning (it showed even with --quiet)."""
    import dataclasses
    import warnings

    from matplotlib.figure import Figure

    from tractor_sil.analyse.plots import plot_gains

    simulation = Simulation(prepare_parameters(None, scenario_path("straight"), controller="improved"),
                            load_scenario(scenario_path("straight")))
    trace = simulation.run(None, 5.0).trace_builder.build()
    empty = np.zeros(0)
    trace = dataclasses.replace(trace, steer_angle_t=empty, steer_angle=empty, steer_rate=empty)
    drawn = []
    monkeypatch.setattr(Figure, "savefig", lambda self, *args, **kwargs: drawn.append(self))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert plot_gains(trace, tmp_path / "gains.png", "straight")
    steer_ax = next(ax for ax in drawn[0].axes if ax.get_ylabel() == "deg, deg/s")
    assert steer_ax.get_legend() is None
    assert "no /tractor/joint_states" in [text.get_text() for text in steer_ax.texts]


def test_program_alone_implies_the_excitation_controller_and_its_help_says_so(capsys):
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    assert "implies --controller excitation" in " ".join(capsys.readouterr().out.split())
    parameters = prepare_parameters(None, scenario_path("straight"), program="steering")
    assert parameters["controller_node"]["controller"] == "excitation"
    assert parameters["controller_node"]["excitation_program"].endswith("steering.yaml")
