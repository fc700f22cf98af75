"""Fast CDR serialisation of the contract's fixed-layout messages, for the bag recorder.

rosbags' generic serialiser costs about 10 us a message; the runner records ~170 000 of them
for the N-shape. These encoders pack the same bytes with one precompiled ``struct`` each
(little-endian CDR: a 4-byte encapsulation header, then every field aligned to its own size
relative to the end of the header). They apply only to messages whose strings are the
contract's frame ids and joint names, and fall back to rosbags otherwise;
``test_cdr.py`` checks every encoder byte for byte against rosbags.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from typing import Any

from tractor_common.topics import BASE_FRAME, ODOM_FRAME, STEER_JOINT, WHEEL_JOINT

HEADER = b"\x00\x01\x00\x00"  # CDR little-endian encapsulation

_FLOAT64 = struct.Struct("<4sd")
_CLOCK = struct.Struct("<4siI")
# Odometry: stamp, "odom", "base_link", pose (7 doubles), covariance (36), twist (6), covariance (36)
_ODOM_HEAD = struct.Struct("<4siII5s3xI10s6x7d")
_ODOM_TWIST = struct.Struct("<6d")
# PoseStamped in "odom": stamp, frame, pose (7 doubles)
_POSE_STAMPED = struct.Struct("<4siII5s7x7d")
# TwistStamped in "base_link": stamp, frame, twist (6 doubles)
_TWIST_STAMPED = struct.Struct("<4siII10s2x6d")
# JointState in "base_link", joints front_steer and rear_wheel, 2 positions, 2 velocities, no effort
_JOINT_STATE = struct.Struct("<4siII10s2xII12sI11sxI2dI4x2dI")

# TFMessage with one odom -> base_link transform: count, stamp, frame, child frame, 7 doubles
_TF = struct.Struct("<4sIiII5s3xI10s2x7d")

_ODOM = (len(ODOM_FRAME) + 1, ODOM_FRAME.encode() + b"\0")
_BASE = (len(BASE_FRAME) + 1, BASE_FRAME.encode() + b"\0")
_STEER = (len(STEER_JOINT) + 1, STEER_JOINT.encode() + b"\0")
_WHEEL = (len(WHEEL_JOINT) + 1, WHEEL_JOINT.encode() + b"\0")


def _float64(msg: Any) -> bytes | None:
    return _FLOAT64.pack(HEADER, msg.data)


def _clock(msg: Any) -> bytes | None:
    return _CLOCK.pack(HEADER, msg.clock.sec, msg.clock.nanosec)


def _odometry(msg: Any) -> bytes | None:
    header = msg.header
    if header.frame_id != ODOM_FRAME or msg.child_frame_id != BASE_FRAME:
        return None
    pose, twist = msg.pose, msg.twist
    p, q = pose.pose.position, pose.pose.orientation
    lin, ang = twist.twist.linear, twist.twist.angular
    return b"".join(
        (
            _ODOM_HEAD.pack(HEADER, header.stamp.sec, header.stamp.nanosec, *_ODOM, *_BASE,
                            p.x, p.y, p.z, q.x, q.y, q.z, q.w),
            pose.covariance.astype("<f8", copy=False).tobytes(),
            _ODOM_TWIST.pack(lin.x, lin.y, lin.z, ang.x, ang.y, ang.z),
            twist.covariance.astype("<f8", copy=False).tobytes(),
        )
    )


def _pose_stamped(msg: Any) -> bytes | None:
    header = msg.header
    if header.frame_id != ODOM_FRAME:
        return None
    p, q = msg.pose.position, msg.pose.orientation
    return _POSE_STAMPED.pack(HEADER, header.stamp.sec, header.stamp.nanosec, *_ODOM, p.x, p.y, p.z, q.x, q.y, q.z, q.w)


def _twist_stamped(msg: Any) -> bytes | None:
    header = msg.header
    if header.frame_id != BASE_FRAME:
        return None
    lin, ang = msg.twist.linear, msg.twist.angular
    return _TWIST_STAMPED.pack(HEADER, header.stamp.sec, header.stamp.nanosec, *_BASE, lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)


def _joint_state(msg: Any) -> bytes | None:
    header = msg.header
    if (
        header.frame_id != BASE_FRAME
        or list(msg.name) != [STEER_JOINT, WHEEL_JOINT]
        or len(msg.position) != 2
        or len(msg.velocity) != 2
        or len(msg.effort) != 0
    ):
        return None
    return _JOINT_STATE.pack(
        HEADER, header.stamp.sec, header.stamp.nanosec, *_BASE, 2, *_STEER, *_WHEEL,
        2, float(msg.position[0]), float(msg.position[1]), 2, float(msg.velocity[0]), float(msg.velocity[1]), 0,
    )


def _tf(msg: Any) -> bytes | None:
    if len(msg.transforms) != 1:
        return None
    transform = msg.transforms[0]
    header = transform.header
    if header.frame_id != ODOM_FRAME or transform.child_frame_id != BASE_FRAME:
        return None
    t, q = transform.transform.translation, transform.transform.rotation
    return _TF.pack(HEADER, 1, header.stamp.sec, header.stamp.nanosec, *_ODOM, *_BASE, t.x, t.y, t.z, q.x, q.y, q.z, q.w)


_STAMP = struct.Struct("<iI")


def _diagnostic_array(msg: Any) -> bytes | None:
    """DiagnosticArray (the status and the command log, 10-60 a second): strings and sequences
    packed in order, each aligned to its size from the end of the encapsulation header."""
    parts: list[bytes] = []
    size = 0  # bytes so far after the encapsulation header

    def string(text: str) -> None:  # inline in the values' loop below (some 40 a status)
        nonlocal size
        data = text.encode()
        pad = -size & 3
        parts.append(_PADDED_LENGTH[pad](len(data) + 1))
        parts.append(data)
        parts.append(b"\0")
        size += pad + 5 + len(data)

    header = msg.header
    parts.append(_STAMP.pack(header.stamp.sec, header.stamp.nanosec))
    size = 8
    string(header.frame_id)
    pad = -size & 3
    parts.append(_PADDED_LENGTH[pad](len(msg.status)))
    size += pad + 4
    for status in msg.status:
        level = status.level
        parts.append(bytes((level[0] if isinstance(level, (bytes, bytearray)) else int(level),)))
        size += 1
        string(status.name)
        string(status.message)
        string(status.hardware_id)
        pad = -size & 3
        parts.append(_PADDED_LENGTH[pad](len(status.values)))
        size += pad + 4
        for item in status.values:
            for text in (item.key, item.value):
                data = text.encode()
                pad = -size & 3
                parts.append(_PADDED_LENGTH[pad](len(data) + 1))
                parts.append(data)
                parts.append(b"\0")
                size += pad + 5 + len(data)
    return HEADER + b"".join(parts)


# A uint32 after 0-3 bytes of alignment padding, one pack each.
_PADDED_LENGTH = tuple(struct.Struct(f"<{pad}xI").pack for pad in range(4))


ENCODERS: dict[str, Callable[[Any], bytes | None]] = {
    "diagnostic_msgs/msg/DiagnosticArray": _diagnostic_array,
    "tf2_msgs/msg/TFMessage": _tf,
    "std_msgs/msg/Float64": _float64,
    "rosgraph_msgs/msg/Clock": _clock,
    "nav_msgs/msg/Odometry": _odometry,
    "geometry_msgs/msg/PoseStamped": _pose_stamped,
    "geometry_msgs/msg/TwistStamped": _twist_stamped,
    "sensor_msgs/msg/JointState": _joint_state,
}


def serializer(types: Any) -> Callable[[Any, str], bytes]:
    """``serialize(message, msgtype) -> bytes``: the fast encoder where one applies, else rosbags'."""
    fallback = types.serialize_cdr

    def serialize(message: Any, msgtype: str) -> bytes:
        encoder = ENCODERS.get(msgtype)
        if encoder is not None:
            data = encoder(message)
            if data is not None:
                return data
        return bytes(fallback(message, msgtype))

    return serialize
