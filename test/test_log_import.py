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

from tractor_common.errors import ConfigError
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
    # the odom frame's origin at the log's first (antenna) position, the log's own coordinates there
    e0, n0 = imported.identity["origin_east_north"]
    first = np.genfromtxt(tmp_path / "log.csv", delimiter=";", names=True, max_rows=1)
    assert (e0, n0) == (float(first["ant_e"]), float(first["ant_n"])) and math.hypot(e0, n0) > 0.5
    for name, tolerance in (("steering_angle", 1e-12), ("east", 1e-9), ("north", 1e-9), ("yaw", 1e-9),
                            ("speed", 1e-12), ("yaw_rate", 1e-12), ("command_angle", 0.0), ("engaged", 0.0)):
        stamps, values = original.series[name]
        expected = values[np.searchsorted(stamps, rows, side="right") - 1]
        got = imported.series[name][1] + {"east": e0, "north": n0}.get(name, 0.0)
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
                 "antenna: {x: 1.5, y: 0.5}\norigin: {east: 0, north: 0}\n")  # the log's own frame kept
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
    found = messages(tmp_path / "rate_bag")
    steer = [m.message.data for m in found["/tractor/cmd/steer"]]
    assert np.allclose(steer, np.radians(0.1 * (np.arange(10) % 5)))
    assert "/tractor/cmd/ackermann" not in found and "/tractor/cmd/drive" in found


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
    assert "dropped: 3 rows" in out and "line 9 (column 'steer'), line 10 (column 'steer'), line 42" in out
    assert "segments: 2" in out and "0.00-0.58 s, 2.60-3.18 s" in out
    assert "missing: speed_command, yaw_rate" in out


def test_a_log_of_3000_rows_at_50_hz_imports(tmp_path):
    log = simple_log(tmp_path / "log.csv", rows=3000)
    summary = import_log(log, write(tmp_path / "map.yaml", SIMPLE_MAP), tmp_path / "runs" / "field" / "bag")
    assert (tmp_path / "runs" / "field" / "bag" / "metadata.yaml").is_file()  # the folders made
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
    "a rate's unit on an angle": (SIMPLE_MAP.replace("unit: deg, kind: angle", "unit: deg/s, kind: angle"), None,
                                   "steering_command.unit: 'deg/s' is a unit of a rate command, not of kind angle "
                                   "(expected rad | deg; or kind: rate)"),
    "text in a number column": (SIMPLE_MAP, "12.5,0.1,left,3.6,0,0,90\n",
                                "log.csv:102: column 'steer' (steering_angle): expected a number, got 'left'"),
    "time running backwards": (SIMPLE_MAP, "1.5,0.1,0.1,3.6,0,0,90\n",
                               "log.csv:102: time runs backwards (1.500000 s after 1.980000 s on the row before)"),
    "text after a blank line": (SIMPLE_MAP, "\n\n12.5,0.1,0.1,3.6,0,0,north\n",
                                "log.csv:104: column 'hdg' (heading): expected a number, got 'north'"),
}


@pytest.mark.parametrize("case", list(BAD_LOGS))
def test_a_bad_map_or_log_is_one_line_exit_2_and_nothing_written(tmp_path, capsys, case):
    text, extra, expected = BAD_LOGS[case]
    log = simple_log(tmp_path / "log.csv", extra=extra or "")
    cmap = write(tmp_path / "map.yaml", text)
    before = sorted(tmp_path.iterdir())
    assert main(["import-log", str(log), "--columns", str(cmap), "--out", str(tmp_path / "new" / "bag")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and expected in err, err
    assert sorted(tmp_path.iterdir()) == before  # no bag, no scratch folder, not even the new folder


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


def test_latitude_and_longitude_round_trip_through_the_tangent_plane(sim_bag, tmp_path):
    cmap = write(tmp_path / "geo.yaml", "time: {column: t, unit: ms}\nposition: {latitude: lat, longitude: lon}\n"
                 "heading: {column: hdg, unit: rad}\norigin: {latitude: 47.5, longitude: 8.7}\nantenna: {x: 2.0}\n")
    export_log(sim_bag, cmap, tmp_path / "log.csv")
    header, first = ((tmp_path / "log.csv").read_text().splitlines()[i].split(",") for i in (0, 1))
    row = dict(zip(header, first))
    assert abs(float(row["lat"]) - 47.5) < 1e-3 and abs(float(row["lon"]) - 8.7) < 1e-3
    import_log(tmp_path / "log.csv", cmap, tmp_path / "bag")
    original, imported = read_bag_signals(sim_bag), read_bag_signals(tmp_path / "bag")
    rows = original.clocks["joint_states"]
    for name in ("east", "north"):
        stamps, values = original.series[name]
        expected = values[np.searchsorted(stamps, rows, side="right") - 1]
        assert np.abs(imported.series[name][1] - expected).max() < 1e-6  # [m]: pyproj there and back


def test_a_decimal_comma_with_semicolons(tmp_path):
    lines = ["t;steer"] + [f"{i * 0.1:.1f};{i * 0.5:.1f}".replace(".", ",") for i in range(10)]
    log = write(tmp_path / "log.csv", "\n".join(lines) + "\n")
    cmap = write(tmp_path / "map.yaml", "time: {column: t}\nsteering_angle: {column: steer, unit: deg}\n"
                 "delimiter: ';'\ndecimal: ','\n")
    import_log(log, cmap, tmp_path / "bag")
    angles = [m.message.position[0] for m in messages(tmp_path / "bag")["/tractor/joint_states"]]
    assert np.allclose(angles, np.radians(0.5 * np.arange(10)))


def test_an_nmea_log_refuses_a_csv_key(tmp_path, capsys):
    log = write(tmp_path / "gnss.nmea", "\n".join(nmea_lines(5, bad=0)) + "\n")
    cmap = write(tmp_path / "map.yaml", "speed: {column: v, unit: km/h}\n")
    assert main(["import-log", str(log), "--columns", str(cmap), "--out", str(tmp_path / "bag")]) == 2
    assert "key 'speed' does not apply to an NMEA log" in capsys.readouterr().err
    assert not (tmp_path / "bag").exists()


def test_iso_times_round_trip_and_a_time_of_day(sim_bag, tmp_path):
    cmap = write(tmp_path / "iso.yaml", "time: {column: when, unit: iso}\nsteering_angle: {column: phi, unit: rad}\n")
    export_log(sim_bag, cmap, tmp_path / "log.csv")
    assert (tmp_path / "log.csv").read_text().splitlines()[2].startswith("1970-01-01T00:00:00.020000000Z,")
    import_log(tmp_path / "log.csv", cmap, tmp_path / "bag")
    assert np.array_equal(read_bag_signals(tmp_path / "bag").clocks["joint_states"],
                          read_bag_signals(sim_bag).clocks["joint_states"])
    # a zone and a decimal comma of the seconds, a time of UTC; and text that is no time
    write(tmp_path / "zoned.csv", "when;phi\n2024-05-01 14:00:00,25+02:00;0.1\n2024-05-01T12:00:00.5Z;0.2\n")
    write(tmp_path / "zoned.yaml", "time: {column: when, unit: iso}\nsteering_angle: {column: phi}\ndelimiter: ';'\n")
    write(tmp_path / "bad.csv", "when;phi\n2024-05-01T12:00:00Z;0.1\nnoon;0.2\n")
    with pytest.raises(ConfigError, match=r"bad.csv:3: column 'when' \(time\): expected an ISO 8601 date and time"):
        import_log(tmp_path / "bad.csv", tmp_path / "zoned.yaml", tmp_path / "bad_bag")
    import_log(tmp_path / "zoned.csv", tmp_path / "zoned.yaml", tmp_path / "zoned_bag")
    stamps = [m.log_time_ns for m in messages(tmp_path / "zoned_bag")["/tractor/joint_states"]]
    assert stamps == [1714564800_250000000, 1714564800_500000000]


def test_a_signal_logged_at_a_lower_rate_is_held_between_its_samples(tmp_path, capsys):
    lines = ["t,steer,e,n"]
    for i in range(50):  # the steering at 50 Hz, the position at 10 Hz
        position = f"{i * 0.02:.2f},5.0" if i % 5 == 0 else ","
        lines.append(f"{i * 0.02:.2f},0.1,{position}")
    log = write(tmp_path / "log.csv", "\n".join(lines) + "\n")
    cmap = write(tmp_path / "map.yaml", "time: {column: t}\nsteering_angle: {column: steer}\nposition: {east: e, north: n}\n")
    assert main(["import-log", str(log), "--columns", str(cmap), "--out", str(tmp_path / "bag")]) == 0
    assert "position is logged in 10 of 50 rows: each of its values is held until the next" in capsys.readouterr().out
    east = [m.message.pose.pose.position.x for m in messages(tmp_path / "bag")["/tractor/odom"]]
    assert len(east) == 50 and east[:6] == [0.0] * 5 + [0.1]
    write(tmp_path / "empty.csv", "t,steer,e,n\n" + "".join(f"{i},0.1,,\n" for i in range(5)))
    assert main(["import-log", str(tmp_path / "empty.csv"), "--columns", str(cmap), "--out", str(tmp_path / "b2")]) == 2
    assert "column 'e' (east) holds no value in any of its 5 rows" in capsys.readouterr().err


@pytest.mark.parametrize("separator", ["\t", ";", "|", "   "])
def test_the_delimiter_is_sniffed(tmp_path, separator):
    lines = [separator.join(["t", "steer"])] + [separator.join([f"{i * 0.1:.1f}", f"{i * 0.5:.1f}"]) for i in range(10)]
    log = write(tmp_path / "log.txt", "\n".join(lines) + "\n")
    cmap = write(tmp_path / "map.yaml", "time: {column: t}\nsteering_angle: {column: steer, unit: deg}\n")
    summary = import_log(log, cmap, tmp_path / "bag")
    assert summary.table.rows == 10 and summary.table.delimiter == separator[0]
    assert math.isclose(summary.table.values["steering_angle"][-1], math.radians(4.5))


def test_a_decimal_comma_without_its_key_says_so(tmp_path, capsys):
    log = write(tmp_path / "log.csv", "t;steer\n0,0;1,5\n0,1;1,6\n")
    cmap = write(tmp_path / "map.yaml", "time: {column: t}\nsteering_angle: {column: steer, unit: deg}\n")
    assert main(["import-log", str(log), "--columns", str(cmap), "--out", str(tmp_path / "bag")]) == 2
    assert "log.csv:2: column 't' (time): expected a number, got '0,0' (a decimal comma? give decimal: ','" in \
        capsys.readouterr().err


def test_an_nmea_recording_across_midnight_takes_its_date_from_zda(tmp_path):
    import datetime

    from pynmeagps import NMEAMessage

    lines = []
    for i in range(30):  # 23:59:58.0 to 00:00:00.9, the date given after midnight
        when = datetime.datetime(2024, 5, 1, 23, 59, 58) + datetime.timedelta(seconds=i * 0.1)
        lines.append(NMEAMessage("GP", "GGA", 0, time=when.time(), lat=52.0 + i * 1e-6, NS="N", lon=5.6, EW="E",
                                 quality=4).serialize().decode().strip())
        if i == 25:
            lines.append(NMEAMessage("GP", "ZDA", 0, time=when.time(), day=2, month=5, year=2024).serialize().decode().strip())
    log = write(tmp_path / "gga.nmea", "\n".join(lines) + "\n")
    summary = import_log(log, None, tmp_path / "bag")
    start = int(datetime.datetime(2024, 5, 1, 23, 59, 58, tzinfo=datetime.timezone.utc).timestamp()) * 10**9
    assert summary.table.time_ns[0] == start and summary.table.time_ns[-1] == start + 2_900_000_000
    assert summary.table.present == ["time", "position"]  # a yaw from the track, but no heading logged
    assert any("direction of the antenna's track" in note for note in summary.table.notes)


def test_engaged_states_as_text_and_yaml_booleans(tmp_path):
    log = write(tmp_path / "log.csv", "t,mode\n0.0,ON\n0.1,off\n0.2,on\n0.3,3.0\n0.4,Standby\n")
    cmap = write(tmp_path / "map.yaml", "time: {column: t}\nengaged: {column: mode, values: [on, 3]}\n")
    import_log(log, cmap, tmp_path / "bag")  # YAML reads `on` as true: ON and on match, and 3.0 is 3
    states = [(m.log_time_ns, m.message.data) for m in messages(tmp_path / "bag")["/tractor/engaged"]]
    assert states == [(0, True), (100_000_000, False), (200_000_000, True), (400_000_000, False)]


def test_a_windows_export_in_cp1252_with_a_decimal_comma(tmp_path):
    log = tmp_path / "export.csv"
    log.write_bytes("Zeit [s];Lenkwinkel [°]\n0,00;1,5\n0,02;-2,5\n".encode("cp1252"))
    cmap = write(tmp_path / "map.yaml", 'time: {column: "Zeit [s]"}\nsteering_angle: {column: "Lenkwinkel [°]", '
                 'unit: deg}\ndecimal: ","\n')
    summary = import_log(log, cmap, tmp_path / "bag")
    assert summary.table.delimiter == ";"
    assert np.allclose(summary.table.values["steering_angle"], np.radians([1.5, -2.5]))


DRIVE_MAP = SIMPLE_MAP + """\
yaw_rate: {column: gyro, unit: deg/s}
tractor: {wheelbase: 2.5}
"""


def drive_log(path: Path, seconds: float = 30.0, rate: float = 50.0, time_scale: float = 1.0) -> Path:
    """A tractor weaving at 3 m/s (bicycle model, wheelbase 2.5 m), with GNSS and sensor noise:
    compass heading, gyro and steering in degrees."""
    rng = np.random.default_rng(3)
    n = int(seconds * rate)
    t = np.arange(n) / rate
    delta = 0.25 * np.sin(0.4 * t)
    omega = 3.0 * np.tan(delta) / 2.5
    yaw = 0.3 + np.concatenate([[0.0], np.cumsum(omega[:-1]) / rate])
    east, north = np.cumsum(3.0 * np.cos(yaw)) / rate, np.cumsum(3.0 * np.sin(yaw)) / rate
    lines = ["t,cmd,steer,v,e,n,hdg,gyro"]
    for k in range(n):
        hdg = (90.0 - math.degrees(yaw[k]) + rng.normal(0, 0.3)) % 360.0
        lines.append(f"{t[k] * time_scale:.6f},{math.degrees(delta[k]):.3f},"
                     f"{math.degrees(delta[k]) + rng.normal(0, 0.2):.3f},{10.8 + rng.normal(0, 0.1):.3f},"
                     f"{east[k] + rng.normal(0, 0.02):.4f},{north[k] + rng.normal(0, 0.02):.4f},{hdg:.3f},"
                     f"{math.degrees(omega[k]) + rng.normal(0, 0.5):.4f}")
    return write(path, "\n".join(lines) + "\n")


def import_err(tmp_path: Path, capsys, log: Path, text: str) -> str:
    cmap = write(tmp_path / "map.yaml", text)
    assert main(["import-log", str(log), "--columns", str(cmap), "--out", str(tmp_path / "bag")]) == 2
    assert not (tmp_path / "bag").exists()
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    return err


def test_milliseconds_read_as_seconds_are_refused_with_the_unit_to_give(tmp_path, capsys):
    log = drive_log(tmp_path / "log.csv", seconds=4.0, time_scale=1000.0)
    err = import_err(tmp_path, capsys, log, DRIVE_MAP)
    assert "median step between rows is 20 s, longer than max_gap 0.5 s" in err
    assert "is the time in ms? (time: {column: 't', unit: ms})" in err
    err = import_err(tmp_path, capsys, drive_log(tmp_path / "s.csv", seconds=4.0),
                     DRIVE_MAP.replace("unit: s}", "unit: ms}"))
    assert "a rate of 50000 Hz; is the time in s? (time: {column: 't', unit: s})" in err


def test_many_segments_are_summarised_in_one_short_line(tmp_path, capsys):
    lines = ["t,cmd,steer,v,e,n,hdg"] + [f"{i * 0.02 + (i // 5) * 1.0:.2f},0,0,3.6,{i * 0.02:.2f},0,90"
                                         for i in range(400)]
    log = write(tmp_path / "log.csv", "\n".join(lines) + "\n")
    assert main(["import-log", str(log), "--columns", str(write(tmp_path / "m.yaml", SIMPLE_MAP)),
                 "--out", str(tmp_path / "bag")]) == 0
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if "segments:" in x)
    assert "segments: 80" in line and "(77 more); the longest" in line and len(line) < 250, line


def test_time_that_does_not_advance_is_refused_naming_the_nanoseconds_column(tmp_path, capsys):
    lines = ["t_s;t_ns;cmd;steer;v;e;n;hdg"] + [f"{100 + i // 50};{(i % 50) * 20_000_000};0;0;3.6;{i * 0.02:.2f};0;90"
                                                for i in range(200)]
    log = write(tmp_path / "log.csv", "\n".join(lines) + "\n")
    err = import_err(tmp_path, capsys, log, SIMPLE_MAP.replace("{column: t, unit: s}", "{column: t_s, unit: s}"))
    assert "log.csv:3: time does not advance (50 rows share the stamp 100.000000 s" in err
    assert "time: {seconds: 't_s', nanoseconds: 't_ns'}" in err


@pytest.mark.parametrize("change, expected", [
    ("convention: compass", None),
    ("convention: enu", "heading ('hdg', convention enu): median"),
    ("unit: deg/s}", "yaw_rate ('gyro', scale -1): turns against the heading's derivative"),
    ("steer, unit: deg", "steering_angle ('steer', scale -1): turns against the curvature"),
])
def test_a_sign_or_convention_at_odds_with_the_motion_warns_in_one_line(tmp_path, capsys, change, expected):
    log = drive_log(tmp_path / "log.csv")
    flipped = {"convention: compass": "convention: compass", "convention: enu": "convention: enu",
               "unit: deg/s}": "unit: deg/s, scale: -1}", "steer, unit: deg": "steer, unit: deg, scale: -1"}
    text = DRIVE_MAP.replace("convention: compass", "convention: enu") if change == "convention: enu" \
        else DRIVE_MAP.replace(change, flipped[change])
    assert main(["import-log", str(log), "--columns", str(write(tmp_path / "m.yaml", text)),
                 "--out", str(tmp_path / "bag")]) == 0
    warnings = [x for x in capsys.readouterr().out.splitlines() if "warning:" in x]
    if expected is None:
        assert warnings == []
    else:
        assert len(warnings) == 1 and expected in warnings[0], warnings
        if change == "convention: enu":
            assert "convention: compass fits it" in warnings[0]
        else:
            assert "scale: 1" in warnings[0].split("give")[-1]


def test_a_standing_tractor_gets_no_motion_warning(tmp_path, capsys):
    log = drive_log(tmp_path / "log.csv")
    text = log.read_text().splitlines()
    rng = np.random.default_rng(1)
    rows = [text[0]] + [",".join([r.split(",")[0], "5", "5", "0.0", f"{rng.normal(0, 0.02):.3f}",
                                  f"{rng.normal(0, 0.02):.3f}", "200", "1.0"]) for r in text[1:]]
    write(log, "\n".join(rows) + "\n")
    assert main(["import-log", str(log), "--columns", str(write(tmp_path / "m.yaml", DRIVE_MAP)),
                 "--out", str(tmp_path / "bag")]) == 0
    assert "warning:" not in capsys.readouterr().out


def test_export_writes_the_logs_delimiter_and_leaves_out_what_the_bag_lacks(tmp_path, capsys):
    log = drive_log(tmp_path / "log.csv", seconds=4.0)
    write(log, log.read_text().replace(",", ";"))
    cmap = write(tmp_path / "m.yaml", DRIVE_MAP)  # no delimiter: sniffed ';' at import, written ';' at export
    import_log(log, cmap, tmp_path / "bag")
    export_log(tmp_path / "bag", cmap, tmp_path / "again.csv")
    assert (tmp_path / "again.csv").read_text().splitlines()[0] == "t;steer;v;gyro;hdg;cmd;e;n"
    comma = write(tmp_path / "comma.yaml", DRIVE_MAP + "decimal: ','\n")
    export_log(tmp_path / "bag", comma, tmp_path / "comma.csv")
    assert (tmp_path / "comma.csv").read_text().splitlines()[2].startswith("0,020000000;")
    nmea = write(tmp_path / "gnss.nmea", "\n".join(nmea_lines(30, bad=4)) + "\n")
    import_log(nmea, write(tmp_path / "a.yaml", "origin: {latitude: 52.0, longitude: 5.6}\n"), tmp_path / "nbag")
    capsys.readouterr()
    assert main(["export-log", str(tmp_path / "nbag"), "--columns", str(cmap), "--out", str(tmp_path / "n.csv")]) == 0
    assert "left out (the bag lacks them): steering_angle, yaw_rate, steering_command" in capsys.readouterr().out
    assert (tmp_path / "n.csv").read_text().splitlines()[0] == "t,v,hdg,e,n"


def test_engaged_values_no_row_holds_warn_naming_the_columns_values(tmp_path, capsys):
    lines = ["t,cmd,steer,v,e,n,hdg,state"] + [f"{i * 0.02:.2f},0,0,3.6,{i * 0.02:.2f},0,90,{3 if i > 20 else 0}"
                                               for i in range(100)]
    log = write(tmp_path / "log.csv", "\n".join(lines) + "\n")
    cmap = write(tmp_path / "m.yaml", SIMPLE_MAP + "engaged: {column: state, values: [ENGAGED]}\n")
    assert main(["import-log", str(log), "--columns", str(cmap), "--out", str(tmp_path / "bag")]) == 0
    warnings = [x for x in capsys.readouterr().out.splitlines() if "warning:" in x]
    assert len(warnings) == 1 and "engaged ('state'): no row holds 'ENGAGED'" in warnings[0]
    assert "the column holds 0, 3 (give engaged: values:" in warnings[0]


def test_a_wrong_delimiter_is_named_instead_of_one_long_column(tmp_path, capsys):
    log = simple_log(tmp_path / "log.csv")
    write(log, log.read_text().replace(",", ";"))
    err = import_err(tmp_path, capsys, log, SIMPLE_MAP + "delimiter: ','\n")
    assert "column 't' (time) is not in the log: its header is delimited by ';', not ','; give delimiter: ';'" in err


@pytest.mark.parametrize("command", ["report", "replay"])
def test_report_and_replay_of_an_imported_log_point_to_identify_and_validate(tmp_path, capsys, command):
    log = simple_log(tmp_path / "log.csv")
    import_log(log, write(tmp_path / "m.yaml", SIMPLE_MAP), tmp_path / "bag")
    argv = [command, str(tmp_path / "bag")] + (["--out", str(tmp_path / "report")] if command == "report" else [])
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "it is an imported log" in err and "'tractor-sil identify BAG'" in err
    assert "'tractor-sil validate BAG --realism PROFILE'" in err
