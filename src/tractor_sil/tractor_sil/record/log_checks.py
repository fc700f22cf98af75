"""Plausibility of a foreign log read through its column map (docs/real_logs.md, "What import
checks"): a time column whose unit or resolution cannot be right is refused; a heading, yaw rate
or steering angle that disagrees with the tractor's own motion is a one-line warning.

The motion checks compare each signal with another one it must agree with on a moving tractor
(no slip, flat ground), over windows of about a second, and decide by medians and residuals
of whole stretches so that GNSS noise and a few turns do not decide it:

- heading vs the track of the antenna's positions: psi = atan2(dn, de) (in reverse + pi);
- yaw rate vs the heading's derivative: omega = d psi / dt;
- steering angle (and an angle command) vs the curvature: delta = atan(L * omega / v).

Each is checked only when its signals are in the log and the tractor drives (and turns) enough.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from tractor_sil.record.column_map import TIME_UNITS, ColumnMap
from tractor_sil.record.log_table import LogError

MIN_STEP = 1e-4  # [s] a median step shorter than this (above 10 kHz) is no tractor's log
REPEATED = 0.05  # refuse a log whose time repeats on more than this share of its rows
WINDOW = 1.0  # [s] the span over which the motion checks difference positions and headings
MIN_MOVE = 0.5  # [m] per window: slower than 0.5 m/s is standing for the checks
MIN_TURN = np.radians(2.0)  # [rad/s] a window turns when its heading changes faster than this
MIN_WINDOWS = 20  # moving (turning) windows a check needs to say anything
HEADING_OFF = np.radians(10.0)  # [rad] median difference of heading and track worth a warning
FLIP_RATIO = 0.5  # a sign is wrong when the flipped signal's RMS residual is below this share


def check_time_steps(path: Path, time_ns: np.ndarray, lines: np.ndarray, cmap: ColumnMap,
                     header: list[str]) -> None:
    """Refuse a time column that does not advance (a stamp shared by many rows: whole seconds
    without their nanoseconds) or whose median step makes every row a segment or the rate
    implausible (milliseconds read as seconds)."""
    if len(time_ns) < 3:
        return
    steps = np.diff(time_ns)
    same = steps == 0
    t = cmap.time
    if same.mean() > REPEATED:
        i = int(np.flatnonzero(same)[0])
        shared = int(np.sum(time_ns == time_ns[i]))
        nano = [name for name in header if re.search(r"(^|[^a-z])(ns|nsec|nanos?)", name.lower())
                and name not in t.columns]
        if nano and not t.seconds:
            hint = f"; map its nanoseconds: time: {{seconds: '{t.column}', nanoseconds: '{nano[0]}'}}"
        else:
            hint = ("; the time needs a finer resolution than its rows (two columns: time: "
                    "{seconds: .., nanoseconds: ..})")
        raise LogError(f"{path}:{lines[i + 1]}: time does not advance ({shared} rows share the stamp "
                       f"{time_ns[i] / 1e9:.6f} s, {same.mean():.0%} of the rows repeat the one before){hint}")
    step = float(np.median(steps)) / 1e9
    if cmap.max_gap >= step >= MIN_STEP:
        return
    why = (f"longer than max_gap {cmap.max_gap:g} s: every row would be a segment of its own" if step > cmap.max_gap
           else f"a rate of {1.0 / step:.0f} Hz")
    hint = ""
    if not t.seconds and t.unit in TIME_UNITS:
        raw = step / TIME_UNITS[t.unit]
        fits = [u for u, f in TIME_UNITS.items() if min(cmap.max_gap, 1.0) >= raw * f >= 1e-3]
        if fits:
            hint = f"; is the time in {fits[0]}? (time: {{column: '{t.column}', unit: {fits[0]}}})"
    raise LogError(f"{path}: column '{'/'.join(t.columns)}' (time, unit {t.unit}): the median step between rows is "
                   f"{step:.6g} s, {why}{hint}")


def summarise_segments(segments: list[tuple[float, float]], shown: int = 3) -> str:
    """The segments relative to the first: all of a few, else the first ``shown`` and the longest."""
    t0 = segments[0][0]

    def span(a: float, b: float) -> str:
        return f"{a - t0:.2f}-{b - t0:.2f} s"

    if len(segments) <= shown + 1:
        return ", ".join(span(a, b) for a, b in segments)
    longest = max(segments, key=lambda s: s[1] - s[0])
    return (", ".join(span(a, b) for a, b in segments[:shown]) + f", ... ({len(segments) - shown} more); "
            f"the longest {span(*longest)}")


# --- the motion checks -------------------------------------------------------------------------


def _wrap(angle: np.ndarray) -> np.ndarray:
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


def _windows(time_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i, j) with t[j] about ``WINDOW`` after t[i] and no gap between."""
    j = np.searchsorted(time_s, time_s + WINDOW)
    i = np.flatnonzero(j < len(time_s))
    j = j[i]
    keep = (time_s[j] - time_s[i]) < 1.5 * WINDOW
    return i[keep], j[keep]


def _mean_angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.arctan2(np.sin(a) + np.sin(b), np.cos(a) + np.cos(b))


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def _flipped(x: np.ndarray, reference: np.ndarray) -> tuple[bool, float, float]:
    """``x`` fits ``-reference`` much better than ``reference``; the two RMS residuals."""
    straight, flipped = _rms(x - reference), _rms(x + reference)
    return flipped < FLIP_RATIO * straight, straight, flipped


def motion_warnings(time_s: np.ndarray, v: dict[str, np.ndarray], cmap: ColumnMap) -> list[str]:
    """One line per signal that disagrees with the tractor's motion. ``v`` holds the antenna's
    ``east``/``north`` and the ENU ``heading`` (before the lever arm is removed)."""
    warnings: list[str] = []
    if "east" not in v or len(time_s) < 2 * MIN_WINDOWS:
        return warnings
    i, j = _windows(time_s)
    de, dn = v["east"][j] - v["east"][i], v["north"][j] - v["north"][i]
    dt = time_s[j] - time_s[i]
    moving = np.hypot(de, dn) > MIN_MOVE * dt
    if moving.sum() < MIN_WINDOWS:
        return warnings
    i, j, dt = i[moving], j[moving], dt[moving]
    track = np.arctan2(dn[moving], de[moving])
    if "reverse" in v:
        track = np.where(v["reverse"][i] > 0.5, track + np.pi, track)
    heading = v.get("heading")
    if heading is not None and "heading" in cmap.signals:
        other = _wrap(np.pi / 2.0 - heading)  # the other convention: compass <-> ENU
        off = float(np.median(np.abs(_wrap(_mean_angle(heading[i], heading[j]) - track))))
        off_other = float(np.median(np.abs(_wrap(_mean_angle(other[i], other[j]) - track))))
        if off > HEADING_OFF:
            better = "enu" if cmap.heading_convention == "compass" else "compass"
            hint = (f"; convention: {better} fits it ({np.degrees(off_other):.1f} deg)" if off_other < off / 3.0
                    else "; check its column, unit and convention")
            warnings.append(f"heading ('{cmap.signals['heading'].column}', convention {cmap.heading_convention}): "
                            f"median {np.degrees(off):.1f} deg off the track of the positions over {len(i)} moving "
                            f"windows{hint}")
            if off_other < off / 3.0:
                heading = other
    if heading is None:
        return warnings
    turn = _wrap(heading[j] - heading[i]) / dt  # [rad/s] the heading's derivative over each window
    turning = np.abs(turn) > MIN_TURN
    if turning.sum() < MIN_WINDOWS:
        return warnings
    omega = turn
    if "yaw_rate" in v:
        # the gyro's mean over each window: its integral (trapezoids) over the window's length
        w = v["yaw_rate"]
        integral = np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(time_s))])
        gyro = (integral[j] - integral[i]) / dt
        flip, straight, flipped = _flipped(gyro[turning], turn[turning])
        if flip:
            warnings.append(_flip_line(cmap, "yaw_rate", "the heading's derivative", straight, flipped, "deg/s"))
        omega = -gyro if flip else gyro
    if "speed" not in v:
        return warnings
    speed = 0.5 * (np.abs(v["speed"][i]) + np.abs(v["speed"][j]))
    fast = turning & (speed > MIN_MOVE)
    if fast.sum() < MIN_WINDOWS:
        return warnings
    wheelbase = cmap.wheelbase or 2.5  # the sign does not depend on it
    curvature = omega[fast] / speed[fast] * np.sign(v["speed"][i][fast] + 1e-9)
    expected = np.arctan(curvature * wheelbase)
    for key in ("steering_angle", "steering_command"):
        if key not in v or (key == "steering_command" and cmap.command_kind == "rate"):
            continue
        mean = 0.5 * (v[key][i] + v[key][j])[fast]
        reference = curvature if key == "steering_command" and cmap.command_kind == "curvature" else expected
        flip, straight, flipped = _flipped(mean, reference)
        if flip:
            unit = "1/m" if reference is curvature else "deg"
            scale = 1.0 if unit == "1/m" else np.degrees(1.0)
            warnings.append(_flip_line(cmap, key, "the curvature of yaw rate / speed", straight * scale,
                                       flipped * scale, unit))
    return warnings


def _flip_line(cmap: ColumnMap, key: str, against: str, straight: float, flipped: float, unit: str) -> str:
    signal = cmap.command if key == "steering_command" else cmap.signals[key]
    conv = np.degrees(1.0) if unit == "deg/s" else 1.0
    return (f"{key} ('{signal.column}', scale {signal.scale:g}): turns against {against} (RMS residual "
            f"{straight * conv:.3g} {unit}, {flipped * conv:.3g} with its sign flipped); give {key} "
            f"scale: {-signal.scale:g}")
