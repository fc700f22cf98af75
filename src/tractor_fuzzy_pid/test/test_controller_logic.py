"""Tests of the controller's node logic: eqs. 22-23, watchdogs and rejected inputs."""

import math

import pytest

from tractor_common.params import defaults
from tractor_common.samples import OdometrySample, ReferenceSample
from tractor_fuzzy_pid.controller_logic import PARAMETERS, ControllerConfig, ControllerLogic
from tractor_fuzzy_pid.tracking import Reference, VehicleState, tracking_errors

MS = 1_000_000


def make_logic(**overrides):
    values = defaults(PARAMETERS)
    values.update(overrides)
    return ControllerLogic(ControllerConfig.from_parameters(values))


def odom(t_ms, x=0.0, y=0.0, yaw=math.pi / 2):
    return OdometrySample(t_ms * MS, x, y, yaw, 0.0, 0.0)


def ref(t_ms, x=0.0, y=1.0, yaw=math.pi / 2):
    return ReferenceSample(t_ms * MS, x, y, yaw, 1.0, 0.0)


def test_eq_22_and_23():
    errors = tracking_errors(VehicleState(1.0, 1.0, math.pi), Reference(4.0, 5.0, 0.0))
    assert errors.distance == pytest.approx(5.0)  # eq. 22
    assert errors.heading == pytest.approx(math.atan2(4.0, 3.0) - math.pi)  # eq. 23, wrapped
    assert -math.pi < errors.heading <= math.pi
    assert errors.along_track == pytest.approx(3.0)
    assert errors.cross_track == pytest.approx(-4.0)  # the tractor is right of the reference line


def test_waits_for_both_inputs_with_a_zero_command():
    logic = make_logic()
    assert logic.tick(0).drive == 0.0
    assert logic.status(0).message == "waiting for odometry and reference"
    logic.on_odometry(odom(0), 0)
    logic.tick(20 * MS)
    assert logic.status(20 * MS).message == "waiting for reference"


def test_tracks_when_fresh_and_stops_on_stale_odometry_then_resumes():
    logic = make_logic(odom_timeout=0.2)
    logic.on_odometry(odom(0), 0)
    logic.on_reference(ref(0), 0)
    command = logic.tick(0)
    assert command.drive > 0.0  # the reference is 1 m ahead
    assert logic.mode == "tracking"
    for t in range(20, 400, 20):  # references keep coming, odometry does not
        logic.on_reference(ref(t), t * MS)
        command = logic.tick(t * MS)
    assert (command.drive, command.steer) == (0.0, 0.0)
    assert logic.mode == "stale_odometry"
    status = logic.status(380 * MS)
    assert status.level == "error" and "odometry is" in status.message and status.values["stale_events"] == 1
    logic.on_odometry(odom(400), 400 * MS)
    logic.on_reference(ref(400), 400 * MS)
    assert logic.tick(400 * MS).drive > 0.0
    assert logic.mode == "tracking"


def test_stale_reference_stops_the_tractor():
    logic = make_logic(reference_timeout=0.5)
    logic.on_reference(ref(0), 0)
    for t in range(0, 700, 20):
        logic.on_odometry(odom(t), t * MS)
        command = logic.tick(t * MS)
    assert (command.drive, command.steer) == (0.0, 0.0)
    assert logic.mode == "stale_reference"


def test_rejects_non_finite_backwards_and_jumping_inputs():
    logic = make_logic()
    assert logic.on_odometry(odom(100), 100 * MS)
    assert not logic.on_odometry(OdometrySample(120 * MS, math.nan, 0.0, 0.0, 0.0, 0.0), 120 * MS)
    assert not logic.on_odometry(odom(50), 130 * MS)  # stamp goes backwards
    assert logic.on_reference(ref(100), 100 * MS)
    assert not logic.on_reference(ref(120, x=100.0), 120 * MS)  # 100 m in 20 ms
    assert not logic.on_reference(ReferenceSample(140 * MS, 0.0, math.inf, 0.0), 140 * MS)
    counts = logic.status(150 * MS).values
    assert (counts["rejected_non_finite"], counts["rejected_stamp_backwards"], counts["rejected_reference_jump"]) == (2, 1, 1)
    assert counts["rejected_total"] == 4
    # The last good inputs are kept.
    assert logic.odometry.stamp_ns == 100 * MS and logic.reference.stamp_ns == 100 * MS


def test_outputs_are_saturated():
    logic = make_logic()
    logic.on_odometry(odom(0), 0)
    logic.on_reference(ref(0, x=0.4, y=50.0), 0)  # far ahead: the drive loop saturates
    command = logic.tick(0)
    assert command.drive == pytest.approx(defaults(PARAMETERS)["distance_output_limit"])
    assert abs(command.steer) <= defaults(PARAMETERS)["heading_output_limit"]


def test_a_reference_pose_keeps_the_last_twist_until_its_own_arrives():
    logic = make_logic()
    logic.on_reference(ReferenceSample(0, 0.0, 0.0, 0.0, 1.0, 0.1), 0)
    logic.on_reference_pose(ReferenceSample(20 * MS, 0.02, 0.0, 0.0), 20 * MS)
    assert (logic.reference.speed, logic.reference.curvature) == (1.0, 0.1)
    logic.on_reference_twist(0.9, 0.9 * 0.2, 20 * MS, 20 * MS)
    assert logic.reference.speed == 0.9 and logic.reference.curvature == pytest.approx(0.2)
    logic.on_reference_twist(5.0, 0.0, 0, 20 * MS)  # a twist for another stamp is ignored
    assert logic.reference.speed == 0.9


def test_malformed_messages_are_counted_and_never_raise():
    from rosbags.typesys import Stores, get_typestore

    from tractor_fuzzy_pid.controller_io import SUBSCRIPTIONS

    wrong = get_typestore(Stores.ROS2_JAZZY).types["std_msgs/msg/Float64"](data=1.0)
    logic = make_logic()
    for handler in SUBSCRIPTIONS.values():
        handler(logic, wrong, 0)  # a Float64 where an Odometry, a Path, ... is expected
        handler(logic, None, 0)
    assert logic.rejected.malformed == 2 * len(SUBSCRIPTIONS)
    assert logic.tick(0).drive == 0.0  # still running, still waiting for real inputs
