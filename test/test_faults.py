"""Fault injection in the ROS-free runner: watchdogs react, tracking recovers."""

import math

import numpy as np
import pytest
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from tractor_common.errors import ConfigError
from tractor_common.params import defaults
from tractor_common.scenario import Pose2D
from tractor_dynamics.dynamics_logic import PARAMETERS as DYNAMICS_PARAMETERS
from tractor_dynamics.dynamics_logic import DynamicsConfig, DynamicsLogic
from tractor_sil.analyse.metrics import error_series
from tractor_sil.record.bag import read_bag
from tractor_sil.run.faults import FaultPlan
from tractor_sil.run.session import run_scenario

STORE = get_typestore(Stores.ROS2_JAZZY)
CONTROL_PERIOD = 0.02  # [s] controller_node.control_rate 50 Hz
ODOM_TIMEOUT = 0.2  # [s] controller_node.odom_timeout


def drive_commands(bag):
    """(log time on the simulated clock [s], drive command): a runner bag is logged from a fixed epoch."""
    offset = read_bag(bag).log_offset_ns
    with Reader(bag) as reader:
        connections = [c for c in reader.connections if c.topic == "/tractor/cmd/drive"]
        return [((t - offset) / 1e9, STORE.deserialize_cdr(raw, c.msgtype).data) for c, t, raw in reader.messages(connections)]


def test_frozen_odometry_stops_the_tractor_within_one_control_period_and_tracking_recovers(tmp_path):
    freeze_at, freeze_for = 50.0, 2.0
    outcome = run_scenario(
        "straight", controller="improved", out_dir=tmp_path / "run", plots=False,
        faults=FaultPlan(freeze_start=freeze_at, freeze_duration=freeze_for),
    )
    commands = drive_commands(tmp_path / "run" / "bag")
    first_zero = next(t for t, v in commands if t >= freeze_at and v == 0.0)
    # The last fresh odometry is stamped just before freeze_at; the watchdog trips once it is
    # older than the timeout, at the next control tick.
    reaction = first_zero - freeze_at
    print(f"zero drive {reaction:.3f} s after the freeze (timeout {ODOM_TIMEOUT} s)")
    assert ODOM_TIMEOUT <= reaction <= ODOM_TIMEOUT + CONTROL_PERIOD + 1e-9
    during = [v for t, v in commands if first_zero <= t < freeze_at + freeze_for]
    assert during and all(v == 0.0 for v in during)
    resumed = next(t for t, v in commands if t >= freeze_at + freeze_for and v != 0.0)
    assert resumed - (freeze_at + freeze_for) <= CONTROL_PERIOD + 1e-9
    metrics = outcome.metrics
    assert metrics["controller_stale_events"] == 1 and metrics["reached_goal"]
    # Tracking recovers: 10 s after the freeze the tractor is back within 1 cm of its path.
    from tractor_sil.analyse.metrics import TraceBuilder
    from tractor_sil.record.bag import read_bag

    builder = TraceBuilder()
    for message in read_bag(tmp_path / "run" / "bag").messages:
        builder.add(message.topic, message.log_time_ns, message.message)
    errors = error_series(builder.build())
    late = errors.t >= freeze_at + freeze_for + 10.0
    assert errors.path_error[late].max() < 0.01


def test_command_watchdog_stops_the_tractor():
    config = DynamicsConfig.from_parameters(defaults(DYNAMICS_PARAMETERS))
    logic = DynamicsLogic(config, Pose2D(0.0, 0.0, 0.0))
    last_command = 0
    for step in range(300):  # 3 s of commands at 1 m/s, at 50 Hz
        if step % 2 == 0:
            last_command = logic.time_ns
            logic.on_drive(1.0, last_command)
            logic.on_steer(0.0, last_command)
        logic.step()
    assert logic.odometry().speed == pytest.approx(1.0, abs=0.01)
    while logic.time_ns - last_command <= round(config.command_timeout * 1e9):
        assert not logic.commands_stale(logic.time_ns)
        logic.step()
    logic.step()  # the first step past the timeout commands a stop
    assert logic.commands_stale(logic.time_ns) and logic.watchdog_trips == 1
    for _ in range(300):
        logic.step()
    assert abs(logic.odometry().speed) < 1e-3
    assert not logic.on_drive(math.nan, logic.time_ns) and logic.rejected == 1


@pytest.mark.parametrize(
    ("faults", "limit"),
    [
        (FaultPlan(drop={"odom": 0.3}, seed=1), 0.01),
        (FaultPlan(drop={"cmd_drive": 0.3, "cmd_steer": 0.3}, seed=2), 0.01),
        (FaultPlan(delay={"cmd_steer": 0.06}), 0.05),
        (FaultPlan(odom_position_noise=0.01, odom_yaw_noise=0.002, seed=3), 0.05),
    ],
    ids=["drop-odom-30%", "drop-commands-30%", "delay-steer-60ms", "odom-noise-1cm"],
)
def test_tracking_survives_faults(faults, limit):
    metrics = run_scenario("curve", controller="improved", feasible_blends=True, record=False, plots=False, faults=faults).metrics
    print(faults, metrics["path_error"])
    assert metrics["reached_goal"]
    assert metrics["path_error"]["max_after_10s"] < limit


def test_faults_are_repeatable():
    plan = FaultPlan(drop={"odom": 0.5}, odom_position_noise=0.02, seed=7)
    first = run_scenario("straight", duration=20, record=False, plots=False, faults=plan).metrics
    second = run_scenario("straight", duration=20, record=False, plots=False, faults=plan).metrics
    assert first["path_error"] == second["path_error"] and first["dropped_messages"] == second["dropped_messages"] > 0


@pytest.mark.parametrize(
    "kwargs",
    [{"drop": {"odom": 1.5}}, {"drop": {"nope": 0.1}}, {"delay": {"odom": -1.0}}, {"odom_position_noise": math.nan}],
)
def test_bad_fault_plans(kwargs):
    with pytest.raises(ConfigError):
        FaultPlan(**kwargs)


def test_recovery_is_shown_in_the_status(tmp_path):
    run_scenario("straight", out_dir=tmp_path / "run", plots=False, duration=30,
                 faults=FaultPlan(freeze_start=15.0, freeze_duration=1.0))
    offset = read_bag(tmp_path / "run" / "bag").log_offset_ns  # logged from a fixed epoch
    with Reader(tmp_path / "run" / "bag") as reader:
        connections = [c for c in reader.connections if c.topic == "/tractor/controller/status"]
        modes = [
            ((t - offset) / 1e9, {kv.key: kv.value for kv in STORE.deserialize_cdr(raw, c.msgtype).status[0].values}["mode"])
            for c, t, raw in reader.messages(connections)
        ]
    stale = [t for t, mode in modes if mode == "stale_odometry"]
    assert stale and 15.2 <= min(stale) <= 15.4 and max(stale) < 16.1
    assert np.all([mode == "tracking" for t, mode in modes if t > 16.2])


def test_without_joint_states_the_run_fails_naming_the_topic(tmp_path, capsys):
    from tractor_sil.cli.main import main

    code = main(["run", "--scenario", "curve", "--controller", "improved", "--feasible-blends", "--duration", "5",
                 "--drop", "joint_states:1.0", "--no-bag", "--no-plots", "--quiet", "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err
    assert code == 1
    assert "/tractor/joint_states" in err and "steering angle" in err
    metrics = run_scenario("curve", controller="improved", feasible_blends=True, duration=5.0, record=False,
                           plots=False, faults=FaultPlan(drop={"joint_states": 1.0})).metrics
    assert metrics["controller_final_mode"] == "stale_joints"
    assert metrics["controller_stale_by_topic"]["/tractor/joint_states"] == 1 and metrics["controller_stale_events"] == 1


def test_joint_names_the_simulated_tractor_does_not_publish_are_refused(tmp_path, capsys):
    from tractor_sil.cli.main import main

    config = tmp_path / "names.yaml"
    config.write_text("controller_node:\n  ros__parameters:\n    steering_joint: steering_cylinder\n")
    assert main(["run", "--scenario", "curve", "--config", str(config), "--duration", "1", "--no-bag",
                 "--no-plots", "--quiet", "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert "steering_joint" in err and "front_steer" in err and "Traceback" not in err
