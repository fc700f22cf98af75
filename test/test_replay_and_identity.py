"""Replay pairs each command with the inputs it was computed from, whatever the bag's receive
times; a bag says what run it is; report uses the bag's own settings unless told otherwise."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from tractor_common import messages as m
from tractor_common.samples import CommandRecord, DriveCommand, OdometrySample
from tractor_fuzzy_pid.controller_logic import ControllerConfig, ControllerLogic
from tractor_sil.analyse.replay import replay_bag
from tractor_sil.analyse.report import report_bag
from tractor_sil.cli.main import main
from tractor_sil.config.parameters import load_parameters
from tractor_sil.record.bag import read_bag

STORE = get_typestore(Stores.ROS2_JAZZY)
MS = 1_000_000


@pytest.fixture(scope="module")
def curve_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("curve") / "run"
    assert main(["run", "--scenario", "curve", "--feasible-blends", "--duration", "40", "--out", str(out), "--quiet"]) == 0
    return out


def test_replay_of_the_runners_bag_is_exact_and_counts_every_command(curve_run, capsys):
    assert main(["replay", str(curve_run / "bag"), "--tolerance", "0"]) == 0
    out = capsys.readouterr().out
    assert "recomputed 2001 commands" in out and "largest difference drive 0 m/s, steer 0 rad/s" in out


def test_replay_with_jittered_receive_times_like_a_ros_bag_is_exact(rewrite, curve_run, tmp_path):
    """Wall-clock receive times: offsets of up to 8 ms, commands sometimes logged before the
    odometry they answer, twists after their poses. Pairing is by stamps, so nothing changes."""
    rng = np.random.default_rng(3)
    jitter = {topic: rng.uniform(0.0, 8.0, 5000) for topic in
              ("/tractor/odom", "/tractor/joint_states", "/tractor/reference", "/tractor/reference_twist",
               "/tractor/cmd/drive", "/tractor/cmd/steer", "/tractor/controller/command_log")}
    wall_start = 1_797_000_000 * 10**9

    def log_time(topic, index, t):
        offset = jitter[topic][index % 5000] if topic in jitter else 0.0
        return wall_start + t + int(offset * MS)

    jittered = rewrite(curve_run / "bag", tmp_path / "bag", log_time=log_time)
    with Reader(jittered) as reader:  # the order did change: some commands precede their odometry
        order = [c.topic for c, _, _ in reader.messages()]
    first_command, first_odom = order.index("/tractor/controller/command_log"), order.index("/tractor/odom")
    assert first_command != first_odom + 3  # not the runner's order any more
    result = replay_bag(jittered)
    assert result.compared == 2001 and result.unpaired == {} and result.cut_off == 0
    assert result.max_drive_diff == 0.0 and result.max_steer_diff == 0.0


def test_a_drivers_own_joint_names_replay_and_report_as_the_contracts(rewrite, drivers_joint_names, curve_run, tmp_path):
    """A real driver names its joints as it likes; the controller's steering_joint and
    wheel_joint (in the bag's identity) say which is which, for replay and report too."""

    renamed = rewrite(curve_run / "bag", tmp_path / "bag", transform=drivers_joint_names)
    with Reader(renamed) as reader:
        joints = next(c for c in reader.connections if c.topic == "/tractor/joint_states")
        first = STORE.deserialize_cdr(next(raw for c, _, raw in reader.messages([joints])), joints.msgtype)
    assert list(first.name) == ["steer_fl", "wheel_rl"]
    result = replay_bag(renamed)
    assert result.compared == 2001 and result.unpaired == {} and result.max_steer_diff == 0.0
    original, _ = report_bag(curve_run / "bag", tmp_path / "original")
    report, _ = report_bag(renamed, tmp_path / "renamed")
    steering = [k for k in original if "steer" in k]
    assert steering and {k: report[k] for k in steering} == {k: original[k] for k in steering}


def test_inputs_missing_from_the_bag_are_counted_and_named_and_fail_the_replay(rewrite, curve_run, tmp_path, capsys):
    gap = rewrite(curve_run / "bag", tmp_path / "bag",
                  keep=lambda topic, index: not (topic == "/tractor/reference" and 500 <= index < 505))
    assert main(["replay", str(gap)]) == 1
    out = capsys.readouterr().out
    assert "not compared: 5 commands: its reference message is not in the bag" in out


def test_commands_after_the_recording_stopped_are_named_but_do_not_fail(rewrite, curve_run, tmp_path, capsys):
    cut = rewrite(curve_run / "bag", tmp_path / "bag", keep=lambda topic, index: not (topic == "/tractor/odom" and index >= 1999))
    assert main(["replay", str(cut)]) == 0
    out = capsys.readouterr().out
    assert "not compared: 2 commands at the end" in out and "recomputed 1999 commands" in out


def test_the_command_log_numbers_every_command_in_sending_order(curve_run):
    with Reader(curve_run / "bag") as reader:
        connections = [c for c in reader.connections if c.topic == "/tractor/controller/command_log"]
        numbers = [m.command_record_from_msg(STORE.deserialize_cdr(raw, c.msgtype)).sequence
                   for c, _, raw in reader.messages(connections=connections)]
    assert numbers == list(range(len(numbers))) and len(numbers) == 2001


def test_commands_the_recorder_missed_are_named_and_what_follows_them_is_not_compared(rewrite, curve_run, tmp_path, capsys):
    """A recorder that matched the controller late: its first commands (and the state they left
    in the controller) are not in the bag. The numbered log says so; nothing is called a difference."""
    late = rewrite(curve_run / "bag", tmp_path / "bag", keep=lambda topic, index: not (
        topic in ("/tractor/controller/command_log", "/tractor/cmd/drive", "/tractor/cmd/steer") and index < 11))
    assert main(["replay", str(late)]) == 1
    captured = capsys.readouterr()
    assert "the command log misses 11 of the controller's commands (11 before #11)" in captured.err
    assert "not compared: 1990 commands: it follows commands of the controller that are not in the bag" in captured.out
    assert "recomputed 0 commands" in captured.out


FIXTURES = Path(__file__).parent / "fixtures"


def test_the_live_bag_that_differed_lacks_the_controllers_first_commands_and_with_them_replays_exactly(tmp_path):
    """A `ros2 launch ... realism:=field rtf:=5` bag (its first 0.4 s) whose recorder matched the
    controller's topics late: replay found a drive difference of 0.000606 m/s. The controller had
    answered odometry 0.02-0.22 s already; those commands, and the error rate they left in the
    distance loop, are not in the bag. Put back as the controller computed them (from the
    references it had then), every recorded command replays exactly."""
    bag = FIXTURES / "live_bag_missing_first_commands"
    as_recorded = replay_bag(bag)
    assert as_recorded.max_drive_diff == pytest.approx(0.000606, abs=1e-6)
    assert any("12 odometry messages precede the one the first recorded command answers (stamp 0.240 s)" in note
               for note in as_recorded.notes)

    opened = read_bag(bag)
    odometry, poses, parameters = {}, {}, {}
    for message in opened.messages:
        if message.topic == "/tractor/odom":
            sample = m.odometry_from_msg(message.message)
            odometry.setdefault(sample.stamp_ns, sample)
        elif message.topic == "/tractor/reference":
            pose = m.reference_from_msgs(message.message)
            poses[pose.stamp_ns] = pose
        elif message.topic == "/tractor/parameters":
            document = m.parameters_from_msg(message.message)
            parameters[document["node"]] = document["parameters"]
    logic = ControllerLogic(ControllerConfig.from_parameters(load_parameters(None)["controller_node"]
                                                             | parameters["controller_node"]))
    missing = []  # odometry stamp -> the reference the controller had (the paper's loops use its pose only)
    for odom_ms, reference_ms in zip(range(20, 240, 20), (20, 60, 80, 100, 130, 150, 160, 180, 200, 220, 240)):
        logic.reference = poses[reference_ms * MS]
        record = logic.answer_odometry(odometry[odom_ms * MS], (odom_ms + 50) * MS)  # 50 ms localisation latency
        missing.append(record._replace(joints_stamp_ns=-1, twist_stamp_ns=-1))

    with Reader(bag) as reader, Writer(tmp_path / "bag", version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connections = {c.topic: writer.add_connection(c.topic, c.msgtype, typestore=STORE) for c in reader.connections}
        log = connections["/tractor/controller/command_log"]
        for connection, t, raw in reader.messages():
            if connection.topic == "/tractor/controller/command_log" and missing:
                for i, record in enumerate(missing):
                    msg = m.command_record_to_msg(record._replace(sequence=-1), STORE.types)
                    writer.write(log, t - len(missing) + i, STORE.serialize_cdr(msg, log.msgtype))
                missing = []
            writer.write(connections[connection.topic], t, raw)
    completed = replay_bag(tmp_path / "bag")
    assert completed.compared == as_recorded.compared + 11 and completed.unpaired == {}
    assert completed.max_drive_diff == 0.0 and completed.max_steer_diff == 0.0


def test_a_bag_carries_its_identity_even_without_metadata(curve_run, tmp_path):
    bag = tmp_path / "bag"
    shutil.copytree(curve_run / "bag", bag)
    (bag / "metadata.yaml").unlink()  # what a hard kill leaves; report reindexes
    metrics, notes = report_bag(bag, tmp_path / "report")
    assert (metrics["scenario"], metrics["controller"], metrics["model"], metrics["feasible_blends"]) == (
        "curve", "paper", "dynamic", True)
    run_metrics = json.loads((curve_run / "metrics.json").read_text())
    assert metrics["path_error"] == run_metrics["path_error"]
    assert metrics["overrides"] == {}


def test_report_with_scenario_replans_with_the_bags_planner_settings_and_says_so(curve_run, tmp_path, capsys):
    """The bag was recorded with feasible blends: --scenario re-plans with them, not the file's."""
    assert main(["report", str(curve_run / "bag"), "--scenario", "curve", "--out", str(tmp_path / "r")]) == 0
    err = capsys.readouterr().err
    assert "path error measured against scenario 'curve' (--scenario)" in err
    metrics = json.loads((tmp_path / "r" / "metrics.json").read_text())
    own = json.loads((curve_run / "metrics.json").read_text())
    assert metrics["overrides"] == {"scenario": "curve"}
    assert metrics["path_error"]["max_after_10s"] == pytest.approx(own["path_error"]["max_after_10s"], rel=1e-3)
    # With the default parameter file (2 m blends) the figure would be another one, and it says so.
    assert main(["report", str(curve_run / "bag"), "--scenario", "curve", "--config", str(Path(__file__).parents[1] / "config" / "tractor.yaml"),
                 "--out", str(tmp_path / "r2")]) == 0
    assert "planner_node parameters: the bag's, with " in capsys.readouterr().err


def test_report_warns_when_the_scenario_is_not_the_bags(curve_run, tmp_path, capsys):
    assert main(["report", str(curve_run / "bag"), "--scenario", "straight", "--out", str(tmp_path / "r")]) == 0
    assert "the bag's reference lies up to" in capsys.readouterr().err


def test_report_and_replay_take_the_run_folder_or_the_mcap_file(curve_run, tmp_path):
    assert main(["report", str(curve_run), "--out", str(tmp_path / "a")]) == 0
    assert main(["report", str(curve_run / "bag" / "bag.mcap"), "--out", str(tmp_path / "b")]) == 0
    assert main(["replay", str(curve_run)]) == 0
    a = json.loads((tmp_path / "a" / "metrics.json").read_text())
    b = json.loads((tmp_path / "b" / "metrics.json").read_text())
    assert a["path_error"] == b["path_error"]


def test_the_parameters_topic_holds_every_nodes_parameters_and_the_scenario(curve_run):
    documents = {}
    with Reader(curve_run / "bag") as reader:
        connections = [c for c in reader.connections if c.topic == "/tractor/parameters"]
        assert connections[0].ext.offered_qos_profiles[0].durability.name == "TRANSIENT_LOCAL"
        for connection, _, raw in reader.messages(connections=connections):
            document = m.parameters_from_msg(STORE.deserialize_cdr(raw, connection.msgtype))
            documents[document["node"]] = document
    assert set(documents) == {"dynamics_node", "planner_node", "controller_node", "tractor_sil"}
    assert documents["planner_node"]["parameters"]["feasible_blends"] is True
    assert documents["planner_node"]["scenario_name"] == "curve"
    assert "waypoints" in documents["planner_node"]["scenario_yaml"]


def test_command_record_round_trips_exactly():
    record = CommandRecord(DriveCommand(0.1 + 0.2, -1 / 3), "odometry", 123, 120, 119, 100, 80, 7)
    msg = m.command_record_to_msg(record, STORE.types)
    back = m.command_record_from_msg(STORE.deserialize_cdr(STORE.serialize_cdr(msg, msg.__msgtype__), msg.__msgtype__))
    assert back == record
    watchdog = CommandRecord(DriveCommand(0.0, 0.0), "watchdog", 555)
    assert m.command_record_from_msg(m.command_record_to_msg(watchdog, STORE.types)) == watchdog
    assert m.command_record_to_msg(watchdog, STORE.types).header.stamp.nanosec == 555


def test_tf_carries_the_odometry_pose_from_odom_to_base_link():
    msg = m.tf_to_msg(OdometrySample(7, 1.5, -2.0, 0.5, 1.0, 0.0), STORE.types)
    (transform,) = msg.transforms
    assert (transform.header.frame_id, transform.child_frame_id) == ("odom", "base_link")
    assert (transform.transform.translation.x, transform.transform.translation.y) == (1.5, -2.0)
    assert transform.transform.rotation.z == pytest.approx(np.sin(0.25))


def test_malformed_parameters_and_command_log_messages_are_message_errors():
    with pytest.raises(m.MessageError, match="/tractor/parameters"):
        m.parameters_from_msg(STORE.types["std_msgs/msg/String"](data="not json"))
    bad = m.status_to_msg(m.StatusReport(0, "ok", "odometry", {"drive": 1.0}), STORE.types)
    with pytest.raises(m.MessageError, match="/tractor/controller/command_log"):
        m.command_record_from_msg(bad)


def test_report_says_what_every_command_answers(curve_run, tmp_path):
    metrics, _ = report_bag(curve_run / "bag", tmp_path / "runner")
    assert metrics["command_answers"] == {
        "odometry": 2001, "watchdog_before_first_answer": 0, "watchdog_after_first_answer": 0, "answered_twice": 0,
        "unanswered_before_last_answer": 0, "unanswered_after_last_answer": 0, "first_odometry_unanswered": 0}
    live, _ = report_bag(FIXTURES / "live_bag_missing_first_commands", tmp_path / "live")
    assert live["command_answers"]["first_odometry_unanswered"] == 1  # its recorder missed the first commands
    assert live["command_answers"]["odometry"] == 70 and live["command_answers"]["answered_twice"] == 0
