"""The yaw model and its fit (equation error on the yaw rate, eq. 1 with the sideslip at both axles,
docs/plant.md): ``r L / v = g cos(beta_R) (tan(phi + delta + beta_F) - tan(beta_R))`` with the
net slip ``n = beta_F - beta_R = -K v^2 tan(phi + delta) + A cos(psi) + B sin(psi)`` shared as
``beta_F = f n``, ``beta_R = (f - 1) n`` -- ``g`` the yaw gain, ``K`` the understeer gradient
(tyre slip, needs several speeds), ``delta`` the steering offset, ``(A, B)`` the constant side
slip of a slope (fixed in the field's frame; needs headings over a wide arc to be told from the
offset), ``f`` the front axle's share of the slip (a turn at a steady angle over the slope's
headings tells it: the front slip acts inside the tangent). Its regressor is the *measured*
angle, whose noise would bias least squares (errors in variables): the fit solves the
corrected score instead, with the noise's variance measured in the bag.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from tractor_sil.analyse.identify.estimates import (
    CONFIDENCE_Z,
    FIT_PARAMETERS,
    Estimate,
    FitReport,
    _estimate,
    _not_identified,
)
from tractor_sil.analyse.identify.fitting import (
    _Fit,
    _least_squares,
    corrected_score,
    correlation_inflation,
    sandwich_covariance,
)
from tractor_sil.analyse.identify.models import hold_out_mask, nrmse
from tractor_sil.analyse.identify.signals import Signals

MIN_YAW_SPEED = 0.5  # [m/s] below this the yaw rate says little about the steering
MIN_HEADING_SPAN = math.radians(120.0)  # headings needed to tell a slope's side slip from the offset
MIN_SPEED_RATIO = 1.2  # fastest over slowest speed (95th / 5th percentile) to fit the understeer gradient
FRONT_SLIP_SHARE_BOUND = 20.0  # |beta_F / (beta_F - beta_R)|: 1.5 for equal tyres and 3/4 of the load in front
QUIET_AFTER_STEERING = 0.5  # [s] the angle's error is measured where no steering was commanded for this long
MIN_QUIET_SAMPLES = 200  # fewer such samples: measured on all of them
YAW_STEP_SHARE = 1e-4  # the yaw fit's difference steps, as a share of each parameter's scale


def yaw_rate_of(x: np.ndarray, phi: np.ndarray, v: np.ndarray, psi: np.ndarray, wheelbase: float) -> np.ndarray:
    """The yaw rate eq. 1 gives with the sideslip at both axles (docs/plant.md) [rad/s]: the net slip
    n = beta_F - beta_R of the turn's tyre force and the slope's pull, shared as beta_F = f n,
    beta_R = (f - 1) n; ``x`` = (gain, offset, understeer, A, B, f)."""
    gain, offset, understeer, a, b, share = x
    steered = np.tan(phi + offset)
    net = -understeer * v**2 * steered + a * np.cos(psi) + b * np.sin(psi)
    front, rear = share * net, (share - 1.0) * net
    return v * gain * np.cos(rear) * (np.tan(phi + offset + front) - np.tan(rear)) / wheelbase


def angle_error_variance(signals: Signals) -> float:
    """The variance of the measured steering angle's error [rad^2] (the sensor's noise and its
    rounding), from the bag itself: the second differences ``w_{k+1} - 2 w_k + w_{k-1}`` of white
    errors have 6 times their variance, and the angle's own curvature hardly adds to them where the
    steering stood still (no steering command since QUIET_AFTER_STEERING before; all samples if the
    bag has too few such, as in a closed loop that steers all the time)."""
    w, t = signals.steer_angle, signals.joint_t
    if w.size < 3:
        return 0.0
    second = w[2:] - 2.0 * w[1:-1] + w[:-2]
    moves = signals.cmd_t[signals.steer_cmd != 0.0]
    quiet = np.ones(second.size, bool)
    if moves.size:
        last = np.searchsorted(moves, t[2:], side="right") - 1  # the last steering command up to each difference's end
        quiet = (last < 0) | (moves[np.maximum(last, 0)] < t[:-2] - QUIET_AFTER_STEERING)
    chosen = second[quiet] if quiet.sum() >= MIN_QUIET_SAMPLES else second
    return float(np.mean(chosen**2) / 6.0)


def interpolation_variance_share(t_from: np.ndarray, t_to: np.ndarray) -> np.ndarray:
    """The share of a white error's variance left in ``np.interp(t_to, t_from, w)``: (1 - a)^2 + a^2
    for an instant a of the way between two samples (1 on the samples themselves)."""
    if t_from.size < 2:
        return np.ones_like(t_to)
    i = np.clip(np.searchsorted(t_from, t_to, side="right") - 1, 0, t_from.size - 2)
    gap = np.diff(t_from)[i]
    a = np.clip((t_to - t_from[i]) / np.where(gap > 0, gap, 1.0), 0.0, 1.0)
    return (1.0 - a) ** 2 + a**2


def fit_yaw(signals: Signals) -> FitReport:
    names = FIT_PARAMETERS["yaw"]
    phi = np.interp(signals.odom_t, signals.joint_t, signals.steer_angle)
    v = np.interp(signals.odom_t, signals.joint_t, signals.speed)
    psi, r, L = signals.yaw, signals.yaw_rate, signals.wheelbase
    use = v > MIN_YAW_SPEED
    if use.sum() < 50:
        return FitReport("yaw", _not_identified(names, f"the tractor drove faster than {MIN_YAW_SPEED:g} m/s for "
                                                       f"only {int(use.sum())} odometry samples"))
    span = float(np.ptp(psi[use]))
    with_slope = span >= MIN_HEADING_SPAN
    # The understeer term is fitted wherever the speed varied (the offset's curvature alone shows it);
    # it is reported only if turns at several speeds pin it down (its interval).
    driven = v[use]
    with_understeer = float(np.percentile(driven, 95) / max(np.percentile(driven, 5), 1e-3)) >= MIN_SPEED_RATIO
    held = hold_out_mask(signals.odom_t)
    train = use & ~held
    notes = []

    # The share shows where the slope's pull, the same at a steady angle over many headings, acts
    # inside the front tangent; a turn's slip alone hardly tells it (it is then taken as 1).
    with_share = with_slope

    def unpack(x: np.ndarray) -> np.ndarray:
        full = [x[0], x[1], 0.0, 0.0, 0.0, 1.0]
        i = 2
        if with_understeer:
            full[2] = x[i]
            i += 1
        if with_slope:
            full[3], full[4] = x[i], x[i + 1]
            i += 2
        if with_share:
            full[5] = x[i]
        return np.asarray(full)

    x0 = [1.0, 0.0] + ([0.0] if with_understeer else []) + ([0.0, 0.0] if with_slope else []) + ([1.0] if with_share else [])
    lower = ([0.3, -0.2] + ([-0.5] if with_understeer else []) + ([-0.3, -0.3] if with_slope else [])
             + ([-FRONT_SLIP_SHARE_BOUND] if with_share else []))
    upper = ([3.0, 0.2] + ([0.5] if with_understeer else []) + ([0.3, 0.3] if with_slope else [])
             + ([FRONT_SLIP_SHARE_BOUND] if with_share else []))
    # Residual in yaw rate [rad/s]: the odometry's noise is in yaw rate.
    scale = [0.1, 0.005] + ([0.01] if with_understeer else []) + ([0.01, 0.01] if with_slope else []) + ([0.5] if with_share else [])

    def model(x: np.ndarray, angle: np.ndarray) -> np.ndarray:
        return yaw_rate_of(unpack(x), angle, v[train], psi[train], L)

    naive = _least_squares(lambda x: model(x, phi[train]) - r[train], x0, (lower, upper), scale)
    # The measured angle is a regressor here, and its error biases least squares (errors in
    # variables): corrected with the error's variance measured in the bag (docs/identification.md, 3).
    angle_variance = angle_error_variance(signals)
    fit = replace(naive, covariance=np.diag(naive.sigma**2))
    corrected = bool(np.isfinite(naive.sigma).all())  # a parameter the data leave free keeps its infinite sigma
    if corrected:
        variance = angle_variance * interpolation_variance_share(signals.joint_t, signals.odom_t)[train]
        fitted, jac, scores = corrected_score(model, naive.x, phi[train], r[train], variance,
                                              YAW_STEP_SHARE * np.asarray(scale))
        fitted = np.clip(fitted, lower, upper)
        # Its covariance: the sandwich of the corrected estimating functions.
        covariance = sandwich_covariance(jac, scores) * correlation_inflation(model(fitted, phi[train]) - r[train])
        fit = _Fit(fitted, np.sqrt(np.clip(np.diag(covariance), 0.0, None)), covariance)
    if angle_variance > 0.0 and corrected:
        notes.append(f"steering-angle error {math.degrees(math.sqrt(angle_variance)):.3g} deg (1 sigma, from the bag): "
                     f"the yaw fit's offset corrected by {math.degrees(fitted[1] - naive.x[1]):+.2g} deg for it")
    x, sigma = unpack(fit.x), np.zeros(6)
    sigma[:2] = fit.sigma[:2]
    estimates = [_estimate("steer_offset", x[1], sigma[1]), _estimate("yaw_gain", x[0], sigma[0])]
    i = 2
    if with_understeer:
        sigma[2] = fit.sigma[i]
        estimates.append(_estimate("understeer_gradient", x[2], sigma[2]))
        i += 1
    else:
        estimates.append(Estimate("understeer_gradient", None, reason=(
            f"the tractor drove at one speed only (within a factor {MIN_SPEED_RATIO:g}): drive "
            "config/excitation/drive.yaml; the yaw gain holds it at this speed")))
    if with_slope:
        a, b = x[3], x[4]
        s = math.hypot(a, b)
        # The (A, B) covariance, propagated to the magnitude and the azimuth (first order).
        ab = fit.covariance[i:i + 2, i:i + 2]
        s_sigma = math.sqrt(max(float(np.array([a, b]) @ ab @ np.array([a, b])), 0.0)) / s if s > 0 else float(
            np.sqrt(ab.diagonal().max()))
        slip = _estimate("side_slip", s, s_sigma, 0.0)
        estimates.append(slip)
        if slip.identified and s > CONFIDENCE_Z * s_sigma:
            azimuth = math.atan2(a, -b)  # s sin(psi_d - psi) = A cos(psi) + B sin(psi)
            turn = np.array([-b, a]) / (s * s)  # d azimuth / d (A, B)
            az_sigma = math.sqrt(max(float(turn @ ab @ turn), 0.0))
            estimates.append(Estimate("side_slip_downhill_azimuth", azimuth, azimuth - CONFIDENCE_Z * az_sigma,
                                      azimuth + CONFIDENCE_Z * az_sigma))
        else:
            estimates.append(Estimate("side_slip_downhill_azimuth", None, reason="no side slip to give a direction to"))
        i += 2
    else:
        reason = (f"the headings spanned only {math.degrees(span):.0f} deg (needs {math.degrees(MIN_HEADING_SPAN):.0f}, "
                  "e.g. the programme's U-turn)")
        estimates += _not_identified(("side_slip", "side_slip_downhill_azimuth"), reason)
        notes.append(f"{reason}: the offset is taken on level ground and includes any constant side slip")
        if estimates[0].identified:  # say so beside the number too
            estimates[0] = replace(estimates[0], reason="on level ground: includes any side slip of a slope")
    if with_share:
        estimates.append(_estimate("front_slip_share", x[5], fit.sigma[i], reason_if_wide=(
            ": its slip shows only through the front axle's tan(phi + beta_F) in turns, and a slope's pull")))
    else:
        estimates.append(Estimate("front_slip_share", None, reason=(
            "needs a slope's side slip over headings of 120 deg: taken as 1 (all the slip at the front axle)")))
    modelled = yaw_rate_of(x, phi, v, psi, L)
    report = FitReport("yaw", estimates, samples=int(train.sum()), t=signals.odom_t, measured=r, modelled=modelled,
                       held_out=held & use, notes=notes)
    report.nrmse_train = nrmse(r, modelled, train)
    report.nrmse_held_out = nrmse(r, modelled, held & use)
    return report
