"""ISO 11783-7 guidance messages: the curvature command a guidance system sends to the steering
ECU, and the machine info the ECU answers with. Pure codec: 8 data bytes and a 29-bit CAN
identifier in, values in SI units and REP-103 signs out, and back.

* PGN 44288 (0xAD00) Guidance System Command (GSC), destination-specific, priority 3, every
  100 ms: bytes 1-2 the commanded curvature, 0.25 km^-1 per bit, offset -8032 km^-1,
  positive = turning **right**; byte 3 bits 1-2 the curvature command status (1: intended to
  steer); the rest 0xFF.
* PGN 44032 (0xAC00) Guidance Machine Info (GMI), every 100 ms: bytes 1-2 the estimated
  curvature (same scaling and sign); byte 3 the mechanical system lockout (bits 1-2), the
  steering system readiness (3-4), the steering input position status (5-6), the request to
  reset the command status (7-8); byte 4 bits 6-8 the guidance limit status; byte 5 the exit
  reason code (bits 1-6) and the remote engage switch (7-8).
* A message older than 150 ms is stale.

REP-103 curvature is positive turning **left** [1/m]: kappa_isobus [km^-1] = -1000 kappa.
"""

from __future__ import annotations

import math
from typing import NamedTuple

GUIDANCE_SYSTEM_COMMAND_PGN = 0xAD00  # 44288
GUIDANCE_MACHINE_INFO_PGN = 0xAC00  # 44032
PRIORITY = 3
PERIOD_NS = 100_000_000  # both messages every 100 ms
STALE_NS = 150_000_000  # older than this: stale
RESOLUTION = 0.25  # [km^-1 per bit]
OFFSET = -8032.0  # [km^-1]
MAX_RAW = 0xFAFF  # the largest valid raw value (SAE J1939: 0xFB00.. are reserved, 0xFF00.. not available)
NOT_AVAILABLE = 0xFFFF


class CommandStatus:
    """GSC byte 3, bits 1-2."""

    NOT_INTENDED_TO_STEER = 0
    INTENDED_TO_STEER = 1


class Readiness:
    """GMI steering system readiness (byte 3, bits 3-4), an SAE bs02 slot."""

    NOT_READY = 0
    READY = 1
    ERROR = 2
    NOT_AVAILABLE = 3


class GuidanceCommand(NamedTuple):
    """A decoded Guidance System Command."""

    curvature: float  # REP-103: [1/m], positive turning left
    intended_to_steer: bool


class MachineInfo(NamedTuple):
    """The parts of a Guidance Machine Info this project reads and writes."""

    estimated_curvature: float  # REP-103: [1/m], positive turning left (NaN: not available)
    readiness: int = Readiness.READY  # Readiness.*
    limit_status: int = 0  # 0: not limited (bits 6-8 of byte 4)
    exit_reason: int = 0x3F  # 0x3F: not available


class IsobusError(ValueError):
    """A frame that is not the guidance message it should be (length, PGN, raw value)."""


def curvature_to_raw(curvature: float) -> int:
    """REP-103 curvature [1/m] to the 16-bit raw value (rounded to 0.25 km^-1, clamped to
    the encodable range -8032 .. +8031.75 km^-1)."""
    km = -1000.0 * curvature  # ISOBUS: km^-1, positive right
    raw = round((km - OFFSET) / RESOLUTION)
    return min(max(raw, 0), MAX_RAW)


def raw_to_curvature(raw: int) -> float:
    """The 16-bit raw value to REP-103 curvature [1/m]; NaN for 'not available' or reserved."""
    if raw > MAX_RAW:
        return math.nan
    return -(raw * RESOLUTION + OFFSET) / 1000.0


def can_id(pgn: int, source: int, destination: int = 0xFF, priority: int = PRIORITY) -> int:
    """The 29-bit identifier: priority, PGN (PDU1: the destination in the PS byte), source."""
    if (pgn >> 8) & 0xFF < 0xF0:  # PDU1: destination-specific
        pgn = (pgn & 0x3FF00) | (destination & 0xFF)
    return (priority & 0x7) << 26 | (pgn & 0x3FFFF) << 8 | (source & 0xFF)


def parse_can_id(identifier: int) -> tuple[int, int, int, int]:
    """(PGN with PS cleared for PDU1, source, destination (0xFF: global), priority)."""
    priority, pgn, source = identifier >> 26 & 0x7, identifier >> 8 & 0x3FFFF, identifier & 0xFF
    destination = 0xFF
    if (pgn >> 8) & 0xFF < 0xF0:
        destination, pgn = pgn & 0xFF, pgn & 0x3FF00
    return pgn, source, destination, priority


def encode_command(command: GuidanceCommand) -> bytes:
    raw = curvature_to_raw(command.curvature)
    status = CommandStatus.INTENDED_TO_STEER if command.intended_to_steer else CommandStatus.NOT_INTENDED_TO_STEER
    return bytes((raw & 0xFF, raw >> 8, 0xFC | status, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF))


def decode_command(data: bytes) -> GuidanceCommand:
    if len(data) != 8:
        raise IsobusError(f"Guidance System Command (PGN 44288): expected 8 bytes, got {len(data)}")
    curvature = raw_to_curvature(data[0] | data[1] << 8)
    if math.isnan(curvature):
        raise IsobusError("Guidance System Command (PGN 44288): curvature not available")
    return GuidanceCommand(curvature, data[2] & 0x03 == CommandStatus.INTENDED_TO_STEER)


def encode_machine_info(info: MachineInfo) -> bytes:
    raw = NOT_AVAILABLE if math.isnan(info.estimated_curvature) else curvature_to_raw(info.estimated_curvature)
    lockout, input_position, reset = 0, 0, 0  # not locked out, not operator input, no reset request
    byte3 = lockout | (info.readiness & 0x3) << 2 | input_position << 4 | reset << 6
    return bytes((raw & 0xFF, raw >> 8, byte3, (info.limit_status & 0x7) << 5 | 0x1F, (info.exit_reason & 0x3F) | 0xC0,
                  0xFF, 0xFF, 0xFF))


def decode_machine_info(data: bytes) -> MachineInfo:
    if len(data) != 8:
        raise IsobusError(f"Guidance Machine Info (PGN 44032): expected 8 bytes, got {len(data)}")
    return MachineInfo(raw_to_curvature(data[0] | data[1] << 8), data[2] >> 2 & 0x3, data[3] >> 5, data[4] & 0x3F)
