"""The scores of a validation: per window and overall, the NRMSE of the steering angle, the yaw
rate and the heading, and the position drift at each window's end.

NRMSE is identify's (:func:`tractor_sil.analyse.identify.models.nrmse`): the RMS of the
simulated minus the logged signal over the samples scored, divided by the logged signal's
standard deviation over every scored sample of the log (all windows), so a window's NRMSE and
the overall one share one scale: 0 the simulator reproduces the log, 1 it does no better than
the log's mean.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tractor_sil.analyse.identify.models import nrmse
from tractor_sil.analyse.validate.simulate import WARM_UP, Simulated, Window, wrap

# The scored signals: (key, words, unit printed, factor from SI to it)
SIGNALS = (("steering_angle", "steering angle", "deg", math.degrees(1.0)),
           ("yaw_rate", "yaw rate", "deg/s", math.degrees(1.0)),
           ("heading", "heading", "deg", math.degrees(1.0)))


@dataclass
class WindowResult:
    """One window: the logged and simulated signals at the log's stamps, and its scores."""

    window: Window
    start_s: float  # from the bag's first stamp
    duration_s: float
    odom_t: np.ndarray  # [s from the bag's first stamp]
    joint_t: np.ndarray
    logged: dict[str, np.ndarray]  # steering_angle (at joint_t), yaw_rate, heading, x, y (at odom_t)
    simulated: dict[str, np.ndarray]
    drift_m: float | None = None  # |simulated - logged position| at the window's last odometry sample [m]
    cross_drift_m: float | None = None  # its part across the logged heading (positive: the simulated tractor is left)
    nrmse: dict[str, float | None] = field(default_factory=dict)
    rms: dict[str, float | None] = field(default_factory=dict)  # [SI units]

    def error(self, key: str) -> np.ndarray:
        difference = self.simulated[key] - self.logged[key]
        return wrap(difference) if key == "heading" else difference


def compare_window(window: Window, simulated: Simulated, odom_t_ns: np.ndarray, odom: dict[str, np.ndarray],
                   joint_t_ns: np.ndarray, angle: np.ndarray, origin_ns: int) -> WindowResult:
    """The simulated signals at the log's stamps in [start, end] of ``window``, beside the logged ones."""
    in_odom = (odom_t_ns >= window.start_ns) & (odom_t_ns <= window.end_ns)
    in_joints = (joint_t_ns >= window.start_ns) & (joint_t_ns <= window.end_ns)
    sim_t = (simulated.t_ns - origin_ns) / 1e9
    ot, jt = (odom_t_ns[in_odom] - origin_ns) / 1e9, (joint_t_ns[in_joints] - origin_ns) / 1e9
    logged = {"steering_angle": angle[in_joints], "yaw_rate": odom["yaw_rate"][in_odom],
              "heading": odom["yaw"][in_odom], "x": odom["x"][in_odom], "y": odom["y"][in_odom]}
    sim = {"steering_angle": np.interp(jt, sim_t, simulated.angle), "yaw_rate": np.interp(ot, sim_t, simulated.yaw_rate),
           "heading": np.interp(ot, sim_t, simulated.yaw), "x": np.interp(ot, sim_t, simulated.x),
           "y": np.interp(ot, sim_t, simulated.y)}
    result = WindowResult(window, (window.start_ns - origin_ns) / 1e9, (window.end_ns - window.start_ns) / 1e9,
                          ot, jt, logged, sim)
    ex, ey = sim["x"][-1] - logged["x"][-1], sim["y"][-1] - logged["y"][-1]
    yaw = logged["heading"][-1]
    result.drift_m = float(math.hypot(ex, ey))
    result.cross_drift_m = float(-math.sin(yaw) * ex + math.cos(yaw) * ey)
    return result


def score(results: list[WindowResult], unscored: frozenset[str] = frozenset()) -> dict[str, dict[str, Any]]:
    """Each window's NRMSE and RMS, and the overall ones (NRMSE on one scale: the logged
    signal's spread over every scored sample), with the worst window; none for a signal in
    ``unscored`` (yaw_rate, heading, position: the log does not have it)."""
    overall: dict[str, dict[str, Any]] = {}
    for key, _, _, _ in SIGNALS:
        if key in unscored:
            for r in results:
                r.nrmse[key], r.rms[key] = None, None
            overall[key] = {"nrmse": None, "rms": None, "logged_std": None, "worst_window_nrmse": None,
                            "worst_window_start_s": None, "not_in_log": True}
            continue
        logged = np.concatenate([r.logged[key] for r in results])
        errors = [r.error(key) for r in results]
        every = np.concatenate(errors)
        modelled = logged + every  # the simulated signal, the heading's error wrapped
        bounds = np.cumsum([0] + [e.size for e in errors])
        for r, e, a, b in zip(results, errors, bounds[:-1], bounds[1:]):
            where = np.zeros(every.size, dtype=bool)
            where[a:b] = True
            r.rms[key] = float(np.sqrt(np.mean(e**2)))
            r.nrmse[key] = nrmse(logged, modelled, where)
        scored = [r for r in results if r.nrmse[key] is not None]
        worst = max(scored, key=lambda r: r.nrmse[key]) if scored else None
        overall[key] = {
            "nrmse": nrmse(logged, modelled, np.ones(every.size, dtype=bool)),
            "rms": float(np.sqrt(np.mean(every**2))),
            "logged_std": float(np.std(logged)),
            "worst_window_nrmse": worst.nrmse[key] if worst else None,
            "worst_window_start_s": worst.start_s if worst else None,
        }
    if "position" in unscored:
        for r in results:
            r.drift_m = r.cross_drift_m = None
        overall["position_drift"] = {"mean_m": None, "max_m": None, "worst_window_start_s": None,
                                     "max_across_m": None, "not_in_log": True}
        return overall
    drifts = [r.drift_m for r in results]
    worst_drift = max(results, key=lambda r: r.drift_m)
    overall["position_drift"] = {
        "mean_m": float(np.mean(drifts)), "max_m": float(max(drifts)), "worst_window_start_s": worst_drift.start_s,
        "max_across_m": float(max(abs(r.cross_drift_m) for r in results)),
    }
    return overall


@dataclass
class Validation:
    """What validate measured: the windows' scores and the overall ones."""

    bag: str
    profile: str
    window_s: float
    steering: str  # the steering command played, in words
    drive: str
    windows: list[WindowResult]
    overall: dict[str, dict[str, Any]]
    played_s: float  # the log's time the windows cover
    notes: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    wall_time_s: float = 0.0

    def as_json(self) -> dict[str, Any]:
        signals = [key for key, *_ in SIGNALS]
        return {
            "bag": self.bag, "profile": self.profile, "window_s": self.window_s, "warm_up_s": WARM_UP,
            "steering_command": self.steering, "drive": self.drive, "played_s": self.played_s,
            "nrmse_definition": "RMS of simulated minus logged over the samples scored, divided by the logged signal's "
                                "standard deviation over every scored sample (identify's NRMSE); heading errors wrapped",
            "overall": self.overall,
            "windows": [{"start_s": r.start_s, "duration_s": r.duration_s,
                         "nrmse": {key: r.nrmse[key] for key in signals}, "rms": {key: r.rms[key] for key in signals},
                         "drift_m": r.drift_m, "drift_across_m": r.cross_drift_m,
                         "samples": {"odometry": int(r.odom_t.size), "joints": int(r.joint_t.size)}}
                        for r in self.windows],
            "skipped": self.skipped, "notes": self.notes, "wall_time_s": self.wall_time_s,
        }
