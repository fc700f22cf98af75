"""The steering model and its fit (output error on the measured angle): the rate command, delayed
by the dead time ``T_s`` (sub-sample: the command's average over each step, shifted), through the
first-order lag ``tau_s`` (exact discretisation), the linkage's play ``b`` (the wheels move once
the play is taken up), the simulator's steering servo (so that the profile, replayed through it,
gives back the response), the rate limit on the wheels (the plant's cylinder, after the servo),
integrated from a free initial angle:
``phi(t) = phi_0 + int limit(servo(play(lag(u(t - T_s)))))``.
"""

from __future__ import annotations

import math

import numpy as np

from tractor_sil.analyse.identify.estimates import Estimate, FitReport, _estimate, _not_identified
from tractor_sil.analyse.identify.fitting import _least_squares
from tractor_sil.analyse.identify.models import Grid, first_order_lag, hold_out_mask, nrmse, play, servo_response
from tractor_sil.analyse.identify.signals import Servo, Signals

RATE_WINDOW = 0.1  # [s] the measured angle's rate is taken over this window (the sensor's steps average out)
RATE_SHORTFALL = 0.9  # the rate limit is fitted where the wheels moved slower than this share of what was asked
MIN_LIMITED_RATE = 0.02  # [rad/s] the slowest steering limit looked for


def steering_angle_model(grid: Grid, dead_time: float, lag: float, backlash: float, phi0: float,
                         rate_limit: float, servo: Servo | None) -> np.ndarray:
    """The modelled steering angle on ``grid`` [rad] (module docstring)."""
    rate = first_order_lag(grid.delayed(dead_time), lag, grid.h)
    rate = play(rate, backlash, grid.h)
    angle = phi0 + servo_response(rate, servo, grid.h, integrate=True)
    # The limit acts on the wheels' rate, after the servo (the plant's steering cylinder), so
    # a servo's overshoot of a step to the limit is cut too: the excess is taken off the angle.
    wheels = servo_response(rate, servo, grid.h)
    excess = wheels - np.clip(wheels, -rate_limit, rate_limit)
    if excess.any():
        angle = angle - np.concatenate([[0.0], np.cumsum(excess[:-1])]) * grid.h
    return angle


def fit_steering(signals: Signals) -> FitReport:
    names = ("steer_dead_time", "steer_lag", "steer_backlash")
    cmd = signals.steer_cmd
    moving = np.abs(cmd) > 1e-4
    travel = float(np.sum(np.abs(cmd[:-1]) * np.diff(signals.cmd_t)))
    if not moving.any() or travel < math.radians(2.0):
        reason = (f"the steering hardly moved (commanded travel {math.degrees(travel):.2f} deg): drive an "
                  "excitation programme with steering steps (config/excitation/steering.yaml)")
        return FitReport("steering", _not_identified((*names, "steer_rate_limit"), reason))
    grid = Grid(signals.cmd_t, cmd, float(signals.joint_t[-1]))
    index = np.clip(np.round((signals.joint_t - grid.t0) / grid.h).astype(int), 0, grid.n - 1)
    # Scored from the end of the first steering move on: before it, where the play stood is unknown.
    first_move_end = float(signals.cmd_t[np.argmax(moving)]) + 1.0
    while first_move_end < signals.cmd_t[-1] and moving[np.searchsorted(signals.cmd_t, first_move_end)]:
        first_move_end += 0.1
    scored = signals.joint_t >= first_move_end
    held = hold_out_mask(signals.joint_t)
    train = scored & ~held
    measured = signals.steer_angle
    reversals = int(np.sum(np.diff(np.sign(cmd[moving])) != 0))
    limit = signals.max_steer_rate

    def model(x: np.ndarray) -> np.ndarray:
        return steering_angle_model(grid, x[0], x[1], x[2], x[3], limit, signals.steer_servo)[index]

    phi0 = float(measured[0])
    fit = _least_squares(lambda x: (model(x) - measured)[train], (0.05, 0.1, math.radians(0.2), phi0),
                         ((0.0, 0.0, 0.0, -1.0), (1.0, 2.0, 0.2, 1.0)), (0.05, 0.1, 0.005, 0.01),
                         diff_step=(1e-3, 1e-3, 1e-2, 1e-3))
    modelled = model(fit.x)
    estimates = [
        _estimate("steer_dead_time", fit.x[0], fit.sigma[0], 0.0, upper=fit.upper_of(0)),
        _estimate("steer_lag", fit.x[1], fit.sigma[1], 0.0, upper=fit.upper_of(1)),
        _estimate("steer_backlash", fit.x[2], fit.sigma[2], 0.0,
                  "" if reversals >= 2 else f"; the steering reversed {reversals} times", upper=fit.upper_of(2)),
    ]
    # The rate limit shows only where the actuator was asked for more than it gave: then the
    # angle's fastest motion falls short of what the unlimited model asks, and the limit is fitted.
    asking = np.abs(play(first_order_lag(grid.delayed(fit.x[0]), fit.x[1], grid.h), fit.x[2], grid.h))
    asked = float(asking[grid.t >= first_move_end].max()) if (grid.t >= first_move_end).any() else 0.0
    window = max(1, round(RATE_WINDOW / float(np.median(np.diff(signals.joint_t)))))

    def fastest_rate(angle: np.ndarray) -> float:
        """The angle's fastest motion over RATE_WINDOW on the scored samples [rad/s]."""
        moved = np.abs(angle[window:] - angle[:-window]) / (signals.joint_t[window:] - signals.joint_t[:-window])
        return float(moved[scored[window:]].max()) if scored[window:].any() else 0.0

    fastest = fastest_rate(measured)
    # Compared with the unlimited model's fastest motion over the same window and samples: the
    # servo and the window round off a short pulse's peak, which is no limit (a fast actuator's
    # peaks fall short of what was asked by more than the noise, limit or not).
    rate_limit = None
    if MIN_LIMITED_RATE < fastest < RATE_SHORTFALL * min(fastest_rate(modelled), limit, asked):
        limited = _least_squares(
            lambda x: (steering_angle_model(grid, x[0], x[1], x[2], x[3], x[4], signals.steer_servo)[index] - measured)[train],
            (*fit.x, fastest), ((0.0, 0.0, 0.0, -1.0, MIN_LIMITED_RATE), (1.0, 2.0, 0.2, 1.0, min(asked, limit))),
            (0.05, 0.1, 0.005, 0.01, 0.05), diff_step=(1e-3, 1e-3, 1e-2, 1e-3, 1e-3))
        rate_limit = _estimate("steer_rate_limit", limited.x[4], limited.sigma[4], 0.0)
        if rate_limit.identified:  # the limit acts: the other values are those of the limited model
            fit = limited
            modelled = steering_angle_model(grid, *fit.x, signals.steer_servo)[index]
            estimates = [_estimate(name, fit.x[i], fit.sigma[i], 0.0, upper=fit.upper_of(i)) for i, name in enumerate(names)]
    estimates.append(rate_limit if rate_limit is not None and rate_limit.identified else Estimate(
        "steer_rate_limit", None, reason=(
            f"never reached: the actuator was asked for at most {asked:.3g} rad/s and the wheels followed "
            f"(up to {fastest:.3g} rad/s over {RATE_WINDOW:g} s; the configured limit is {limit:g} rad/s, which a "
            "programme keeps), so the limit is at least that")))
    report = FitReport("steering", estimates, samples=int(train.sum()), t=signals.joint_t, measured=measured,
                       modelled=modelled, held_out=held & scored)
    report.nrmse_train = nrmse(measured, modelled, train)
    report.nrmse_held_out = nrmse(measured, modelled, held & scored)
    return report
