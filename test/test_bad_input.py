"""Bad configuration, scenario files and bags: one clear line, exit status 2, no traceback."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from tractor_common.messages import odometry_to_msg, reference_to_msg
from tractor_common.samples import OdometrySample, ReferenceSample
from tractor_sil.cli.main import main

ROOT = Path(__file__).resolve().parents[1]
STORE = get_typestore(Stores.ROS2_JAZZY)
GOOD_SCENARIO = "waypoints: [[0, 0], [20, 0]]\nv_max: 1.0\na_max: 1.0\n"

# (name, parameter file text, scenario text, what the message must say)
BAD_INPUTS = [
    ("unknown parameter", "controller_node:\n  ros__parameters:\n    controler: paper\n", None, "unknown parameter 'controler'"),
    ("unknown node", "controllers_node:\n  ros__parameters: {}\n", None, "unknown node 'controllers_node'"),
    ("wrong type", "planner_node:\n  ros__parameters:\n    publish_rate: fast\n", None, "parameter 'publish_rate': expected a number"),
    ("non-finite", "dynamics_node:\n  ros__parameters:\n    m_p: .nan\n", None, "parameter 'm_p'"),
    ("negative mass", "dynamics_node:\n  ros__parameters:\n    m_w: -90.0\n", None, "parameter 'm_w': expected a number in (0, 10000] kg"),
    ("steering limit >= 90 deg", "/**:\n  ros__parameters:\n    max_steer_angle: 1.6\n", None, "parameter 'max_steer_angle'"),
    ("tractor parameter for one node only", "dynamics_node:\n  ros__parameters:\n    wheelbase: 3.0\n", None,
     "'wheelbase' is a tractor parameter shared by dynamics_node, planner_node, controller_node"),
    ("tractor parameters that disagree", "/**:\n  ros__parameters:\n    wheelbase: 3.0\nplanner_node:\n  ros__parameters:\n    wheelbase: 2.0\n",
     None, "2.0 under planner_node, 3.0 under /**"),
    ("negative pure pursuit integral gain", "controller_node:\n  ros__parameters:\n    baseline_integral_gain: -0.1\n", None,
     "parameter 'baseline_integral_gain': expected a number in [0, 1e+06] rad/(m s), got -0.1"),
    ("integral clamp past 0.5 rad", "controller_node:\n  ros__parameters:\n    baseline_integral_offset_limit: 0.8\n", None,
     "parameter 'baseline_integral_offset_limit': expected a number in (0, 0.5] rad, got 0.8"),
    ("integral zone of zero", "controller_node:\n  ros__parameters:\n    baseline_integral_zone: 0.0\n", None,
     "parameter 'baseline_integral_zone': expected a number in (0, 1e+06] m, got 0.0"),
    ("misspelt parameter", "controller_node:\n  ros__parameters:\n    distance_kp: 0.5\n", None, "did you mean 'distance_kp0'?"),
    ("unknown wildcard parameter", "/**:\n  ros__parameters:\n    wheel_base: 2.0\n", None, "/**: unknown parameter 'wheel_base'; did you mean 'wheelbase'?"),
    ("YAML syntax error names file and line", "controller_node:\n  ros__parameters:\n    control_rate: [50\n", None, "tractor.yaml:4:1: not valid YAML"),
    ("scenario YAML syntax error names file and line", None, "waypoints: [[0, 0], [20, 0]\nv_max: 1.0\n", "scenario.yaml:2:"),
    ("scenario faster than the tractor", None, "waypoints: [[0, 0], [20, 0]]\nv_max: 5.0\na_max: 1.0\n", "faster than the tractor's max_speed 3 m/s"),
    ("dt <= 0", "dynamics_node:\n  ros__parameters:\n    physics_dt: 0.0\n", None, "parameter 'physics_dt'"),
    ("dt above the control period", "dynamics_node:\n  ros__parameters:\n    physics_dt: 0.05\n", None, "physics_dt: 0.05 s is longer than the period"),
    ("rate <= 0", "controller_node:\n  ros__parameters:\n    control_rate: 0.0\n", None, "parameter 'control_rate'"),
    ("bad choice", "dynamics_node:\n  ros__parameters:\n    model: bicycle\n", None, "expected one of 'dynamic', 'kinematic'"),
    ("misspelt choice", "controller_node:\n  ros__parameters:\n    controller: stanly\n", None, "got 'stanly'; did you mean 'stanley'?"),
    ("boolean as string", "planner_node:\n  ros__parameters:\n    feasible_blends: 'yes'\n", None, "expected a boolean"),
    ("unreadable YAML", "controller_node:\n  ros__parameters:\n    control_rate: [50\n", None, "not valid YAML"),
    ("no ros__parameters", "controller_node:\n  control_rate: 50.0\n", None, "expected exactly one key 'ros__parameters'"),
    ("v_max <= 0", None, "waypoints: [[0, 0], [20, 0]]\nv_max: 0.0\na_max: 1.0\n", "'v_max': expected a number > 0"),
    ("too few waypoints", None, "waypoints: [[0, 0]]\nv_max: 1.0\na_max: 1.0\n", "expected at least 2 points"),
    ("duplicate waypoints", None, "waypoints: [[0, 0], [0, 0], [5, 5]]\nv_max: 1.0\na_max: 1.0\n", "repeats waypoint 0"),
    ("missing scenario key", None, "waypoints: [[0, 0], [20, 0]]\nv_max: 1.0\n", "missing key 'a_max'"),
    ("unknown scenario key", None, GOOD_SCENARIO + "speed: 3\n", "unknown key 'speed'"),
    ("non-finite waypoint", None, "waypoints: [[0, 0], [.inf, 0]]\nv_max: 1.0\na_max: 1.0\n", "'waypoints[1]'"),
    ("scenario not a mapping", None, "- [0, 0]\n", "expected a mapping"),
]


@pytest.mark.parametrize(("name", "params", "scenario", "expected"), BAD_INPUTS, ids=[b[0] for b in BAD_INPUTS])
def test_bad_input_is_one_line_and_exit_2(tmp_path, name, params, scenario, expected):
    args = [sys.executable, "-m", "tractor_sil.cli", "run", "--quiet", "--no-bag", "--no-plots", "--duration", "1",
            "--out", str(tmp_path / "out")]
    path = tmp_path / "scenario.yaml"
    path.write_text(scenario if scenario is not None else GOOD_SCENARIO)
    args += ["--scenario", str(path)]
    if params is not None:
        config = tmp_path / "tractor.yaml"
        config.write_text(params)
        args += ["--config", str(config)]
    result = subprocess.run(args, capture_output=True, text=True, check=False, cwd=ROOT)
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("tractor-sil: error: ")
    assert expected in lines[0]
    assert str(config if params is not None else path) in lines[0]
    assert not (tmp_path / "out").exists()  # nothing written


BAD_OPTIONS = [
    (["--duration", "nan"], "--duration: expected a finite number > 0"),
    (["--duration", "inf"], "--duration: expected a finite number > 0"),
    (["--duration", "0"], "--duration: expected a finite number > 0"),
    (["--duration", "-5"], "--duration: expected a finite number > 0"),
    (["--duration", "ten"], "--duration: expected a number, got 'ten'"),
    (["--seed", "-1"], "--seed: expected an integer >= 0"),
    (["--seed", "1.5"], "--seed: expected an integer >= 0"),
    (["--max-path-error", "-0.1"], "--max-path-error: expected a finite number > 0"),
    (["--max-time-error", "nan"], "--max-time-error: expected a finite number > 0"),
    (["--odom-noise", "nan"], "odom_position_noise"),
    (["--drop", "odom:1.5"], "--drop odom: expected a fraction in [0, 1]"),
    (["--delay", "odom:inf"], "--delay odom: expected seconds >= 0"),
    (["--freeze-odom", "10:nan"], "--freeze-odom 10:nan: expected START:DURATION"),
    (["--controller", "pid"], "--controller: parameter 'controller': expected one of 'paper', 'improved'"),
    (["--controller", "excitatoin"], "got 'excitatoin'; did you mean 'excitation'?"),
]


@pytest.mark.parametrize(("options", "expected"), BAD_OPTIONS, ids=[" ".join(o) for o, _ in BAD_OPTIONS])
def test_bad_numeric_options_are_one_line_exit_2_and_write_nothing(tmp_path, capsys, options, expected):
    out = tmp_path / "out"
    code = main(["run", "--scenario", "straight", "--quiet", "--out", str(out), *options])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and expected in err[0], err
    assert not out.exists()


def test_replay_tolerance_is_checked(tmp_path, capsys):
    assert main(["replay", str(tmp_path), "--tolerance", "nan"]) == 2
    assert "--tolerance: expected a finite number >= 0" in capsys.readouterr().err


def test_at_least_15_distinct_bad_inputs():
    assert len({b[0] for b in BAD_INPUTS}) >= 15


def write_bag(path: Path, topics: dict[str, str], count: int = 20) -> None:
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connections = {t: writer.add_connection(t, m, typestore=STORE) for t, m in topics.items()}
        for k in range(count):
            stamp = k * 20_000_000
            for topic, msgtype in topics.items():
                if msgtype == "nav_msgs/msg/Odometry":
                    msg = odometry_to_msg(OdometrySample(stamp, 0.02 * k, 0.0, 0.0, 1.0, 0.0), STORE.types)
                elif msgtype == "geometry_msgs/msg/PoseStamped":
                    msg = reference_to_msg(ReferenceSample(stamp, 0.02 * k + 0.1, 0.0, 0.0), STORE.types)
                else:
                    msg = STORE.types["std_msgs/msg/Float64"](data=1.0)
                writer.write(connections[topic], stamp, STORE.serialize_cdr(msg, msgtype))


def report(tmp_path, bag) -> tuple[int, str]:
    code = main(["report", str(bag), "--out", str(tmp_path / "report")])
    return code


def test_report_on_a_folder_that_is_not_a_bag(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert report(tmp_path, tmp_path / "empty") == 2
    assert "no metadata.yaml and no .mcap" in capsys.readouterr().err


def test_report_on_a_corrupt_mcap(tmp_path, capsys):
    bag = tmp_path / "bag"
    write_bag(bag, {"/tractor/odom": "nav_msgs/msg/Odometry", "/tractor/reference": "geometry_msgs/msg/PoseStamped"})
    (bag / "bag.mcap").write_bytes(b"\x89MCAP0\r\n" + bytes(np.random.default_rng(1).integers(0, 255, 4096, dtype=np.uint8)))
    assert report(tmp_path, bag) == 2
    err = capsys.readouterr().err
    assert "tractor-sil: error:" in err and str(bag) in err


def test_report_on_a_bag_without_odometry(tmp_path, capsys):
    bag = tmp_path / "bag"
    write_bag(bag, {"/tractor/reference": "geometry_msgs/msg/PoseStamped"})
    assert report(tmp_path, bag) == 2
    assert "topic /tractor/odom is missing" in capsys.readouterr().err


def test_report_on_a_bag_with_a_wrong_type(tmp_path, capsys):
    bag = tmp_path / "bag"
    write_bag(bag, {"/tractor/odom": "std_msgs/msg/Float64", "/tractor/reference": "geometry_msgs/msg/PoseStamped"})
    assert report(tmp_path, bag) == 2
    assert "/tractor/odom has type std_msgs/msg/Float64, expected nav_msgs/msg/Odometry" in capsys.readouterr().err


def test_report_on_a_partial_bag_says_what_is_missing(tmp_path, capsys):
    bag = tmp_path / "bag"
    write_bag(bag, {"/tractor/odom": "nav_msgs/msg/Odometry", "/tractor/reference": "geometry_msgs/msg/PoseStamped"})
    assert report(tmp_path, bag) == 0
    err = capsys.readouterr().err
    assert "topic /tractor/cmd/drive is not in the bag" in err
    assert "no /tractor/planned_path" in err


def test_replay_without_commands_exits_2(tmp_path, capsys):
    bag = tmp_path / "bag"
    write_bag(bag, {"/tractor/odom": "nav_msgs/msg/Odometry", "/tractor/reference": "geometry_msgs/msg/PoseStamped"})
    assert main(["replay", str(bag)]) == 2
    assert "topic /tractor/controller/command_log is missing" in capsys.readouterr().err


@pytest.mark.parametrize(
    "args",
    [["--drop", "odom:2"], ["--drop", "nowhere:0.1"], ["--delay", "odom"], ["--freeze-odom", "10"], ["--odom-noise", "x"]],
)
def test_bad_fault_flags(args, capsys):
    assert main(["run", "--scenario", "straight", "--no-bag", "--quiet", "--duration", "1", *args]) == 2
    assert "tractor-sil: error: --" in capsys.readouterr().err


def test_a_file_written_by_ros2_param_dump_is_accepted(tmp_path):
    """Leading slashes, ROS's own parameters, the tractor parameters repeated under every node
    (as a dump of the three nodes writes them), integers for floats."""
    from tractor_sil.config.parameters import load_parameters

    dump = tmp_path / "dump.yaml"
    dump.write_text(
        "/dynamics_node:\n  ros__parameters:\n    model: kinematic\n    wheelbase: 2.5\n    max_speed: 3\n"
        "    use_sim_time: false\n    start_type_description_service: true\n"
        "    qos_overrides:\n      /parameter_events:\n        publisher:\n          depth: 1000\n"
        "/planner_node:\n  ros__parameters:\n    wheelbase: 2.5\n    max_speed: 3.0\n    publish_rate: 50\n"
        "/controller_node:\n  ros__parameters:\n    wheelbase: 2.5\n    control_rate: 50\n"
    )
    values = load_parameters(dump)
    assert values["dynamics_node"]["model"] == "kinematic"
    assert {node: values[node]["wheelbase"] for node in values} == dict.fromkeys(values, 2.5)
    assert values["controller_node"]["control_rate"] == 50.0 and isinstance(values["controller_node"]["control_rate"], float)


def test_a_wildcard_block_reaches_every_node_that_declares_the_parameter(tmp_path):
    from tractor_sil.config.parameters import load_parameters

    path = tmp_path / "p.yaml"
    path.write_text("/**:\n  ros__parameters:\n    wheelbase: 3.0\n    use_sim_time: true\n")
    values = load_parameters(path)
    assert [values[node]["wheelbase"] for node in ("dynamics_node", "planner_node", "controller_node")] == [3.0] * 3
    assert "max_speed" not in values["controller_node"]


def test_the_launcher_refuses_a_programme_with_a_tracking_controller_in_one_line():
    """Checked before ROS is needed: --program plays with the excitation controller only."""
    result = subprocess.run(["bash", str(ROOT / "scripts" / "launch_sil.sh"), "--program", "steering", "--controller",
                             "paper", "bag"], capture_output=True, text=True, check=False, timeout=60)
    assert result.returncode == 2
    assert result.stderr.strip() == ("launch_sil.sh: --program: plays with --controller excitation only (or without "
                                     "--controller), not with --controller paper")
