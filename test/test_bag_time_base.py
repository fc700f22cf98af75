"""A runner bag's time base: logged from a fixed epoch (not 1970), its stamps on the simulated
clock from 0, and every reader's figures as for the same bag logged at the stamps' clock."""

import json
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import pytest
import yaml
from rosbags.rosbag2 import Reader, StoragePlugin, Writer

from tractor_sil.analyse.identify.bag import signals_from_bag
from tractor_sil.analyse.replay import replay_bag
from tractor_sil.analyse.report import report_bag
from tractor_sil.record.bag import LOG_TIME_OFFSET_KEY, RUNNER_LOG_EPOCH_NS, read_bag, typestore
from tractor_sil.run.session import run_scenario

STORE = typestore()


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("time_base") / "run"
    run_scenario("curve", controller="improved", realism="rtk", duration=15.0, out_dir=out, plots=False)
    return out


def copy(bag: Path, out: Path, *, shift_ns: int = 0, drop: tuple[str, ...] = (), custom: bool = True) -> Path:
    """``bag`` logged ``shift_ns`` later, without the topics ``drop``, with its custom_data
    (less the log offset's, when ``custom`` is False)."""
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    with Reader(bag) as reader, Writer(out, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        for key, value in (info.get("custom_data") or {}).items():
            if custom or key != LOG_TIME_OFFSET_KEY:
                writer.set_custom_data(key, value)
        connections = {c.topic: writer.add_connection(c.topic, c.msgtype, typestore=STORE)
                       for c in reader.connections if c.topic not in drop}
        for connection, t, raw in reader.messages():
            if connection.topic in connections:
                writer.write(connections[connection.topic], t + shift_ns, raw)
    return out


def test_a_runner_bag_starts_at_a_date_its_metadata_names_and_its_stamps_at_the_simulated_zero(run):
    bag = run / "bag"
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    start = info["starting_time"]["nanoseconds_since_epoch"]
    assert start == RUNNER_LOG_EPOCH_NS  # what `ros2 bag info` shows as the bag's start
    assert datetime.fromtimestamp(start / 1e9, timezone.utc) == datetime(2000, 1, 1, tzinfo=timezone.utc)
    assert info["custom_data"][LOG_TIME_OFFSET_KEY] == str(RUNNER_LOG_EPOCH_NS)
    assert read_bag(bag).log_offset_ns == RUNNER_LOG_EPOCH_NS
    assert info["duration"]["nanoseconds"] == 15 * 10**9
    with Reader(bag) as reader:
        firsts = {}
        for connection, t, raw in reader.messages():
            if connection.topic in ("/tractor/ground_truth/odom", "/clock") and connection.topic not in firsts:
                firsts[connection.topic] = (t, STORE.deserialize_cdr(raw, connection.msgtype))
    t, odom = firsts["/tractor/ground_truth/odom"]
    stamp = odom.header.stamp.sec * 10**9 + odom.header.stamp.nanosec
    assert t - stamp == RUNNER_LOG_EPOCH_NS  # logged when stamped, from the epoch
    t, clock = firsts["/clock"]
    assert (t, clock.clock.sec, clock.clock.nanosec) == (RUNNER_LOG_EPOCH_NS, 0, 0)


def test_report_replay_and_identify_figures_do_not_depend_on_the_log_epoch(run, tmp_path):
    """The runner's bag against the same bag logged at the stamps' clock (the runner's time base
    before the epoch: no offset in its metadata): the same figures, to the bit."""
    bag = run / "bag"
    at_zero = copy(bag, tmp_path / "at_zero", shift_ns=-RUNNER_LOG_EPOCH_NS, custom=False)
    reports = []
    for name, source in (("epoch", bag), ("zero", at_zero)):
        metrics, _ = report_bag(source, tmp_path / f"report_{name}")
        reports.append({k: v for k, v in metrics.items() if k != "bag"})
    assert reports[0] == reports[1]
    assert reports[0]["odometry_to_command_latency_ms"]["n"] > 500  # log-time differences, the same
    replays = [replay_bag(source) for source in (bag, at_zero)]
    figures = [(r.compared, r.watchdog, r.max_drive_diff, r.max_steer_diff, r.unpaired, r.cut_off) for r in replays]
    assert figures[0] == figures[1] and figures[0][0] > 500 and figures[0][3] == 0.0
    # identify: timed by the command log (the controller's clock) in both, and where a bag has
    # neither the command log nor /clock, by the log times less the offset the bag records
    original = signals_from_bag(bag)
    cases = {
        "zero": at_zero,
        "epoch, no log": copy(bag, tmp_path / "no_log", drop=("/tractor/controller/command_log", "/clock")),
        "zero, no log": copy(at_zero, tmp_path / "zero_no_log", drop=("/tractor/controller/command_log", "/clock")),
    }
    for case, source in cases.items():
        signals = signals_from_bag(source)
        for name in ("cmd_t", "steer_cmd", "drive_cmd", "joint_t", "steer_angle", "odom_t", "yaw_rate"):
            np.testing.assert_array_equal(getattr(signals, name), getattr(original, name), err_msg=f"{case}: {name}")
    assert len(original.cmd_t) > 500


def test_a_bag_that_does_not_say_its_offset_is_read_on_its_log_times(run, tmp_path):
    """Without the offset in the metadata (a cut recording, another recorder) log times are
    taken as the stamps' clock: a runner bag so read without its command log and /clock is
    refused as a recording on two clocks, naming what to record."""
    from tractor_common.errors import BagError

    stripped = copy(run / "bag", tmp_path / "stripped", drop=("/tractor/controller/command_log", "/clock"), custom=False)
    assert read_bag(stripped).log_offset_ns == 0
    with pytest.raises(BagError, match="are on different clocks"):
        signals_from_bag(stripped)
    metadata = yaml.safe_load((stripped / "metadata.yaml").read_text())
    metadata["rosbag2_bagfile_information"]["custom_data"][LOG_TIME_OFFSET_KEY] = "soon"
    (stripped / "metadata.yaml").write_text(yaml.safe_dump(metadata))
    with pytest.raises(BagError, match=f"'{LOG_TIME_OFFSET_KEY}': expected an integer"):
        _ = read_bag(stripped).log_offset_ns
    assert json.loads(read_bag(run / "bag").custom_data["tractor_sil.parameters"])["dynamics_node"]
