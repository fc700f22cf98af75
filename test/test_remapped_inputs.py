"""A bag whose controller read its odometry under another name (robot_localization's
``/odometry/filtered``, remapped onto ``/tractor/odom`` at launch): the bag's identity says so,
and ``replay`` and ``report`` read that topic as the controller did, beside the dynamics' own
``/tractor/odom``."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tractor_sil.cli.main import main

FILTERED = "/odometry/filtered"


@pytest.fixture(scope="module")
def localised_bag(tmp_path_factory) -> Path:
    """A runner bag under `rtk` rewritten as the live graph with robot_localization records it: what
    the controller read is on /odometry/filtered, /tractor/odom holds the dynamics' other odometry
    (here the ground truth: it differs from what the controller read), and the controller's
    identity names its remapping."""
    from rosbags.rosbag2 import Reader, StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    folder = tmp_path_factory.mktemp("localised")
    assert main(["run", "--scenario", "curve", "--controller", "improved", "--feasible-blends", "--realism", "rtk",
                 "--duration", "30", "--no-plots", "--out", str(folder / "run"), "--quiet"]) == 0
    types = get_typestore(Stores.ROS2_JAZZY)
    out = folder / "bag"
    with Reader(folder / "run" / "bag") as reader, Writer(out, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        names = {c.topic: c.topic for c in reader.connections}
        names["/tractor/odom"] = FILTERED
        connections = {c.topic: writer.add_connection(names[c.topic], c.msgtype, typestore=types) for c in reader.connections}
        decoy = writer.add_connection("/tractor/odom", "nav_msgs/msg/Odometry", typestore=types)
        for connection, t, raw in reader.messages():
            if connection.topic == "/tractor/parameters":
                message = types.deserialize_cdr(raw, connection.msgtype)
                document = json.loads(message.data)
                if document["node"] == "controller_node":
                    document["remapped"] = {"/tractor/odom": FILTERED}
                    message.data = json.dumps(document, sort_keys=True)
                    raw = types.serialize_cdr(message, connection.msgtype)
            writer.write(connections[connection.topic], t, raw)
            if connection.topic == "/tractor/ground_truth/odom":
                writer.write(decoy, t, raw)
    return out


def test_replay_recomputes_every_command_from_the_topic_the_controller_read(localised_bag, capsys):
    assert main(["replay", str(localised_bag), "--tolerance", "1e-9"]) == 0
    out = capsys.readouterr().out
    assert "recomputed" in out


def test_report_says_which_topic_the_localisation_claims_came_from(localised_bag, tmp_path, capsys):
    assert main(["report", str(localised_bag), "--out", str(tmp_path / "r")]) == 0
    out = capsys.readouterr().out
    metrics = json.loads((tmp_path / "r" / "metrics.json").read_text())
    assert metrics["sensed_topic"] == FILTERED
    assert f"{FILTERED} said path_error" in out
    assert any("the bag's own /tractor/odom is left out" in note for note in metrics["report_notes"])


def test_a_remap_onto_a_topic_the_bag_has_replaces_it(localised_bag, tmp_path, capsys):
    """What the user spells by hand works too (it used to be refused: the bag has /tractor/odom)."""
    assert main(["replay", str(localised_bag), "--remap", f"{FILTERED}:=/tractor/odom", "--tolerance", "1e-9"]) == 0
