"""Engage / disengage and live parameter changes in the ROS-free runner (the same logic the
rclpy node's service and parameter callback drive), recorded so that replay stays exact."""

import json
from pathlib import Path

import pytest
from rosbags.rosbag2 import Reader

from tractor_common import messages as m
from tractor_sil.analyse.replay import replay_bag
from tractor_sil.cli.main import main
from tractor_sil.record.bag import typestore

STORE = typestore()
S = 1_000_000_000


def read(bag: Path, topic: str) -> list[tuple[int, object]]:
    with Reader(bag) as reader:
        connections = [c for c in reader.connections if c.topic == topic]
        return [(t, STORE.deserialize_cdr(raw, c.msgtype)) for c, t, raw in reader.messages(connections=connections)]


def command_log(bag: Path):
    return [m.command_record_from_msg(msg) for _, msg in read(bag, "/tractor/controller/command_log")]


def references(bag: Path):
    return [m.reference_from_msgs(msg) for _, msg in read(bag, "/tractor/reference")]


def run(out: Path, *options: str, scenario: str = "curve", duration: str = "30") -> int:
    return main(["run", "--scenario", scenario, "--feasible-blends", "--duration", duration, "--out", str(out),
                 "--quiet", "--no-plots", *options])


@pytest.fixture(scope="module")
def plain(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("plain") / "run"
    assert run(out) == 0
    return out / "bag"


@pytest.fixture(scope="module")
def retuned(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("retuned") / "run"
    assert run(out, "--set-param-at", "12:controller_node.distance_kp0=1.2",
               "--set-param-at", "20:controller_node.heading_kd0=1.5") == 0
    return out / "bag"


def test_a_default_run_logs_what_it_always_logged_and_says_it_is_engaged(plain):
    records = command_log(plain)
    assert all(r.engaged and r.parameters_revision == 0 for r in records)
    raw = read(plain, "/tractor/controller/command_log")[0][1]
    assert {kv.key for kv in raw.status[0].values} == {"drive", "steer", "receive_ns", "odom_stamp_ns", "joints_stamp_ns",
                                                       "reference_stamp_ns", "twist_stamp_ns", "sequence"}
    assert [msg.data for _, msg in read(plain, "/tractor/engaged")] == [True]


def test_a_live_change_applies_from_its_time_is_recorded_and_replays_exactly(plain, retuned):
    before, after = command_log(plain), command_log(retuned)
    assert len(before) == len(after)
    change = next(i for i, r in enumerate(after) if r.parameters_revision == 1)
    assert after[change].receive_ns == 12 * S  # the first command at or after 12 s
    assert [r.command for r in after[:change]] == [r.command for r in before[:change]]  # nothing changed before
    assert after[change].command != before[change].command  # and the very next command did
    assert {r.parameters_revision for r in after} == {0, 1, 2}
    documents = [m.parameters_from_msg(msg) for _, msg in read(retuned, "/tractor/parameters")]
    revisions = [d for d in documents if d["node"] == "controller_node" and "parameters_revision" in d]
    assert [(d["parameters_revision"], d["changed"], d["effective_ns"]) for d in revisions] == [
        (1, {"distance_kp0": 1.2}, 12 * S), (2, {"heading_kd0": 1.5}, 20 * S)]
    assert revisions[1]["parameters"]["distance_kp0"] == 1.2  # the full values, both changes
    result = replay_bag(retuned)
    assert any("followed the bag's 2 live parameter change(s) and 0 engage/disengage(s)" in n for n in result.notes)
    assert result.compared == len(after) and result.unpaired == {}
    assert result.max_drive_diff == 0.0 and result.max_steer_diff == 0.0


def test_a_bag_without_the_change_says_which_revision_is_missing(retuned, tmp_path, capsys):
    from rosbags.rosbag2 import StoragePlugin, Writer

    stripped = tmp_path / "bag"
    with Reader(retuned) as reader, Writer(stripped, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connections = {c.topic: writer.add_connection(c.topic, c.msgtype, typestore=STORE) for c in reader.connections}
        for connection, t, raw in reader.messages():
            if connection.topic == "/tractor/parameters" and b'"parameters_revision": 2' in raw:
                continue
            writer.write(connections[connection.topic], t, raw)
    assert main(["replay", str(stripped)]) == 1
    assert "its parameter revision 2 is not in the bag (/tractor/parameters)" in capsys.readouterr().out


def test_replay_with_another_config_applies_the_bags_changes_on_top(retuned, tmp_path):
    config = tmp_path / "params.yaml"
    config.write_text("controller_node:\n  ros__parameters:\n    heading_kp0: 4.5\n")
    result = replay_bag(retuned, config=config)
    assert result.unpaired == {} and result.max_steer_diff > 0.0  # another heading gain, so other commands


@pytest.mark.parametrize(("option", "message"), [
    ("5:controller_node.controller=improved", "parameter 'controller' cannot change while the controller runs"),
    ("5:controller_node.distance_kp0=-2", "parameter 'distance_kp0': expected a number in [0, 1e+06] 1/s, got -2"),
    ("5:planner_node.publish_rate=10", "only controller_node's parameters change while the graph runs"),
    ("5:controller_node.distance_kp0", "expected TIME:NODE.PARAMETER=VALUE"),
    ("soon:controller_node.distance_kp0=1", "expected a time in seconds >= 0, got 'soon'"),
])
def test_a_refused_change_stops_the_run_before_it_starts(option, message, tmp_path, capsys):
    assert run(tmp_path / "run", "--set-param-at", option) == 2
    err = capsys.readouterr().err
    assert message in err and f"--set-param-at {option}" in err
    assert not (tmp_path / "run" / "bag").exists()


def test_engaged_later_the_tractor_waits_with_zero_commands_and_the_reference_starts_then(plain, tmp_path):
    out = tmp_path / "run"
    assert run(out, "--engage-at", "5", duration="35") == 0
    bag = out / "bag"
    records = command_log(bag)
    waiting = [r for r in records if r.receive_ns < 5 * S]
    assert len(waiting) == 250 and all(r.command == (0.0, 0.0) and not r.engaged for r in waiting)
    assert all(r.engaged for r in records if r.receive_ns >= 5 * S)
    assert any(r.command.drive > 0.5 for r in records if r.receive_ns >= 5 * S)
    # The reference's clock starts at the engagement: the reference 5 s later is the plain run's.
    late, own = references(bag), references(plain)
    shift = 250  # samples at 50 Hz
    assert all((r.x, r.y) == (late[0].x, late[0].y) for r in late[:shift + 1])
    assert [(r.x, r.y, r.yaw) for r in late[shift:shift + 1000]] == [(r.x, r.y, r.yaw) for r in own[:1000]]
    assert [msg.data for _, msg in read(bag, "/tractor/engaged")] == [False, True]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["failed_checks"] == []  # 35 s: the 30 s run of the plain bag, from the engagement
    result = replay_bag(bag)
    assert result.compared == len(records) and result.max_drive_diff == 0.0 and result.max_steer_diff == 0.0


def test_disengaged_mid_run_the_tractor_stops_and_the_reference_holds_until_engaged_again(tmp_path):
    out = tmp_path / "run"
    assert run(out, "--disengage-at", "10", "--engage-at", "16", duration="30") == 0
    bag = out / "bag"
    records = command_log(bag)
    off = [r for r in records if 10 * S <= r.receive_ns < 16 * S]
    assert off and all(r.command == (0.0, 0.0) and not r.engaged for r in off)
    assert all(r.engaged for r in records if not 10 * S <= r.receive_ns < 16 * S)
    held = [(r.x, r.y) for r in references(bag) if 10 * S <= r.stamp_ns < 16 * S]
    assert len(set(held)) == 1 and all(r.speed == 0.0 for r in references(bag) if 10 * S <= r.stamp_ns < 16 * S)
    odometry = [m.odometry_from_msg(msg) for _, msg in read(bag, "/tractor/ground_truth/odom")]
    stopped = [o for o in odometry if 14 * S <= o.stamp_ns < 16 * S]
    assert max(abs(o.speed) for o in stopped) < 0.01  # zero commands stop the tractor
    assert [msg.data for _, msg in read(bag, "/tractor/engaged")] == [True, False, True]
    result = replay_bag(bag)
    assert any("0 live parameter change(s) and 2 engage/disengage(s)" in n for n in result.notes)
    assert result.unpaired == {} and result.max_drive_diff == 0.0 and result.max_steer_diff == 0.0


def test_a_controller_never_engaged_needs_a_duration_and_a_waiting_planner(tmp_path, capsys):
    config = tmp_path / "params.yaml"
    config.write_text("controller_node:\n  ros__parameters:\n    engage_on_start: false\n")
    assert main(["run", "--scenario", "curve", "--config", str(config), "--out", str(tmp_path / "a"), "--quiet"]) == 2
    assert "controller_node.engage_on_start is false but planner_node.wait_for_engage is false" in capsys.readouterr().err
    config.write_text(config.read_text() + "planner_node:\n  ros__parameters:\n    wait_for_engage: true\n")
    assert main(["run", "--scenario", "curve", "--config", str(config), "--out", str(tmp_path / "b"), "--quiet"]) == 2
    assert "the controller is never engaged for the planner's run" in capsys.readouterr().err
    assert main(["run", "--scenario", "curve", "--config", str(config), "--duration", "5", "--out", str(tmp_path / "c"),
                 "--quiet", "--no-plots"]) == 0
    assert all(r.command == (0.0, 0.0) for r in command_log(tmp_path / "c" / "bag"))
