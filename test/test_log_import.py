"""tractor-sil import-log and export-log: a simulator bag through a CSV in an ECU's units and
conventions and back gives the same signals; each convention of the column map (compass
heading, km/h, the antenna's lever arm, two-column time, curvature and rate commands, reverse)
lands in the contract's frames; an NMEA 0183 file becomes ENU odometry; each bad map or log is
one line, exit 2, and nothing written."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from tractor_common.topics import STEER_JOINT
from tractor_sil.cli.main import main
from tractor_sil.record.bag import read_bag
from tractor_sil.record.log_export import export_log, read_bag_signals
from tractor_sil.record.log_import import import_log
from tractor_sil.run.session import run_scenario

ECU_MAP = """\
time: {seconds: "t_s", nanoseconds: "t_ns"}
steering_command: {column: "steer_target", unit: deg, kind: angle, scale: -1}
steering_angle: {column: "steer_meas", unit: deg, scale: -1, offset: 0.01}
speed: {column: "gnss_speed", unit: km/h}
position: {east: "ant_e", north: "ant_n", unit: m}
heading: {column: "gnss_course", unit: deg, convention: compass}
yaw_rate: {column: "gyro_z", unit: deg/s, scale: -1}
engaged: {column: "state", values: [3]}
antenna: {x: 1.2, y: 0.3, z: 3.0}
tractor: {wheelbase: 2.0}
delimiter: ";"
"""

SIMPLE_MAP = """\
time: {column: t, unit: s}
steering_command: {column: cmd, unit: deg, kind: angle}
steering_angle: {column: steer, unit: deg}
speed: {column: v, unit: km/h}
position: {east: e, north: n}
heading: {column: hdg, unit: deg, convention: compass}
"""


def messages(bag: Path) -> dict[str, list]:
    found: dict[str, list] = {}
    for message in read_bag(bag).messages:
        found.setdefault(message.topic, []).append(message)
    return found


def write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def simple_log(path: Path, rows: int = 100, rate: float = 50.0, hdg: float = 90.0, v: float = 3.6,
               extra: str = "") -> Path:
    lines = ["t,cmd,steer,v,e,n,hdg"]
    for i in range(rows):
        t = i / rate
        lines.append(f"{t:.6f},{math.sin(t):.4f},{math.sin(t - 0.1):.4f},{v},{t * v / 3.6:.4f},0.0,{hdg}")
    return write(path, "\n".join(lines) + "\n" + extra)


@pytest.fixture(scope="module")
def sim_bag(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("sim")
    config = write(folder / "ackermann.yaml", "dynamics_node:\n  ros__parameters:\n    command_interface: ackermann\n"
                   "controller_node:\n  ros__parameters:\n    command_interface: ackermann\n")
    run_scenario("curve", config=[config], out_dir=folder / "run", duration=12.0, plots=False, realism="rtk",
                 feasible_blends=True)
    return folder / "run" / "bag"


def test_a_simulator_bag_survives_a_round_trip_through_an_ecu_csv(sim_bag, tmp_path):
    cmap = write(tmp_path / "ecu.yaml", ECU_MAP)
    export_log(sim_bag, cmap, tmp_path / "log.csv")
    header = (tmp_path / "log.csv").read_text().splitlines()[0]
    assert header.split(";") == ["t_s", "t_ns", "steer_meas", "gnss_speed", "gyro_z", "gnss_course", "steer_target",
                                 "ant_e", "ant_n", "state"]
    summary = import_log(tmp_path / "log.csv", cmap, tmp_path / "bag")
    original, imported = read_bag_signals(sim_bag), read_bag_signals(tmp_path / "bag")
    rows = original.clocks["joint_states"]
    assert summary.table.rows == len(rows) and summary.table.dropped == 0
    assert np.array_equal(imported.clocks["odom"], rows)  # the time exact to the nanosecond
    for name, tolerance in (("steering_angle", 1e-12), ("east", 1e-9), ("north", 1e-9), ("yaw", 1e-9),
                            ("speed", 1e-12), ("yaw_rate", 1e-12), ("command_angle", 0.0), ("engaged", 0.0)):
        stamps, values = original.series[name]
        expected = values[np.searchsorted(stamps, rows, side="right") - 1]
        got = imported.series[name][1]
        difference = np.abs(np.angle(np.exp(1j * (got - expected)))) if name == "yaw" else np.abs(got - expected)
        assert difference.max() <= tolerance, name
    assert np.ptp(original.series["command_angle"][1]) > 0.1  # the curve moved the steering
    # and back again: the imported bag exports the same CSV
    export_log(tmp_path / "bag", cmap, tmp_path / "again.csv")
    first = np.genfromtxt(tmp_path / "log.csv", delimiter=";", skip_header=1)
    second = np.genfromtxt(tmp_path / "again.csv", delimiter=";", skip_header=1)
    assert np.allclose(first, second, rtol=0.0, atol=1e-9)


def test_the_bag_follows_the_contract_and_carries_the_logs_identity(sim_bag, tmp_path):
    cmap = write(tmp_path / "ecu.yaml", ECU_MAP)
    export_log(sim_bag, cmap, tmp_path / "log.csv")
    import_log(tmp_path / "log.csv", cmap, tmp_path / "bag")
    found = messages(tmp_path / "bag")
    assert set(found) == {"/tractor/parameters", "/tractor/odom", "/tractor/joint_states", "/tractor/cmd/ackermann",
                          "/tractor/imu/data", "/tractor/engaged"}
    joint = found["/tractor/joint_states"][0].message
    assert list(joint.name) == [STEER_JOINT]  # no wheel speed logged: no rear_wheel
    odom = found["/tractor/odom"][5]
    assert odom.message.header.frame_id == "odom" and odom.message.child_frame_id == "base_link"
    assert odom.log_time_ns == odom.message.header.stamp.sec * 10**9 + odom.message.header.stamp.nanosec
    import json

    identity = json.loads(found["/tractor/parameters"][0].message.data)
    assert identity["node"] == "log_import"
    values = identity["parameters"]
    assert values["steering_command_kind"] == "angle" and values["wheelbase"] == 2.0
    assert values["antenna"] == [1.2, 0.3, 3.0] and len(values["segments"]) == 1
    assert "roll" in values["signals_missing"] and "heading" in values["signals_present"]


def test_compass_heading_km_per_hour_and_the_lever_arm(tmp_path):
    # heading north (compass 0) at 7.2 km/h, the antenna 1.5 m ahead and 0.5 m left of the rear axle
    lines = ["t;v;e;n;hdg"] + [f"{i * 0.1:.1f};7.2;10.0;{20.0 + 0.2 * i:.1f};0.0" for i in range(20)]
    log = write(tmp_path / "log.csv", "\n".join(lines) + "\n")
    cmap = write(tmp_path / "map.yaml", "time: {column: t, unit: s}\nspeed: {column: v, unit: km/h}\n"
                 "position: {east: e, north: n}\nheading: {column: hdg, unit: deg, convention: compass}\n"
                 "antenna: {x: 1.5, y: 0.5}\n")
    import_log(log, cmap, tmp_path / "bag")
    odom = messages(tmp_path / "bag")["/tractor/odom"]
    first = odom[0].message
    q = first.pose.pose.orientation
    assert math.isclose(2.0 * math.atan2(q.z, q.w), math.pi / 2.0, abs_tol=1e-12)  # north is ENU yaw pi/2
    assert math.isclose(first.twist.twist.linear.x, 2.0, abs_tol=1e-12)  # 7.2 km/h
    # facing north, x forward is north and y left is west: the rear axle is 1.5 m south, 0.5 m east
    assert math.isclose(first.pose.pose.position.x, 10.5, abs_tol=1e-9)
    assert math.isclose(first.pose.pose.position.y, 18.5, abs_tol=1e-9)


def test_two_column_time_keeps_every_nanosecond_and_epoch_time(tmp_path):
    lines = ["sec,nsec,steer"] + [f"1700000000,{i * 20_000_001},{i * 0.01}" for i in range(10)]
    log = write(tmp_path / "log.csv", "\n".join(lines) + "\n")
    cmap = write(tmp_path / "map.yaml", "time: {seconds: sec, nanoseconds: nsec}\n"
                 "steering_angle: {column: steer, unit: rad}\n")
    summary = import_log(log, cmap, tmp_path / "bag")
    stamps = [m.log_time_ns for m in messages(tmp_path / "bag")["/tractor/joint_states"]]
    assert stamps == [1_700_000_000 * 10**9 + i * 20_000_001 for i in range(10)]
    assert summary.missing == ["steering_command", "speed", "speed_command", "position", "heading", "yaw_rate",
                               "roll", "pitch", "wheel_speed", "engaged", "direction"]


def test_curvature_and_rate_commands_and_reverse(tmp_path):
    lines = ["t,kappa,gear,v"] + [f"{i * 0.02:.2f},{0.1 * (i % 5)},{'R' if i >= 5 else 'F'},1.0" for i in range(10)]
    log = write(tmp_path / "log.csv", "\n".join(lines) + "\n")
    cmap = write(tmp_path / "map.yaml", "time: {column: t}\nsteering_command: {column: kappa, kind: curvature, unit: 1/m}\n"
                 "speed: {column: v}\ndirection: {column: gear, reverse: [R]}\ntractor: {wheelbase: 3.0}\n")
    summary = import_log(log, cmap, tmp_path / "bag")
    found = messages(tmp_path / "bag")
    angles = [m.message.drive.steering_angle for m in found["/tractor/cmd/ackermann"]]
    assert np.allclose(angles, np.arctan(3.0 * 0.1 * (np.arange(10) % 5)), atol=1e-6)  # float32
    speeds = [m.message.twist.twist.linear.x for m in found["/tractor/odom"]]
    assert speeds == [1.0] * 5 + [-1.0] * 5
    assert "atan(curvature * 3 m)" in "\n".join(summary.lines())
    rate = write(tmp_path / "rate.yaml", "time: {column: t}\nsteering_command: {column: kappa, kind: rate, unit: deg/s}\n")
    import_log(log, rate, tmp_path / "rate_bag")
    steer = [m.message.data for m in messages(tmp_path / "rate_bag")["/tractor/cmd/steer"]]
    assert np.allclose(steer, np.radians(0.1 * (np.arange(10) % 5)))


def test_nan_rows_are_dropped_and_gaps_split_segments(tmp_path, capsys):
    lines = ["t,cmd,steer,v,e,n,hdg"]
    for i in range(60):
        t = i * 0.02 + (2.0 if i >= 30 else 0.0)  # a 2 s gap after row 30
        steer = "NaN" if i in (7, 8) else ("" if i == 40 else "0.5")
        lines.append(f"{t:.2f},0.4,{steer},3.6,{i * 0.02},0,90")
    log = write(tmp_path / "log.csv", "\n".join(lines) + "\n")
    cmap = write(tmp_path / "map.yaml", SIMPLE_MAP + "max_gap: 1.0\n")
    assert main(["import-log", str(log), "--columns", str(cmap), "--out", str(tmp_path / "bag")]) == 0
    out = capsys.readouterr().out
    assert "dropped: 3 rows" in out and "segments: 2" in out and "0.00-0.58 s, 2.60-3.18 s" in out
    assert "missing: speed_command, yaw_rate" in out


def test_a_log_of_3000_rows_at_50_hz_imports(tmp_path):
    log = simple_log(tmp_path / "log.csv", rows=3000)
    summary = import_log(log, write(tmp_path / "map.yaml", SIMPLE_MAP), tmp_path / "bag")
    assert summary.table.rows == 3000 and math.isclose(summary.rate_hz, 50.0, rel_tol=1e-6)
    assert summary.counts["/tractor/odom"] == 3000 and summary.counts["/tractor/cmd/ackermann"] == 3000


def nmea_lines(rows: int, bad: int) -> list[str]:
    from pynmeagps import NMEAMessage

    lines = []
    for i in range(rows):
        time = f"12:00:{i * 0.1:04.1f}"
        lat, lon = 52.0 + i * 1e-6, 5.6  # due north, 0.111 m a step at 10 Hz
        for message in (
            NMEAMessage("GN", "GGA", 0, time=time, lat=lat, NS="N", lon=lon, EW="E", quality=4, numSV=14, HDOP=0.7,
                        alt=10.0, altUnit="M", sep=47.0, sepUnit="M"),
            NMEAMessage("GN", "RMC", 0, time=time, date="2024-05-01", status="A", lat=lat, NS="N", lon=lon, EW="E",
                        spd=2.16, cog=0.5, posMode="R"),
            NMEAMessage("GN", "HDT", 0, headingT=0.0),
        ):
            lines.append(message.serialize().decode().strip())
    lines[bad] = lines[bad][:-2] + ("00" if not lines[bad].endswith("00") else "11")  # a wrong checksum
    return lines


def test_an_nmea_recording_becomes_enu_odometry(tmp_path, capsys):
    log = write(tmp_path / "gnss.nmea", "\n".join(nmea_lines(30, bad=4)) + "\n")
    cmap = write(tmp_path / "antenna.yaml", "origin: {latitude: 52.0, longitude: 5.6}\nantenna: {x: 1.0, y: 0.0}\n")
    assert main(["import-log", str(log), "--columns", str(cmap), "--out", str(tmp_path / "bag")]) == 0
    out = capsys.readouterr().out
    assert "NMEA 0183" in out and "1 sentences failed their checksum" in out and "10.0 Hz" in out
    odom = messages(tmp_path / "bag")["/tractor/odom"]
    assert odom[0].log_time_ns == 1714564800 * 10**9  # 2024-05-01 12:00:00 UTC
    last = odom[-1].message
    q = last.pose.pose.orientation
    assert math.isclose(2.0 * math.atan2(q.z, q.w), math.pi / 2.0, abs_tol=1e-9)  # HDT 0: north
    assert math.isclose(last.twist.twist.linear.x, 2.16 * 1852.0 / 3600.0, rel_tol=1e-9)  # knots
    # 29 steps of 1e-6 deg of latitude (0.1113 m at 52 deg) north, less the 1 m lever arm
    assert math.isclose(last.pose.pose.position.y, 29 * 0.11131 - 1.0, abs_tol=0.003)
    assert abs(last.pose.pose.position.x) < 1e-6


BAD_LOGS = {
    "unknown key": ("time: {column: t}\nsteering_angel: {column: steer, unit: deg}\n", None,
                    "map.yaml: unknown key 'steering_angel'; did you mean 'steering_angle'?"),
    "unknown column": (SIMPLE_MAP.replace("column: steer,", "column: steering,"), None,
                       "log.csv: column 'steering' (steering_angle) is not in the log; did you mean 'steer'? "
                       "(its columns: t, cmd, steer, v, e, n, hdg)"),
    "unknown unit": (SIMPLE_MAP.replace("unit: km/h", "unit: kmh"), None,
                     "map.yaml: speed.unit: unknown unit 'kmh'; did you mean 'km/h'? (expected m/s | km/h | knot | mph)"),
    "unknown convention": (SIMPLE_MAP.replace("compass", "north"), None,
                           "map.yaml: heading.convention: unknown convention 'north' (expected compass | enu)"),
    "curvature without a wheelbase": (SIMPLE_MAP.replace("kind: angle", "kind: curvature, unit: 1/m")
                                      .replace("unit: deg, kind", "kind"), None,
                                      "steering_command.kind curvature needs tractor.wheelbase"),
    "text in a number column": (SIMPLE_MAP, "12.5,0.1,left,3.6,0,0,90\n",
                                "log.csv:102: column 'steer' (steering_angle): expected a number, got 'left'"),
    "time running backwards": (SIMPLE_MAP, "1.5,0.1,0.1,3.6,0,0,90\n",
                               "log.csv:102: time runs backwards (1.500000 s after 1.980000 s on the row before)"),
}


@pytest.mark.parametrize("case", list(BAD_LOGS))
def test_a_bad_map_or_log_is_one_line_exit_2_and_nothing_written(tmp_path, capsys, case):
    text, extra, expected = BAD_LOGS[case]
    log = simple_log(tmp_path / "log.csv", extra=extra or "")
    cmap = write(tmp_path / "map.yaml", text)
    before = sorted(tmp_path.iterdir())
    assert main(["import-log", str(log), "--columns", str(cmap), "--out", str(tmp_path / "bag")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and expected in err, err
    assert sorted(tmp_path.iterdir()) == before  # no bag, no scratch folder


def test_an_existing_out_is_refused_for_both_commands(sim_bag, tmp_path, capsys):
    log = simple_log(tmp_path / "log.csv")
    cmap = write(tmp_path / "map.yaml", SIMPLE_MAP)
    (tmp_path / "bag").mkdir()
    (tmp_path / "bag" / "keep.txt").write_text("mine")
    assert main(["import-log", str(log), "--columns", str(cmap), "--out", str(tmp_path / "bag")]) == 2
    assert "exists already; choose another --out" in capsys.readouterr().err
    assert main(["export-log", str(sim_bag), "--columns", str(cmap), "--out", str(log)]) == 2
    assert "exists already" in capsys.readouterr().err
    assert (tmp_path / "bag" / "keep.txt").read_text() == "mine" and log.read_text().startswith("t,cmd")


def test_the_example_map_reads_the_example_log(tmp_path):
    from tractor_sil.config.files import config_dir

    folder = config_dir() / "logs"
    summary = import_log(folder / "example.csv", folder / "example.yaml", tmp_path / "bag")
    assert summary.table.dropped == 0 and summary.engaged_s is not None and 0.0 < summary.engaged_s < summary.duration_s
    assert "steering_command" in summary.table.present and summary.column_map.command_kind == "angle"
