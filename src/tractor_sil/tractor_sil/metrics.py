"""The figures of merit of INTERFACES.md, computed in one place from topic traffic.

:class:`TraceBuilder` takes ``(topic, log time, message)`` as the runner publishes them or as a
bag yields them, so ``tractor-sil run``, ``report`` and ``bench`` compute their metrics from
the same messages the same way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tractor_common.angles import NS_PER_S
from tractor_common.messages import (
    MessageError,
    float64_from_msg,
    joint_state_from_msg,
    odometry_from_msg,
    path_from_msg,
    reference_from_msgs,
)
from tractor_common.topics import TOPIC_BY_KEY

SKIP_SECONDS = 10.0  # "excluding the first 10 s" (INTERFACES.md)
GOAL_TOLERANCE = 0.5  # [m] reached_goal: within this of the last waypoint at the end


@dataclass
class Trace:
    """Time series of one run [s, m, rad], aligned on the odometry stamps."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    ref_t: np.ndarray
    ref_x: np.ndarray
    ref_y: np.ndarray
    path: np.ndarray  # (N, 2) geometric path
    steer_angle_t: np.ndarray
    steer_angle: np.ndarray
    steer_cmd: np.ndarray
    counts: dict[str, int] = field(default_factory=dict)
    malformed: int = 0

    def reference_at_odometry(self) -> tuple[np.ndarray, np.ndarray]:
        """The reference position at each odometry stamp (linear interpolation)."""
        if self.ref_t.size == 0:
            return np.full_like(self.t, np.nan), np.full_like(self.t, np.nan)
        return np.interp(self.t, self.ref_t, self.ref_x), np.interp(self.t, self.ref_t, self.ref_y)


class TraceBuilder:
    """Collects the messages of a run into a :class:`Trace`."""

    def __init__(self) -> None:
        self._odom: list[tuple[float, float, float, float]] = []
        self._ref: list[tuple[float, float, float]] = []
        self._joints: list[tuple[float, float]] = []
        self._steer_cmd: list[float] = []
        self._path: np.ndarray | None = None
        self.counts: dict[str, int] = {}
        self.malformed = 0
        # What each topic the metrics need contributes; every other topic is only counted.
        self._readers = {
            TOPIC_BY_KEY["odom"].name: self._add_odometry,
            TOPIC_BY_KEY["reference"].name: self._add_reference,
            TOPIC_BY_KEY["joint_states"].name: self._add_joints,
            TOPIC_BY_KEY["cmd_steer"].name: self._add_steer_command,
            TOPIC_BY_KEY["planned_path"].name: self._add_path,
        }

    def add(self, topic: str, log_time_ns: int, msg: Any) -> None:
        self.counts[topic] = self.counts.get(topic, 0) + 1
        reader = self._readers.get(topic)
        if reader is not None:
            try:
                reader(msg)
            except MessageError:
                self.malformed += 1

    def _add_odometry(self, msg: Any) -> None:
        o = odometry_from_msg(msg)
        self._odom.append((o.stamp_ns / NS_PER_S, o.x, o.y, o.yaw))

    def _add_reference(self, msg: Any) -> None:
        r = reference_from_msgs(msg)
        self._ref.append((r.stamp_ns / NS_PER_S, r.x, r.y))

    def _add_joints(self, msg: Any) -> None:
        j = joint_state_from_msg(msg)
        self._joints.append((j.stamp_ns / NS_PER_S, j.steer_angle))

    def _add_steer_command(self, msg: Any) -> None:
        self._steer_cmd.append(float64_from_msg(msg, TOPIC_BY_KEY["cmd_steer"].name))

    def _add_path(self, msg: Any) -> None:
        if self._path is None:
            self._path = path_from_msg(msg)

    def build(self) -> Trace:
        odom = np.array(self._odom, dtype=np.float64).reshape(-1, 4)
        ref = np.array(self._ref, dtype=np.float64).reshape(-1, 3)
        joints = np.array(self._joints, dtype=np.float64).reshape(-1, 2)
        if ref.size:
            ref = ref[np.argsort(ref[:, 0], kind="stable")]
        path = self._path if self._path is not None and len(self._path) >= 2 else ref[:, 1:3]
        return Trace(
            t=odom[:, 0], x=odom[:, 1], y=odom[:, 2], yaw=odom[:, 3],
            ref_t=ref[:, 0], ref_x=ref[:, 1], ref_y=ref[:, 2],
            path=np.asarray(path, dtype=np.float64).reshape(-1, 2),
            steer_angle_t=joints[:, 0], steer_angle=joints[:, 1],
            steer_cmd=np.array(self._steer_cmd, dtype=np.float64),
            counts=dict(self.counts), malformed=self.malformed,
        )


def distance_to_polyline(points: np.ndarray, polyline: np.ndarray, chunk: int = 2048) -> np.ndarray:
    """Distance of each of ``points`` (M, 2) to the nearest point of ``polyline`` (N, 2) [m]."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    polyline = np.asarray(polyline, dtype=np.float64).reshape(-1, 2)
    if len(polyline) == 0:
        return np.full(len(points), np.nan)
    if len(polyline) == 1:
        return np.hypot(*(points - polyline[0]).T)
    start, delta = polyline[:-1], np.diff(polyline, axis=0)
    length2 = np.einsum("ij,ij->i", delta, delta)
    length2[length2 == 0.0] = 1.0  # a repeated vertex: its segment is the vertex itself
    result = np.empty(len(points))
    for first in range(0, len(points), chunk):
        block = points[first : first + chunk]
        rel = block[:, None, :] - start[None, :, :]
        u = np.clip(np.einsum("mnk,nk->mn", rel, delta) / length2, 0.0, 1.0)
        nearest = start[None, :, :] + u[:, :, None] * delta[None, :, :]
        result[first : first + chunk] = np.sqrt(((block[:, None, :] - nearest) ** 2).sum(-1)).min(1)
    return result


def _summary(values: np.ndarray, t: np.ndarray) -> dict[str, float | None]:
    def stat(v: np.ndarray, kind: str) -> float | None:
        v = v[np.isfinite(v)]
        if v.size == 0:
            return None
        return float(v.max()) if kind == "max" else float(math.sqrt(float(np.mean(v * v))))

    late = values[t >= t[0] + SKIP_SECONDS] if t.size else values
    return {
        "max": stat(values, "max"),
        "rms": stat(values, "rms"),
        "max_after_10s": stat(late, "max"),
        "rms_after_10s": stat(late, "rms"),
    }


@dataclass(frozen=True)
class ErrorSeries:
    """Per-odometry-sample errors [m]."""

    t: np.ndarray
    path_error: np.ndarray
    time_error: np.ndarray
    x_error: np.ndarray  # reference x - tractor x
    y_error: np.ndarray


def error_series(trace: Trace) -> ErrorSeries:
    ref_x, ref_y = trace.reference_at_odometry()
    xy = np.column_stack([trace.x, trace.y])
    return ErrorSeries(
        t=trace.t,
        path_error=distance_to_polyline(xy, trace.path),
        time_error=np.hypot(ref_x - trace.x, ref_y - trace.y),
        x_error=ref_x - trace.x,
        y_error=ref_y - trace.y,
    )


def compute_metrics(trace: Trace, goal: tuple[float, float] | None = None) -> dict[str, Any]:
    """The metrics.json figures (without the run's identity, which the caller adds)."""
    if trace.t.size == 0:
        raise ValueError("no odometry messages: nothing to measure")
    errors = error_series(trace)
    if goal is None:
        goal = (float(trace.path[-1, 0]), float(trace.path[-1, 1])) if len(trace.path) else None
    final_distance = (
        float(math.hypot(trace.x[-1] - goal[0], trace.y[-1] - goal[1])) if goal is not None else None
    )
    steer_rate = np.abs(trace.steer_cmd)
    if trace.steer_angle.size > 1:
        used = np.abs(np.diff(trace.steer_angle) / np.maximum(np.diff(trace.steer_angle_t), 1e-9))
        max_steer_rate = float(used.max())
    else:
        max_steer_rate = float(steer_rate.max()) if steer_rate.size else 0.0
    return {
        "sim_time_s": float(trace.t[-1] - trace.t[0]),
        "reached_goal": bool(final_distance is not None and final_distance <= GOAL_TOLERANCE),
        "final_distance_to_goal_m": final_distance,
        "time_to_goal_s": _time_to_goal(trace, goal),
        "path_error": _summary(errors.path_error, trace.t),
        "time_error": _summary(errors.time_error, trace.t),
        "max_abs_x_error": float(np.nanmax(np.abs(errors.x_error))),
        "max_abs_y_error": float(np.nanmax(np.abs(errors.y_error))),
        "max_steer_rate_used": max_steer_rate,
        "message_counts": dict(sorted(trace.counts.items())),
        "malformed_messages": trace.malformed,
    }


def _time_to_goal(trace: Trace, goal: tuple[float, float] | None) -> float | None:
    """First time [s] after which the tractor stays within GOAL_TOLERANCE of the goal."""
    if goal is None:
        return None
    far = np.hypot(trace.x - goal[0], trace.y - goal[1]) > GOAL_TOLERANCE
    if far[-1]:
        return None
    last_far = np.flatnonzero(far)
    index = int(last_far[-1]) + 1 if last_far.size else 0
    return float(trace.t[index] - trace.t[0])
