"""The self-tuning PID of Fig. 5: K = K0 + scale * dK, dK from the fuzzy tuner."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import NamedTuple

from tractor_fuzzy_pid.fuzzy import INPUT_LIMIT, gain_tuner


@dataclass(frozen=True)
class FuzzyPidParams:
    """Gains, scales and limits of one self-tuning fuzzy PID loop.

    Attributes:
        kp0, ki0, kd0: Base gains (output unit per error unit, per error unit s, per error unit/s).
        kp_scale, ki_scale, kd_scale: How far the fuzzy tuner moves each gain (K = K0 + scale dK).
        error_range: |e| mapped to the edge of the input universe (PB / NB).
        error_rate_range: |e'| mapped to the edge of the input universe.
        output_limit: |u| saturation.
        integral_limit: |integral of e| clamp (anti-windup).
        derivative_tau: Time constant of the first-order derivative filter [s].
    """

    kp0: float
    ki0: float
    kd0: float
    kp_scale: float
    ki_scale: float
    kd_scale: float
    error_range: float
    error_rate_range: float
    output_limit: float
    integral_limit: float = math.inf
    derivative_tau: float = 0.05

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            positive = f.name in ("error_range", "error_rate_range", "output_limit", "integral_limit")
            ok = value > 0.0 if positive else value >= 0.0
            if not (isinstance(value, (int, float)) and not math.isnan(value) and ok):
                raise ValueError(
                    f"FuzzyPidParams.{f.name}: expected a number {'>' if positive else '>='} 0, got {value!r}"
                )
        if not math.isfinite(self.error_range) or not math.isfinite(self.error_rate_range):
            raise ValueError("FuzzyPidParams: error_range and error_rate_range must be finite")


class PidOutput(NamedTuple):
    """One step of the loop: the saturated output and the gains that produced it."""

    u: float
    kp: float
    ki: float
    kd: float
    error_rate: float
    saturated: bool


class SelfTuningFuzzyPid:
    """u = Kp e + Ki integral(e) + Kd e', with Kp, Ki, Kd retuned every step by Table 1.

    The derivative is filtered (first order, ``derivative_tau``); the integral stops while the
    output saturates in the direction of the error (conditional integration) and is clamped to
    ``integral_limit``.
    """

    def __init__(self, params: FuzzyPidParams, use_fuzzy: bool = True) -> None:
        self.params = params
        self.use_fuzzy = use_fuzzy
        self._tune = gain_tuner((params.kp_scale > 0.0, params.ki_scale > 0.0, params.kd_scale > 0.0))
        self.reset()

    def reset(self) -> None:
        self.integral = 0.0
        self.error_rate = 0.0
        self.previous_error: float | None = None

    def step(self, error: float, dt: float, feedforward: float = 0.0, integrand: float | None = None) -> PidOutput:
        """Advance by ``dt`` [s] with the new ``error``; ``feedforward`` is added before saturation.

        ``integrand`` is what the integral accumulates (default: ``error``). A loop whose error
        combines an offset with a rate-like term (the improved lateral loop's e_y + l e_psi)
        integrates the offset alone: the combination can be zero while the offset is not."""
        p = self.params
        rate = self.error_rate
        if self.previous_error is not None and dt > 0.0:
            raw_rate = (error - self.previous_error) / dt
            alpha = dt / (p.derivative_tau + dt)
            rate += alpha * (raw_rate - rate)
            self.error_rate = rate
        self.previous_error = error
        if self.use_fuzzy:
            scale = INPUT_LIMIT
            d_kp, d_ki, d_kd = self._tune(scale * error / p.error_range, scale * rate / p.error_rate_range)
            kp = p.kp0 + p.kp_scale * d_kp
            ki = p.ki0 + p.ki_scale * d_ki
            kd = p.kd0 + p.kd_scale * d_kd
            kp, ki, kd = (kp if kp > 0.0 else 0.0), (ki if ki > 0.0 else 0.0), (kd if kd > 0.0 else 0.0)
        else:
            kp, ki, kd = p.kp0, p.ki0, p.kd0
        limit, output_limit = p.integral_limit, p.output_limit
        integrated = error if integrand is None else integrand
        candidate = self.integral + integrated * dt
        candidate = -limit if candidate < -limit else (limit if candidate > limit else candidate)
        unsaturated = feedforward + kp * error + ki * candidate + kd * rate
        saturated = unsaturated > output_limit or unsaturated < -output_limit
        if not saturated or (unsaturated > 0.0) != (integrated > 0.0):
            self.integral = candidate  # conditional integration (anti-windup)
        u = feedforward + kp * error + ki * self.integral + kd * rate
        u = -output_limit if u < -output_limit else (output_limit if u > output_limit else u)
        return PidOutput(u, kp, ki, kd, rate, saturated)
