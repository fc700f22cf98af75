"""Both ends of the ISOBUS guidance link, without ROS and without a clock of their own (time
is passed in as integer nanoseconds):

* :class:`GuidanceBridge` -- the guidance system: the controller's steering-rate commands,
  integrated into the angle they ask for, become a curvature command (PGN 44288) every 100 ms; the steering ECU's estimated curvature
  (PGN 44032) becomes the steering angle of ``/tractor/joint_states``.
* :class:`SteeringEcu` -- a simulated steering ECU for the SIL and the tests: it steers towards
  the commanded curvature while the command is fresh and intended, disengages 150 ms after the
  last one, and reports its estimated curvature every 100 ms.

The curvature of a steering angle is eq. 1's kappa = tan(phi) / L (positive left, REP-103);
:mod:`tractor_driver.isobus` turns it into ISOBUS's km^-1, positive right.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from tractor_common.driver_commands import steering_angle_target
from tractor_common.samples import JointSample
from tractor_driver import isobus

BRIDGE_ADDRESS = 0x80  # the guidance system's preferred address (self-configurable range)
ECU_ADDRESS = 0x13  # SAE J1939 preferred address 19: steering controller

Frame = tuple[int, bytes]  # (29-bit CAN identifier, 8 data bytes)
HOLD_CENTRE = isobus.PERIOD_NS / 2e9  # [s] the middle of the 100 ms an ECU holds a command


@dataclass(frozen=True)
class GuidanceParams:
    """The tractor as both ends know it."""

    wheelbase: float = 2.0  # L [m]
    max_steer_angle: float = math.radians(35.0)  # [rad]
    command_timeout: float = 0.5  # the controller's commands older than this: not intended to steer [s]
    bridge_address: int = BRIDGE_ADDRESS
    ecu_address: int = ECU_ADDRESS


def curvature_of(angle: float, wheelbase: float) -> float:
    """kappa = tan(phi) / L [1/m] (eq. 1)."""
    return math.tan(angle) / wheelbase


def angle_of(curvature: float, wheelbase: float) -> float:
    """phi = atan(L kappa) [rad]."""
    return math.atan(wheelbase * curvature)


class GuidanceBridge:
    """The guidance system's side: the controller's commands in, guidance frames out."""

    def __init__(self, params: GuidanceParams) -> None:
        self.params = params
        self.steer_rate = 0.0  # the controller's latest steering rate [rad/s]
        self.steer_received_ns: int | None = None
        self.estimate: isobus.MachineInfo | None = None
        self.estimate_received_ns: int | None = None
        self.next_command_ns: int | None = None
        self.rejected = 0
        self._last_joint: JointSample | None = None
        self._timeout_ns = round(params.command_timeout * 1e9)
        # The steering angle the controller has asked for: its rate commands integrated, from
        # the ECU's estimate at engagement on (None: not steering) [rad], and up to when [ns].
        self.commanded_angle: float | None = None
        self.integrated_ns: int | None = None

    def _integrate(self, now_ns: int) -> None:
        """Advance the commanded angle by the latest rate up to ``now_ns`` (phi_c' = v2)."""
        if self.commanded_angle is not None and self.integrated_ns is not None and now_ns > self.integrated_ns:
            limit = self.params.max_steer_angle
            moved = self.commanded_angle + self.steer_rate * (now_ns - self.integrated_ns) / 1e9
            self.commanded_angle = min(max(moved, -limit), limit)
        self.integrated_ns = now_ns

    def on_steer(self, rate: float, now_ns: int) -> bool:
        """The controller's ``/tractor/cmd/steer`` [rad/s]."""
        if not math.isfinite(rate):
            self.rejected += 1
            return False
        self._integrate(now_ns)
        self.steer_rate, self.steer_received_ns = rate, now_ns
        return True

    def measured_angle(self, now_ns: int) -> float | None:
        """The steering angle of the ECU's latest fresh estimate [rad]; None if stale."""
        if self.estimate is None or self.estimate_received_ns is None or now_ns - self.estimate_received_ns > isobus.STALE_NS:
            return None
        return angle_of(self.estimate.estimated_curvature, self.params.wheelbase)

    def command(self, now_ns: int) -> isobus.GuidanceCommand:
        """The curvature command now; not intended to steer while the controller's commands or
        the ECU's estimate are stale.

        The ECU holds each command for a period T = 100 ms, so the bridge sends the angle the
        controller's rate commands ask for at the middle of that hold: the commanded angle
        (every rate integrated as the Float64 plant would, not only the last one each period)
        plus the latest rate times T / 2. The wheels then follow the rate commands with no
        extra delay on average (sending the angle of now would add T / 2 of dead time), and
        the controller needs no other delay than the tractor's own."""
        angle = self.measured_angle(now_ns)
        fresh = self.steer_received_ns is not None and now_ns - self.steer_received_ns <= self._timeout_ns
        if angle is None or not fresh:
            self.commanded_angle = None  # engaging again starts from the wheels' estimate
            return isobus.GuidanceCommand(0.0 if angle is None else curvature_of(angle, self.params.wheelbase), False)
        if self.commanded_angle is None:
            self.commanded_angle, self.integrated_ns = angle, now_ns
        self._integrate(now_ns)
        target = steering_angle_target(self.steer_rate, self.commanded_angle, HOLD_CENTRE, self.params.max_steer_angle)
        return isobus.GuidanceCommand(curvature_of(target, self.params.wheelbase), True)

    def tick(self, now_ns: int) -> Frame | None:
        """The Guidance System Command frame, when one is due (every 100 ms)."""
        if self.next_command_ns is not None and now_ns < self.next_command_ns:
            return None
        self.next_command_ns = now_ns + isobus.PERIOD_NS if self.next_command_ns is None else self.next_command_ns + isobus.PERIOD_NS
        identifier = isobus.can_id(isobus.GUIDANCE_SYSTEM_COMMAND_PGN, self.params.bridge_address, self.params.ecu_address)
        return identifier, isobus.encode_command(self.command(now_ns))

    def on_frame(self, identifier: int, data: bytes, now_ns: int) -> JointSample | None:
        """A frame from the bus: the ECU's machine info gives the steering joint (angle from
        the estimated curvature, rate from the last two); anything else is ignored."""
        pgn, source, _, _ = isobus.parse_can_id(identifier)
        if pgn != isobus.GUIDANCE_MACHINE_INFO_PGN or source != self.params.ecu_address:
            return None
        try:
            info = isobus.decode_machine_info(data)
        except isobus.IsobusError:
            self.rejected += 1
            return None
        if math.isnan(info.estimated_curvature):
            self.rejected += 1
            return None
        self.estimate, self.estimate_received_ns = info, now_ns
        angle = angle_of(info.estimated_curvature, self.params.wheelbase)
        previous = self._last_joint
        rate = 0.0
        if previous is not None and now_ns > previous.stamp_ns:
            rate = (angle - previous.steer_angle) / ((now_ns - previous.stamp_ns) / 1e9)
        # The guidance messages carry no wheel speed: the joint's velocity is 0 (unknown).
        self._last_joint = JointSample(now_ns, angle, rate, 0.0)
        return self._last_joint


class SteeringEcu:
    """A simulated steering ECU: guidance commands in, a steering-angle target and machine
    info out."""

    def __init__(self, params: GuidanceParams) -> None:
        self.params = params
        self.command: isobus.GuidanceCommand | None = None
        self.command_received_ns: int | None = None
        self.next_info_ns: int | None = None
        self.rejected = 0

    def on_frame(self, identifier: int, data: bytes, now_ns: int) -> bool:
        """A frame from the bus; True if it was a guidance command for this ECU."""
        pgn, source, destination, _ = isobus.parse_can_id(identifier)
        if pgn != isobus.GUIDANCE_SYSTEM_COMMAND_PGN or destination not in (self.params.ecu_address, 0xFF):
            return False
        try:
            self.command = isobus.decode_command(data)
        except isobus.IsobusError:
            self.rejected += 1
            return False
        self.command_received_ns = now_ns
        return True

    def engaged(self, now_ns: int) -> bool:
        """Steering automatically: a command intended to steer, at most 150 ms old."""
        return (self.command is not None and self.command.intended_to_steer and self.command_received_ns is not None
                and now_ns - self.command_received_ns <= isobus.STALE_NS)

    def steering_target(self, now_ns: int) -> float | None:
        """The steering angle the ECU steers to [rad]; None when disengaged (it holds)."""
        if not self.engaged(now_ns):
            return None
        assert self.command is not None
        angle = angle_of(self.command.curvature, self.params.wheelbase)
        return min(max(angle, -self.params.max_steer_angle), self.params.max_steer_angle)

    def tick(self, now_ns: int, measured_angle: float) -> Frame | None:
        """The Guidance Machine Info frame, when one is due (every 100 ms)."""
        if self.next_info_ns is not None and now_ns < self.next_info_ns:
            return None
        self.next_info_ns = now_ns + isobus.PERIOD_NS if self.next_info_ns is None else self.next_info_ns + isobus.PERIOD_NS
        info = isobus.MachineInfo(curvature_of(measured_angle, self.params.wheelbase), isobus.Readiness.READY)
        return isobus.can_id(isobus.GUIDANCE_MACHINE_INFO_PGN, self.params.ecu_address), isobus.encode_machine_info(info)
