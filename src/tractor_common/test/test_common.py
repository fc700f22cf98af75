"""Tests of the shared pieces: angles, parameter rows and files, message conversion."""

import math

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from tractor_common import messages as m
from tractor_common.angles import quaternion_to_yaw, wrap_angle, yaw_to_quaternion
from tractor_common.errors import ConfigError
from tractor_common.params import ParamSpec, load_parameter_file, resolve
from tractor_common.samples import JointSample, OdometrySample, ReferenceSample, StatusReport
from tractor_common.topics import TOPICS

STORE = get_typestore(Stores.ROS2_JAZZY)
TYPES = STORE.types


@pytest.mark.parametrize("angle", [0.0, 1.0, -1.0, math.pi, -math.pi, 3 * math.pi, 7.5, -7.5])
def test_wrap_angle(angle):
    wrapped = wrap_angle(angle)
    assert -math.pi < wrapped <= math.pi
    assert math.isclose(math.cos(wrapped), math.cos(angle), abs_tol=1e-12)
    assert math.isclose(math.sin(wrapped), math.sin(angle), abs_tol=1e-12)


@pytest.mark.parametrize("yaw", np.linspace(-3.1, 3.1, 13))
def test_quaternion_round_trip(yaw):
    assert quaternion_to_yaw(*yaw_to_quaternion(float(yaw))) == pytest.approx(float(yaw))


SPECS = (
    ParamSpec("rate", 50.0, "a rate", "Hz", 0.0, 1000.0, min_exclusive=True),
    ParamSpec("mode", "a", "a mode", choices=("a", "b")),
    ParamSpec("flag", True, "a flag"),
)


def test_resolve_fills_defaults_and_converts_ints():
    assert resolve(SPECS, {"rate": 10}, "here") == {"rate": 10.0, "mode": "a", "flag": True}


@pytest.mark.parametrize(
    ("overrides", "expected"),
    [
        ({"rate": 0.0}, "parameter 'rate': expected a number in (0, 1000] Hz, got 0.0"),
        ({"rate": -5.0}, "expected a number in (0, 1000] Hz, got -5.0"),
        ({"rate": float("nan")}, "got nan"),
        ({"rate": "fast"}, "got 'fast'"),
        ({"rate": True}, "got True"),
        ({"mode": "c"}, "expected one of 'a', 'b', got 'c'"),
        ({"flag": "yes"}, "parameter 'flag': expected a boolean, got 'yes'"),
        ({"speed": 1.0}, "unknown parameter 'speed'"),
    ],
)
def test_bad_values_are_named(overrides, expected):
    with pytest.raises(ConfigError) as error:
        resolve(SPECS, overrides, "file.yaml: node")
    assert str(error.value).startswith("file.yaml: node: ")
    assert expected in str(error.value)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("node: {ros__parameters: {rate: [1, 2}", "not valid YAML"),
        ("- just\n- a list\n", "expected a mapping of node names"),
        ("other_node: {ros__parameters: {}}", "unknown node 'other_node'"),
        ("node: {rate: 5.0}", "node: expected exactly one key 'ros__parameters'"),
        ("node: {ros__parameters: [1]}", "node.ros__parameters: expected a mapping"),
        ("node: {ros__parameters: {rate: .inf}}", "parameter 'rate'"),
    ],
)
def test_bad_parameter_files_are_named(tmp_path, text, expected):
    path = tmp_path / "params.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as error:
        load_parameter_file(path, {"node": SPECS})
    assert str(path) in str(error.value) and expected in str(error.value)


def test_missing_parameter_file(tmp_path):
    with pytest.raises(ConfigError, match="cannot read parameter file"):
        load_parameter_file(tmp_path / "nope.yaml", {"node": SPECS})


def test_wildcard_block_applies_to_every_node(tmp_path):
    path = tmp_path / "params.yaml"
    path.write_text("/**: {ros__parameters: {use_sim_time: true, rate: 20.0}}\nnode: {ros__parameters: {flag: false}}\n")
    assert load_parameter_file(path, {"node": SPECS})["node"] == {"rate": 20.0, "mode": "a", "flag": False}


def serialise_round_trip(message, msgtype):
    return STORE.deserialize_cdr(STORE.serialize_cdr(message, msgtype), msgtype)


def test_odometry_round_trip_through_cdr():
    sample = OdometrySample(1_500_000_123, 1.5, -2.0, 0.7, 0.9, 0.05)
    msg = serialise_round_trip(m.odometry_to_msg(sample, TYPES), "nav_msgs/msg/Odometry")
    assert msg.header.frame_id == "odom" and msg.child_frame_id == "base_link"
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1, 500_000_123)
    back = m.odometry_from_msg(msg)
    assert back.stamp_ns == sample.stamp_ns
    assert (back.x, back.y, back.speed, back.yaw_rate) == (1.5, -2.0, 0.9, 0.05)
    assert back.yaw == pytest.approx(0.7)


def test_joint_state_round_trip():
    sample = JointSample(20_000_000, 0.3, -0.1, 2.0)
    msg = serialise_round_trip(m.joint_state_to_msg(sample, TYPES), "sensor_msgs/msg/JointState")
    assert list(msg.name) == ["front_steer", "rear_wheel"]
    assert m.joint_state_from_msg(msg) == sample


def test_reference_and_twist_round_trip():
    sample = ReferenceSample(40_000_000, 3.0, 4.0, -0.5, 0.8, 0.25)
    pose = serialise_round_trip(m.reference_to_msg(sample, TYPES), "geometry_msgs/msg/PoseStamped")
    twist = serialise_round_trip(m.reference_twist_to_msg(sample, TYPES), "geometry_msgs/msg/TwistStamped")
    back = m.reference_from_msgs(pose, twist)
    assert (back.stamp_ns, back.x, back.y, back.speed) == (sample.stamp_ns, 3.0, 4.0, 0.8)
    assert back.yaw == pytest.approx(-0.5) and back.curvature == pytest.approx(0.25)


def test_path_status_command_and_clock():
    path = serialise_round_trip(m.path_to_msg(0, [(0.0, 0.0, 0.0), (1.0, 2.0, 0.5)], TYPES), "nav_msgs/msg/Path")
    assert m.path_from_msg(path).tolist() == [[0.0, 0.0], [1.0, 2.0]]
    report = StatusReport(10, "warn", "waiting", {"mode": "waiting", "distance_error": 0.25, "rejected_total": 3})
    status = serialise_round_trip(m.status_to_msg(report, TYPES), "diagnostic_msgs/msg/DiagnosticArray")
    assert m.status_from_msg(status) == report
    drive = serialise_round_trip(m.float64_to_msg(0.75, TYPES), "std_msgs/msg/Float64")
    assert m.float64_from_msg(drive, "/tractor/cmd/drive") == 0.75
    clock = serialise_round_trip(m.clock_to_msg(3_000_000_007, TYPES), "rosgraph_msgs/msg/Clock")
    assert (clock.clock.sec, clock.clock.nanosec) == (3, 7)


def test_malformed_messages_raise_message_error_naming_the_topic():
    with pytest.raises(m.MessageError, match="/tractor/odom"):
        m.odometry_from_msg(TYPES["std_msgs/msg/Float64"](data=1.0))
    joint = TYPES["sensor_msgs/msg/JointState"](
        header=m.header_to_msg(0, "", TYPES), name=["other"], position=np.zeros(1), velocity=np.zeros(1), effort=np.zeros(0)
    )
    with pytest.raises(m.MessageError, match="front_steer"):
        m.joint_state_from_msg(joint)


def test_every_contract_type_is_in_the_jazzy_typestore():
    for topic in TOPICS:
        assert topic.msgtype in TYPES
