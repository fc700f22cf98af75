"""The models' building blocks on a grid of the simulator's step: the command through a dead time
of any length (:class:`Grid`), the first-order lag, the linkage's play and the simulator's PI
servo; and the fits' quality: the held-out blocks (every fifth block of 5 s is held out of the
fits) and the NRMSE on them.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from tractor_sil.analyse.identify.signals import Servo

HOLD_OUT_BLOCK = 5.0  # [s] every fifth block of this length is held out of the fits
HOLD_OUT_EVERY = 5
GRID_STEP = 0.01  # [s] the models' step (the simulator's physics step)


class Grid:
    """The models' time grid and the commands on it."""

    def __init__(self, cmd_t: np.ndarray, values: np.ndarray, t_end: float, h: float = GRID_STEP) -> None:
        self.h = h
        self.t0 = float(cmd_t[0])
        self.n = int(math.ceil((t_end - self.t0) / h)) + 1
        self.t = self.t0 + h * np.arange(self.n)
        # The command's integral at each command time: U(t) is piecewise linear (ZOH command).
        self._cmd_t = np.append(cmd_t, cmd_t[-1] + 1e3)
        self._values = values
        self._integral = np.concatenate([[0.0], np.cumsum(values * np.diff(self._cmd_t))])

    def integral(self, t: np.ndarray) -> np.ndarray:
        return np.interp(t, self._cmd_t, self._integral, left=0.0)

    def delayed(self, delay: float) -> np.ndarray:
        """The command's average over each step ``[t_k - delay, t_k - delay + h]``: a dead time
        of any length, smooth in ``delay`` (whole steps give the FIFO's values exactly)."""
        start = self.t - delay
        return (self.integral(start + self.h) - self.integral(start)) / self.h


def first_order_lag(u: np.ndarray, tau: float, h: float) -> np.ndarray:
    """y_k = y_{k-1} + (u_k - y_{k-1}) (1 - exp(-h / tau)) (the actuator's exact step)."""
    from scipy.signal import lfilter

    if tau <= 0.0:
        return u
    alpha = 1.0 - math.exp(-h / tau)
    return lfilter([alpha], [1.0, alpha - 1.0], u)


def play(rate: np.ndarray, backlash: float, h: float, gap: float = 0.0) -> np.ndarray:
    """The wheels' rate behind a linkage with ``backlash`` of play (realism.Actuators)."""
    if backlash <= 0.0:
        return rate
    half = 0.5 * backlash
    out = np.empty_like(rate)
    moved_all = (rate * h).tolist()
    for k, moved in enumerate(moved_all):
        new = gap + moved
        new = half if new > half else (-half if new < -half else new)
        out[k] = moved - (new - gap)
        gap = new
    return out / h


@functools.lru_cache(maxsize=16)
def _servo_filter(servo: Servo, h: float, integrate: bool) -> tuple[np.ndarray, np.ndarray]:
    """The servo's exact zero-order-hold discretisation as a transfer function from the held
    input to its output x (or, with ``integrate``, to the integral of x)."""
    from scipy.signal import cont2discrete, ss2tf

    a = np.array([[-servo.k, servo.ki, 0.0], [-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    b = np.array([[servo.k], [1.0], [0.0]])
    c = np.array([[0.0, 0.0, 1.0]]) if integrate else np.array([[1.0, 0.0, 0.0]])
    ad, bd, cd, dd, _ = cont2discrete((a, b, c, np.zeros((1, 1))), h, method="zoh")
    num, den = ss2tf(ad, bd, cd, dd)
    return num[0], den


def servo_response(u: np.ndarray, servo: Servo | None, h: float, integrate: bool = False) -> np.ndarray:
    """x_k of the PI servo ``x' = k (u - x) + k_i z, z' = u - x`` at the grid's instants, from
    rest, under ``u_k`` held over each step (exact); with ``integrate`` the integral of x.
    Without a servo, x is ``u`` itself."""
    from scipy.signal import lfilter

    if servo is None:
        return np.concatenate([[0.0], np.cumsum(u[:-1]) * h]) if integrate else u
    num, den = _servo_filter(servo, h, integrate)
    return lfilter(num, den, u)  # strictly proper: the output at k is the state entering step k


def hold_out_mask(t: np.ndarray) -> np.ndarray:
    """True where a sample is held out of the fits (every fifth block of HOLD_OUT_BLOCK s)."""
    return (np.floor(t / HOLD_OUT_BLOCK).astype(int) % HOLD_OUT_EVERY) == HOLD_OUT_EVERY - 1


def nrmse(measured: np.ndarray, modelled: np.ndarray, where: np.ndarray) -> float | None:
    """RMS of the error on the samples ``where`` over the measured signal's standard deviation
    on all of them (0: perfect; 1: no better than its mean)."""
    spread = float(np.std(measured))
    if not where.any() or spread <= 0.0:
        return None
    return float(np.sqrt(np.mean((measured[where] - modelled[where]) ** 2)) / spread)
