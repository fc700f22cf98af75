"""The tractor-sil commands other than run: report, replay, scenarios, and their errors."""

import json
import subprocess
import sys

from tractor_sil.cli.main import main


def test_report_gives_the_runs_own_metrics(main_job_run, tmp_path):
    out = tmp_path / "report"
    assert main(["report", str(main_job_run / "bag"), "--out", str(out)]) == 0
    run = json.loads((main_job_run / "metrics.json").read_text())
    report = json.loads((out / "metrics.json").read_text())
    # One metrics implementation: the report of the bag equals what the run computed.
    for key in ("path_error", "time_error", "max_abs_x_error", "max_abs_y_error", "reached_goal", "message_counts"):
        assert report[key] == run[key], key
    assert report["controller"] == "paper" and report["scenario"] == "n_shape"
    assert (out / "path.png").is_file() and (out / "errors.png").is_file()


def test_report_against_a_scenario(main_job_run, tmp_path):
    out = tmp_path / "report"
    assert main(["report", str(main_job_run / "bag"), "--scenario", "n_shape", "--out", str(out)]) == 0
    report = json.loads((out / "metrics.json").read_text())
    run = json.loads((main_job_run / "metrics.json").read_text())
    assert abs(report["path_error"]["max"] - run["path_error"]["max"]) < 1e-6


def test_replay_reproduces_the_recorded_commands(main_job_run, capsys):
    assert main(["replay", str(main_job_run / "bag")]) == 0
    out = capsys.readouterr().out
    assert "largest difference drive 0 m/s, steer 0 rad/s" in out


def test_replay_with_other_gains_reports_a_difference(main_job_run, tmp_path, capsys):
    config = tmp_path / "tractor.yaml"
    config.write_text("controller_node:\n  ros__parameters:\n    distance_kp0: 0.9\n")
    assert main(["replay", str(main_job_run / "bag"), "--config", str(config)]) == 1
    assert "differs" in capsys.readouterr().out


def test_scenarios_lists_every_file(capsys):
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    for name in ("straight", "curve", "n_shape"):
        assert name in out
    assert "405.9" in out  # n_shape polyline length [m]


def test_bad_input_exits_2_with_one_line_and_no_traceback():
    result = subprocess.run(
        [sys.executable, "-m", "tractor_sil.cli", "run", "--scenario", "no_such_scenario", "--quiet"],
        capture_output=True, text=True, check=False,
    )
    assert result.returncode == 2
    assert "unknown scenario 'no_such_scenario'" in result.stderr
    assert "Traceback" not in result.stderr


def test_report_on_a_missing_bag_exits_2(tmp_path, capsys):
    assert main(["report", str(tmp_path / "nothing")]) == 2
    assert "no such bag directory" in capsys.readouterr().err


def test_the_parameter_file_documents_every_declared_parameter():
    from pathlib import Path

    from tractor_sil.config.parameters import render_parameter_file

    committed = (Path(__file__).resolve().parents[1] / "config" / "tractor.yaml").read_text()
    # The committed file is the generated one: no parameter undocumented, no default drifted.
    assert committed == render_parameter_file()
