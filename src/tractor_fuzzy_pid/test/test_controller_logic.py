"""Tests of the controller's node logic: eqs. 22-23, watchdogs and rejected inputs."""

import math

import pytest

from tractor_common.params import defaults
from tractor_common.samples import JointSample, OdometrySample, ReferenceSample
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


def test_each_accepted_odometry_is_answered_by_one_command_computed_from_it():
    logic = make_logic()
    logic.on_reference(ref(0), 0)
    answers = [logic.answer_odometry(odom(t), t * MS) for t in range(0, 200, 20)]
    assert all(a is not None and a.source == "odometry" for a in answers)
    assert [a.odom_stamp_ns for a in answers] == [t * MS for t in range(0, 200, 20)]
    assert all(a.reference_stamp_ns == 0 and a.joints_stamp_ns == -1 for a in answers)
    assert answers[-1].command.drive > 0.0
    # A rejected message gets no command.
    assert logic.answer_odometry(OdometrySample(300 * MS, math.nan, 0.0, 0.0, 0.0, 0.0), 300 * MS) is None
    assert logic.answer_odometry(odom(100), 300 * MS) is None  # stamp backwards


def test_the_step_is_the_odometry_interval_not_the_arrival_interval():
    """Two controllers fed the same stamps at different arrival times command the same."""
    a, b = make_logic(), make_logic()
    for logic in (a, b):
        logic.on_reference(ref(0, y=3.0), 0)
    for k, t in enumerate(range(0, 400, 20)):
        first = a.answer_odometry(odom(t, y=0.001 * t), t * MS)
        second = b.answer_odometry(odom(t, y=0.001 * t), t * MS + (7 * MS if k % 2 else 0))  # jittered arrival
        assert first.command == second.command


def test_the_watchdog_sends_zero_only_while_odometry_is_stale_and_never_twice_in_a_period():
    logic = make_logic(odom_timeout=0.2, control_rate=50.0)
    assert logic.watchdog(0).source == "watchdog"  # nothing yet: zero commands keep the topic alive
    logic.on_reference(ref(0), 0)
    for t in range(0, 200, 20):
        logic.answer_odometry(odom(t), t * MS)
        assert logic.watchdog(t * MS + MS) is None  # fresh odometry: the commands answer it
    sent = [logic.watchdog(t * MS) for t in range(200, 600, 10)]  # a 100 Hz timer, odometry gone
    zeros = [s for s in sent if s is not None]
    assert zeros and all((z.command.drive, z.command.steer) == (0.0, 0.0) for z in zeros)
    assert zeros[0].receive_ns > 380 * MS  # stale only after odom_timeout past the last odometry
    assert len(zeros) <= len(range(380, 600, 20)) + 1  # at most one per control period
    assert logic.mode == "stale_odometry"
    # A hung driver republishing its last message: answered with zeros, and no watchdog extra.
    record = logic.answer_odometry(odom(180), 610 * MS)
    assert record is not None and (record.command.drive, record.command.steer) == (0.0, 0.0)
    assert logic.watchdog(615 * MS) is None


def test_stale_reference_is_judged_by_stamps():
    logic = make_logic(reference_timeout=0.5)
    logic.on_reference(ref(0), 0)
    assert logic.answer_odometry(odom(400), 0).command.drive > 0.0  # 0.4 s apart, however it arrives
    assert logic.answer_odometry(odom(600), 0).command == logic.answer_odometry(odom(620), 0).command
    assert logic.mode == "stale_reference"


def joints(t_ms, angle=0.0):
    return JointSample(t_ms * MS, angle, 0.0, 0.0)


@pytest.mark.parametrize("controller", ["improved", "pure_pursuit", "stanley"])
def test_missing_joint_states_stop_a_controller_that_steers_by_the_angle(controller):
    logic = make_logic(controller=controller, joints_timeout=0.2)
    logic.on_planned_path([(0.0, 0.0), (0.0, 50.0)])
    for t in range(0, 500, 20):  # odometry and reference, never a joint state
        logic.on_odometry(odom(t), t * MS)
        logic.on_reference(ref(t), t * MS)
        command = logic.tick(t * MS)
    assert (command.drive, command.steer) == (0.0, 0.0)
    status = logic.status(480 * MS)
    assert logic.mode == "stale_joints" and status.level == "error"
    assert "joint states" in status.message and "front_steer" in status.message
    assert status.values["stale_joints_events"] == 1 and status.values["stale_events"] == 1
    # They arrive: tracking resumes; they stop (by stamp, against the odometry's): stopped again.
    logic.on_joints(joints(500), 500 * MS)
    logic.on_odometry(odom(500), 500 * MS)
    logic.on_reference(ref(500), 500 * MS)
    assert logic.tick(500 * MS).drive != 0.0 and logic.mode == "tracking"
    for t in range(520, 800, 20):
        logic.on_odometry(odom(t), t * MS)
        logic.on_reference(ref(t), t * MS)
        logic.tick(t * MS)
    assert logic.mode == "stale_joints" and logic.status(780 * MS).values["stale_joints_events"] == 2


def test_the_paper_controller_needs_no_joint_states():
    logic = make_logic(controller="paper")
    for t in range(0, 500, 20):
        logic.on_odometry(odom(t), t * MS)
        logic.on_reference(ref(t), t * MS)
        command = logic.tick(t * MS)
    assert logic.mode == "tracking" and command.drive > 0.0


def test_joint_names_are_parameters():
    from tractor_common.messages import joint_state_to_msg
    from tractor_fuzzy_pid import controller_io
    from tractor_sil.record.bag import typestore

    types = typestore().types
    msg = joint_state_to_msg(JointSample(0, 0.1, 0.0, 2.0), types)
    msg.name = ["steering_cylinder", "wheel_rl"]  # a driver's own names
    handle = controller_io.SUBSCRIPTIONS["joint_states"]
    contract = make_logic(controller="improved")
    handle(contract, msg, 0)
    assert contract.joints is None and contract.rejected.malformed == 1
    named = make_logic(controller="improved", steering_joint="steering_cylinder", wheel_joint="wheel_rl")
    handle(named, msg, 0)
    assert named.joints is not None and named.joints.steer_angle == 0.1 and named.rejected.malformed == 0


def at_rest(t_ms, x=0.0, y=10.0):
    return ReferenceSample(t_ms * MS, x, y, math.pi / 2, 0.0, 0.0)


@pytest.mark.parametrize("controller", ["paper", "improved", "pure_pursuit", "stanley"])
def test_at_the_goal_the_steering_holds_and_the_tractor_stops_until_the_reference_moves(controller):
    logic = make_logic(controller=controller)
    logic.on_planned_path([(0.0, 0.0), (0.0, 10.0)])
    logic.on_joints(joints(0), 0)
    logic.on_odometry(odom(0, y=9.0), 0)
    logic.on_reference(ref(0, y=9.5), 0)
    logic.tick(0)  # the reference has moved: it is a trajectory's
    # The reference rests at the goal; the tractor is 3 cm beside it with a noisy pose: the
    # trackers would steer at every tick (their lateral gains grow as the speed falls).
    steer, drive = [], []
    for k, t in enumerate(range(20, 2000, 20)):
        noise = 0.02 * math.sin(1.7 * k)
        logic.on_joints(joints(t), t * MS)
        logic.on_odometry(odom(t, x=0.03 + noise, y=10.0 - 0.01 * noise, yaw=math.pi / 2 + noise), t * MS)
        logic.on_reference(at_rest(t), t * MS)
        command = logic.tick(t * MS)
        steer.append(command.steer)
        drive.append(command.drive)
    assert all(s == 0.0 for s in steer)  # held from the first tick near the goal
    assert drive[-1] == 0.0 and logic.mode == "at_goal"
    status = logic.status(2000 * MS)
    assert status.level == "ok" and "at the goal" in status.message
    # The reference moves on (a next pass): tracking resumes.
    logic.on_joints(joints(2000), 2000 * MS)
    logic.on_odometry(odom(2000, y=10.0), 2000 * MS)
    logic.on_reference(ReferenceSample(2000 * MS, 0.0, 10.5, math.pi / 2, 1.0, 0.0), 2000 * MS)
    assert logic.tick(2000 * MS).drive > 0.0 and logic.mode == "tracking"


def test_a_reference_at_rest_before_it_has_moved_is_no_goal():
    logic = make_logic(controller="improved")
    for t in range(0, 1000, 20):  # a start delay: the reference waits at the start
        logic.on_joints(joints(t), t * MS)
        logic.on_odometry(odom(t, x=0.05, y=9.9), t * MS)
        logic.on_reference(at_rest(t), t * MS)
        command = logic.tick(t * MS)
    assert logic.mode == "tracking" and command.steer != 0.0  # it steers towards the start as before


def test_the_status_heading_error_is_the_one_the_mode_uses():
    # The tractor 3 mm left of a reference 1 cm behind it, both heading north: eq. 23's bearing
    # to the reference points backwards (about 180 deg), the heading the loops use is 0.
    state = OdometrySample(0, -0.003, 0.01, math.pi / 2, 1.0, 0.0)
    reference = ReferenceSample(0, 0.0, 0.0, math.pi / 2, 1.0, 0.0)
    assert abs(tracking_errors(VehicleState(state.x, state.y, state.yaw), Reference(0.0, 0.0, math.pi / 2)).heading) > 2.0
    for controller in ("improved", "pure_pursuit", "stanley", "paper"):
        logic = make_logic(controller=controller)
        logic.on_planned_path([(0.0, -10.0), (0.0, 10.0)])
        logic.on_joints(joints(0), 0)
        logic.on_odometry(state, 0)
        logic.on_reference(reference, 0)
        logic.tick(0)
        heading = logic.status(0).values["heading_error"]
        assert abs(heading) < 1e-9, (controller, heading)


def test_the_smith_predictor_counts_the_rates_sent_before_an_old_steering_angle_was_measured():
    """A steering angle measured ``steer_age`` ago has not seen the rates sent within the delay
    before its measurement either: the in-flight window is the delay plus that age, so the
    same history and angle give a smaller correction when the angle is older."""
    from tractor_fuzzy_pid.tracking import ImprovedParams, ImprovedTracker, Reference, VehicleState

    def last_command(steer_age):
        tracker = ImprovedTracker(ImprovedParams(actuation_delay=0.1))
        dt, out = 0.02, None
        for k in range(30):  # 1 cm right of a straight path north (the angle stays 0): it steers left
            t = k * dt
            ref = Reference(0.0, 1.0 * t, math.pi / 2, 1.0, 0.0, t)
            state = VehicleState(0.01, 1.0 * t, math.pi / 2, 1.0, 0.0, t, steer_age=steer_age if k == 29 else 0.0)
            out = tracker.step(state, ref, dt)
        return out.steer

    fresh, old = last_command(0.0), last_command(0.1)
    assert fresh > 0.0  # left, towards the path
    assert old < fresh - 0.05  # five more 20 ms steps of left rates counted as on their way
