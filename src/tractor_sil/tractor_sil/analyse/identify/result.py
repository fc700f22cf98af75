"""The fits of one :class:`Signals` gathered into an :class:`Identification`: its estimates, the
improved controller's numbers and the realism profile's values. A fit the optimiser cannot do
names its parameters as not identified instead of ending the identification. A new model's fit
joins :func:`identify_signals` (and its parameters FIT_PARAMETERS).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from tractor_sil.analyse.identify.drive import fit_drive
from tractor_sil.analyse.identify.estimates import FIT_PARAMETERS, Estimate, FitReport, _not_identified
from tractor_sil.analyse.identify.servo_fit import fit_servo
from tractor_sil.analyse.identify.signals import AngleSignals, Signals
from tractor_sil.analyse.identify.steering import fit_steering
from tractor_sil.analyse.identify.yaw import fit_yaw

GOOD_NRMSE = 0.05  # the steering and drive models' held-out NRMSE on a good bag stays below this
NOISE_MARGIN = 1.5  # an angle servo whose held-out error is within this many times the sensor's noise floor is as good as the log allows
# The angle servo's keys (dynamics_node) and the ranges a realism profile takes them in.
SERVO_RANGES = {"steer_servo_dead_time": (0.0, 2.0), "steer_servo_time_constant": (0.0, 5.0),
                "steer_servo_second_time_constant": (0.0, 5.0), "steer_servo_rate_limit": (0.0, 10.0),
                "steer_servo_dead_band": (0.0, 0.1), "steer_servo_offset": (-0.2, 0.2)}
SERVO_ALONE_SHOWN = ("steer_servo_dead_time", "steer_servo_time_constant", "steer_servo_second_time_constant")
SERVO_SPEED_LEAD = 0.04  # [s] the speed servo's own share of improved_speed_lead (ImprovedParams' default)


@dataclass
class Identification:
    """Everything ``identify`` found in one bag."""

    bag: str
    fits: list[FitReport]
    notes: list[str]
    duration_s: float
    wall_time_s: float = 0.0  # reading the bag and fitting
    cpu_time_s: float = 0.0  # the same in CPU time of this process
    command_interface: str = "float64"  # the interface the identified tractor is to be run with
    replay: dict[str, Estimate] = field(default_factory=dict)  # a foreign log's servo as the simulator replays it
    tractor: dict[str, float] = field(default_factory=dict)  # the tractor's parameters its log states (wheelbase)

    @property
    def estimates(self) -> dict[str, Estimate]:
        return {e.name: e for fit in self.fits for e in fit.estimates}

    def profile_estimate(self, name: str) -> Estimate:
        """What identified.yaml writes for ``name``: the replayed servo's (:func:`identify_angle_signals`),
        else the estimate itself."""
        return self.replay.get(name) or self.estimates[name]

    def value(self, name: str) -> float | None:
        estimate = self.estimates.get(name)
        return None if estimate is None else estimate.value

    def controller_numbers(self) -> dict[str, float]:
        """The improved controller's two numbers from what was identified (docs/plant.md): the
        steering's delay (dead time plus lag) and the speed look-ahead (drive dead time plus lag
        plus the servo's share)."""
        out = {}
        dead, lag = self.value("steer_dead_time"), self.value("steer_lag")
        if dead is not None and lag is not None:
            out["improved_actuation_delay"] = round(dead + lag, 4)
        servo = [self.value(name) for name in
                 ("steer_servo_dead_time", "steer_servo_time_constant", "steer_servo_second_time_constant")]
        if all(value is not None for value in servo):  # the angle servo's delay: its dead time and both lags
            out["improved_actuation_delay"] = round(sum(value for value in servo if value is not None), 4)
        drive_dead, drive_lag = self.value("drive_dead_time"), self.value("drive_lag")
        if drive_lag is not None:
            out["improved_speed_lead"] = round((drive_dead or 0.0) + drive_lag + SERVO_SPEED_LEAD, 4)
        return out

    def profile_values(self) -> dict[str, float]:
        """The realism parameters (dynamics_node) this identification gives."""
        out = {}
        for name in ("steer_dead_time", "steer_lag", "steer_backlash", "steer_offset", "drive_dead_time", "drive_lag"):
            value = self.value(name)
            if value is not None:
                limit = 0.2 if name in ("steer_backlash", "steer_offset") else 2.0
                out[name] = round(float(min(max(value, -limit if name == "steer_offset" else 0.0), limit)), 5)
        for name, (low, high) in SERVO_RANGES.items():
            value = self.profile_estimate(name).value if name in self.estimates else None
            if value is not None:
                out[name] = round(float(min(max(value, low), high)), 5) + 0.0  # no -0.0 in the profile
        return out

    def doubtful(self, fit: FitReport) -> str | None:
        """Why ``fit``'s values cannot be trusted on this bag, or None: it identified nothing, or
        (steering, drive) its held-out NRMSE is above :data:`GOOD_NRMSE`."""
        if not any(e.identified for e in fit.estimates):
            return "identified nothing"
        if fit.name in ("steering", "drive") and (fit.nrmse_held_out or 0.0) > good_nrmse(fit):
            return f"NRMSE {fit.nrmse_held_out:.3f} on the held-out blocks"
        return None

    @property
    def all_doubtful(self) -> bool:
        """Every model doubtful: a profile written from it would be a guess (``identify`` writes
        nothing then, unless ``--force``)."""
        return all(self.doubtful(fit) is not None for fit in self.fits)

    def as_json(self) -> dict[str, Any]:
        return {
            "bag": self.bag,
            "duration_s": self.duration_s,
            "wall_time_s": self.wall_time_s,
            "cpu_time_s": self.cpu_time_s,
            "parameters": {name: e.as_json() for name, e in self.estimates.items()},
            "fits": {fit.name: fit.as_json() for fit in self.fits},
            "controller_node": self.controller_numbers(),
            "notes": self.notes,
        }


def good_nrmse(fit: FitReport) -> float:
    """The held-out NRMSE below which ``fit`` explains its bag: GOOD_NRMSE, or for an angle servo
    NOISE_MARGIN times its sensor's noise floor if larger (a 0.1 deg resolution dominates the
    error of small steering: the model is then as good as the log can show)."""
    return max(GOOD_NRMSE, NOISE_MARGIN * float(fit.details.get("noise_floor_nrmse", 0.0)))


def _guarded(name: str, fit: Callable[[Any], FitReport], signals: Signals | AngleSignals) -> FitReport:
    """One model's fit; a fit the optimiser cannot do (degenerate data) names its parameters
    as not identified instead of ending the whole identification."""
    try:
        return fit(signals)
    except (ValueError, FloatingPointError, np.linalg.LinAlgError) as exc:
        return FitReport(name, _not_identified(FIT_PARAMETERS[name], f"the {name} fit failed on this bag: {exc}"))


def identify_angle_signals(signals: AngleSignals, bag: str = "<signals>") -> Identification:
    """The angle servo of an angle-commanded steering (:mod:`.servo_fit`), to be run with the
    ackermann interface."""
    started = time.perf_counter()
    fits = [_guarded("steering_servo", fit_servo, signals)]
    replay: dict[str, Estimate] = {}
    if signals.plant_servo is not None and not math.isfinite(signals.plant_rate):
        # A foreign log: the servo alone is the tractor's own (what the table reports, its
        # intervals about the tractor); fitted through the simulator's steering-rate servo, it
        # is what identified.yaml replays: that PI servo is no pure delay (its zero lets a step
        # overshoot), so the fit through it moves dead time into lag to make the wheels follow.
        through = fits[0]
        fits = [_guarded("steering_servo", fit_servo, replace(signals, plant_servo=None))]
        replay = {e.name: e for e in through.estimates}
        values = {e.name: e.value for e in through.estimates}
        fits[0].details["simulator"] = {"values": values, "nrmse_held_out": through.nrmse_held_out,
                                        "order": through.details.get("order")}
        if all(values.get(name) is not None for name in SERVO_ALONE_SHOWN):
            fits[0].notes.append(
                "the servo alone is reported (the tractor's own figures); identified.yaml carries it as fitted "
                "through the simulator's steering-rate servo, which makes the simulated wheels follow the log: dead "
                f"time {values['steer_servo_dead_time']:.3f} s, lags {values['steer_servo_time_constant']:.3f} s and "
                f"{values['steer_servo_second_time_constant']:.3f} s (identify.json: simulator)")
    notes = list(signals.notes) + [note for fit in fits for note in fit.notes]
    notes += [f"the steering servo model leaves NRMSE {fit.nrmse_held_out:.3f} on the held-out blocks (a good bag: "
              f"below {good_nrmse(fit):.3g}, the larger of {GOOD_NRMSE:g} and {NOISE_MARGIN:g} times the angle "
              "sensor's noise floor): its values are doubtful (docs/real_logs.md)"
              for fit in fits if (fit.nrmse_held_out or 0.0) > good_nrmse(fit)]
    result = Identification(bag, fits, notes, signals.duration, command_interface="ackermann", replay=replay,
                            tractor=dict(signals.tractor))
    result.wall_time_s = time.perf_counter() - started
    return result


def identify_signals(signals: Signals, bag: str = "<signals>") -> Identification:
    started = time.perf_counter()
    fits = [_guarded(name, fit, signals) for name, fit in (("steering", fit_steering), ("drive", fit_drive), ("yaw", fit_yaw))]
    notes = list(signals.notes) + [note for fit in fits for note in fit.notes]
    notes += [f"the {fit.name} model leaves NRMSE {fit.nrmse_held_out:.3f} on the held-out blocks (a good bag: below "
              f"{GOOD_NRMSE:g}): it does not explain this bag well, so its values are doubtful (docs/identification.md, 2)"
              for fit in fits if fit.name in ("steering", "drive") and (fit.nrmse_held_out or 0.0) > GOOD_NRMSE]
    result = Identification(bag, fits, notes, signals.duration)
    result.wall_time_s = time.perf_counter() - started
    return result
