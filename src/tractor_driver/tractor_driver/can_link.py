"""Guidance frames over a CAN bus with python-can: socketcan on a tractor, python-can's
``udp_multicast`` bus between the SIL's ROS processes (an interface-local group: this machine
only), its in-process ``virtual`` bus in the runner and the tests.

:class:`SimulatedGuidanceLink` runs the bridge and the simulated steering ECU over two ends of
one virtual bus, stepped with the simulation: every frame really crosses python-can (its
``Message``, its bus), but in simulated time, so a run stays deterministic.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from typing import Any

from tractor_common.samples import JointSample
from tractor_driver.guidance import Frame, GuidanceBridge, GuidanceParams, SteeringEcu

_CHANNELS = itertools.count()


class CanEndpoint:
    """One node's connection to a CAN bus (a python-can ``Bus``)."""

    def __init__(self, bus: Any) -> None:
        self.bus = bus

    @classmethod
    def open(cls, interface: str, channel: str, port: int | None = None, **kwargs: Any) -> CanEndpoint:
        """A python-can bus; ``port``: the UDP port of a udp_multicast bus (ignored otherwise)."""
        import can

        if interface == "udp_multicast" and port is not None:
            kwargs["port"] = port
        return cls(can.Bus(interface=interface, channel=channel, **kwargs))

    def send(self, frame: Frame) -> None:
        import can

        identifier, data = frame
        self.bus.send(can.Message(arbitration_id=identifier, data=data, is_extended_id=True))

    def receive(self) -> Iterator[Frame]:
        """The frames waiting now (does not block); remote and error frames are skipped."""
        while True:
            message = self.bus.recv(0.0)
            if message is None:
                return
            if message.is_extended_id and not message.is_remote_frame and not message.is_error_frame:
                yield message.arbitration_id, bytes(message.data)

    def close(self) -> None:
        self.bus.shutdown()


def virtual_pair(channel: str | None = None) -> tuple[CanEndpoint, CanEndpoint]:
    """Two ends of a new in-process virtual CAN bus (each hears the other, not itself)."""
    name = channel or f"tractor_sil_guidance_{next(_CHANNELS)}"
    return CanEndpoint.open("virtual", name), CanEndpoint.open("virtual", name)


def bridge_send(bridge: GuidanceBridge, port: Any, now_ns: int) -> bool:
    """The bridge's Guidance System Command onto ``port`` when one is due; True if sent."""
    frame = bridge.tick(now_ns)
    if frame is None:
        return False
    port.send(frame)
    return True


def bridge_receive(bridge: GuidanceBridge, port: Any, now_ns: int) -> list[JointSample]:
    """The frames waiting on ``port`` into the bridge: the joint samples it makes of the
    ECU's machine info (the bridge's own frames, echoed by a multicast bus, are ignored)."""
    joints = []
    for identifier, data in port.receive():
        joint = bridge.on_frame(identifier, data, now_ns)
        if joint is not None:
            joints.append(joint)
    return joints


def ecu_exchange(ecu: SteeringEcu, port: Any, now_ns: int, measured_angle: float) -> tuple[float | None, bool]:
    """The steering ECU's side at ``now_ns``: the guidance commands waiting on ``port``, then
    its machine info when due. Returns the steering-angle target if a command reached it (None:
    no new command; a command not intended to steer disengages the ECU: the wheels hold the
    measured angle), and whether machine info was sent."""
    target = None
    for identifier, data in port.receive():
        if ecu.on_frame(identifier, data, now_ns):
            target = ecu.steering_target(now_ns)
            target = measured_angle if target is None else target
    info = ecu.tick(now_ns, measured_angle)
    if info is not None:
        port.send(info)
    return target, info is not None


class SimulatedGuidanceLink:
    """The guidance bridge and a simulated steering ECU on a virtual CAN bus."""

    def __init__(self, params: GuidanceParams) -> None:
        self.bridge = GuidanceBridge(params)
        self.ecu = SteeringEcu(params)
        self.bridge_end, self.ecu_end = virtual_pair()
        self.frames = 0

    def step(self, now_ns: int, measured_angle: float) -> tuple[list[JointSample], float | None]:
        """One simulation step at ``now_ns``: the bridge's command and the ECU's machine info
        when due, each delivered across the bus (:func:`bridge_send`, :func:`ecu_exchange`,
        :func:`bridge_receive`). Returns the joint samples the bridge makes of the machine
        info, and the ECU's steering-angle target if a command reached it (None: no new
        command)."""
        self.frames += bridge_send(self.bridge, self.bridge_end, now_ns)
        target, informed = ecu_exchange(self.ecu, self.ecu_end, now_ns, measured_angle)
        self.frames += informed
        return bridge_receive(self.bridge, self.bridge_end, now_ns), target

    def close(self) -> None:
        self.bridge_end.close()
        self.ecu_end.close()


class J1939Port:
    """The bridge's place on a live bus through can-j1939: it claims its address (SAE J1939-81
    address claim, NAME in the agricultural industry group) before it sends, and sends and
    receives guidance frames as that controller application. can-j1939 runs its own receive
    thread; received frames wait in a queue for :meth:`receive`."""

    def __init__(self, interface: str, channel: str, address: int, identity_number: int = 0x1C5,
                 port: int | None = None) -> None:
        import queue

        import j1939

        self._j1939 = j1939
        self._frames: queue.Queue[Frame] = queue.Queue()
        name = j1939.Name(arbitrary_address_capable=0, industry_group=j1939.Name.IndustryGroup.AgriculturalAndForestry,
                          vehicle_system_instance=0, vehicle_system=0, function=0, function_instance=0, ecu_instance=0,
                          manufacturer_code=0x7FF, identity_number=identity_number)
        self.ecu = j1939.ElectronicControlUnit()
        self.ecu.connect(interface=interface, channel=channel, **({"port": port} if interface == "udp_multicast" else {}))
        self.ca = j1939.ControllerApplication(name, address)
        self.ecu.add_ca(controller_application=self.ca)
        self.ca.subscribe(self._on_message)
        self.ca.start()

    @property
    def claimed(self) -> bool:
        """Whether the address claim has succeeded (can-j1939 waits 250 ms for a veto)."""
        return self.ca.state == self._j1939.ControllerApplication.State.NORMAL

    def _on_message(self, priority: int, pgn: int, source: int, timestamp: float, data: Any) -> None:
        from tractor_driver.isobus import can_id

        if (pgn >> 8) & 0xFF < 0xF0:
            pgn &= 0x3FF00  # PDU1: the destination is not part of the group number
        self._frames.put((can_id(pgn, source, 0xFF, priority), bytes(data)))

    def send(self, frame: Frame) -> bool:
        """Send as the claimed address; False (nothing sent) until the claim has succeeded."""
        if not self.claimed:
            return False
        identifier, data = frame
        pdu_format, pdu_specific = identifier >> 16 & 0xFF, identifier >> 8 & 0xFF
        self.ca.send_pgn(identifier >> 24 & 0x1, pdu_format, pdu_specific, identifier >> 26 & 0x7, list(data))
        return True

    def receive(self) -> Iterator[Frame]:
        import queue

        while True:
            try:
                yield self._frames.get_nowait()
            except queue.Empty:
                return

    def close(self) -> None:
        self.ca.stop()
        self.ecu.disconnect()
