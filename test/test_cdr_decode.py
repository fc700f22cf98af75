"""The raw CDR decoders of the trace's topics (record/cdr_decode.py) against rosbags'
deserialisation and ``DECODE``: every message of a runner bag, odd messages, and what they
leave to rosbags; the chunk reader's order against rosbags' reader; the fast bag writer's bytes."""

import json
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import Reader

from tractor_common.topics import TOPIC_BY_KEY, TOPIC_BY_NAME
from tractor_common.wire import DECODE
from tractor_sil.record import bag as bag_module
from tractor_sil.record.bag import read_bag, typestore
from tractor_sil.record.cdr_decode import DECODERS, NOT_READ, JointStateFields, decode
from tractor_sil.run.session import run_scenario

STORE = typestore()
TYPES = STORE.types


@pytest.fixture(scope="module")
def rtk_run(tmp_path_factory) -> Path:
    """A recorded run under rtk: its odometry carries covariances, its statuses every value."""
    out = tmp_path_factory.mktemp("cdr_decode") / "run"
    run_scenario("curve", controller="improved", realism="rtk", duration=12.0, out_dir=out, plots=False)
    return out


def expected(key: str, msg):
    """What ``DECODE`` makes of the message (the joint states: their fields, as the decoder gives them)."""
    if key == "joint_states":
        return JointStateFields(int(msg.header.stamp.sec) * 10**9 + int(msg.header.stamp.nanosec), tuple(msg.name),
                                tuple(msg.position.tolist()), tuple(msg.velocity.tolist()))
    return DECODE[key](msg)


def same(a, b) -> bool:
    """Equal, and of the same types field by field (a float is not an int, NaN equals NaN)."""
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (a != a and b != b)
    if type(a) is not type(b):
        return False
    if isinstance(a, (tuple, list)):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if hasattr(a, "__dataclass_fields__"):
        return all(same(getattr(a, f), getattr(b, f)) for f in a.__dataclass_fields__)
    return a == b


def test_every_message_of_a_runner_bag_decodes_as_rosbags_and_decode_read_it(rtk_run):
    decoded: dict[str, int] = {}
    covariances = 0
    with Reader(rtk_run / "bag") as reader:
        for connection, _, raw in reader.messages():
            key = TOPIC_BY_NAME[connection.topic].key
            if key not in DECODERS:
                continue
            value = decode(key, connection.msgtype, raw)
            assert value is not NOT_READ, connection.topic
            want = expected(key, STORE.deserialize_cdr(raw, connection.msgtype))
            assert same(value, want), (connection.topic, value, want)
            decoded[key] = decoded.get(key, 0) + 1
            covariances += key == "odom" and value.position_variance > 0.0
    assert set(decoded) == set(DECODERS)
    assert min(decoded.values()) >= 1 and decoded["odom"] > 500 and decoded["command_log"] > 500
    assert covariances > 500  # rtk's odometry reports its variances in the pose covariance


def header(stamp_ns: int, frame: str):
    return TYPES["std_msgs/msg/Header"](stamp=TYPES["builtin_interfaces/msg/Time"](sec=stamp_ns // 10**9,
                                                                                  nanosec=stamp_ns % 10**9), frame_id=frame)


def odd_messages():
    """Messages no runner writes: other and empty frame ids, covariances, several statuses,
    empty strings, joints with efforts and of other names, an empty path."""
    t = TYPES
    rng = np.random.default_rng(7)
    pose = t["geometry_msgs/msg/Pose"](position=t["geometry_msgs/msg/Point"](x=1.5, y=-2.25, z=0.125),
                                       orientation=t["geometry_msgs/msg/Quaternion"](x=0.01, y=-0.02, z=0.6, w=0.8))
    twist = t["geometry_msgs/msg/Twist"](linear=t["geometry_msgs/msg/Vector3"](x=1.25, y=0.5, z=0.0),
                                         angular=t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=-0.3))
    odometry = [
        t["nav_msgs/msg/Odometry"](header=header(stamp, frame), child_frame_id=child,
                                   pose=t["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=rng.normal(size=36)),
                                   twist=t["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=rng.normal(size=36)))
        for stamp, frame, child in ((1, "", ""), (1_797_366_430_123_456_789, "map", "gps_antenna_link"), (7, "odom", "b"))
    ]
    kv = t["diagnostic_msgs/msg/KeyValue"]
    status = t["diagnostic_msgs/msg/DiagnosticStatus"]
    statuses = [
        t["diagnostic_msgs/msg/DiagnosticArray"](header=header(5, ""), status=[
            status(level=level, name=name, message=message, hardware_id=hardware, values=values)
            for level, name, message, hardware, values in rows])
        for rows in (
            [(0, "", "", "", [])],
            [(1, "tractor_fuzzy_pid: tracking", "", "tractor", [kv(key="mode", value=""), kv(key="", value="0.5"),
                                                                kv(key="n", value="12"), kv(key="x", value="1e-05"),
                                                                kv(key="word", value="nan"), kv(key="ü", value="é")])],
            [(2, "a", "first", "h", [kv(key="gain", value="2.0")]), (0, "second", "other", "", [kv(key="k", value="v")])],
            [(3, "x", "beyond error", "", [])],
        )
    ]
    records = [
        t["diagnostic_msgs/msg/DiagnosticArray"](header=header(9, "base_link"), status=[status(
            level=0, name="tractor_fuzzy_pid: command", message=source, hardware_id="tractor",
            values=[kv(key=k, value=v) for k, v in pairs])])
        for source, pairs in (
            ("odometry", [("drive", "1.5"), ("steer", "-0.25"), ("receive_ns", "20000000"), ("odom_stamp_ns", "0"),
                          ("joints_stamp_ns", "-1"), ("reference_stamp_ns", "0"), ("twist_stamp_ns", "0"),
                          ("sequence", "3"), ("engaged", "0"), ("commanded_angle", "0.125")]),
            ("watchdog", [("drive", "0.0"), ("steer", "0.0"), ("receive_ns", "5"), ("odom_stamp_ns", "-1"),
                          ("joints_stamp_ns", "-1"), ("reference_stamp_ns", "-1"), ("twist_stamp_ns", "-1")]),
        )
    ]
    joint = t["sensor_msgs/msg/JointState"]
    joints = [
        joint(header=header(3, frame), name=names, position=np.array(position, dtype=np.float64),
              velocity=np.array(velocity, dtype=np.float64), effort=np.array(effort, dtype=np.float64))
        for frame, names, position, velocity, effort in (
            ("base_link", ["steer_fl", "wheel_rl", "hitch"], [0.1, 2.0, 0.3], [0.01, 4.5, 0.0], [1.0, 2.0, 3.0]),
            ("", ["front_steer", "rear_wheel"], [0.2, 0.0], [], []),
            ("x", [], [], [], []),
        )
    ]
    stamped = t["geometry_msgs/msg/PoseStamped"]
    references = [stamped(header=header(11, frame), pose=pose) for frame in ("", "odom", "a_long_frame_name")]
    path = [t["nav_msgs/msg/Path"](header=header(0, "odom"), poses=poses)
            for poses in ([], [stamped(header=header(k, "o" * k), pose=pose) for k in range(5)])]
    steer = [t["std_msgs/msg/Float64"](data=value) for value in (0.0, -1e-300, float("inf"))]
    return [("odom", m) for m in odometry] + [("ground_truth", odometry[1]), ("status", statuses[0])] + [
        ("status", m) for m in statuses[1:]] + [("command_log", m) for m in records] + [
        ("joint_states", m) for m in joints] + [("reference", m) for m in references] + [
        ("planned_path", m) for m in path] + [("cmd_steer", m) for m in steer]


@pytest.mark.parametrize("key,msg", odd_messages())
def test_odd_messages_decode_as_rosbags_and_decode_read_them(key, msg):
    msgtype = TOPIC_BY_KEY[key].msgtype
    raw = bytes(STORE.serialize_cdr(msg, msgtype))
    value = decode(key, msgtype, raw)
    assert value is not NOT_READ
    assert same(value, expected(key, STORE.deserialize_cdr(raw, msgtype)))


def test_what_the_decoders_leave_to_rosbags():
    odd = dict(odd_messages()[:1])
    msgtype = "nav_msgs/msg/Odometry"
    raw = bytes(STORE.serialize_cdr(odd["odom"], msgtype))
    big_endian = bytes(STORE.serialize_cdr(odd["odom"], msgtype, little_endian=False))
    assert decode("odom", msgtype, big_endian) is NOT_READ  # rosbags reads it (the fallback)
    assert decode("odom", msgtype, raw[:-8]) is NOT_READ  # truncated: rosbags says what is wrong
    assert decode("odom", msgtype, raw + b"\0" * 8) is NOT_READ  # oversized: rosbags' size check
    assert decode("odom", "geometry_msgs/msg/PoseStamped", raw) is NOT_READ  # not the contract's type
    assert decode("parameters", "std_msgs/msg/String", raw) is NOT_READ  # a topic read through rosbags
    empty = TYPES["diagnostic_msgs/msg/DiagnosticArray"](header=header(1, ""), status=[])
    assert decode("status", "diagnostic_msgs/msg/DiagnosticArray",
                  bytes(STORE.serialize_cdr(empty, "diagnostic_msgs/msg/DiagnosticArray"))) is NOT_READ
    named = odd["odom"]
    named.header.frame_id, named.child_frame_id = "odom", "base_link"
    broken = bytearray(STORE.serialize_cdr(named, msgtype))
    assert bytes(broken[28:38]) == b"base_link\0"  # after the stamp and "odom" (aligned to 4)
    broken[28] = 0xFF  # not UTF-8: rosbags refuses it, and says so
    assert decode("odom", msgtype, bytes(broken)) is NOT_READ


@pytest.mark.parametrize("jittered", [False, True])
def test_the_chunk_reader_reads_rosbags_order_and_payloads(rtk_run, rewrite, tmp_path, jittered):
    """In the recorder's order, and in a live recorder's (receive times up to 8 ms late, out
    of order within a chunk: sorted by log time as rosbags sorts, equal times in file order)."""
    bag = rtk_run / "bag"
    if jittered:
        late = np.random.default_rng(5).integers(0, 8_000_000, 100_000)
        bag = rewrite(bag, tmp_path / "jittered", log_time=lambda topic, index, t: t + int(late[index]) // 10**6 * 10**6)
    with Reader(bag) as reader:
        rosbags = [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]
    fast = [(m.topic, m.log_time_ns, m.message) for m in read_bag(bag, raw=True).messages]
    assert len(fast) == len(rosbags) > 5000 and fast == rosbags
    in_file = [record.log_time for kind, record in bag_module._mcap_records(bag / f"{bag.name}.mcap") if kind == "message"]
    assert jittered == any(a > b for a, b in zip(in_file, in_file[1:]))  # the file's order is not the log times'
    some = {"/tractor/odom", "/tractor/controller/status"}
    assert [(m.topic, m.log_time_ns, m.message) for m in read_bag(bag, some, raw=True).messages] == [
        r for r in rosbags if r[0] in some]


def test_the_fast_writer_writes_rosbags_bytes(tmp_path, monkeypatch):
    """The recorder's own message records (one struct pack) against rosbags' Writer.write: the
    same MCAP file and metadata, byte for byte."""
    run_scenario("curve", controller="improved", duration=6.0, out_dir=tmp_path / "fast", plots=False)
    monkeypatch.setattr(bag_module, "_record_appender", lambda writer: None)
    run_scenario("curve", controller="improved", duration=6.0, out_dir=tmp_path / "rosbags", plots=False)
    fast, slow = (tmp_path / name / "bag" for name in ("fast", "rosbags"))
    assert (fast / "bag.mcap").read_bytes() == (slow / "bag.mcap").read_bytes()
    assert (fast / "metadata.yaml").read_text() == (slow / "metadata.yaml").read_text()
    assert json.loads((tmp_path / "fast" / "metrics.json").read_text())["message_counts"]["/tractor/odom"] > 250
