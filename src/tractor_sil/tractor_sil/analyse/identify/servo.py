"""The angle servo of an angle-commanded steering (docs/interfaces.md, the dynamics node's
``steer_servo_*`` parameters), simulated at a log's sample period ``h`` from the held target:

    u_k  = target(t_k - T_d)     the latest target held, the delay to a fraction of a step by
                                 linear interpolation between the neighbouring steps' targets
    e_k  = u_k + o - phi_k       (phi: the steering angle, o: the servo's offset)
    r*_k = 0 if |e_k| <= d else clip(e_k (1 - exp(-h / tau1)) / h, -R, R)
    first order:  phi'_k = r*_k
    second order: r_k = r_{k-1} + (r*_k - r_{k-1}) (1 - exp(-h / tau2)); phi'_k = clip(r_k, -R, R)

and phi' goes to the plant as its steering-rate command: integrated over the step, or (a bag
of this project's dynamic plant) through the plant's PI velocity servo (:class:`.signals.Servo`),
within the plant's own rate limit. A command's nonzero ``steering_angle_velocity`` caps R.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from tractor_sil.analyse.identify.signals import Servo


@dataclass(frozen=True)
class AngleServo:
    """The servo's parameters (SI): the contract's ``steer_servo_*`` keys."""

    dead_time: float  # T_d [s]
    time_constant: float  # tau1 [s]
    second_time_constant: float = 0.0  # tau2 [s]; 0: first order
    rate_limit: float = math.inf  # R [rad/s]
    dead_band: float = 0.0  # d [rad], the half-width
    offset: float = 0.0  # o [rad]: where the servo settles minus its target


SAME_INSTANT = 1e-6  # [s] a command this close to a step's instant is in force at it (rounding of the stamps)


def held(t_cmd: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The latest of ``values`` (given at ``t_cmd``) at each instant ``t``; the first before it."""
    index = np.searchsorted(t_cmd, t + SAME_INSTANT, side="right") - 1
    return values[np.clip(index, 0, values.size - 1)]


def delayed(u: np.ndarray, dead_time: float, h: float) -> np.ndarray:
    """``u`` (held over steps of ``h``) ``dead_time`` later: ``T_d = (m + f) h`` gives
    ``(1 - f) u_{k-m} + f u_{k-m-1}``, the first value before the grid starts."""
    steps = max(dead_time, 0.0) / h
    m = int(math.floor(steps))
    f = steps - m
    index = np.arange(u.size)
    first, second = np.clip(index - m, 0, None), np.clip(index - m - 1, 0, None)
    return (1.0 - f) * u[first] + f * u[second]


@functools.lru_cache(maxsize=16)
def _pi_step(servo: Servo, h: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The exact zero-order-hold step of the plant's PI velocity servo and the angle it moves:
    state (x, z, phi), ``x' = k (v - x) + k_i z, z' = v - x, phi' = x`` under a held ``v``."""
    from scipy.signal import cont2discrete

    a = np.array([[-servo.k, servo.ki, 0.0], [-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    b = np.array([[servo.k], [1.0], [0.0]])
    ad, bd, *_ = cont2discrete((a, b, np.eye(3), np.zeros((3, 1))), h, method="zoh")
    return tuple(ad.ravel().tolist()), tuple(bd.ravel().tolist())


def servo_angle(u: np.ndarray, servo: AngleServo, h: float, phi0: float, cap: np.ndarray | None = None,
                plant: Servo | None = None, plant_rate: float = math.inf, start: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The steering angle phi_k at each step of the held target ``u`` (not yet delayed) from
    ``phi0`` at rest, and the rate r*_k the servo asked for before its limit (module docstring).
    ``cap``: each step's cap on R (0: none). ``start``: the servo starts at that step, the
    steps before it only fill its dead time (the commands logged before an engaged span)."""
    target = (delayed(u, servo.dead_time, h)[start:] + servo.offset).tolist()
    n = len(target)
    limits = [servo.rate_limit] * n
    if cap is not None:
        limits = np.where(cap[start:] > 0.0, np.minimum(cap[start:], servo.rate_limit), servo.rate_limit).tolist()
    a1 = 1.0 - math.exp(-h / servo.time_constant) if servo.time_constant > 0.0 else 1.0
    gain = a1 / h
    second = servo.second_time_constant > 0.0
    a2 = 1.0 - math.exp(-h / servo.second_time_constant) if second else 1.0
    d = servo.dead_band
    phi, r, x, z = phi0, 0.0, 0.0, 0.0
    ad, bd = _pi_step(plant, h) if plant is not None else ((), ())
    angles, asked = [0.0] * n, [0.0] * n
    for k in range(n):
        angles[k] = phi
        e = target[k] - phi
        limit = limits[k]
        wanted = 0.0 if -d <= e <= d else e * gain
        asked[k] = wanted
        rate = limit if wanted > limit else (-limit if wanted < -limit else wanted)
        if second:
            r += (rate - r) * a2
            rate = limit if r > limit else (-limit if r < -limit else r)
        if rate > plant_rate:
            rate = plant_rate
        elif rate < -plant_rate:
            rate = -plant_rate
        if plant is None:
            phi += rate * h
        else:  # the plant's PI velocity servo follows the rate command
            x, z, phi = (ad[0] * x + ad[1] * z + ad[2] * phi + bd[0] * rate,
                         ad[3] * x + ad[4] * z + ad[5] * phi + bd[1] * rate,
                         ad[6] * x + ad[7] * z + ad[8] * phi + bd[2] * rate)
    return np.asarray(angles), np.asarray(asked)
