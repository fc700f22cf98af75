"""Angle and time helpers (REP-103: radians, yaw counter-clockwise about +z)."""

from __future__ import annotations

import math

NS_PER_S = 1_000_000_000


def wrap_angle(angle: float) -> float:
    """Wrap an angle to (-pi, pi] [rad]."""
    wrapped = math.remainder(angle, math.tau)  # in [-pi, pi]
    return math.pi if wrapped == -math.pi else wrapped


def yaw_to_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of a rotation by ``yaw`` [rad] about +z."""
    half = 0.5 * yaw
    return (0.0, 0.0, math.sin(half), math.cos(half))


def quaternion_to_yaw(x: float, y: float, z: float, w: float) -> float:
    """Yaw [rad] of a quaternion; exact for rotations about +z, the z-component for others."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def yaw_through_quaternion(yaw: float) -> float:
    """``quaternion_to_yaw(*yaw_to_quaternion(yaw))`` in one step, bit for bit: a yaw as a
    subscriber gets it back from a message (rounded, wrapped to (-pi, pi])."""
    half = 0.5 * yaw
    z, w = math.sin(half), math.cos(half)
    return math.atan2(2.0 * (w * z + 0.0), 1.0 - 2.0 * (0.0 + z * z))


def seconds_to_ns(seconds: float) -> int:
    """Seconds to integer nanoseconds, rounded to the nearest nanosecond."""
    return round(seconds * NS_PER_S)


def split_ns(ns: int) -> tuple[int, int]:
    """Nanoseconds to the (sec, nanosec) pair of builtin_interfaces/Time."""
    sec, nanosec = divmod(ns, NS_PER_S)
    return sec, nanosec
