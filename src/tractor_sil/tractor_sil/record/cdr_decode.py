"""Raw CDR -> what a subscriber makes of the message, for the topics a run's trace is made of.

Reading a whole field's bag, rosbags' generic deserialiser (about 10 us a message, a message
object per nested field) was most of ``report``'s time. These decoders read the few fields
``tractor_common.wire.DECODE`` uses straight from the payload with ``struct`` (little-endian
CDR: a 4-byte encapsulation header, then every field aligned to its own size relative to the
end of the header) and build the same value: ``DECODE[key](deserialize_cdr(data))`` for every
message, bit for bit (``test_cdr_decode.py`` holds them equal on a runner bag and on odd
messages). Strings may be of any length (any recorder's frame ids and joint names).

A decoder returns None for what it does not read itself (big-endian CDR, a truncated or
oversized payload, a string without its terminator, a DiagnosticArray without a status): the
caller then deserialises the message with rosbags, which says what is wrong as it always did.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from typing import Any, NamedTuple

from tractor_common.angles import quaternion_to_yaw
from tractor_common.messages import command_record_from_report, status_report_from_fields
from tractor_common.samples import OdometrySample, ReferenceSample, StatusReport

_LE = b"\x00\x01"  # CDR little-endian encapsulation (its two option bytes are not read)
_BASE = 4  # alignment is relative to the end of the encapsulation header

_STAMP = struct.Struct("<iI")
_U32 = struct.Struct("<I")
_F64 = struct.Struct("<d")
_POSE = struct.Struct("<7d")  # position x, y, z, orientation x, y, z, w
_TWIST = struct.Struct("<6d")  # linear x, y, z, angular x, y, z
_COVARIANCE = 36 * 8


class JointStateFields(NamedTuple):
    """A JointState's fields as the metrics read them (joints are picked by name later: the
    bag's identity, which names them, may come after the first joint states)."""

    stamp_ns: int
    name: tuple[str, ...]
    position: tuple[float, ...]
    velocity: tuple[float, ...]


class _Unread(Exception):
    """A payload these decoders leave to rosbags."""


def _string(data: bytes, pos: int) -> tuple[str, int]:
    """The string at ``pos`` (aligned to 4 first) and the position after it; _Unread where
    rosbags would refuse it (no room, no terminator)."""
    pos += -(pos - _BASE) & 3
    (size,) = _U32.unpack_from(data, pos)
    end = pos + 4 + size
    if size < 1 or end > len(data) or data[end - 1] != 0:
        raise _Unread
    return data[pos + 4:end - 1].decode(), end


def _skip_string(data: bytes, pos: int) -> int:
    """The position after the string at ``pos`` (decoded all the same: rosbags refuses what is not UTF-8)."""
    return _string(data, pos)[1]


def _align8(pos: int) -> int:
    return pos + (-(pos - _BASE) & 7)


def _header(data: bytes) -> tuple[int, int]:
    """A std_msgs/Header's stamp [ns] and the position after its frame id."""
    if data[:2] != _LE:
        raise _Unread
    sec, nanosec = _STAMP.unpack_from(data, _BASE)
    return sec * 1_000_000_000 + nanosec, _skip_string(data, _BASE + 8)


def _end(data: bytes, pos: int) -> None:
    """rosbags' size check: at most the 3 bytes of padding a payload may end with."""
    if pos > len(data) or pos + 3 < len(data):
        raise _Unread


def odometry(data: bytes) -> OdometrySample:
    """nav_msgs/Odometry -> ``odometry_from_msg``'s sample (the pose covariance's x and yaw
    variances at its entries 0 and 35)."""
    stamp_ns, pos = _header(data)
    pos = _align8(_skip_string(data, pos))  # child_frame_id
    px, py, _, x, y, z, w = _POSE.unpack_from(data, pos)
    pos += _POSE.size
    (position_variance,) = _F64.unpack_from(data, pos)
    (yaw_variance,) = _F64.unpack_from(data, pos + 35 * 8)
    pos += _COVARIANCE
    speed, _, _, _, _, yaw_rate = _TWIST.unpack_from(data, pos)
    _end(data, pos + _TWIST.size + _COVARIANCE)
    return OdometrySample(stamp_ns, px, py, quaternion_to_yaw(x, y, z, w), speed, yaw_rate, position_variance,
                          yaw_variance)


def pose_stamped(data: bytes) -> ReferenceSample:
    """geometry_msgs/PoseStamped -> ``reference_from_msgs``' sample of the pose alone."""
    stamp_ns, pos = _header(data)
    pos = _align8(pos)
    px, py, _, x, y, z, w = _POSE.unpack_from(data, pos)
    _end(data, pos + _POSE.size)
    return ReferenceSample(stamp_ns, px, py, quaternion_to_yaw(x, y, z, w), 0.0, 0.0)


def path_points(data: bytes) -> list[tuple[float, float]]:
    """nav_msgs/Path -> ``path_points_from_msg``'s (x, y) points (a field's path: some 70 000
    poses, which rosbags makes 70 000 message objects of)."""
    _, pos = _header(data)
    pos += -(pos - _BASE) & 3
    (count,) = _U32.unpack_from(data, pos)
    pos += 4
    points = []
    xy = struct.Struct("<2d").unpack_from
    for _ in range(count):
        pos += -(pos - _BASE) & 3
        pos = _align8(_skip_string(data, pos + 8))  # each pose's header: stamp, frame id
        points.append(xy(data, pos))
        pos += _POSE.size
    _end(data, pos)
    return points


def float64(data: bytes) -> float:
    """std_msgs/Float64 -> its value."""
    if data[:2] != _LE:
        raise _Unread
    (value,) = _F64.unpack_from(data, _BASE)
    _end(data, _BASE + 8)
    return value


def _doubles(data: bytes, pos: int) -> tuple[tuple[float, ...], int]:
    """A float64[] sequence (its elements aligned to 8 only when there are any, as rosbags reads it)."""
    pos += -(pos - _BASE) & 3
    (count,) = _U32.unpack_from(data, pos)
    pos += 4
    if count:
        pos = _align8(pos)
    if pos + 8 * count > len(data):
        raise _Unread
    return struct.unpack_from(f"<{count}d", data, pos), pos + 8 * count


def joint_state(data: bytes) -> JointStateFields:
    """sensor_msgs/JointState -> its stamp, names, positions and velocities."""
    stamp_ns, pos = _header(data)
    pos += -(pos - _BASE) & 3
    (count,) = _U32.unpack_from(data, pos)
    pos += 4
    if pos + 5 * count > len(data):
        raise _Unread
    names = []
    for _ in range(count):
        name, pos = _string(data, pos)
        names.append(name)
    position, pos = _doubles(data, pos)
    velocity, pos = _doubles(data, pos)
    _, pos = _doubles(data, pos)  # effort
    _end(data, pos)
    return JointStateFields(stamp_ns, tuple(names), position, velocity)


def _status_fields(data: bytes) -> tuple[int, int, str, list[tuple[str, str]]]:
    """A DiagnosticArray's stamp and its first status's level, message and (key, value)
    pairs; the other statuses are walked over (rosbags reads them all)."""
    stamp_ns, pos = _header(data)
    pos += -(pos - _BASE) & 3
    (count,) = _U32.unpack_from(data, pos)
    pos += 4
    if count < 1 or pos + count > len(data):
        raise _Unread  # no status: status_from_msg says so, after rosbags' reading
    first: tuple[int, str, list[tuple[str, str]]] | None = None
    unpack, size = _U32.unpack_from, len(data)
    for _ in range(count):
        level = data[pos]
        pos = _skip_string(data, pos + 1)  # name
        message, pos = _string(data, pos)
        pos = _skip_string(data, pos)  # hardware_id
        pos += -(pos - _BASE) & 3
        (n_values,) = unpack(data, pos)
        pos += 4
        if pos + 10 * n_values > size:
            raise _Unread
        texts = []  # key, value, key, value, ...: two strings a pair, inline (some 40 pairs a status)
        for _ in range(2 * n_values):
            pos += -(pos - _BASE) & 3
            start = pos + 4
            pos = start + unpack(data, pos)[0]
            if pos > size or pos == start or data[pos - 1]:
                raise _Unread
            texts.append(data[start:pos - 1].decode())
        if first is None:
            first = (level, message, list(zip(texts[::2], texts[1::2])))
    _end(data, pos)
    assert first is not None
    return stamp_ns, *first


def status(data: bytes) -> StatusReport:
    """diagnostic_msgs/DiagnosticArray -> ``status_from_msg``'s report."""
    return status_report_from_fields(*_status_fields(data))


def command_record(data: bytes) -> Any:
    """The command log's DiagnosticArray -> ``command_record_from_msg``'s record."""
    return command_record_from_report(status(data))


# By topic key (tractor_common.topics): the message type each decoder reads and the decoder.
DECODERS: dict[str, tuple[str, Callable[[bytes], Any]]] = {
    "odom": ("nav_msgs/msg/Odometry", odometry),
    "ground_truth": ("nav_msgs/msg/Odometry", odometry),
    "reference": ("geometry_msgs/msg/PoseStamped", pose_stamped),
    "joint_states": ("sensor_msgs/msg/JointState", joint_state),
    "planned_path": ("nav_msgs/msg/Path", path_points),
    "cmd_steer": ("std_msgs/msg/Float64", float64),
    "cmd_drive": ("std_msgs/msg/Float64", float64),
    "command_log": ("diagnostic_msgs/msg/DiagnosticArray", command_record),
    "status": ("diagnostic_msgs/msg/DiagnosticArray", status),
}

NOT_READ = object()


def decode(key: str, msgtype: str, data: bytes | memoryview) -> Any:
    """``DECODE[key]`` of the message whose CDR payload is ``data`` (JointStateFields for the
    joint states), or :data:`NOT_READ` where rosbags must read it (see the module's note).

    Raises:
        MessageError: As ``DECODE[key]`` raises it, of a well-formed message that lacks what
            the topic contract says it carries (a command log without its keys).
    """
    entry = DECODERS.get(key)
    if entry is None or entry[0] != msgtype:
        return NOT_READ
    try:
        return entry[1](bytes(data) if isinstance(data, memoryview) else data)
    except (_Unread, struct.error, UnicodeDecodeError, IndexError):
        return NOT_READ
