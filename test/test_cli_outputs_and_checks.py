"""What a user sees and what the exit status says: --out that would overwrite or is a file,
report's realism and its checks (the same as run's), --remap for a bag with other topic names,
did-you-mean for names, cross-parameter checks, the main job's comparison exactly as the README
shows it."""

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from tractor_sil.cli.main import main

ROOT = Path(__file__).resolve().parents[1]
STORE = get_typestore(Stores.ROS2_JAZZY)
SHORT_SCENARIO = "name: short\nwaypoints: [[0, 0], [0, 10]]\nv_max: 1.0\na_max: 1.0\n"


def short_run(out: Path, *options: str) -> int:
    return main(["run", "--scenario", "straight", "--duration", "11", "--out", str(out), "--quiet", "--no-plots", *options])


def one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("tractor-sil: error: "), err
    return err[0]


# --- --out -------------------------------------------------------------------------------------


def test_out_naming_a_file_is_one_line_exit_2(tmp_path, capsys):
    existing = tmp_path / "notes.txt"
    existing.write_text("mine")
    assert short_run(existing) == 2
    assert f"--out {existing}: is a file; expected a folder for the run" in one_error_line(capsys)
    assert existing.read_text() == "mine"
    assert main(["sweep", str(ROOT / "config" / "sweeps" / "quick.yaml"), "--out", str(existing), "--quiet"]) == 2
    assert "is a file; expected a folder for the sweep" in one_error_line(capsys)


def test_no_bag_into_an_earlier_run_is_refused_and_leaves_it_alone(tmp_path, capsys):
    out = tmp_path / "run"
    assert short_run(out, "--no-bag") == 0
    before = (out / "metrics.json").read_text()
    capsys.readouterr()
    assert short_run(out, "--no-bag", "--controller", "improved") == 2
    assert "holds an earlier run already (metrics.json); choose another --out" in one_error_line(capsys)
    assert (out / "metrics.json").read_text() == before


# --- report: realism and checks ----------------------------------------------------------------


def test_report_names_the_realism_profile_of_the_bag(tmp_path, capsys):
    out = tmp_path / "field"
    assert short_run(out, "--realism", "field", "--seed", "3") == 0
    capsys.readouterr()
    assert main(["report", str(out), "--out", str(tmp_path / "r")]) == 0
    metrics = json.loads((tmp_path / "r" / "metrics.json").read_text())
    assert metrics["realism"] == "field"
    assert "realism field" in capsys.readouterr().out.splitlines()[0]
    ideal = tmp_path / "ideal"
    assert short_run(ideal) == 0
    assert main(["report", str(ideal), "--out", str(tmp_path / "r2")]) == 0
    assert json.loads((tmp_path / "r2" / "metrics.json").read_text())["realism"] == "ideal"


def test_report_fails_a_missed_goal_as_run_does(tmp_path, capsys):
    scenario = tmp_path / "short.yaml"
    scenario.write_text(SHORT_SCENARIO)
    out = tmp_path / "stuck"
    # Odometry frozen from the start: the controller holds the tractor, which never gets there.
    assert main(["run", "--scenario", str(scenario), "--freeze-odom", "0:1000", "--out", str(out), "--quiet",
                 "--no-plots"]) == 1
    run_failure = [line for line in capsys.readouterr().err.splitlines() if "check failed" in line]
    assert main(["report", str(out), "--out", str(tmp_path / "r")]) == 1
    err = capsys.readouterr().err.splitlines()
    assert [line for line in err if "check failed" in line] == run_failure
    assert "did not reach the goal" in run_failure[0]
    # A bag that stops before the scenario's end is not checked for its goal (as run does)...
    partial = tmp_path / "partial"
    assert main(["run", "--scenario", str(scenario), "--duration", "15", "--out", str(partial), "--quiet", "--no-plots"]) == 0
    assert main(["report", str(partial), "--out", str(tmp_path / "r2")]) == 0
    # So is a run the planner's run_duration cuts short (a launch with --duration), run and report alike.
    short_config = tmp_path / "run8.yaml"
    short_config.write_text("planner_node:\n  ros__parameters:\n    run_duration: 8.0\n")
    cut = tmp_path / "cut"
    assert main(["run", "--scenario", str(scenario), "--config", str(short_config), "--out", str(cut), "--quiet",
                 "--no-plots"]) == 0
    assert json.loads((cut / "metrics.json").read_text())["reached_goal"] is False
    assert main(["report", str(cut), "--out", str(tmp_path / "r-cut")]) == 0
    # ...and report takes run's thresholds.
    assert main(["report", str(partial), "--out", str(tmp_path / "r3"), "--max-time-error", "1e-9"]) == 1
    assert "above --max-time-error" in capsys.readouterr().err


# --- --remap -----------------------------------------------------------------------------------


def renamed_copy(bag: Path, copy: Path, renames: dict[str, str]) -> None:
    """The bag with some topics under other names, as a real tractor's recording has them."""
    with Reader(bag) as reader, Writer(copy, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connections = {c.id: writer.add_connection(renames.get(c.topic, c.topic), c.msgtype, typestore=STORE)
                       for c in reader.connections}
        for connection, timestamp, raw in reader.messages():
            writer.write(connections[connection.id], timestamp, raw)


def test_a_bag_with_other_topic_names_is_reported_and_replayed_with_remap(tmp_path, capsys):
    run = tmp_path / "run"
    assert short_run(run) == 0
    renames = {"/tractor/odom": "/gnss/odom", "/tractor/cmd/drive": "/drive_cmd"}
    tractor = tmp_path / "tractor_bag"
    renamed_copy(run / "bag", tractor, renames)
    capsys.readouterr()
    assert main(["report", str(tractor), "--out", str(tmp_path / "r0")]) == 2
    assert "topic /tractor/odom is missing" in one_error_line(capsys)
    remaps = [item for source, target in renames.items() for item in ("--remap", f"{target}:={source}")]
    assert main(["report", str(tractor), "--out", str(tmp_path / "r"), *remaps]) == 0
    assert main(["report", str(run), "--out", str(tmp_path / "own")]) == 0
    remapped = json.loads((tmp_path / "r" / "metrics.json").read_text())
    own = json.loads((tmp_path / "own" / "metrics.json").read_text())
    assert remapped["path_error"] == own["path_error"]
    assert remapped["overrides"]["remap"] == "/gnss/odom:=/tractor/odom /drive_cmd:=/tractor/cmd/drive"
    capsys.readouterr()
    assert main(["replay", str(tractor), *remaps]) == 0
    out = capsys.readouterr().out
    assert "replay matches the recorded commands" in out
    # Mistakes are one line, exit 2.
    assert main(["report", str(tractor), "--out", str(tmp_path / "r4"), "--remap", "/gnss/odom=/tractor/odom"]) == 2
    assert "--remap /gnss/odom=/tractor/odom: expected FROM:=TO" in one_error_line(capsys)
    assert main(["report", str(tractor), "--out", str(tmp_path / "r5"), "--remap", "/fix:=/tractor/odom"]) == 2
    assert "the bag has no topic /fix" in one_error_line(capsys)


# --- names, files and cross-parameter checks ---------------------------------------------------


def test_a_misspelt_scenario_or_profile_gets_a_did_you_mean(tmp_path, capsys):
    assert short_run(tmp_path / "a", "--realism", "feild") == 2
    assert "unknown realism profile 'feild'; did you mean 'field'?" in one_error_line(capsys)
    assert main(["run", "--scenario", "n_shap", "--out", str(tmp_path / "b"), "--quiet"]) == 2
    assert "unknown scenario 'n_shap'; did you mean 'n_shape'?" in one_error_line(capsys)


def test_an_empty_parameter_file_is_refused(tmp_path, capsys):
    empty = tmp_path / "empty.yaml"
    empty.write_text("# nothing here yet\n")
    assert short_run(tmp_path / "out", "--config", str(empty)) == 2
    assert f"{empty}: the parameter file is empty" in one_error_line(capsys)
    assert not (tmp_path / "out").exists()


def test_the_centre_of_mass_must_lie_between_the_axles(tmp_path, capsys):
    short = tmp_path / "short_tractor.yaml"
    short.write_text("/**:\n  ros__parameters:\n    wheelbase: 0.8\n")
    assert short_run(tmp_path / "out", "--config", str(short)) == 2
    line = one_error_line(capsys)
    assert str(short) in line and "dynamics_node.L_r: 1.5 m" in line and "expected L_r < wheelbase" in line
    fixed = tmp_path / "fixed.yaml"
    fixed.write_text("dynamics_node:\n  ros__parameters:\n    L_r: 0.5\n")
    assert short_run(tmp_path / "out", "--config", str(short), "--config", str(fixed)) == 0


def test_feasible_blends_on_a_path_without_corners_says_so_plainly(tmp_path):
    result = subprocess.run([sys.executable, "-m", "tractor_sil.cli", "run", "--scenario", "straight", "--feasible-blends",
                             "--duration", "2", "--no-bag", "--no-plots", "--out", str(tmp_path / "o")],
                            capture_output=True, text=True, check=False, cwd=ROOT)
    assert result.returncode == 0, result.stderr
    assert "feasible blends: no corners to blend" in result.stderr and "(no corners)" not in result.stderr


def test_an_unreachable_scheduler_writes_nothing(tmp_path, capsys):
    pytest.importorskip("distributed", reason="Dask distributed is not installed")
    import socket

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    out = tmp_path / "x"
    assert main(["sweep", str(ROOT / "config" / "sweeps" / "quick.yaml"), "--scheduler", f"tcp://127.0.0.1:{port}",
                 "--out", str(out), "--quiet"]) == 2
    assert "cannot reach the Dask scheduler" in one_error_line(capsys)
    assert not out.exists()  # no spec.json either


# --- the main job ------------------------------------------------------------------------------


def readme_main_job_output() -> list[str]:
    text = (ROOT / "README.md").read_text()
    section = text[text.index("## What you should see"):]
    return section.split("```\n", 2)[1].rstrip("\n").splitlines()


def test_the_main_job_prints_exactly_what_the_readme_shows(tmp_path, capsys, monkeypatch):
    """`scripts/run_main_job.sh` without arguments is `tractor-sil compare --scenario n_shape`,
    run from the repository's root; its output is the README's, line for line (but the folder's
    time stamp)."""
    script = (ROOT / "scripts" / "run_main_job.sh").read_text()
    assert "exec tractor-sil compare --scenario n_shape" in script
    monkeypatch.chdir(ROOT)
    out = tmp_path / "compare"
    assert main(["compare", "--scenario", "n_shape", "--out", str(out)]) == 0
    captured = capsys.readouterr()
    printed = captured.err.splitlines() + captured.out.splitlines()
    expected = [re.sub(r"runs/compare-n_shape-\d{8}-\d{6}", str(out), line) for line in readme_main_job_output()]
    assert printed == expected
    assert all(len(line) < 260 for line in printed)  # one line each, warnings included
    for folder in ("paper", "paper-feasible", "improved"):
        assert (out / folder / "bag" / "metadata.yaml").exists() and (out / folder / "metrics.json").exists()
