"""What a fit reports: one parameter's value and 95 % interval, or the reason it has none, and each
model's :class:`FitReport`. A parameter the bag does not constrain (its interval wider than
:data:`USEFUL_HALF_WIDTH`, or no excitation at all) is reported with the reason instead of a
number.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

CONFIDENCE_Z = 1.959964  # two-sided 95 % of the normal distribution
RESOLUTION = 1e-4  # the narrowest interval, as a share of USEFUL_HALF_WIDTH
# Half-widths of a 95 % interval beyond which a parameter counts as not identified [SI units].
USEFUL_HALF_WIDTH = {
    "steer_dead_time": 0.05, "steer_lag": 0.1, "steer_backlash": math.radians(0.5), "steer_offset": math.radians(0.3),
    "steer_rate_limit": 0.2, "drive_dead_time": 0.1, "drive_lag": 0.15, "yaw_gain": 0.1,
    "understeer_gradient": 0.02, "side_slip": math.radians(0.5), "front_slip_share": 1.0,
    "steer_servo_dead_time": 0.05, "steer_servo_time_constant": 0.1, "steer_servo_second_time_constant": 0.1,
    "steer_servo_rate_limit": 0.2, "steer_servo_dead_band": math.radians(0.3), "steer_servo_offset": math.radians(0.3),
}
UNITS = {
    "steer_dead_time": "s", "steer_lag": "s", "steer_backlash": "rad", "steer_offset": "rad", "steer_rate_limit": "rad/s",
    "drive_dead_time": "s", "drive_lag": "s", "yaw_gain": "", "understeer_gradient": "s^2/m^2", "side_slip": "rad",
    "side_slip_downhill_azimuth": "rad", "front_slip_share": "",
    "steer_servo_dead_time": "s", "steer_servo_time_constant": "s", "steer_servo_second_time_constant": "s",
    "steer_servo_rate_limit": "rad/s", "steer_servo_dead_band": "rad", "steer_servo_offset": "rad",
}
DISPLAY = {"rad": ("deg", math.degrees(1.0)), "rad/s": ("deg/s", math.degrees(1.0))}
# Each fit's parameters, in the order of its estimates.
FIT_PARAMETERS = {
    "steering": ("steer_dead_time", "steer_lag", "steer_backlash", "steer_rate_limit"),
    "drive": ("drive_dead_time", "drive_lag"),
    "yaw": ("steer_offset", "yaw_gain", "understeer_gradient", "side_slip", "side_slip_downhill_azimuth",
            "front_slip_share"),
    "steering_servo": ("steer_servo_dead_time", "steer_servo_time_constant", "steer_servo_second_time_constant",
                       "steer_servo_rate_limit", "steer_servo_dead_band", "steer_servo_offset"),
}


@dataclass(frozen=True)
class Estimate:
    """One identified parameter: its value and 95 % interval, or why it has none."""

    name: str
    value: float | None
    low: float | None = None
    high: float | None = None
    reason: str = ""

    @property
    def identified(self) -> bool:
        return self.value is not None

    def as_json(self) -> dict[str, Any]:
        if self.value is None:
            return {"identified": False, "reason": self.reason, "unit": UNITS.get(self.name, "")}
        out: dict[str, Any] = {"identified": True, "value": self.value, "interval_95": [self.low, self.high],
                               "unit": UNITS.get(self.name, "")}
        if self.reason:
            out["note"] = self.reason
        return out


@dataclass
class FitReport:
    """One model's fit: its estimates, quality and the traces for the figure."""

    name: str
    estimates: list[Estimate]
    nrmse_train: float | None = None
    nrmse_held_out: float | None = None
    samples: int = 0
    t: np.ndarray | None = None
    measured: np.ndarray | None = None
    modelled: np.ndarray | None = None
    held_out: np.ndarray | None = None
    notes: list[str] = field(default_factory=list)
    details: dict[str, Any] = field(default_factory=dict)  # more of the fit for identify.json (e.g. both lag orders)

    def as_json(self) -> dict[str, Any]:
        return {"nrmse_train": self.nrmse_train, "nrmse_held_out": self.nrmse_held_out, "samples": self.samples,
                "notes": self.notes, **self.details}


def _estimate(name: str, value: float, sigma: float, lower: float = -math.inf, reason_if_wide: str = "",
              upper: float | None = None) -> Estimate:
    """The estimate with its 95 % interval ``value +- z sigma`` (not below ``lower``), or with
    ``upper`` (a value at its lower bound, :func:`profile_upper_end`) the one-sided ``[lower, upper]``."""
    unit, factor = DISPLAY.get(UNITS[name], (UNITS[name], 1.0))
    if upper is not None:
        if 0.5 * (upper - value) > USEFUL_HALF_WIDTH[name]:
            return Estimate(name, None, reason=f"the bag bounds it only to below {upper * factor:.3g} {unit} "
                                               f"(95 %){reason_if_wide}".replace("  ", " "))
        return Estimate(name, float(value), float(lower if math.isfinite(lower) else value), float(upper), reason=(
            "at its bound: a one-sided 95 % interval (the fit's profile)"))
    # Never narrower than the optimiser's resolution (a noise-free bag fits to its tolerance only).
    half = max(CONFIDENCE_Z * sigma, RESOLUTION * USEFUL_HALF_WIDTH[name])
    if not math.isfinite(half):
        return Estimate(name, None, reason=f"the bag does not constrain it (its 95 % interval is unbounded){reason_if_wide}")
    if half > USEFUL_HALF_WIDTH[name]:
        width = f"+-{half * factor:.3g} {unit}".strip()
        return Estimate(name, None, reason=f"the bag constrains it only to {width} (95 %){reason_if_wide}")
    return Estimate(name, float(value), float(max(lower, value - half)), float(value + half))


def _not_identified(names: Sequence[str], reason: str) -> list[Estimate]:
    return [Estimate(name, None, reason=reason) for name in names]
