"""The command interfaces a tractor driver speaks, as conversions of the controller's command.

The controller computes a rear-wheel speed v1 [m/s] and a front-wheel steering *rate*
v2 [rad/s] (``DriveCommand``, on two ``std_msgs/Float64`` topics). Drivers take other forms:

* ``ackermann`` -- ``ackermann_msgs/AckermannDriveStamped``: a steering-angle target, the
  steering-angle velocity to reach it with, and a speed. The target is the rate command
  integrated over one command period from the *measured* angle (phi* = phi + v2 T), so a
  driver that moves its wheels towards phi* at |v2| does what the rate command asked.
* ``twist`` -- ``geometry_msgs/TwistStamped`` for ros2_controllers' steering controllers
  (bicycle, tricycle, Ackermann: ``~/reference``): speed v and yaw rate omega = v tan(phi*) / L.
  Those controllers recover phi* = atan(omega L / v) and take 0 where that is not a number, so a
  twist cannot carry a steering angle at standstill: at v = 0 the wheels go straight.

The plant side (the dynamics node driven by a driver's message) follows the angle target with
:func:`steering_rate_towards`: at the commanded angle velocity (Ackermann; 0 means as fast as
the steering can), or at the steering's own rate limit (twist: a position command).
Everything here is pure; REP-103 signs (a positive angle steers left).
"""

from __future__ import annotations

import math
from typing import NamedTuple

from tractor_common.params import ParamSpec
from tractor_common.samples import DriveCommand

COMMAND_INTERFACES = ("float64", "ackermann", "twist", "isobus")

# The topic key each interface's commands travel on (tractor_common.topics). ``isobus``: the
# Float64 commands reach tractor_driver's guidance bridge, which sends curvature over CAN.
INTERFACE_TOPICS = {"float64": ("cmd_drive", "cmd_steer"), "ackermann": ("cmd_ackermann",), "twist": ("cmd_twist",),
                    "isobus": ()}
# [s] What an interface's own link adds to the steering's delay, whatever the tractor: ISO
# 11783-7 holds each curvature command for its 100 ms period (the bridge sends the angle of the
# hold's middle, so half a period on average) and reports the wheels' angle once a period. A
# controller that models the steering's delay (the improved mode's Smith predictor) adds it to
# the tractor's own, so over ISOBUS it is never told "no delay" (its steering loop oscillates).
INTERFACE_DELAY = {"float64": 0.0, "ackermann": 0.0, "twist": 0.0, "isobus": 0.05}


# The ISOBUS as python-can opens it. On a tractor: socketcan on can0. Between the SIL's
# processes (the guidance bridge node, the dynamics node's simulated steering ECU): python-can's
# udp_multicast interface on an interface-local IPv6 group (scope ff01::/16, which the kernel
# delivers to this machine's own sockets and never puts on a network), on a port of the graph's
# own. ``virtual``: python-can's in-process bus (one process only: the runner, tests).
CAN_INTERFACES = ("socketcan", "virtual", "udp_multicast")
SIL_CAN_GROUP = "ff01::4953:4f42:5553"  # interface-local multicast group of the SIL's ISOBUS
SIL_CAN_PORT = 43113  # python-can's udp_multicast default port


def can_bus_parameters(interface: str, channel: str) -> tuple[ParamSpec, ...]:
    """The ``can_interface``, ``can_channel`` and ``can_port`` rows of a node on the ISOBUS."""
    return (
        ParamSpec("can_interface", interface, "python-can interface of the ISOBUS: socketcan on a tractor, udp_multicast "
                  "between the SIL's processes, virtual within one process", choices=CAN_INTERFACES),
        ParamSpec("can_channel", channel, "python-can channel of the ISOBUS: the socketcan device (can0) or the "
                  "udp_multicast group (the SIL's is interface-local)"),
        ParamSpec("can_port", SIL_CAN_PORT, "udp_multicast only: the UDP port of the bus (a graph's own: two graphs on "
                  "one machine must not share it)", "", 1024, 65535),
    )


def twist_creep_parameter() -> ParamSpec:
    """The controller's ``twist_creep_speed`` row (:func:`twist_command`)."""
    return ParamSpec(
        "twist_creep_speed", 0.05,
        "twist: speed sent instead of a lower one while the wheels must still turn (a twist cannot steer at "
        "standstill; 0: send the speed as it is, and the wheels go straight at v = 0)", "m/s", 0.0, 1.0)


ANGLE_TARGET_BASES = ("measured", "commanded")


def angle_target_parameter() -> ParamSpec:
    """The controller's ``angle_target_from`` row (:func:`ackermann_command`, :func:`twist_command`)."""
    return ParamSpec(
        "angle_target_from", "measured",
        "ackermann, twist: what the steering-angle target starts from: measured (phi + v2 T, from the latest "
        "measured angle: a driver that moves its wheels there at |v2|) or commanded (phi_c + v2 T / 2, from the "
        "angle the rates sent so far ask for, at the middle of the period the target is held: a steering ECU with "
        "its own angle servo, which lags its targets; as the ISOBUS bridge does)", choices=ANGLE_TARGET_BASES)


def command_interface_parameter(node: str) -> ParamSpec:
    """The ``command_interface`` row of the controller and the dynamics node."""
    what = {
        "controller": "Commands published besides the two Float64 topics",
        "dynamics": "Commands the simulated tractor obeys",
    }[node]
    return ParamSpec(
        "command_interface", "float64",
        f"{what}: float64 (/tractor/cmd/drive and /tractor/cmd/steer), ackermann "
        "(/tractor/cmd/ackermann, AckermannDriveStamped), twist (/tractor/cmd/twist, TwistStamped) or isobus "
        "(the Float64 commands through the guidance bridge: ISO 11783-7 curvature over CAN); the same for both nodes",
        choices=COMMAND_INTERFACES,
    )


class AckermannCommand(NamedTuple):
    """What ``ackermann_msgs/AckermannDriveStamped`` carries (its ``drive`` field)."""

    stamp_ns: int
    speed: float  # rear-wheel speed v1 [m/s]
    steering_angle: float  # target phi* [rad], positive left
    steering_angle_velocity: float  # |rate| to move at towards phi* [rad/s]; 0: as fast as possible


class TwistCommand(NamedTuple):
    """What ``geometry_msgs/TwistStamped`` carries for a steering controller."""

    stamp_ns: int
    speed: float  # linear.x [m/s]
    yaw_rate: float  # angular.z [rad/s]


def steering_angle_target(steer_rate: float, measured_angle: float, period: float, max_angle: float) -> float:
    """phi* = phi + v2 T, within the steering-angle limit [rad]."""
    return min(max(measured_angle + steer_rate * period, -max_angle), max_angle)


def ackermann_command(stamp_ns: int, command: DriveCommand, measured_angle: float, period: float,
                      max_angle: float) -> AckermannCommand:
    """The controller's command as an Ackermann drive command (``period``: until the next one [s])."""
    target = steering_angle_target(command.steer, measured_angle, period, max_angle)
    return AckermannCommand(stamp_ns, float(command.drive), target, abs(float(command.steer)))


# A steering-angle gap below this needs no creeping (the wheels are where they should be) [rad].
CREEP_ANGLE = 0.005


def twist_command(stamp_ns: int, command: DriveCommand, measured_angle: float, period: float,
                  max_angle: float, wheelbase: float, creep_speed: float = 0.0,
                  base_angle: float | None = None) -> TwistCommand:
    """The controller's command as a twist: omega = v tan(phi*) / L (eq. 1's yaw rate), phi*
    integrated over ``period`` from ``base_angle`` (None: from the measured angle; whether the
    wheels must still turn is the rate's move from the measured angle either way).

    A twist cannot steer at standstill (v = 0 makes omega = 0 and the driver straightens the
    wheels), so while the wheels must still turn by more than :data:`CREEP_ANGLE` and the
    commanded speed is below ``creep_speed`` [m/s], ``creep_speed`` is sent instead (forwards,
    or backwards for a reverse command): the tractor creeps while it steers."""
    target = steering_angle_target(command.steer, measured_angle, period, max_angle)
    turning = abs(target - measured_angle) > CREEP_ANGLE
    if base_angle is not None:
        target = steering_angle_target(command.steer, base_angle, period, max_angle)
    speed = float(command.drive)
    if abs(speed) < creep_speed and turning:
        speed = -creep_speed if speed < 0.0 else creep_speed  # a zero of either sign: forwards
    return TwistCommand(stamp_ns, speed, speed * math.tan(target) / wheelbase)


def steering_angle_of_twist(speed: float, yaw_rate: float, wheelbase: float) -> float:
    """phi* = atan(omega L / v) as ros2_controllers computes it: 0 where it is not a number
    (v = omega = 0); +-pi/2 for a yaw rate at standstill (then clipped by the steering)."""
    with_nan = yaw_rate * wheelbase / speed if speed != 0.0 else (math.copysign(math.inf, yaw_rate) if yaw_rate else math.nan)
    angle = math.atan(with_nan)
    return angle if math.isfinite(angle) else 0.0


def steering_rate_towards(target: float, angle: float, velocity: float, dt: float) -> float:
    """The steering rate [rad/s] that moves ``angle`` towards ``target`` at ``velocity`` and
    stops on it within one step ``dt``."""
    return min(max((target - angle) / dt, -velocity), velocity)
