"""``tractor-sil validate``: the simulator checked against a log. A runner bag validated against
the profile it was recorded under agrees with itself to the log's sensor noise; against another
world it does not; bad bags are one line and exit 2."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from tractor_common.topics import TOPIC_BY_KEY
from tractor_sil.analyse.validate.pipeline import validate_bag
from tractor_sil.cli.main import main
from tractor_sil.config.files import realism_path
from tractor_sil.config.realism import load_realism
from tractor_sil.record.bag import BagRecorder, read_bag, typestore

ACKERMANN = "/**:\n  ros__parameters:\n    command_interface: ackermann\n"


def noisy_profile(path: Path) -> Path:
    """rtk's world without its rate actuator's dead time and lag: its sensors' noise, the drive's
    lag, the tyres' slip."""
    text = realism_path("rtk").read_text(encoding="utf-8")
    path.write_text("\n".join(line for line in text.splitlines()
                              if not line.strip().startswith(("steer_dead_time", "steer_lag"))) + "\n", encoding="utf-8")
    return path


def record(out: Path, realism: str, *extra: str, ackermann: bool = True, duration: str = "30") -> Path:
    args = ["run", "--scenario", "curve", "--feasible-blends", "--controller", "improved", "--realism", realism,
            "--seed", "3", "--duration", duration, "--out", str(out), "--no-plots", "--quiet", *extra]
    if ackermann:
        config = out.parent / "ackermann.yaml"
        config.write_text(ACKERMANN, encoding="utf-8")
        args += ["--config", str(config)]
    assert main(args) == 0
    return out / "bag"


@pytest.fixture(scope="module")
def noisy(tmp_path_factory) -> tuple[Path, Path]:
    folder = tmp_path_factory.mktemp("validate")
    profile = noisy_profile(folder / "noisy.yaml")
    return record(folder / "run", str(profile)), profile


def test_a_bag_validated_against_its_own_world_agrees_to_its_sensor_noise(noisy):
    bag, profile = noisy
    result = validate_bag(bag, str(profile), 5.0)
    assert len(result.windows) == 6 and result.steering == "/tractor/cmd/ackermann angle targets"
    o = result.overall
    assert o["steering_angle"]["nrmse"] < 0.02 and o["yaw_rate"]["nrmse"] < 0.05 and o["heading"]["nrmse"] < 0.01
    # What remains is the log's noise: the steering sensor's (white noise and its resolution's
    # rounding, uniform: q / sqrt(12)) and the gyro's, each sample against a noise-free simulation.
    world = load_realism(profile)["dynamics_node"]
    steering_noise = math.hypot(world["steer_sensor_noise"], world["steer_sensor_resolution"] / math.sqrt(12.0))
    assert o["steering_angle"]["rms"] == pytest.approx(steering_noise, rel=0.25)
    assert o["yaw_rate"]["rms"] == pytest.approx(world["sensor_yaw_rate_noise"], rel=0.25)
    # the heading: the logged heading's noise, and the start's (each window starts on a noisy heading)
    assert o["heading"]["rms"] == pytest.approx(math.sqrt(2.0) * world["sensor_heading_noise"], rel=0.35)
    assert o["position_drift"]["max_m"] < 0.06  # 1 cm noise at the start and the end, a 5 mm wandering bias


def test_against_another_world_the_scores_are_clearly_larger(noisy):
    bag, profile = noisy
    own = validate_bag(bag, str(profile), 5.0).overall
    ideal = validate_bag(bag, "ideal", 5.0).overall  # no slip, no drive lag
    assert ideal["yaw_rate"]["nrmse"] > 4 * own["yaw_rate"]["nrmse"]
    assert ideal["heading"]["nrmse"] > 4 * own["heading"]["nrmse"]
    assert ideal["position_drift"]["max_m"] > 2 * own["position_drift"]["max_m"]


def test_rate_commands_play_open_loop_too(tmp_path):
    bag = record(tmp_path / "rate", "rtk", ackermann=False, duration="25")
    own = validate_bag(bag, "rtk", 5.0)
    assert own.steering == "/tractor/cmd/steer steering rates" and own.drive == "/tractor/cmd/drive"
    ideal = validate_bag(bag, "ideal", 5.0).overall
    assert own.overall["steering_angle"]["nrmse"] < 0.03 and own.overall["yaw_rate"]["nrmse"] < 0.05
    for key in ("steering_angle", "yaw_rate", "heading"):
        assert ideal[key]["nrmse"] > 5 * own.overall[key]["nrmse"], key


def test_the_command_prints_the_summary_and_writes_json_and_figure(noisy, tmp_path, capsys):
    bag, profile = noisy
    out = tmp_path / "v"
    assert main(["validate", str(bag), "--realism", str(profile), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "steering angle NRMSE 0.0" in printed and "(worst window" in printed and "position drift" in printed
    document = json.loads((out / "validation.json").read_text(encoding="utf-8"))
    assert len(document["windows"]) == 6 and document["windows"][1]["start_s"] == pytest.approx(5.0)
    assert set(document["windows"][0]["nrmse"]) == {"steering_angle", "yaw_rate", "heading"}
    assert (out / "validate.png").stat().st_size > 10_000
    # a second run into the same folder would mix with the first
    assert main(["validate", str(bag), "--realism", str(profile), "--out", str(out)]) == 2
    assert "holds an earlier validation" in capsys.readouterr().err


def test_only_the_engaged_time_is_played(tmp_path):
    bag = record(tmp_path / "engaged", "ideal", "--disengage-at", "8", "--engage-at", "14", duration="24")
    result = validate_bag(bag, "ideal", 5.0)
    starts = [r.start_s for r in result.windows]
    assert starts == pytest.approx([0.0, 5.0, 14.0, 19.0])
    assert all(not (8.0 < r.start_s + r.duration_s / 2 < 14.0) for r in result.windows)
    assert any("not engaged left out" in note for note in result.notes)
    assert result.overall["steering_angle"]["nrmse"] < 1e-3  # the ideal world replays itself


def test_a_window_shorter_than_a_few_samples_is_skipped_and_said(noisy):
    bag, profile = noisy
    result = validate_bag(bag, str(profile), 7.48)  # 29.96 s of odometry: four windows, 0.04 s left over
    assert len(result.windows) == 4
    assert len(result.skipped) == 1 and "too short to score" in result.skipped[0]


def _bag_without(source: Path, out: Path, leave_out: set[str]) -> Path:
    """A copy of ``source`` without the topics ``leave_out``."""
    opened = read_bag(source)
    topics = [spec for key, spec in TOPIC_BY_KEY.items() if spec.name in opened.topic_types and spec.name not in leave_out]
    store = typestore()
    with BagRecorder(out, store, topics) as recorder:
        by_name = {spec.name: spec for spec in topics}
        for message in opened.messages:
            if message.topic in by_name:
                recorder.write(by_name[message.topic], message.log_time_ns, message.message)
    return out


@pytest.mark.parametrize("missing,words", [
    ({"/tractor/cmd/ackermann", "/tractor/cmd/steer"}, "no steering commands: topic /tractor/cmd/ackermann"),
    ({"/tractor/joint_states"}, "no steering angle: topic /tractor/joint_states"),
])
def test_a_bag_without_steering_commands_or_angle_is_one_line_and_exit_2(noisy, tmp_path, capsys, missing, words):
    bag = _bag_without(noisy[0], tmp_path / "cut", missing)
    out = tmp_path / "out"
    assert main(["validate", str(bag), "--realism", "ideal", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0] and str(bag) in err[0]
    assert not out.exists()  # nothing written half


def test_bad_options_are_one_line_and_exit_2(noisy, tmp_path, capsys):
    bag, _ = noisy
    for args, words in ((["--realism", "nosuch"], "realism"), (["--realism", "ideal", "--window", "0"], "--window"),
                        (["--realism", "ideal", "--window", "0.02"], "no window of 0.02 s")):
        assert main(["validate", str(bag), *args, "--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and words in err[0], err
    assert not (tmp_path / "o").exists()


def test_the_simulation_starts_each_window_on_the_logs_state(noisy):
    bag, profile = noisy
    result = validate_bag(bag, str(profile), 5.0)
    for r in result.windows:
        assert r.simulated["x"][0] == pytest.approx(r.logged["x"][0], abs=1e-9)
        assert r.simulated["heading"][0] == pytest.approx(r.logged["heading"][0], abs=1e-9)
        assert r.simulated["steering_angle"][0] == pytest.approx(r.logged["steering_angle"][0], abs=1e-9)
    assert np.all(np.diff([r.start_s for r in result.windows]) == pytest.approx(5.0))
