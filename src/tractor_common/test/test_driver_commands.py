"""The driver command interfaces: Ackermann and Twist forms of the controller's command, and
their inverse on the driver side (units and REP-103 signs both ways)."""

import math

import pytest

from tractor_common.driver_commands import (
    CREEP_ANGLE,
    ackermann_command,
    steering_angle_of_twist,
    steering_angle_target,
    twist_command,
)
from tractor_common.samples import DriveCommand

L, MAX_ANGLE, PERIOD = 2.0, math.radians(35.0), 0.02


def test_the_angle_target_is_the_rate_integrated_over_one_period_from_the_measured_angle():
    assert steering_angle_target(0.5, 0.1, PERIOD, MAX_ANGLE) == pytest.approx(0.11)
    assert steering_angle_target(-0.5, -0.1, PERIOD, MAX_ANGLE) == pytest.approx(-0.11)
    assert steering_angle_target(1.0, 0.6, PERIOD, MAX_ANGLE) == MAX_ANGLE  # within the limit
    command = ackermann_command(7, DriveCommand(1.5, -0.4), 0.2, PERIOD, MAX_ANGLE)
    assert (command.stamp_ns, command.speed) == (7, 1.5)
    assert command.steering_angle == pytest.approx(0.2 - 0.4 * PERIOD)
    assert command.steering_angle_velocity == pytest.approx(0.4)  # a magnitude, the target gives the sign


@pytest.mark.parametrize("speed", [1.0, -1.0, 0.3])
@pytest.mark.parametrize("angle", [0.3, -0.3, 0.0])
def test_a_twist_carries_the_angle_that_ros2_controllers_recovers_forwards_and_in_reverse(speed, angle):
    twist = twist_command(0, DriveCommand(speed, 0.0), angle, PERIOD, MAX_ANGLE, L)
    # Left steering (positive angle) turns left (positive yaw rate) forwards, right in reverse.
    assert twist.yaw_rate == pytest.approx(speed * math.tan(angle) / L)
    assert math.copysign(1.0, twist.yaw_rate) == math.copysign(1.0, speed * angle) or angle == 0.0
    assert steering_angle_of_twist(twist.speed, twist.yaw_rate, L) == pytest.approx(angle)


def test_at_standstill_a_twist_straightens_the_wheels_or_steers_to_the_limit():
    assert steering_angle_of_twist(0.0, 0.0, L) == 0.0  # atan(0/0) is not a number: 0
    assert steering_angle_of_twist(0.0, 0.1, L) == pytest.approx(math.pi / 2)
    assert steering_angle_of_twist(0.0, -0.1, L) == pytest.approx(-math.pi / 2)


def test_the_twist_creeps_while_the_wheels_must_still_turn_and_not_otherwise():
    turning = twist_command(0, DriveCommand(0.0, 1.0), 0.0, PERIOD, MAX_ANGLE, L, creep_speed=0.05)
    assert turning.speed == 0.05 and steering_angle_of_twist(turning.speed, turning.yaw_rate, L) == pytest.approx(PERIOD)
    backwards = twist_command(0, DriveCommand(-0.01, 1.0), 0.0, PERIOD, MAX_ANGLE, L, creep_speed=0.05)
    assert backwards.speed == -0.05
    assert twist_command(0, DriveCommand(-0.0, 1.0), 0.0, PERIOD, MAX_ANGLE, L, creep_speed=0.05).speed == 0.05
    still = twist_command(0, DriveCommand(0.0, CREEP_ANGLE / PERIOD / 2), 0.0, PERIOD, MAX_ANGLE, L, creep_speed=0.05)
    assert still.speed == 0.0 and still.yaw_rate == 0.0
    fast = twist_command(0, DriveCommand(1.0, 1.0), 0.0, PERIOD, MAX_ANGLE, L, creep_speed=0.05)
    assert fast.speed == 1.0
    off = twist_command(0, DriveCommand(0.0, 1.0), 0.0, PERIOD, MAX_ANGLE, L, creep_speed=0.0)
    assert off.speed == 0.0 and steering_angle_of_twist(off.speed, off.yaw_rate, L) == 0.0
