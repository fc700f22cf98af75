"""``tractor-sil validate``: the simulator checked against a log. A runner bag validated against
the profile it was recorded under agrees with itself to the log's sensor noise; against another
world it does not; bad bags are one line and exit 2."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from tractor_common.topics import TOPIC_BY_KEY
from tractor_sil.analyse.validate.log import log_from_bag
from tractor_sil.analyse.validate.pipeline import validate_bag, validate_log
from tractor_sil.cli.main import main
from tractor_sil.config.files import realism_path
from tractor_sil.config.realism import load_realism
from tractor_sil.record.bag import BagRecorder, read_bag, typestore

ROOT = Path(__file__).resolve().parents[1]


def slower_servo(path: Path) -> Path:
    """servo.yaml with twice its dead time and a lag more than twice as long: a slower steering."""
    text = realism_path("servo").read_text(encoding="utf-8")
    text = text.replace("steer_servo_time_constant: 0.13 ", "steer_servo_time_constant: 0.3 ")
    text = text.replace("steer_servo_dead_time: 0.1 ", "steer_servo_dead_time: 0.2 ")
    path.write_text(text, encoding="utf-8")
    world = load_realism(path)["dynamics_node"]
    assert (world["steer_servo_dead_time"], world["steer_servo_time_constant"]) == (0.2, 0.3)
    return path


def record(out: Path, realism: str, *extra: str, ackermann: bool = True, duration: str = "30") -> Path:
    args = ["run", "--scenario", "curve", "--feasible-blends", "--controller", "improved", "--realism", realism,
            "--seed", "3", "--duration", duration, "--out", str(out), "--no-plots", "--quiet", *extra]
    if ackermann:
        args += ["--command-interface", "ackermann"]
    assert main(args) == 0
    return out / "bag"


@pytest.fixture(scope="module")
def noisy(tmp_path_factory) -> tuple[Path, Path]:
    """An angle-commanded tractor with an angle servo and rtk's sensors (servo.yaml), recorded."""
    folder = tmp_path_factory.mktemp("validate")
    return record(folder / "run", "servo"), realism_path("servo")


def test_a_bag_validated_against_its_own_world_agrees_to_its_sensor_noise(noisy):
    bag, profile = noisy
    result = validate_bag(bag, str(profile), 5.0)
    assert len(result.windows) == 6 and result.steering == "/tractor/cmd/ackermann angle targets"
    o = result.overall
    assert o["steering_angle"]["nrmse"] < 0.02 and o["yaw_rate"]["nrmse"] < 0.05 and o["heading"]["nrmse"] < 0.01
    # What remains is the log's noise, each sample against a noise-free simulation: the steering
    # sensor's (white noise and its resolution's rounding, uniform: q / sqrt(12)) and the gyro's.
    world = load_realism(profile)["dynamics_node"]
    steering_noise = math.hypot(world["steer_sensor_noise"], world["steer_sensor_resolution"] / math.sqrt(12.0))
    assert o["steering_angle"]["rms"] == pytest.approx(steering_noise, rel=0.25)
    assert o["yaw_rate"]["rms"] == pytest.approx(world["sensor_yaw_rate_noise"], rel=0.25)
    # the heading: the logged heading's white noise and its wandering bias (steady spread
    # walk sqrt(T / 2)), which the window's start (a line through the log) mostly leaves out
    bias = world["sensor_heading_bias_walk"] * math.sqrt(world["sensor_bias_time_constant"] / 2.0)
    assert o["heading"]["rms"] == pytest.approx(math.hypot(world["sensor_heading_noise"], bias), rel=0.25)
    assert o["position_drift"]["max_m"] < 0.06  # 1 cm noise at the start and the end, a 5 mm wandering bias


def test_against_another_world_the_scores_are_clearly_larger(noisy, tmp_path):
    bag, profile = noisy
    own = validate_bag(bag, str(profile), 5.0).overall
    slower = validate_bag(bag, str(slower_servo(tmp_path / "slower.yaml")), 5.0).overall
    ideal = validate_bag(bag, "ideal", 5.0).overall  # no servo: the wheels at the target at the rate limit, no slip
    for other in (slower, ideal):
        assert other["steering_angle"]["nrmse"] > 10 * own["steering_angle"]["nrmse"]
        assert other["yaw_rate"]["nrmse"] > 4 * own["yaw_rate"]["nrmse"]
        assert other["heading"]["nrmse"] > 4 * own["heading"]["nrmse"]
        assert other["position_drift"]["max_m"] > 2 * own["position_drift"]["max_m"]


def test_rate_commands_play_open_loop_too(tmp_path):
    bag = record(tmp_path / "rate", "rtk", ackermann=False, duration="25")
    own = validate_bag(bag, "rtk", 5.0)
    assert own.steering == "/tractor/cmd/steer steering rates" and own.drive == "/tractor/cmd/drive"
    ideal = validate_bag(bag, "ideal", 5.0).overall
    assert own.overall["steering_angle"]["nrmse"] < 0.03 and own.overall["yaw_rate"]["nrmse"] < 0.05
    for key in ("steering_angle", "yaw_rate", "heading"):
        assert ideal[key]["nrmse"] > 5 * own.overall[key]["nrmse"], key
    # through an ECU's CSV of rate commands: import-log writes the measured speed as the drive
    # command of a log without one, so validate imposes it
    columns = tmp_path / "rate.yaml"
    text = (ROOT / "config" / "logs" / "example.yaml").read_text(encoding="utf-8").replace("wheelbase: 2.9", "wheelbase: 2.0")
    columns.write_text("\n".join('steering_command: {column: "steer_rate", unit: deg/s, kind: rate, scale: -1}'
                                 if line.startswith("steering_command:") else line for line in text.splitlines()) + "\n",
                       encoding="utf-8")
    assert main(["export-log", str(bag), "--columns", str(columns), "--out", str(tmp_path / "log.csv"), "--quiet"]) == 0
    assert main(["import-log", str(tmp_path / "log.csv"), "--columns", str(columns), "--out", str(tmp_path / "log"),
                 "--quiet"]) == 0
    imported = validate_bag(tmp_path / "log", "rtk", 5.0)
    assert imported.steering == "/tractor/cmd/steer steering rates" and imported.drive.startswith("the logged speed")
    assert imported.overall["steering_angle"]["nrmse"] < 0.04 and imported.overall["yaw_rate"]["nrmse"] < 0.06
    assert validate_bag(tmp_path / "log", "ideal", 5.0).overall["steering_angle"]["nrmse"] > 5 * (
        imported.overall["steering_angle"]["nrmse"])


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
    # the ideal world replays itself, but for the start state: a parabola through the log about
    # each window's start, which misses a kink (the steering reaching its rate limit) by a little
    assert result.overall["steering_angle"]["nrmse"] < 5e-3 and result.overall["yaw_rate"]["nrmse"] < 1e-2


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
    """From the log's state, its sensors' noise filtered out: closer to the true tractor's
    (/tractor/ground_truth/odom, which validate never reads) than the sample there."""
    bag, profile = noisy
    result = validate_bag(bag, str(profile), 5.0)
    origin = log_from_bag(bag).origin_ns  # the windows' times count from it, on the stamps' clock
    truth = {m.message.header.stamp.sec * 10**9 + m.message.header.stamp.nanosec - origin: m.message.pose.pose.position.x
             for m in read_bag(bag, ["/tractor/ground_truth/odom"]).messages}
    start_error, sample_error = [], []
    for r in result.windows:
        assert r.simulated["x"][0] == pytest.approx(r.logged["x"][0], abs=0.03)  # 1 cm noise
        assert r.simulated["heading"][0] == pytest.approx(r.logged["heading"][0], abs=math.radians(0.5))
        assert r.simulated["steering_angle"][0] == pytest.approx(r.logged["steering_angle"][0], abs=math.radians(0.3))
        true_x = truth[round(r.odom_t[0] * 1e9)]
        start_error.append(abs(r.simulated["x"][0] - true_x))
        sample_error.append(abs(r.logged["x"][0] - true_x))
    assert np.mean(start_error) < 0.7 * np.mean(sample_error)
    assert np.all(np.diff([r.start_s for r in result.windows]) == pytest.approx(5.0))


def test_an_imported_log_validates_through_the_csv_path(noisy, tmp_path):
    """runner bag -> export-log CSV (an ECU's columns) -> import-log -> validate: a log's bag
    (absolute times, no drive command, no angle velocity in its targets) plays as the runner's."""
    bag, profile = noisy
    columns = tmp_path / "ecu.yaml"
    text = (ROOT / "config" / "logs" / "example.yaml").read_text(encoding="utf-8")
    columns.write_text(text.replace("tractor: {wheelbase: 2.9}", "tractor: {wheelbase: 2.0}"), encoding="utf-8")
    assert main(["export-log", str(bag), "--columns", str(columns), "--out", str(tmp_path / "log.csv"), "--quiet"]) == 0
    assert main(["import-log", str(tmp_path / "log.csv"), "--columns", str(columns), "--out", str(tmp_path / "log"),
                 "--quiet"]) == 0
    imported = validate_bag(tmp_path / "log", str(profile), 5.0)
    assert imported.drive.startswith("the logged speed, imposed") and any("wheelbase 2 m" in n for n in imported.notes)
    assert imported.steering == "/tractor/cmd/ackermann angle targets" and len(imported.windows) == 6
    # The runner's Ackermann targets carry the controller's rate as their angle velocity, which
    # caps the servo's; a CSV has no such column, so the imported targets are followed at the
    # servo's own limit; and it has no speed command, so the logged speed is imposed. Without the
    # caps and with the speed imposed, the runner's bag scores as the imported one, window by
    # window: what is left is the row clock (a target logged up to a row after it was sent).
    runner = log_from_bag(bag)
    runner.steering.values["velocity"][:] = 0.0
    runner.drive = None
    uncapped = validate_log(runner, str(profile), 5.0)
    for a, b in zip(uncapped.windows, imported.windows):
        assert a.start_s == pytest.approx(b.start_s)
        for key in ("steering_angle", "yaw_rate", "heading"):
            assert b.nrmse[key] == pytest.approx(a.nrmse[key], rel=0.2, abs=0.01), (a.start_s, key)
        assert b.drift_m == pytest.approx(a.drift_m, abs=0.04)
    # the same log on absolute epoch time (as an ECU writes it) validates the same, its windows'
    # times counted from its start
    rows = (tmp_path / "log.csv").read_text(encoding="utf-8").splitlines()
    epoch = [rows[0]] + [",".join([str(int(r.split(",")[0]) + 1_766_400_000), *r.split(",")[1:]]) for r in rows[1:]]
    (tmp_path / "epoch.csv").write_text("\n".join(epoch) + "\n", encoding="utf-8")
    assert main(["import-log", str(tmp_path / "epoch.csv"), "--columns", str(columns), "--out", str(tmp_path / "epoch"),
                 "--quiet"]) == 0
    on_epoch = validate_bag(tmp_path / "epoch", str(profile), 5.0)
    assert [r.start_s for r in on_epoch.windows] == pytest.approx([r.start_s for r in imported.windows])
    assert on_epoch.overall == imported.overall


def test_a_bag_never_engaged_is_one_line_and_exit_2(tmp_path, capsys):
    bag = record(tmp_path / "off", "ideal", "--disengage-at", "0", duration="3")
    assert main(["validate", str(bag), "--realism", "ideal", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "never engaged" in err[0]
    assert not (tmp_path / "o").exists()


def test_a_signal_the_log_lacks_is_not_scored(noisy, tmp_path):
    """A log without a gyro: import-log writes no yaw rate (0 in the odometry), validate says so."""
    from tractor_sil.analyse.validate.report import summary_lines

    bag, profile = noisy
    columns = tmp_path / "no_gyro.yaml"
    text = (ROOT / "config" / "logs" / "example.yaml").read_text(encoding="utf-8")
    columns.write_text("\n".join(line for line in text.replace("wheelbase: 2.9", "wheelbase: 2.0").splitlines()
                                 if not line.startswith("yaw_rate:")) + "\n", encoding="utf-8")
    assert main(["export-log", str(bag), "--columns", str(columns), "--out", str(tmp_path / "log.csv"), "--quiet"]) == 0
    assert main(["import-log", str(tmp_path / "log.csv"), "--columns", str(columns), "--out", str(tmp_path / "log"),
                 "--quiet"]) == 0
    result = validate_bag(tmp_path / "log", str(profile), 5.0, tmp_path / "out")
    assert result.overall["yaw_rate"]["not_in_log"] and all(r.nrmse["yaw_rate"] is None for r in result.windows)
    assert result.overall["steering_angle"]["nrmse"] < 0.2 and result.overall["heading"]["nrmse"] is not None
    assert "yaw rate: not in the log, not scored" in summary_lines(result)
    assert any("no yaw rate" in note for note in result.notes)
    document = json.loads((tmp_path / "out" / "validation.json").read_text(encoding="utf-8"))
    assert document["overall"]["yaw_rate"]["nrmse"] is None and document["windows"][0]["rms"]["yaw_rate"] is None


def test_a_gap_in_the_log_restarts_the_windows_after_it(noisy, tmp_path):
    bag, profile = noisy
    columns = tmp_path / "ecu.yaml"
    text = (ROOT / "config" / "logs" / "example.yaml").read_text(encoding="utf-8")
    columns.write_text(text.replace("wheelbase: 2.9", "wheelbase: 2.0"), encoding="utf-8")
    assert main(["export-log", str(bag), "--columns", str(columns), "--out", str(tmp_path / "log.csv"), "--quiet"]) == 0
    rows = (tmp_path / "log.csv").read_text(encoding="utf-8").splitlines()
    (tmp_path / "gap.csv").write_text("\n".join(rows[:601] + rows[701:]) + "\n", encoding="utf-8")  # 12.0-13.98 s gone
    assert main(["import-log", str(tmp_path / "gap.csv"), "--columns", str(columns), "--out", str(tmp_path / "log"),
                 "--quiet"]) == 0
    result = validate_bag(tmp_path / "log", str(profile), 5.0)
    assert [r.start_s for r in result.windows] == pytest.approx([0.0, 5.0, 10.0, 14.0, 19.0, 24.0, 29.0])
    assert result.windows[2].duration_s == pytest.approx(1.98)  # to the last row before the gap
    assert any("pauses longer than 0.5 s" in note and "2 stretches" in note for note in result.notes)


def test_a_log_faster_than_the_default_tractors_speed_limit_does_not_fall_behind(tmp_path):
    """An imported log at 3.1 m/s (above config/tractor.yaml's max_speed of 3 m/s), its speed
    imposed: the simulated tractor keeps up with the logged positions (clipped to 3 m/s within
    every physics step it fell 0.7 % behind: 0.22 m per 10 s)."""
    from tractor_sil.record.log_import import import_log

    rng = np.random.default_rng(5)
    rows = ["t,cmd,steer,v,e,n,hdg"]
    for k in range(600):  # 12 s at 50 Hz, straight north-east at 3.1 m/s
        t = k / 50.0
        rows.append(f"{t:.2f},0.0,{rng.normal(0, 0.05):.3f},{3.1 + rng.normal(0, 0.01):.4f},"
                    f"{3.1 * t * math.cos(0.5) + rng.normal(0, 0.01):.4f},"
                    f"{3.1 * t * math.sin(0.5) + rng.normal(0, 0.01):.4f},{90.0 - math.degrees(0.5):.3f}")
    (tmp_path / "log.csv").write_text("\n".join(rows) + "\n", encoding="utf-8")
    (tmp_path / "m.yaml").write_text(
        "time: {column: t, unit: s}\nsteering_command: {column: cmd, unit: deg, kind: angle}\n"
        "steering_angle: {column: steer, unit: deg}\nspeed: {column: v, unit: m/s}\nposition: {east: e, north: n}\n"
        "heading: {column: hdg, unit: deg, convention: compass}\ntractor: {wheelbase: 2.9}\n", encoding="utf-8")
    import_log(tmp_path / "log.csv", tmp_path / "m.yaml", tmp_path / "bag")
    result = validate_bag(tmp_path / "bag", "ideal", 10.0)
    assert any("max_speed 3 m/s: raised to" in note for note in result.notes), result.notes
    along = [math.sqrt(max(w.drift_m ** 2 - w.cross_drift_m ** 2, 0.0)) for w in result.windows]
    assert result.windows and max(along) < 0.05, along


def test_a_flipped_yaw_rate_sign_is_said(noisy, tmp_path):
    """The same exported log imported with the gyro's scale -1 left out: its yaw rate scores
    about 2 (the signature of a flipped sign), and validate says so; the right map says nothing."""
    bag, profile = noisy
    text = (ROOT / "config" / "logs" / "example.yaml").read_text(encoding="utf-8")
    text = text.replace("tractor: {wheelbase: 2.9}", "tractor: {wheelbase: 2.0}")
    right, wrong = tmp_path / "right.yaml", tmp_path / "wrong.yaml"
    right.write_text(text, encoding="utf-8")
    wrong.write_text(text.replace('yaw_rate: {column: "gyro_z", unit: deg/s, scale: -1}',
                                  'yaw_rate: {column: "gyro_z", unit: deg/s}'), encoding="utf-8")
    assert main(["export-log", str(bag), "--columns", str(right), "--out", str(tmp_path / "log.csv"), "--quiet"]) == 0
    for cmap in (right, wrong):
        assert main(["import-log", str(tmp_path / "log.csv"), "--columns", str(cmap), "--out",
                     str(tmp_path / cmap.stem), "--quiet"]) == 0
    said = [n for n in validate_bag(tmp_path / "wrong", str(profile), 5.0).notes if "turns against" in n]
    assert len(said) == 1 and said[0].startswith("the logged yaw_rate turns against the simulated one"), said
    assert not [n for n in validate_bag(tmp_path / "right", str(profile), 5.0).notes if "turns against" in n]
