"""ISO 11783-7 guidance: the codec both ways on units and signs (REP-103 left positive, ISOBUS
right positive), the identifiers, and the bridge and the simulated steering ECU across
python-can's virtual bus, with their staleness rules."""

import math

import pytest
from tractor_driver.can_link import SimulatedGuidanceLink, virtual_pair
from tractor_driver.guidance import ECU_ADDRESS, GuidanceBridge, GuidanceParams, SteeringEcu, angle_of, curvature_of

from tractor_driver import isobus

L = 2.0
MS = 1_000_000


def test_zero_curvature_is_raw_32128_and_the_scale_is_a_quarter_per_kilometre():
    assert isobus.curvature_to_raw(0.0) == 32128 == 0x7D80
    # REP-103 +0.01 1/m is a left turn of 10 km^-1: ISOBUS says -10 km^-1 (positive is right).
    assert isobus.curvature_to_raw(0.01) == 32128 - 40
    assert isobus.curvature_to_raw(-0.01) == 32128 + 40
    assert isobus.raw_to_curvature(32128 - 40) == pytest.approx(0.01)
    assert isobus.raw_to_curvature(0) == pytest.approx(8.032)  # -8032 km^-1: hard left
    assert isobus.curvature_to_raw(100.0) == 0 and isobus.curvature_to_raw(-100.0) == isobus.MAX_RAW  # clamped
    assert math.isnan(isobus.raw_to_curvature(0xFFFF))


@pytest.mark.parametrize("curvature", [0.0, 0.2, -0.2, 0.123456, -0.0004, 0.00012])
def test_a_command_round_trips_within_half_a_step_with_its_sign(curvature):
    command = isobus.decode_command(isobus.encode_command(isobus.GuidanceCommand(curvature, True)))
    assert command.intended_to_steer is True
    assert abs(command.curvature - curvature) <= 0.125e-3 + 1e-12  # half of 0.25 km^-1
    if abs(curvature) > 0.125e-3:
        assert math.copysign(1.0, command.curvature) == math.copysign(1.0, curvature)
    data = isobus.encode_command(isobus.GuidanceCommand(curvature, False))
    assert data[2] == 0xFC and data[3:] == b"\xff" * 5 and isobus.decode_command(data).intended_to_steer is False


def test_machine_info_round_trips_and_says_when_the_curvature_is_not_available():
    info = isobus.decode_machine_info(isobus.encode_machine_info(isobus.MachineInfo(-0.05, isobus.Readiness.READY)))
    assert info.estimated_curvature == pytest.approx(-0.05) and info.readiness == isobus.Readiness.READY
    assert math.isnan(isobus.decode_machine_info(isobus.encode_machine_info(isobus.MachineInfo(math.nan))).estimated_curvature)
    with pytest.raises(isobus.IsobusError, match="PGN 44032.*8 bytes"):
        isobus.decode_machine_info(b"\x00" * 7)
    with pytest.raises(isobus.IsobusError, match="PGN 44288.*8 bytes"):
        isobus.decode_command(b"\x00" * 9)


def test_identifiers_priority_3_destination_specific():
    gsc = isobus.can_id(isobus.GUIDANCE_SYSTEM_COMMAND_PGN, 0x80, ECU_ADDRESS)
    assert gsc == 0x0CAD1380  # what can-j1939's send_pgn(0, 0xAD, 0x13, 3, ...) from 0x80 puts on the bus
    assert isobus.parse_can_id(gsc) == (isobus.GUIDANCE_SYSTEM_COMMAND_PGN, 0x80, ECU_ADDRESS, 3)
    gmi = isobus.can_id(isobus.GUIDANCE_MACHINE_INFO_PGN, ECU_ADDRESS)
    assert gmi == 0x0CACFF13 and isobus.parse_can_id(gmi) == (isobus.GUIDANCE_MACHINE_INFO_PGN, ECU_ADDRESS, 0xFF, 3)


def test_a_left_steering_rate_becomes_a_negative_isobus_curvature_and_a_left_target_at_the_ecu():
    params = GuidanceParams(wheelbase=L)
    link = SimulatedGuidanceLink(params)
    try:
        link.step(0, 0.1)  # the first command (nothing estimated yet: not intended) and machine info
        link.bridge.on_steer(0.5, 50 * MS)  # steer left at 0.5 rad/s
        data = isobus.encode_command(link.bridge.command(100 * MS))
        assert data[0] | data[1] << 8 < 32128  # ISOBUS: a left turn is a negative curvature
        joints, target = link.step(100 * MS, 0.1)
        # quantised twice: the estimate the target starts from, and the command
        assert link.ecu.command.curvature == pytest.approx(curvature_of(0.125, L), abs=0.25e-3)
        # the measured 0.1 rad (engaging starts there) plus 0.5 rad/s for half the 100 ms hold
        assert target == pytest.approx(0.125, abs=1e-3)
        assert [round(j.steer_angle, 3) for j in joints] == [0.1]
        assert link.frames == 4
    finally:
        link.close()


def test_the_bridge_sends_every_rate_integrated_and_half_a_period_ahead():
    """The angle asked for is every rate command integrated (not the period's last one alone),
    sent for the middle of the 100 ms the ECU holds it; engaging again starts from the estimate."""
    bridge = GuidanceBridge(GuidanceParams(wheelbase=L, command_timeout=0.5))
    gmi = isobus.can_id(isobus.GUIDANCE_MACHINE_INFO_PGN, ECU_ADDRESS)
    bridge.on_frame(gmi, isobus.encode_machine_info(isobus.MachineInfo(curvature_of(0.1, L))), 0)
    bridge.on_steer(0.4, 0)
    start = angle_of(bridge.command(0).curvature, L)  # engaged at the estimate: 0.1 + 0.4 x 0.05
    assert start == pytest.approx(0.12, abs=1e-3)
    for k in range(1, 5):  # 20 ms apart: 0.4 rad/s for 40 ms, then -0.4 rad/s for 40 ms
        bridge.on_steer(0.4 if k < 3 else -0.4, k * 20 * MS)
    bridge.on_frame(gmi, isobus.encode_machine_info(isobus.MachineInfo(curvature_of(0.3, L))), 90 * MS)
    # 0.1 + 0.4 x 0.06 - 0.4 x 0.04 = 0.108 by 100 ms, then -0.4 rad/s for 50 ms more: 0.088.
    # (The last rate over a whole period from the estimate would say 0.3 - 0.04 = 0.26.)
    assert angle_of(bridge.command(100 * MS).curvature, L) == pytest.approx(0.088, abs=1e-3)
    assert bridge.commanded_angle == pytest.approx(0.108, abs=1e-3)  # the estimate quantised to 0.25 km^-1
    assert not bridge.command(600 * MS).intended_to_steer and bridge.commanded_angle is None  # commands stale
    bridge.on_frame(gmi, isobus.encode_machine_info(isobus.MachineInfo(curvature_of(0.3, L))), 650 * MS)
    bridge.on_steer(0.0, 650 * MS)
    assert angle_of(bridge.command(700 * MS).curvature, L) == pytest.approx(0.3, abs=1e-3)  # from the estimate again


def test_the_ecu_disengages_150_ms_after_the_last_command():
    ecu = SteeringEcu(GuidanceParams(wheelbase=L))
    identifier = isobus.can_id(isobus.GUIDANCE_SYSTEM_COMMAND_PGN, 0x80, ECU_ADDRESS)
    assert ecu.on_frame(identifier, isobus.encode_command(isobus.GuidanceCommand(0.1, True)), 0)
    assert ecu.steering_target(150 * MS) == pytest.approx(angle_of(0.1, L), abs=1e-3)
    assert ecu.steering_target(151 * MS) is None and not ecu.engaged(151 * MS)
    assert not ecu.on_frame(isobus.can_id(isobus.GUIDANCE_SYSTEM_COMMAND_PGN, 0x80, 0x22), b"\x00" * 8, 0)  # not ours
    assert not ecu.on_frame(identifier, b"\x00" * 3, 0) and ecu.rejected == 1


def test_the_bridge_stops_intending_to_steer_when_the_controller_or_the_ecu_go_quiet():
    bridge = GuidanceBridge(GuidanceParams(wheelbase=L, command_timeout=0.5))
    gmi = isobus.can_id(isobus.GUIDANCE_MACHINE_INFO_PGN, ECU_ADDRESS)
    bridge.on_frame(gmi, isobus.encode_machine_info(isobus.MachineInfo(0.0)), 0)
    bridge.on_steer(0.2, 0)
    assert bridge.command(100 * MS).intended_to_steer
    assert not bridge.command(151 * MS).intended_to_steer  # the ECU's estimate is stale
    bridge.on_frame(gmi, isobus.encode_machine_info(isobus.MachineInfo(0.0)), 450 * MS)
    assert bridge.command(500 * MS).intended_to_steer
    assert not bridge.command(501 * MS).intended_to_steer  # the controller's command is 0.5 s old
    assert bridge.on_frame(gmi, isobus.encode_machine_info(isobus.MachineInfo(math.nan)), 0) is None
    assert bridge.rejected == 1


def test_frames_cross_python_cans_virtual_bus_between_two_ends_only():
    a, b = virtual_pair()
    c, d = virtual_pair()
    try:
        a.send((0x0CAD1380, b"\x01" * 8))
        assert list(b.receive()) == [(0x0CAD1380, b"\x01" * 8)]
        assert list(a.receive()) == [] and list(d.receive()) == []  # not its own, not another bus
    finally:
        for end in (a, b, c, d):
            end.close()


def test_the_bridge_claims_its_address_with_can_j1939_and_then_talks_to_the_ecu():
    import time

    from tractor_driver.can_link import CanEndpoint, J1939Port
    from tractor_driver.guidance import BRIDGE_ADDRESS

    port = J1939Port("virtual", "j1939_claim_test", BRIDGE_ADDRESS)
    ecu_end = CanEndpoint.open("virtual", "j1939_claim_test")
    ecu = SteeringEcu(GuidanceParams(wheelbase=L))
    try:
        deadline = time.monotonic() + 10.0  # the claim takes 250 ms; bounded, not a fixed sleep
        while not port.claimed and time.monotonic() < deadline:
            time.sleep(0.01)
        assert port.claimed and port.ca.device_address == BRIDGE_ADDRESS
        claim = [f for f in ecu_end.receive() if f[0] >> 8 & 0x3FF00 == 0xEE00]  # PGN 60928 address claimed
        assert claim and claim[0][0] & 0xFF == BRIDGE_ADDRESS
        gsc = isobus.can_id(isobus.GUIDANCE_SYSTEM_COMMAND_PGN, BRIDGE_ADDRESS, ECU_ADDRESS)
        assert port.send((gsc, isobus.encode_command(isobus.GuidanceCommand(0.05, True))))
        received: list = []
        while not received and time.monotonic() < deadline:
            received = [f for f in ecu_end.receive() if ecu.on_frame(*f, 0)]
        assert received and ecu.command.curvature == pytest.approx(0.05) and ecu.engaged(0)
        ecu_end.send(ecu.tick(0, 0.1))
        bridge = GuidanceBridge(GuidanceParams(wheelbase=L))
        joints: list = []
        while not joints and time.monotonic() < deadline:
            joints = [j for f in port.receive() if (j := bridge.on_frame(*f, 0)) is not None]
        assert joints and joints[0].steer_angle == pytest.approx(0.1, abs=1e-3)
    finally:
        port.close()
        ecu_end.close()
