"""A bag's signals written as a tractor's CSV log through a column map: the inverse of
:mod:`tractor_sil.record.log_import`, so that the simulator can write logs with known values in
any ECU's columns, units and conventions (``tractor-sil export-log``).

One row per message of the bag's row clock (``/tractor/joint_states``, else ``/tractor/odom``,
else ``/tractor/imu/data``, else the steering command), at its header stamp; every other signal
is its topic's latest message at or before the row (what a logger holding the last value of
each input writes), an empty cell before its first one. Each value goes through the map
backwards: the antenna = the rear axle + R(yaw) (x, y), ENU yaw to the map's convention,
``raw = (value - offset) / scale`` in the map's unit. Numbers are written with ``repr`` (the
shortest text that reads back to the same double), the time as exact decimal fractions of its
integer nanoseconds, so export then import gives back the bag's values.
"""

from __future__ import annotations

import csv
import math
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tractor_sil.record.column_map import TIME_UNITS, ColumnMap, Signal, load_column_map
from tractor_sil.record.log_import import check_new_path
from tractor_sil.record.log_table import LOG_NODE, SIGNALS, LogError

ROW_CLOCKS = ("joint_states", "odom", "imu", "cmd_ackermann", "cmd_steer")


@dataclass
class ExportSummary:
    bag: Path
    rows: int
    columns: list[str]
    left_out: list[str]  # signals of the map the bag lacks
    out: Path
    delimiter: str = ","
    decimal: str = "."
    notes: list[str] = field(default_factory=list)

    def lines(self) -> list[str]:
        lines = [f"{self.bag}: {self.rows} rows (delimiter {self.delimiter!r}, decimal {self.decimal!r}), "
                 f"columns {', '.join(self.columns)}"]
        if self.left_out:
            lines.append(f"  left out (the bag lacks them): {', '.join(self.left_out)}")
        lines += [f"  note: {note}" for note in self.notes]
        lines.append(f"wrote {self.out}")
        return lines


@dataclass
class BagSignals:
    """Each signal of a bag as (stamps [ns], values) in SI."""

    series: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    clocks: dict[str, np.ndarray] = field(default_factory=dict)  # topic key -> its stamps
    identity: dict[str, Any] = field(default_factory=dict)  # log_import's, when the bag is an imported log


def _yaw(q: Any) -> tuple[float, float, float]:
    """(roll, pitch, yaw) of a quaternion (ZYX)."""
    x, y, z, w = q.x, q.y, q.z, q.w
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    return roll, pitch, math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def read_bag_signals(bag: Path) -> BagSignals:
    """The contract topics of ``bag`` an export can write, as arrays."""
    from tractor_common.messages import parameters_from_msg, stamp_from_msg
    from tractor_common.topics import STEER_JOINT, TOPIC_BY_KEY, WHEEL_JOINT
    from tractor_sil.record.bag import read_bag
    from tractor_sil.record.identity import resolve_bag

    keys = ("odom", "joint_states", "cmd_ackermann", "cmd_steer", "cmd_drive", "imu", "engaged", "parameters")
    names = {TOPIC_BY_KEY[k].name: k for k in keys}
    rows: dict[str, list[tuple[Any, ...]]] = {k: [] for k in keys}
    out = BagSignals()
    opened = read_bag(resolve_bag(bag), names)
    offset = opened.log_offset_ns  # the unstamped topics' log times onto the stamps' clock (a runner bag's epoch)
    for message in opened.messages:
        key, msg = names[message.topic], message.message
        if key == "odom":
            p, t = msg.pose.pose, msg.twist.twist
            rows[key].append((stamp_from_msg(msg.header.stamp), p.position.x, p.position.y, _yaw(p.orientation)[2],
                              t.linear.x, t.angular.z))
        elif key == "joint_states":
            names_ = list(msg.name)
            steer = float(msg.position[names_.index(STEER_JOINT)]) if STEER_JOINT in names_ else math.nan
            wheel = (float(msg.velocity[names_.index(WHEEL_JOINT)])
                     if WHEEL_JOINT in names_ and len(msg.velocity) > names_.index(WHEEL_JOINT) else math.nan)
            rows[key].append((stamp_from_msg(msg.header.stamp), steer, wheel))
        elif key == "cmd_ackermann":  # in force from when it was sent (its stamp is the odometry it answers,
            # which a localisation's latency delivered later): an ECU logs the target it has at each row
            rows[key].append((message.log_time_ns - offset, float(msg.drive.steering_angle), float(msg.drive.speed)))
        elif key in ("cmd_steer", "cmd_drive", "engaged"):
            rows[key].append((message.log_time_ns - offset, float(msg.data)))
        elif key == "imu":
            roll, pitch, _ = _yaw(msg.orientation)
            known = msg.orientation_covariance[0] >= 0.0
            rows[key].append((stamp_from_msg(msg.header.stamp), roll if known else math.nan,
                              pitch if known else math.nan, float(msg.angular_velocity.z)))
        elif key == "parameters":
            document = parameters_from_msg(msg)
            if document["node"] == LOG_NODE:
                out.identity = document["parameters"]
    fields = {"odom": ("east", "north", "yaw", "speed", "yaw_rate"), "joint_states": ("steering_angle", "wheel_speed"),
              "cmd_ackermann": ("command_angle", "speed_command"), "cmd_steer": ("command_rate",),
              "cmd_drive": ("drive_command",), "imu": ("roll", "pitch", "imu_yaw_rate"), "engaged": ("engaged",)}
    for key, names_of in fields.items():
        if not rows[key]:
            continue
        array = np.asarray(rows[key], dtype=np.float64)
        order = np.argsort(array[:, 0], kind="stable")
        stamps = np.asarray([rows[key][i][0] for i in order], dtype=np.int64)
        out.clocks[key] = stamps
        for j, name in enumerate(names_of):
            values = array[order, j + 1]
            if np.isfinite(values).any():
                out.series[name] = (stamps, values)
    return out


def held(series: tuple[np.ndarray, np.ndarray], at: np.ndarray) -> np.ndarray:
    """The latest value at or before each of ``at`` (NaN before the first)."""
    stamps, values = series
    index = np.searchsorted(stamps, at, side="right") - 1
    return np.where(index >= 0, values[np.maximum(index, 0)], math.nan)


def _other(values: tuple[Any, ...]) -> Any:
    """A value that is none of ``values`` (what a disengaged state or forward gear is written as)."""
    numbers = [v for v in values if isinstance(v, (int, float)) and not isinstance(v, bool)]
    if 0 not in numbers:
        return 0
    return int(max(numbers)) + 1


def _fixed(ns: int, digits: int) -> str:
    """``ns`` in units of 10^-digits s... written exactly: 1234567890123 ns, 9 digits -> 1234.567890123."""
    if digits == 0:
        return str(ns)
    whole, fraction = divmod(ns, 10**digits)
    return f"{whole}.{fraction:0{digits}d}"


def iso_text(ns: int) -> str:
    """Epoch nanoseconds as ISO 8601 UTC, every nanosecond kept: 2024-05-01T12:00:00.020000000Z."""
    import datetime

    seconds, fraction = divmod(ns, 1_000_000_000)
    when = datetime.datetime.fromtimestamp(seconds, datetime.timezone.utc)
    return f"{when:%Y-%m-%dT%H:%M:%S}.{fraction:09d}Z"


def export_columns(signals: BagSignals, cmap: ColumnMap) -> tuple[dict[str, list[str]], list[str], np.ndarray]:
    """The CSV's columns (name -> cells) and the map's signals the bag lacks."""
    row_key = next((k for k in ROW_CLOCKS if k in signals.clocks), None)
    if row_key is None:
        raise LogError("the bag holds none of /tractor/joint_states, /tractor/odom, /tractor/imu/data and the "
                       "steering commands: nothing to export")
    at = signals.clocks[row_key]
    s = signals.series
    columns: dict[str, list[str]] = {}
    left_out: list[str] = []

    def cells(values: np.ndarray) -> list[str]:
        texts = ["" if not math.isfinite(x) else repr(float(x)) for x in values.tolist()]
        return [t.replace(".", ",") for t in texts] if cmap.decimal == "," else texts

    # an imported log's bag holds zeros where its log had no signal (a twist's yaw rate): left out
    absent = set(SIGNALS) - set(signals.identity.get("signals_present", SIGNALS))

    def put(signal: Signal, si: np.ndarray | None) -> None:
        if si is None or signal.name in absent:
            left_out.append(signal.name)
        else:
            columns[signal.column] = cells(signal.from_si(si))

    def get(name: str) -> np.ndarray | None:
        return held(s[name], at) if name in s else None

    if cmap.time is not None:
        t = cmap.time
        if t.seconds:
            columns[t.seconds] = [str(ns // 1_000_000_000) for ns in at.tolist()]
            columns[t.nanoseconds] = [str(ns % 1_000_000_000) for ns in at.tolist()]
        elif t.unit == "iso":
            columns[t.column] = [iso_text(int(ns)) for ns in at.tolist()]
        else:
            digits = 9 - round(-math.log10(TIME_UNITS[t.unit]))  # ns in s: 9 digits, in ms: 6, in ns: 0
            texts = [_fixed(int(ns), digits) for ns in at.tolist()]
            columns[t.column] = [x.replace(".", ",") for x in texts] if cmap.decimal == "," else texts
    reverse = get("speed") if cmap.direction is not None else None
    for name, signal in cmap.signals.items():
        if name == "heading":
            yaw = get("yaw")
            heading = None if yaw is None else (
                (np.pi / 2.0 - yaw) % (2.0 * np.pi) if cmap.heading_convention == "compass" else yaw)
            put(signal, heading)
        elif name in ("speed", "speed_command"):
            speed = get("speed" if name == "speed" else "speed_command")
            if name == "speed_command" and speed is None:
                speed = get("drive_command")
            put(signal, None if speed is None else (np.abs(speed) if reverse is not None else speed))
        elif name == "yaw_rate":
            put(signal, get("yaw_rate") if "yaw_rate" in s else get("imu_yaw_rate"))
        else:
            put(signal, get(name))
    if cmap.command is not None:
        if cmap.command_kind == "rate":
            command = get("command_rate")
        else:
            angle = get("command_angle")
            command = angle if cmap.command_kind == "angle" or angle is None else np.tan(angle) / cmap.wheelbase
        put(cmap.command, command)
    if cmap.position is not None:
        x, y, yaw = get("east"), get("north"), get("yaw")
        if x is None or y is None or yaw is None or "position" in absent:
            left_out.append("position")
        else:
            ax, ay = cmap.antenna[0], cmap.antenna[1]
            east, north = x + np.cos(yaw) * ax - np.sin(yaw) * ay, y + np.sin(yaw) * ax + np.cos(yaw) * ay
            if cmap.geodetic:
                east, north = _geodetic(east, north, cmap, signals)
            else:  # the log's frame: the odom frame moved to its origin there (an imported log's, as it was)
                e0, n0 = cmap.local_origin or signals.identity.get("origin_east_north") or (0.0, 0.0)
                east, north = east + e0, north + n0
            for signal, value in zip(cmap.position, (east, north)):
                put(signal, value)
    for key, spec, series in (("engaged", cmap.engaged, get("engaged")), ("direction", cmap.direction, reverse)):
        if spec is None:
            continue
        if series is None or key in absent:
            left_out.append(key)
            continue
        on = series > 0.5 if key == "engaged" else series < 0.0
        columns[spec[0]] = [("" if not math.isfinite(v) else str(spec[1][0] if o else _other(spec[1])))
                            for v, o in zip(series.tolist(), on.tolist())]
    return columns, left_out, at


def _geodetic(east: np.ndarray, north: np.ndarray, cmap: ColumnMap, signals: BagSignals) -> tuple[np.ndarray, np.ndarray]:
    from tractor_dynamics.driver_sensors import LocalTangentPlane

    origin = cmap.origin or signals.identity.get("origin")
    if not origin:
        raise LogError("position: latitude/longitude columns need the odom frame's origin: give "
                       "origin: {latitude: .., longitude: ..} in the column map")
    latitude, longitude, _ = LocalTangentPlane(float(origin[0]), float(origin[1]), 0.0).to_geodetic(
        east, north, np.zeros_like(east))
    return np.asarray(latitude, dtype=float), np.asarray(longitude, dtype=float)


def export_log(bag: Path, column_map: Path, out: Path) -> ExportSummary:
    """``tractor-sil export-log``: write ``bag``'s signals as the CSV ``out`` through ``column_map``."""
    out = Path(out)
    if out.exists():
        raise LogError(f"--out {out}: exists already; choose another --out for the log")
    check_new_path(out, "log")
    cmap = load_column_map(column_map)
    if cmap.time is None:
        raise LogError(f"{column_map}: the column map has no 'time' (e.g. time: {{column: t, unit: s}})")
    signals = read_bag_signals(bag)
    try:
        columns, left_out, at = export_columns(signals, cmap)
    except LogError as exc:
        raise LogError(f"{bag}: {exc}") from None
    delimiter = export_delimiter(cmap, signals)
    out.parent.mkdir(parents=True, exist_ok=True)
    handle, scratch = tempfile.mkstemp(prefix=f".{out.name}.", dir=out.parent)
    try:
        with os.fdopen(handle, "w", encoding="utf-8", newline="") as stream:
            writer = csv.writer(stream, delimiter=delimiter, lineterminator="\n")
            writer.writerow(list(columns))
            writer.writerows(zip(*columns.values()))
        os.replace(scratch, out)
    finally:
        if os.path.exists(scratch):
            os.unlink(scratch)
    return ExportSummary(Path(bag), len(at), list(columns), left_out, out, delimiter, cmap.decimal)


def export_delimiter(cmap: ColumnMap, signals: BagSignals) -> str:
    """The map's delimiter; without one, that of the log the bag was imported from; else ','
    (';' beside a decimal comma)."""
    if cmap.delimiter:
        return cmap.delimiter
    logged = signals.identity.get("delimiter")
    if logged and not (logged == "," and cmap.decimal == ","):
        return str(logged)
    return ";" if cmap.decimal == "," else ","
