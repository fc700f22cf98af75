"""Line acquisition: how a controller brings the tractor onto its line from a start beside it.

An autosteer is engaged off its line (the driver lines up by eye: tens of centimetres, a few
degrees) and must bring the tractor onto it: fast, without swinging through to the other side,
without sawing at the steering. From the trace alone (the true tractor where the bag has ground
truth, against the planned path), from the controller's first engagement:

* e(t): the signed cross-track error [m], positive left of the path (REP-103);
* the time to within a band b (5 cm and 2 cm): the first t from which |e| <= b for ``hold``
  seconds (1 s) without a break, counted from the engagement;
* the overshoot [m]: the largest excursion to the other side of the line than the start's,
  max(0, max(-side e)), over the acquisition window (from the engagement until the finest band
  is held: its time plus the hold; the rest of the trace when it never is). ``side`` is the sign
  of e at the start, or, for a start on the line with a heading error, of the first excursion
  out of the coarsest band;
* the steering effort over the same window: the RMS steering rate [rad/s] and the steering's
  travel, the integral of |phi'| dt [rad] (from the joints' steering rate, which a sensor's noise
  on the angle does not inflate; from the angle's differences when the joints carry no rate),
  and the largest |phi| [rad] (at the angle limit the controller asked for more).

A run that starts within the coarsest band and within ``ON_LINE_HEADING`` of the path's
direction started on the line: its figures are ``None`` and ``started_on_line`` says so.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from tractor_sil.analyse.metrics import Trace, _nearest_segments, signed_cross_track

ACQUISITION_BANDS = (0.05, 0.02)  # [m] within 5 cm, within 2 cm
ACQUISITION_HOLD = 1.0  # [s] the band must be held this long without a break
ON_LINE_HEADING = math.radians(2.0)  # [rad] a start within the coarsest band and this: on the line
FIRST_WINDOW = 30.0  # [s] the cross-track error is computed over this much first, doubled while unsettled


def band_key(band: float) -> str:
    """metrics.json's key of the time to within ``band`` [m], e.g. ``time_to_5cm_s``."""
    return f"time_to_{band * 100:g}cm_s"


def time_to_band(t: np.ndarray, error: np.ndarray, band: float, hold: float) -> float | None:
    """The first ``t`` [s] from which |error| <= ``band`` for ``hold`` seconds without a break
    (the hold ending within the data), or None."""
    inside = np.abs(error) <= band
    if not inside.any():
        return None
    # runs of consecutive samples inside: where each starts and where the next outside sample is
    edges = np.diff(np.concatenate([[0], inside.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    for start, end in zip(starts, ends):
        until = t[end] if end < t.size else t[-1]  # the run lasts until the next sample leaves the band
        if until - t[start] >= hold - 1e-9:
            return float(t[start])
    return None


def engagement_time(engaged: list[tuple[float, bool]], t0: float) -> float | None:
    """When the controller was first engaged [s] (``engaged``: (time, state) in order), ``t0``
    without any engagement record (a bag without ``/tractor/engaged``), None if never engaged."""
    if not engaged:
        return t0
    first = next((t for t, state in engaged if state), None)
    return None if first is None else max(first, t0)


def add_acquisition(metrics: dict[str, Any], trace: Trace) -> None:
    """``metrics["acquisition"]``: :func:`acquisition_figures` of a run tracking a path (none for
    an excitation programme, which tracks nothing)."""
    if "excitation" not in metrics:
        metrics["acquisition"] = acquisition_figures(trace)


def acquisition_figures(trace: Trace, bands: tuple[float, ...] = ACQUISITION_BANDS,
                        hold: float = ACQUISITION_HOLD) -> dict[str, Any] | None:
    """The acquisition figures of ``trace`` (module docstring), from its first engagement
    (``trace.engagements``, ``/tractor/engaged``); None without a path or odometry, or when the
    controller was never engaged."""
    if trace.t.size < 2 or len(trace.path) < 2:
        return None
    start_t = engagement_time(trace.engagements, float(trace.t[0]))
    if start_t is None:
        return None
    first = int(np.searchsorted(trace.t, start_t - 1e-9))
    if first >= trace.t.size - 1:
        return None
    figures: dict[str, Any] = {"start_time_s": float(trace.t[first] - trace.t[0]), "hold_s": hold}
    figures.update(_start_state(trace, first))
    on_line = abs(figures["initial_offset_m"]) <= max(bands) and abs(figures["initial_heading_error_rad"]) <= ON_LINE_HEADING
    figures["started_on_line"] = bool(on_line)
    keys = [band_key(b) for b in bands] + ["overshoot_m", "window_s", "steering_rate_rms_rad_s", "steering_travel_rad",
                                           "max_steering_angle_rad"]
    if on_line:
        return figures | dict.fromkeys(keys)
    t, error = _error_until_settled(trace, first, min(bands), hold)
    for band in bands:
        at = time_to_band(t, error, band, hold)
        figures[band_key(band)] = None if at is None else at - float(t[0])
    settled = figures[band_key(min(bands))]
    window_end = float(t[-1]) if settled is None else float(t[0]) + settled + hold
    within = t <= window_end + 1e-9
    outside = np.flatnonzero(np.abs(error) > max(bands))
    side = np.sign(error[0]) if abs(error[0]) > max(bands) or outside.size == 0 else np.sign(error[outside[0]])
    figures["overshoot_m"] = float(max(0.0, np.nanmax(-side * error[within])))
    figures["window_s"] = window_end - float(t[0])
    figures.update(_steering_effort(trace, float(t[0]), window_end))
    return figures


def _start_state(trace: Trace, index: int) -> dict[str, float]:
    """The start's offset from the path [m], heading error against the nearest segment [rad] and speed [m/s]."""
    point = np.array([[trace.x[index], trace.y[index]]])
    offset = float(signed_cross_track(point, trace.path)[0])
    _, segment, _ = _nearest_segments(point, trace.path)
    (ax, ay), (bx, by) = trace.path[segment[0]], trace.path[segment[0] + 1]
    heading = math.remainder(float(trace.yaw[index]) - math.atan2(by - ay, bx - ax), math.tau)
    speed = float(trace.speed[index]) if trace.speed.size > index else math.nan
    return {"initial_offset_m": offset, "initial_heading_error_rad": heading, "initial_speed_m_s": speed}


def _error_until_settled(trace: Trace, first: int, band: float, hold: float) -> tuple[np.ndarray, np.ndarray]:
    """(t, e) from sample ``first`` on, over a window doubled from ``FIRST_WINDOW`` until the
    finest band is held in it (or the trace ends): a field run's hours are not all measured."""
    span = FIRST_WINDOW
    while True:
        last = int(np.searchsorted(trace.t, trace.t[first] + span, side="right"))
        t = trace.t[first:last]
        error = signed_cross_track(np.column_stack([trace.x[first:last], trace.y[first:last]]), trace.path)
        if last >= trace.t.size or time_to_band(t, error, band, hold) is not None:
            return t, error
        span *= 2.0


def _steering_effort(trace: Trace, start: float, end: float) -> dict[str, float | None]:
    """RMS steering rate [rad/s], steering travel int |phi'| dt [rad] and max |phi| [rad] over [start, end]."""
    t, angle, rate = trace.steer_angle_t, trace.steer_angle, trace.steer_rate
    keep = (t >= start - 1e-9) & (t <= end + 1e-9)
    t, angle = t[keep], angle[keep]
    rate = rate[keep] if rate.size == keep.size else np.zeros(0)
    if t.size < 2:
        return {"steering_rate_rms_rad_s": None, "steering_travel_rad": None, "max_steering_angle_rad": None}
    if rate.size != t.size or not np.any(rate):  # no rate in the joints (a real log's): the angle's differences
        rate = np.gradient(angle, t)
    speed = np.abs(rate)
    travel = float(np.sum(0.5 * (speed[1:] + speed[:-1]) * np.diff(t)))  # trapezoids of |phi'|
    return {"steering_rate_rms_rad_s": float(math.sqrt(float(np.mean(rate * rate)))), "steering_travel_rad": travel,
            "max_steering_angle_rad": float(np.max(np.abs(angle)))}


def acquisition_lines(figures: dict[str, Any] | None) -> list[str]:
    """The run and report summaries' lines on the acquisition (none without figures)."""
    if not figures:
        return []
    start = (f"start {figures['initial_offset_m']:+.3f} m, {math.degrees(figures['initial_heading_error_rad']):+.1f} deg, "
             f"{figures['initial_speed_m_s']:.2f} m/s")
    if figures["started_on_line"]:
        return [f"acquisition: started on the line ({start})"]

    def seconds(key: str) -> str:
        value = figures.get(key)
        return "never" if value is None else f"{value:.2f} s"

    times = ", ".join(f"within {b * 100:g} cm (held {figures['hold_s']:g} s) {seconds(band_key(b))}" for b in ACQUISITION_BANDS)
    effort = ""
    if figures.get("steering_travel_rad") is not None:
        effort = (f"; steering rate RMS {math.degrees(figures['steering_rate_rms_rad_s']):.1f} deg/s, travel "
                  f"{math.degrees(figures['steering_travel_rad']):.1f} deg, max {math.degrees(figures['max_steering_angle_rad']):.1f} deg")
    return [f"acquisition from {start}: {times}", f"  overshoot {figures['overshoot_m'] * 100:.1f} cm{effort}"]
