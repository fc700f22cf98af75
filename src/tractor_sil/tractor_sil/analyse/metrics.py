"""The figures of merit of docs/interfaces.md, computed in one place from topic traffic.

:class:`TraceBuilder` takes ``(topic, log time, message)`` as the runner publishes them or as a
bag yields them, so ``tractor-sil run``, ``report`` and ``bench`` compute their metrics from
the same messages the same way.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tractor_common.angles import NS_PER_S
from tractor_common.messages import MessageError, joint_names, joint_sample_from_fields, joint_state_from_msg
from tractor_common.samples import CommandRecord, JointSample, OdometrySample, ReferenceSample, StatusReport
from tractor_common.topics import TOPIC_BY_KEY
from tractor_common.wire import DECODE
from tractor_sil.record.cdr_decode import NOT_READ, JointStateFields
from tractor_sil.record.cdr_decode import decode as decode_cdr

SKIP_SECONDS = 10.0  # "excluding the first 10 s" (docs/interfaces.md)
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
    speed: np.ndarray = field(default_factory=lambda: np.zeros(0))  # odometry v1 [m/s], at t
    steer_rate: np.ndarray = field(default_factory=lambda: np.zeros(0))  # [rad/s], at steer_angle_t
    status_t: np.ndarray = field(default_factory=lambda: np.zeros(0))  # [s]
    status: dict[str, np.ndarray] = field(default_factory=dict)  # numeric status values, at status_t
    measured_against: str = "odom"  # where x, y come from: "ground_truth" or "odom"
    engagements: list[tuple[float, bool]] = field(default_factory=list)  # /tractor/engaged: (log time [s], state)

    def reference_at_odometry(self) -> tuple[np.ndarray, np.ndarray]:
        """The reference position at each odometry stamp (linear interpolation)."""
        if self.ref_t.size == 0:
            return np.full_like(self.t, np.nan), np.full_like(self.t, np.nan)
        return np.interp(self.t, self.ref_t, self.ref_x), np.interp(self.t, self.ref_t, self.ref_y)


class TraceBuilder:
    """Collects the messages of a run into a :class:`Trace`."""

    def __init__(self, status: bool = True) -> None:
        """``status`` False: leave out the controller's status series (the gain plots' data;
        no metric uses it), so that a run without plots need not produce it."""
        # The samples themselves: columns are made once, in build().
        self._odom: list[OdometrySample] = []
        self._ref: list[ReferenceSample] = []
        self._joints: list[JointSample] = []
        self._joint_messages: list[Any] = []  # a bag's joint states, decoded in build() by the identity's joint names
        self._joints_topic = TOPIC_BY_KEY["joint_states"].name
        self._status: list[tuple[float, dict[str, float]]] = []
        self._reports: list[StatusReport] = []  # the controller's statuses as received (their mode and reason)
        self._truth: list[OdometrySample] = []
        self._odom_log_ns: dict[int, int] = {}  # odometry stamp -> when the bag got it
        self._answered: list[int] = []  # odometry stamp each command answers (-1: watchdog), in order
        self._steer_log_ns: list[int] = []  # when the bag got each /tractor/cmd/steer, in order
        self._steer_cmd: list[float] = []
        self._path: np.ndarray | None = None
        self._engaged: list[tuple[float, bool]] = []
        self.counts: dict[str, int] = {}
        self.malformed = 0
        # what the log times are ahead of the stamps' clock (a bag's log_offset_ns; the runner hands
        # over its simulated clock: 0); the unstamped /tractor/engaged is timed by its log time less it
        self.log_offset_ns = 0
        self.identity: dict[str, dict[str, Any]] = {}  # /tractor/parameters, by node
        # What each topic the metrics need contributes; every other topic is only counted.
        readers = {
            "odom": self._add_odometry,
            "ground_truth": self._add_ground_truth,
            "reference": self._add_reference,
            "joint_states": self._add_joints,
            "cmd_steer": self._add_steer_command,
            "planned_path": self._add_path,
            "parameters": self._add_parameters,
            "status": self._add_status,
            "command_log": self._add_command_record,
            "engaged": self._add_engaged,
        }
        if not status:
            del readers["status"]
        self._readers = {TOPIC_BY_KEY[key].name: (DECODE[key], reader) for key, reader in readers.items()}
        self._keys = {TOPIC_BY_KEY[key].name: key for key in [*readers, "joint_states"]}

    @property
    def topics_read(self) -> set[str]:
        """The topics whose messages the trace is made of; every other topic is only counted."""
        return {*self._readers, self._joints_topic}

    def add(self, topic: str, log_time_ns: int, msg: Any) -> None:
        """A message of ``topic`` (full name) that a recorder got at ``log_time_ns``."""
        self.counts[topic] = self.counts.get(topic, 0) + 1
        entry = self._readers.get(topic)
        if topic == self._joints_topic:
            # A driver names its joints as it likes (controller_node.steering_joint, wheel_joint);
            # the names are in /tractor/parameters, which the bag may hold after the first joints.
            self._joint_messages.append(msg)
            return
        if entry is not None:
            try:
                value = entry[0](msg)
            except MessageError:
                self.malformed += 1
                return
            entry[1](value, log_time_ns)

    def add_cdr(self, topic: str, log_time_ns: int, msgtype: str, data: bytes | memoryview) -> bool:
        """:meth:`add` of a message given as its CDR payload, read without deserialising it
        (``record.cdr_decode``: the same value, bit for bit); False, and nothing added, for a
        payload the caller must deserialise and :meth:`add` (a topic only counted, big-endian CDR,
        a damaged message)."""
        key = self._keys.get(topic)
        if key is None:
            return False
        try:
            value = decode_cdr(key, msgtype, data)
        except MessageError:
            self.count(topic)
            self.malformed += 1
            return True
        if value is NOT_READ:
            return False
        self.counts[topic] = self.counts.get(topic, 0) + 1
        if topic == self._joints_topic:
            self._joint_messages.append(value)
        else:
            self._readers[topic][1](value, log_time_ns)
        return True

    def reader(self, topic: str) -> Callable[[Any, int], None] | None:
        """What the metrics do with a decoded value of ``topic`` (``tractor_common.wire.DECODE``)
        and its log time, or None for a topic they only count. The caller counts (:meth:`count`)."""
        entry = self._readers.get(topic)
        return entry[1] if entry is not None else None

    def count(self, topic: str, n: int = 1) -> None:
        self.counts[topic] = self.counts.get(topic, 0) + n

    def _add_command_record(self, record: CommandRecord, log_time_ns: int) -> None:
        self._answered.append(record.odom_stamp_ns if record.source == "odometry" else -1)

    def command_latency_ms(self) -> dict[str, float | int | None]:
        """Odometry -> command latency from the bag's receive times [ms] (p50, p99, max, n): when
        a recorder got each steer command (published after the drive command) minus when it got
        the odometry that command answers (the k-th command-log entry is the k-th command: one
        publisher, in order)."""
        latencies = np.array(
            [(logged - self._odom_log_ns[stamp]) / 1e6 for stamp, logged in zip(self._answered, self._steer_log_ns)
             if stamp in self._odom_log_ns],
            dtype=np.float64,
        )
        if latencies.size == 0:
            return {"n": 0, "p50": None, "p99": None, "max": None}
        return {"n": int(latencies.size), "p50": float(np.percentile(latencies, 50)),
                "p99": float(np.percentile(latencies, 99)), "max": float(latencies.max())}

    def command_answers(self) -> dict[str, int]:
        """What the command log says the commands answer, whatever the load: commands answering
        odometry, watchdog commands (from the timer) before and after the first answer, odometry
        answered more than once, and odometry left unanswered before the last answered one
        (after it: messages in flight when the run stopped, counted apart)."""
        answered = [stamp for stamp in self._answered if stamp >= 0]
        distinct = set(answered)
        first = self._answered.index(answered[0]) if answered else len(self._answered)
        last = max(answered, default=-1)
        return {
            "odometry": len(answered),
            "watchdog_before_first_answer": first,
            "watchdog_after_first_answer": len(self._answered) - first - len(answered),
            "answered_twice": len(answered) - len(distinct),
            "unanswered_before_last_answer": sum(1 for s in self._odom_log_ns if s < last and s not in distinct),
            "unanswered_after_last_answer": sum(1 for s in self._odom_log_ns if s > last),
            "first_odometry_unanswered": int(bool(self._odom_log_ns) and min(self._odom_log_ns) not in distinct),
        }

    def _add_ground_truth(self, o: OdometrySample, log_time_ns: int) -> None:
        self._truth.append(o)

    def _add_odometry(self, o: OdometrySample, log_time_ns: int) -> None:
        self._odom.append(o)
        self._odom_log_ns.setdefault(o.stamp_ns, log_time_ns)

    def _add_reference(self, r: ReferenceSample, log_time_ns: int) -> None:
        self._ref.append(r)

    def _add_joints(self, j: JointSample, log_time_ns: int) -> None:
        self._joints.append(j)

    def _add_steer_command(self, steer: float, log_time_ns: int) -> None:
        self._steer_cmd.append(steer)
        self._steer_log_ns.append(log_time_ns)

    def _add_engaged(self, engaged: bool, log_time_ns: int) -> None:
        self._engaged.append(((log_time_ns - self.log_offset_ns) / NS_PER_S, bool(engaged)))

    def _add_path(self, points: list[tuple[float, float]], log_time_ns: int) -> None:
        if self._path is None:
            self._path = np.array(points, dtype=np.float64).reshape(-1, 2)

    def _add_status(self, report: StatusReport, log_time_ns: int) -> None:
        self._reports.append(report)
        numbers = dict(report.values)  # the numeric values as floats (most are floats already: kept as they are)
        for k, v in report.values.items():
            if type(v) is not float:
                if isinstance(v, (int, float)):
                    numbers[k] = float(v)
                else:
                    del numbers[k]
        self._status.append((report.stamp_ns / NS_PER_S, numbers))

    def final_status(self) -> StatusReport | None:
        """The controller's last status while the planner still published: how the run ended.
        At the end of a live run the planner stops first, and the controller's statuses after
        its last reference only say that the reference has stopped."""
        if not self._reports:
            return None
        if not self._ref:
            return self._reports[-1]
        last_reference_ns = self._ref[-1].stamp_ns
        before = [r for r in self._reports if r.stamp_ns <= last_reference_ns]
        return before[-1] if before else self._reports[0]

    def _add_parameters(self, document: dict[str, Any], log_time_ns: int) -> None:
        self.identity.setdefault(document["node"], document)

    def joint_names(self) -> tuple[str, str]:
        """The steering and wheel joints' names: the controller's parameters in the bag's
        identity, else the contract's."""
        return joint_names(self.identity.get("controller_node", {}).get("parameters", {}))

    def _decode_joint_messages(self) -> None:
        steering, wheel = self.joint_names()
        for msg in self._joint_messages:
            try:
                if isinstance(msg, JointStateFields):  # read from its CDR payload
                    self._joints.append(joint_sample_from_fields(msg.stamp_ns, msg.name, msg.position, msg.velocity,
                                                                 steering, wheel))
                else:
                    self._joints.append(joint_state_from_msg(msg, steering, wheel))
            except MessageError:
                self.malformed += 1
        self._joint_messages = []

    def build(self, measured_against: str | None = None) -> Trace:
        """The trace of the tractor's position from ``/tractor/ground_truth/odom`` when the bag
        has it (the default), or from ``/tractor/odom`` (``measured_against="odom"``: what the
        localisation said, which is all a real tractor's bag has)."""
        if measured_against is None:
            measured_against = "ground_truth" if self._truth else "odom"
        rows = self._truth if measured_against == "ground_truth" else self._odom
        self._decode_joint_messages()
        odom = _columns(rows, ("x", "y", "yaw", "speed"))
        ref = _columns(self._ref, ("x", "y"))
        joints = _columns(self._joints, ("steer_angle", "steer_rate"))
        keys = sorted({k for _, values in self._status for k in values})
        status = {k: np.array([values.get(k, np.nan) for _, values in self._status]) for k in keys}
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
            speed=odom[:, 4], steer_rate=joints[:, 2],
            status_t=np.array([t for t, _ in self._status], dtype=np.float64), status=status,
            measured_against=measured_against, engagements=list(self._engaged),
        )


def _columns(samples: list[Any], names: tuple[str, ...]) -> np.ndarray:
    """(N, 1 + len(names)): each sample's stamp [s] (exact from its integer ns, also for
    wall-clock stamps beyond 2^53 ns) and the named fields."""
    out = np.empty((len(samples), 1 + len(names)), dtype=np.float64)
    out[:, 0] = [s.stamp_ns / NS_PER_S for s in samples]
    for column, name in enumerate(names, start=1):
        out[:, column] = [getattr(s, name) for s in samples]
    return out


def _nearest_segments(points: np.ndarray, polyline: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For the finite ``points``: which they are, the index of each one's nearest segment of
    ``polyline`` and the distance to it [m], by an STR-tree of the segments."""
    import shapely

    tree = shapely.STRtree(shapely.linestrings(np.stack([polyline[:-1], polyline[1:]], axis=1)))  # the N-1 segments
    finite = np.flatnonzero(np.isfinite(points).all(axis=1))
    (which, segment), distance = tree.query_nearest(shapely.points(points[finite]), return_distance=True,
                                                    all_matches=False)
    order = np.argsort(which, kind="stable")
    return finite[which[order]], segment[order], distance[order]


def distance_to_polyline(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """Distance of each of ``points`` (M, 2) to the nearest point of ``polyline`` (N, 2) [m].

    Exact point-to-segment distances (GEOS), each point against its nearest segment found in an
    STR-tree of the segments: O(M log N). GEOS's distance to the whole line is O(N) per point,
    which on a field's plan (10^5 vertices) and a field's run (10^5-10^6 samples) took longer
    than the run; a brute force over every segment likewise.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    polyline = np.asarray(polyline, dtype=np.float64).reshape(-1, 2)
    if len(polyline) == 0:
        return np.full(len(points), np.nan)
    if len(polyline) == 1:
        return np.hypot(*(points - polyline[0]).T)
    result = np.full(len(points), np.nan)
    which, _, distance = _nearest_segments(points, polyline)
    result[which] = distance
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


def signed_cross_track(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """Signed distance of ``points`` to ``polyline`` [m]: positive left of the path (REP-103),
    the side taken from the nearest segment's direction."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    polyline = np.asarray(polyline, dtype=np.float64).reshape(-1, 2)
    if len(polyline) < 2:
        return distance_to_polyline(points, polyline)
    result = np.full(len(points), np.nan)
    which, segment, distance = _nearest_segments(points, polyline)
    start, end = polyline[segment], polyline[segment + 1]
    tangent, offset = end - start, points[which] - start
    side = np.sign(tangent[:, 0] * offset[:, 1] - tangent[:, 1] * offset[:, 0])
    result[which] = np.where(side < 0.0, -distance, distance)
    return result


@dataclass(frozen=True)
class ErrorSeries:
    """Per-odometry-sample errors [m]."""

    t: np.ndarray
    path_error: np.ndarray
    time_error: np.ndarray
    x_error: np.ndarray  # reference x - tractor x
    y_error: np.ndarray


def error_series(trace: Trace) -> ErrorSeries:
    """Per-sample errors of ``trace``, computed once per path (metrics and plots share them)."""
    key = (id(trace.path), trace.path.shape, trace.t.size)
    cached = trace.__dict__.get("_errors")
    if cached is not None and cached[0] == key:
        return cached[1]
    series = _error_series(trace)
    trace.__dict__["_errors"] = (key, series)
    return series


def _error_series(trace: Trace) -> ErrorSeries:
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
    figures = {
        "measured_against": trace.measured_against,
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
    cusps = cusp_figures(trace)
    if cusps is not None:
        figures["cusps"] = cusps
    excitation = excitation_figures(trace)
    if excitation is not None:
        figures["excitation"] = excitation
    return figures


EXCITATION_ENDS = {"complete": "played to its end", "area bound": "stopped at its area bound",
                   "playing": "still playing when the run ended"}


PROGRAMME_STATUS = ("programme_ended", "stopped_at_area_bound", "programme_time")  # an excitation status's keys


def excitation_figures(trace: Trace) -> dict[str, Any] | None:
    """How an excitation programme ended, from the controller's status trace
    (:func:`programme_end`); ``None`` for a run of another controller (its status has no programme)."""
    ended = trace.status.get("programme_ended")
    if ended is None or not np.isfinite(ended).any():
        return None
    none = np.full(ended.shape, np.nan)
    columns = [trace.status.get(key, none) for key in PROGRAMME_STATUS]
    return programme_end([row for row in zip(*(c.tolist() for c in columns)) if math.isfinite(row[0])])


def programme_end(statuses: list[tuple[float, float, float]]) -> dict[str, Any] | None:
    """How an excitation programme ended (docs/identification.md), from its statuses in order,
    each (``programme_ended``, ``stopped_at_area_bound``, ``programme_time``; NaN where absent):
    ``ended`` is "complete", "area bound" (it stopped before leaving its area, and its later
    steps were not driven) or "playing" (the run ended first), with the programme's time then
    [s]; ``None`` without statuses."""
    if not statuses:
        return None
    finished = next((row for row in statuses if row[0] == 1.0), None)
    row = finished if finished is not None else statuses[-1]
    how = "playing" if finished is None else ("area bound" if row[1] == 1.0 else "complete")
    return {"ended": how, "programme_time_s": row[2] if math.isfinite(row[2]) else None}


def excitation_line(figures: dict[str, Any]) -> str:
    """The run summary's line for an excitation programme's end (:func:`excitation_figures`)."""
    at = figures["programme_time_s"]
    line = f"excitation programme {EXCITATION_ENDS[figures['ended']]}" + (f" after {at:.1f} s" if at is not None else "")
    if figures["ended"] == "area bound":
        line += ": its later steps were not driven (widen `area` in the programme file, docs/identification.md)"
    return line


def cusp_figures(trace: Trace) -> dict[str, Any] | None:
    """How the controller met the plan's cusps, from its status (docs/controller.md,
    "Reversing"): cusps driven through, cusps stuck at, seconds waited. ``None`` for a run
    without cusps (its status carries no cusp figures)."""
    passed = trace.status.get("cusps_passed")
    if passed is None or not np.isfinite(passed).any():
        return None
    last = {key: float(np.nanmax(trace.status[key])) for key in ("cusps_passed", "cusps_stuck", "cusp_wait_s")}
    at_cusp = trace.status.get("at_cusp")
    return {"passed": int(last["cusps_passed"]), "stuck": int(last["cusps_stuck"]), "wait_s": last["cusp_wait_s"],
            "waiting_at_end": bool(at_cusp is not None and at_cusp.size and at_cusp[-1] == 1)}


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
