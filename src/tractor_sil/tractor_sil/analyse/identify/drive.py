"""The drive model and its fit (output error on the wheel speed): ``v = servo(lag(u(t - T_d)))``."""

from __future__ import annotations

import numpy as np

from tractor_sil.analyse.identify.estimates import FitReport, _estimate, _not_identified
from tractor_sil.analyse.identify.fitting import _least_squares
from tractor_sil.analyse.identify.models import Grid, first_order_lag, hold_out_mask, nrmse, servo_response
from tractor_sil.analyse.identify.signals import Servo, Signals

MIN_SPEED_STEP = 0.2  # [m/s] within a second: the least speed step that shows the drive's lag


def speed_model(grid: Grid, dead_time: float, lag: float, servo: Servo | None) -> np.ndarray:
    """The modelled rear-wheel speed on ``grid`` [m/s] (module docstring)."""
    return servo_response(first_order_lag(grid.delayed(dead_time), lag, grid.h), servo, grid.h)


def fit_drive(signals: Signals) -> FitReport:
    names = ("drive_dead_time", "drive_lag")
    # A speed step (or a steep ramp): the command changing by MIN_SPEED_STEP within a second.
    every = np.arange(signals.cmd_t[0], signals.cmd_t[-1], 0.1)
    command = np.interp(every, signals.cmd_t, signals.drive_cmd)
    change = float(np.abs(command[10:] - command[:-10]).max()) if command.size > 10 else 0.0
    if change < MIN_SPEED_STEP:
        return FitReport("drive", _not_identified(names, (
            f"the drive command never stepped (largest change within 1 s: {change:.3g} m/s, needs {MIN_SPEED_STEP:g}): "
            "drive a programme with speed steps (config/excitation/drive.yaml)")))
    grid = Grid(signals.cmd_t, signals.drive_cmd, float(signals.joint_t[-1]))
    index = np.clip(np.round((signals.joint_t - grid.t0) / grid.h).astype(int), 0, grid.n - 1)
    held = hold_out_mask(signals.joint_t)
    measured = signals.speed

    def model(x: np.ndarray) -> np.ndarray:
        return speed_model(grid, x[0], x[1], signals.drive_servo)[index]

    fit = _least_squares(lambda x: (model(x) - measured)[~held], (0.05, 0.2), ((0.0, 0.0), (1.0, 5.0)),
                         (0.05, 0.1), diff_step=(1e-3, 1e-3))
    modelled = model(fit.x)
    report = FitReport("drive", [_estimate("drive_dead_time", fit.x[0], fit.sigma[0], 0.0, upper=fit.upper_of(0)),
                                 _estimate("drive_lag", fit.x[1], fit.sigma[1], 0.0, upper=fit.upper_of(1))],
                       samples=int((~held).sum()), t=signals.joint_t, measured=measured, modelled=modelled, held_out=held)
    report.nrmse_train = nrmse(measured, modelled, ~held)
    report.nrmse_held_out = nrmse(measured, modelled, held)
    return report
