"""The main job's bag: contract topics and rates, reference values, readers, determinism."""

import json
import math
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from tractor_common.topics import TOPIC_BY_KEY, TOPICS
from tractor_path_planner.planner_logic import PlannerConfig, PlannerLogic
from tractor_sil.cli.main import main
from tractor_sil.config.files import resolve_scenario
from tractor_sil.config.parameters import load_parameters

STORE = get_typestore(Stores.ROS2_JAZZY)


def bag_messages(bag: Path):
    with Reader(bag) as reader:
        yield from reader.messages()


def test_main_job_writes_bag_metrics_and_plots(main_job_run):
    for name in ("metrics.json", "path.png", "errors.png", "bag/metadata.yaml", "bag/bag.mcap"):
        assert (main_job_run / name).is_file(), name
    assert (main_job_run / "path.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    metrics = json.loads((main_job_run / "metrics.json").read_text())
    for key in ("scenario", "controller", "model", "sim_time_s", "wall_time_s", "realtime_factor", "reached_goal",
                "path_error", "time_error", "max_abs_x_error", "max_abs_y_error", "message_counts"):
        assert key in metrics, key
    for key in ("path_error", "time_error"):
        assert set(metrics[key]) == {"max", "rms", "max_after_10s", "rms_after_10s"}
    assert metrics["scenario"] == "n_shape" and metrics["reached_goal"] is True


def test_every_contract_topic_with_its_type_and_rate(main_job_run):
    bag = main_job_run / "bag"
    with Reader(bag) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        counts = {c.topic: c.msgcount for c in reader.connections}
        duration_s = reader.duration / 1e9
    for topic in TOPICS:
        assert types[topic.name] == topic.msgtype
        assert counts[topic.name] > 0, topic.name
        if topic.rate_hz is not None:
            rate = (counts[topic.name] - 1) / duration_s
            assert abs(rate - topic.rate_hz) <= 0.02 * topic.rate_hz, (topic.name, rate)
    assert counts["/tractor/planned_path"] == 1
    assert counts["/clock"] == pytest.approx(duration_s / 0.01 + 1, abs=1)


def test_reference_matches_the_planner_core_at_the_stamps(main_job_run):
    scenario = resolve_scenario("n_shape")
    planner = PlannerLogic(scenario, PlannerConfig.from_parameters(load_parameters()["planner_node"]))
    trajectory = planner.trajectory
    worst, checked = 0.0, 0
    for connection, _, raw in bag_messages(main_job_run / "bag"):
        if connection.topic != TOPIC_BY_KEY["reference"].name:
            continue
        msg = STORE.deserialize_cdr(raw, connection.msgtype)
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        expected = trajectory.reference_at(t)
        worst = max(worst, math.hypot(msg.pose.position.x - expected.x, msg.pose.position.y - expected.y))
        yaw = 2 * math.atan2(msg.pose.orientation.z, msg.pose.orientation.w)
        worst = max(worst, abs(math.remainder(yaw - expected.yaw, math.tau)))
        checked += 1
    assert checked > 20000
    assert worst < 1e-9


def test_mcap_library_alone_reads_the_bag(main_job_run):
    from mcap.reader import make_reader

    with open(main_job_run / "bag" / "bag.mcap", "rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert summary is not None
        schemas = {schema.name: schema.encoding for schema in summary.schemas.values()}
        channels = {channel.topic: channel.message_encoding for channel in summary.channels.values()}
        for topic in TOPICS:
            assert schemas[topic.msgtype] == "ros2msg"
            assert channels[topic.name] == "cdr"
        first_odom = next(reader.iter_messages(topics=["/tractor/odom"]))
    _, channel, message = first_odom
    odom = STORE.deserialize_cdr(message.data, "nav_msgs/msg/Odometry")
    assert odom.header.frame_id == "odom" and odom.child_frame_id == "base_link"
    assert odom.pose.pose.orientation.z == pytest.approx(math.sin(math.pi / 4))  # yaw pi/2


def test_the_bag_is_zstd_compressed_chunk_by_chunk_and_the_metadata_says_no_file_compression(main_job_run):
    """Chunk compression inside the MCAP (what ros2 bag, Foxglove and the mcap library read as
    they are), not rosbag2's file or message compression (which Foxglove cannot read)."""
    import yaml
    from mcap.reader import make_reader

    with open(main_job_run / "bag" / "bag.mcap", "rb") as stream:
        summary = make_reader(stream).get_summary()
    chunks = summary.chunk_indexes
    assert chunks and {chunk.compression for chunk in chunks} == {"zstd"}
    assert sum(c.compressed_size for c in chunks) < 0.5 * sum(c.uncompressed_size for c in chunks)
    info = yaml.safe_load((main_job_run / "bag" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["compression_mode"] == "" and info["compression_format"] == ""


def test_same_inputs_give_identical_payloads(tmp_path):
    payloads = []
    for index in range(2):
        out = tmp_path / f"run{index}"
        assert main(["run", "--scenario", "curve", "--duration", "30", "--out", str(out), "--quiet", "--no-plots"]) == 0
        payloads.append([(c.topic, t, bytes(raw)) for c, t, raw in bag_messages(out / "bag")])
    assert len(payloads[0]) > 10000
    assert payloads[0] == payloads[1]


def test_metadata_is_version_9_with_qos(main_job_run):
    import yaml

    info = yaml.safe_load((main_job_run / "bag" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    qos = {t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"] for t in info["topics_with_message_count"]}
    assert qos["/tractor/planned_path"][0]["durability"] == "transient_local"
    assert qos["/tractor/odom"][0]["reliability"] == "reliable"
    assert np.isclose(info["duration"]["nanoseconds"] / 1e9, json.loads((main_job_run / "metrics.json").read_text())["sim_time_s"])
