"""The steering ECU's angle servo: how a real autosteer tractor follows a steering-angle target
(docs/plant.md, "The angle servo").

An autosteer ECU closes its own loop on the wheel angle: it compares the target with the
kingpin sensor and opens a PWM-driven proportional hydraulic valve; the cylinder's speed follows
the valve's opening (the lag), the valve and the ECU's cycle add a dead time, the pump's flow
caps the speed (the rate limit), and a closed centre keeps the valve shut for small errors (the
dead band). Each physics step dt, for a target held since the last command::

    u(t) = target(t - Td)           the latest target held, delayed (a fraction of a step by
                                    linear interpolation between two steps' held targets)
    e    = u + o - phi              o: where the servo settles minus its target
    r*   = 0                                         if |e| <= d
         = clip(e (1 - exp(-dt / tau1)) / dt, -R, R)  otherwise (first order, exact per step)
    first order  (tau2 = 0): phi' = r*
    second order (tau2 > 0): r <- r + (r* - r)(1 - exp(-dt / tau2)); phi' = clip(r, -R, R)

phi' is the steering-rate command the plant gets (the plant still enforces its own angle and
rate limits). The identification of angle-commanded steering simulates exactly this model at a
log's sample period. Pure arithmetic: no ROS, no clock of its own.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, fields

NO_TARGET = None  # before the first target the servo holds the wheels


@dataclass(frozen=True)
class SteeringServoParams:
    """The angle servo (``steer_servo_*`` realism parameters).

    Attributes:
        time_constant: tau1 [s], the first (or only) lag; 0: no servo (an angle target is a move
            planned at the commanded angle velocity, the simulator's behaviour without it).
        second_time_constant: tau2 [s], the second lag (of the valve's spool); 0: first order.
        dead_time: Td [s], from a target to the valve's first response.
        rate_limit: R [rad/s], the cylinder's top speed; 0: the tractor's ``max_steer_rate``.
        dead_band: d [rad], half-width: the valve stays closed while |e| <= d.
        offset: o [rad], where the servo settles minus its target (the ECU's zero against the
            sensor's).
    """

    time_constant: float = 0.0
    second_time_constant: float = 0.0
    dead_time: float = 0.0
    rate_limit: float = 0.0
    dead_band: float = 0.0
    offset: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and (f.name == "offset" or value >= 0.0)):
                bound = "finite" if f.name == "offset" else "finite and >= 0"
                raise ValueError(f"SteeringServoParams.{f.name}: expected a number {bound}, got {value!r}")

    @property
    def enabled(self) -> bool:
        return self.time_constant > 0.0

    @property
    def actuation_delay(self) -> float:
        """Td + tau1 + tau2 [s]: how long the wheels lag a ramp of targets (the dead time plus
        the first moment of the lags' impulse response), what a controller's Smith predictor is
        told (``improved_actuation_delay``)."""
        return self.dead_time + self.time_constant + self.second_time_constant if self.enabled else 0.0


def split_dead_time(dead_time: float, dt: float) -> tuple[int, float]:
    """Td = (n + f) dt: whole steps n and the fraction f in [0, 1) (rounding noise of an exact
    multiple, e.g. 0.1 / 0.01, counts as a whole step)."""
    steps = dead_time / dt
    whole = math.floor(steps + 1e-9)
    fraction = steps - whole
    return whole, (0.0 if fraction < 1e-9 else fraction)


def delayed_target(newer: float, older: float, fraction: float) -> float:
    """u = (1 - f) h[k - n] + f h[k - n - 1]: the held target Td ago, between two steps."""
    return newer + fraction * (older - newer)


def valve_rate(error: float, gain: float, dead_band: float, rate_limit: float) -> float:
    """r* = 0 if |e| <= d, else clip(gain e, -R, R), gain = (1 - exp(-dt / tau1)) / dt [rad/s]:
    the rate that closes the fraction 1 - exp(-dt / tau1) of the error in one step (a
    first-order lag sampled exactly), at most the rate limit."""
    if abs(error) <= dead_band:
        return 0.0
    rate = error * gain
    return min(max(rate, -rate_limit), rate_limit)


class SteeringServo:
    """One servo, stepped once per physics step: :meth:`hold` a target, :meth:`rate` per step."""

    def __init__(self, params: SteeringServoParams, dt: float, max_steer_rate: float) -> None:
        if not params.enabled:
            raise ValueError("SteeringServo: time_constant must be > 0 (0 means no servo)")
        self.params = params
        self.dt = dt
        self.rate_limit = params.rate_limit if params.rate_limit > 0.0 else max_steer_rate
        self._gain = (1.0 - math.exp(-dt / params.time_constant)) / dt
        tau2 = params.second_time_constant
        self._alpha2 = 1.0 - math.exp(-dt / tau2) if tau2 > 0.0 else 0.0
        self._steps, self._fraction = split_dead_time(params.dead_time, dt)
        self.reset()

    def reset(self) -> None:
        """Forget the targets and the valve's motion (the ECU disengaged: the wheels hold)."""
        self._held: tuple[float, float] | None = NO_TARGET  # (target [rad], rate cap [rad/s])
        self._history: deque[tuple[float, float] | None] = deque([NO_TARGET] * (self._steps + 2),
                                                                   maxlen=self._steps + 2)
        self._rate = 0.0  # r, the second order's state [rad/s]

    def hold(self, target: float, rate_cap: float = 0.0) -> None:
        """A new target [rad], held until the next; ``rate_cap`` > 0 [rad/s] lowers the rate limit
        while it is in force (an AckermannDriveStamped's steering_angle_velocity)."""
        self._held = (target, min(rate_cap, self.rate_limit) if rate_cap > 0.0 else self.rate_limit)

    def rate(self, angle: float) -> float:
        """phi' for this step [rad/s], from the measured angle ``angle`` [rad] (before the sensor's
        noise): the held target enters the dead time's queue, the one Td ago comes out."""
        history = self._history
        history.append(self._held)
        newer, older = history[-1 - self._steps], history[-2 - self._steps]
        if newer is None:
            delayed = None
        elif older is None or self._fraction == 0.0:
            delayed = newer
        else:  # between two steps: the target interpolated, the limit of the one in force then
            delayed = (delayed_target(newer[0], older[0], self._fraction), older[1])
        if delayed is None:
            command = 0.0
        else:
            p = self.params
            command = valve_rate(delayed[0] + p.offset - angle, self._gain, p.dead_band, delayed[1])
        if self._alpha2 == 0.0:
            return command
        self._rate += (command - self._rate) * self._alpha2
        limit = self.rate_limit if delayed is None else delayed[1]
        return min(max(self._rate, -limit), limit)
