"""The angle servo's fit (output error on the measured angle, :mod:`.servo`'s model simulated at
the log's sample period from the held target, on the engaged spans only): dead time, the lag of
first and of second order (both fitted; the held-out NRMSE chooses, both reported), rate limit,
dead band and offset, with the intervals of :mod:`.fitting` and the reasons of what the log
cannot tell: a rate limit the command never asked for, a dead band it never dwelt within.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from tractor_sil.analyse.identify.estimates import FIT_PARAMETERS, Estimate, FitReport, _estimate, _not_identified
from tractor_sil.analyse.identify.fitting import _Fit, _least_squares
from tractor_sil.analyse.identify.models import hold_out_mask, nrmse
from tractor_sil.analyse.identify.servo import AngleServo, held, servo_angle
from tractor_sil.analyse.identify.signals import AngleSignals

MIN_TRAVEL = math.radians(2.0)  # [rad] the least commanded travel that shows a servo
SETTLE_SKIP = 0.2  # [s] each span's first samples are not scored (the servo's state there is unknown)
PRIME = 2.0  # [s] the commands this long before a span fill the servo's dead time (the fit's bound on it)
START_WINDOW = 0.1  # [s] the servo's angle at a span's start: the median of the angles measured this long up to it
RATE_WINDOW = 0.1  # [s] the measured angle's fastest motion is taken over this window
MIN_LIMITED_TIME = 0.3  # [s] the fitted limit must have cut what the servo asked for this long to be identified
MIN_LIMITED_RATE = 0.02  # [rad/s] the slowest rate limit looked for
SETTLE_LAGS, SETTLE_MARGIN = 4.0, 0.25  # a servo settles in its dead time, 4 lags (2 % left) and this [s]
SETTLED_HOLDS = 2  # the dead band needs the servo to settle this often, from each side
CHOICE_MARGIN = 0.05  # the second order is chosen only if it lowers the held-out NRMSE by this share (noise moves it ~1 %)
SECOND_ORDER_STARTS = (0.0, 0.5, 0.9)
RATE_STARTS = (1.0, 1.5)  # the first order's starts of the rate limit, shares of the angle's fastest measured motion
SCREEN_STEPS = 8  # the optimiser's steps a start of the second order is tried for  # shares of the first order's dead time a second order's starts move to its lags
NAMES = FIT_PARAMETERS["steering_servo"]


@dataclass
class _Spans:
    """The engaged spans on the log's sample grid: the held target and cap on each span's grid,
    and where the measured samples fall on it."""

    h: float
    grids: list[tuple[np.ndarray, np.ndarray, np.ndarray | None, float]]  # grid t, held target, cap, phi0 (from the span's start)
    primes: list[tuple[np.ndarray, np.ndarray | None]]  # the held target and cap PRIME s before each span
    samples: list[np.ndarray]  # indices into joint_t of each span's samples
    scored: np.ndarray  # mask over the concatenated samples

    @property
    def index(self) -> np.ndarray:
        return np.concatenate(self.samples)


def _spans(signals: AngleSignals) -> _Spans:
    t, phi = signals.joint_t, signals.steer_angle
    h = float(np.median(np.diff(t)))
    grids, primes, samples, scored = [], [], [], []
    prime = np.arange(-int(math.ceil(PRIME / h)), 0) * h
    capped = bool(np.any(signals.target_cap > 0.0))
    for start, end in signals.segments:
        inside = np.flatnonzero((t >= start) & (t <= end))
        if inside.size < 10:
            continue
        # The grid in phase with the commands (a target takes effect at the step it is sent in),
        # from the span's first measured sample on; the model is interpolated to the samples.
        t0 = float(t[inside[0]])
        sent = signals.target_t[(signals.target_t >= start) & (signals.target_t <= end)]
        if sent.size:  # the commands' most common phase on the grid (a first one may be off it)
            phases, counts = np.unique(np.round(np.mod(sent - t0, h), 6), return_counts=True)
            t0 -= (h - float(phases[np.argmax(counts)])) % h
        grid = t0 + h * np.arange(int(math.ceil((float(t[inside[-1]]) - t0) / h)) + 2)
        early = t[inside] < t0 + SETTLE_SKIP
        # The servo at rest where the span starts, at the angle measured there (an ECU may engage
        # on the row of a full-lock command: the angle moves a dead time later, not before).
        before = (t >= float(t[inside[0]]) - START_WINDOW) & (t <= float(t[inside[0]]))
        phi0 = float(np.median(phi[before]))
        grids.append((grid, held(signals.target_t, signals.target, grid),
                      held(signals.target_t, signals.target_cap, grid) if capped else None, phi0))
        # The dead time is filled with the commands logged before the span (the first one logged
        # before those), not with the span's first target.
        primes.append((held(signals.target_t, signals.target, t0 + prime),
                       held(signals.target_t, signals.target_cap, t0 + prime) if capped else None))
        samples.append(inside)
        scored.append(~early)
    if not grids:
        raise ValueError("no engaged span holds 10 measured angles")
    return _Spans(h, grids, primes, samples, np.concatenate(scored))


def simulate(signals: AngleSignals, spans: _Spans, servo: AngleServo) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """The modelled angle at the measured samples of every span, the rate asked there before the
    limit, and each span's grid of asked rates."""
    angles, asked, grid_asked = [], [], []
    for (grid, u, cap, phi0), (u_before, cap_before), inside in zip(spans.grids, spans.primes, spans.samples):
        primed = np.concatenate([u_before, u])
        caps = None if cap is None else np.concatenate([cap_before, cap])
        phi, wanted = servo_angle(primed, servo, spans.h, phi0, caps, signals.plant_servo, signals.plant_rate,
                                  start=u_before.size)
        at = signals.joint_t[inside]
        angles.append(np.interp(at, grid, phi))
        asked.append(np.interp(at, grid, wanted))
        grid_asked.append(wanted)
    return np.concatenate(angles), np.concatenate(asked), grid_asked


def _servo_of(x: np.ndarray, second: bool) -> AngleServo:
    if second:
        return AngleServo(x[0], x[1], x[2], x[3], x[4], x[5])
    return AngleServo(x[0], x[1], 0.0, x[2], x[3], x[4])


def _fastest_rate(t: np.ndarray, angle: np.ndarray, where: np.ndarray, h: float) -> float:
    """The angle's fastest motion over RATE_WINDOW on the samples ``where`` [rad/s]."""
    window = max(1, round(RATE_WINDOW / h))
    if angle.size <= window:
        return 0.0
    moved = np.abs(angle[window:] - angle[:-window]) / np.maximum(t[window:] - t[:-window], 1e-9)
    use = where[window:] & where[:-window]
    return float(moved[use].max()) if use.any() else 0.0


def _settled_holds(spans: _Spans, settle: float) -> tuple[int, int]:
    """How often the held target stood still for ``settle`` s and more after rising, and after
    falling: each such hold lets the servo come to rest within its dead band, from that side."""
    rising = falling = 0
    for grid, u, _, _ in spans.grids:
        changes = np.flatnonzero(np.diff(u) != 0.0) + 1
        ends = np.append(changes[1:], u.size - 1)
        for start, end in zip(changes, ends):
            if grid[end] - grid[start] >= settle:
                if u[start] > u[start - 1]:
                    rising += 1
                else:
                    falling += 1
    return rising, falling


def _fit_order(signals: AngleSignals, spans: _Spans, second: bool, start: AngleServo,
               screen: int = 0) -> tuple[_Fit, np.ndarray]:
    """One order's least squares on the scored, not held-out samples; the fit and the held-out
    mask. ``screen`` > 0: only that many of scipy's steps, and no intervals (a start's trial)."""
    measured = signals.steer_angle[spans.index]
    held_out = hold_out_mask(signals.joint_t[spans.index])
    train = spans.scored & ~held_out
    top_rate = signals.plant_rate if math.isfinite(signals.plant_rate) else 20.0
    if second:
        x0 = (start.dead_time, start.time_constant, max(start.second_time_constant, 1e-3), start.rate_limit,
              start.dead_band, start.offset)
        bounds = ((0.0, 0.0, 0.0, MIN_LIMITED_RATE, 0.0, -0.2), (2.0, 5.0, 5.0, top_rate, 0.1, 0.2))
        scale = (0.05, 0.1, 0.05, 0.05, 0.002, 0.002)
        steps = (1e-3, 1e-3, 1e-3, 1e-3, 1e-1, 1e-3)
    else:
        x0 = (start.dead_time, start.time_constant, start.rate_limit, start.dead_band, start.offset)
        bounds = ((0.0, 0.0, MIN_LIMITED_RATE, 0.0, -0.2), (2.0, 5.0, top_rate, 0.1, 0.2))
        scale = (0.05, 0.1, 0.05, 0.002, 0.002)
        steps = (1e-3, 1e-3, 1e-3, 1e-1, 1e-3)

    def residuals(x: np.ndarray) -> np.ndarray:
        return (simulate(signals, spans, _servo_of(x, second))[0] - measured)[train]

    if screen:
        from scipy.optimize import least_squares

        trial = least_squares(residuals, np.clip(x0, *bounds), bounds=bounds, x_scale=np.asarray(scale),
                              diff_step=np.asarray(steps), method="trf", max_nfev=screen)
        return _Fit(trial.x, np.full(trial.x.size, np.inf)), held_out
    return _least_squares(residuals, x0, bounds, scale, diff_step=steps), held_out


def _second_order(signals: AngleSignals, spans: _Spans, first: AngleServo) -> _Fit:
    """The second order's fit, from starts that share the first order's delay (dead time plus
    lag, which both orders see) out differently between the dead time and the two lags: a first
    order fitted to a second-order servo trades its second lag for dead time, and a start from
    it alone can stay in that valley. Each start is tried for SCREEN_STEPS of the optimiser;
    the best is fitted to the end, with its intervals."""
    best, best_cost = first, math.inf
    measured = signals.steer_angle[spans.index]
    train = spans.scored & ~hold_out_mask(signals.joint_t[spans.index])
    for share in SECOND_ORDER_STARTS:
        moved = share * first.dead_time
        start = AngleServo(first.dead_time - moved, first.time_constant + 0.5 * moved, max(0.5 * moved, 0.02),
                           first.rate_limit, first.dead_band, first.offset)
        trial, _ = _fit_order(signals, spans, True, start, screen=SCREEN_STEPS)
        cost = float(np.sum((simulate(signals, spans, _servo_of(trial.x, True))[0] - measured)[train] ** 2))
        if cost < best_cost:
            best, best_cost = _servo_of(trial.x, True), cost
    return _fit_order(signals, spans, True, best)[0]


def _order_report(signals: AngleSignals, spans: _Spans, fit: _Fit, held_out: np.ndarray,
                  second: bool) -> tuple[FitReport, dict[str, Any]]:
    """One order's estimates (the rules of what the log cannot tell applied) and its quality."""
    servo = _servo_of(fit.x, second)
    measured, t = signals.steer_angle[spans.index], signals.joint_t[spans.index]
    modelled, _, grid_asked = simulate(signals, spans, servo)
    i = {"dead": 0, "tau1": 1, "tau2": 2, "rate": 2 + second, "band": 3 + second, "offset": 4 + second}
    estimates = {
        "steer_servo_dead_time": _estimate("steer_servo_dead_time", fit.x[0], fit.sigma[0], 0.0, upper=fit.upper_of(0)),
        "steer_servo_time_constant": _estimate("steer_servo_time_constant", fit.x[1], fit.sigma[1], 0.0,
                                               upper=fit.upper_of(1)),
        "steer_servo_second_time_constant": (
            _estimate("steer_servo_second_time_constant", fit.x[2], fit.sigma[2], 0.0, upper=fit.upper_of(2))
            if second else Estimate("steer_servo_second_time_constant", 0.0, 0.0, 0.0, reason="first order")),
        "steer_servo_offset": _estimate("steer_servo_offset", fit.x[i["offset"]], fit.sigma[i["offset"]]),
    }
    # The rate limit shows only where the servo asked for more than it: the fitted limit must
    # have cut what was asked for MIN_LIMITED_TIME (else it is only bounded from below).
    limit = servo.rate_limit
    cut = sum(float(np.sum(np.abs(a) > limit * (1.0 + 1e-6))) for a in grid_asked) * spans.h
    fastest = _fastest_rate(t, measured, spans.scored, spans.h)
    most = max(float(np.abs(a).max()) for a in grid_asked)
    if cut >= MIN_LIMITED_TIME:
        estimates["steer_servo_rate_limit"] = _estimate("steer_servo_rate_limit", limit, fit.sigma[i["rate"]], 0.0)
    elif cut > 0.0:  # touched only: the fit places it where a few samples want it
        estimates["steer_servo_rate_limit"] = Estimate("steer_servo_rate_limit", None, reason=(
            f"barely reached: the fitted limit ({limit:.3g} rad/s) cut what the servo asked for during {cut:.2g} s only "
            f"(needs {MIN_LIMITED_TIME:g} s), so the limit is at least about {min(fastest, limit):.3g} rad/s (the lower of that and the angle's fastest motion "
            f"over {RATE_WINDOW:g} s): command a step larger than the rate limit times the lag"))
    else:
        estimates["steer_servo_rate_limit"] = Estimate("steer_servo_rate_limit", None, reason=(
            f"never reached: the command asked the servo for at most {min(most, limit):.3g} rad/s and it followed (the "
            f"angle moved at up to {fastest:.3g} rad/s over {RATE_WINDOW:g} s), so the limit is at least that: command a "
            "step larger than the rate limit times the lag"))
    # The dead band shows where the servo comes to rest: the target held still long enough to
    # settle, from both sides (one side alone cannot tell it from the offset).
    settle = servo.dead_time + SETTLE_LAGS * (servo.time_constant + servo.second_time_constant) + SETTLE_MARGIN
    rising, falling = _settled_holds(spans, settle)
    band = i["band"]
    if min(rising, falling) < SETTLED_HOLDS:
        estimates["steer_servo_dead_band"] = Estimate("steer_servo_dead_band", None, reason=(
            f"the command never dwelt within it: it stood still for {settle:.2g} s (the servo's settling) "
            f"{rising} times after rising and {falling} after falling, needs {SETTLED_HOLDS} of each"))
    else:
        estimates["steer_servo_dead_band"] = _estimate("steer_servo_dead_band", fit.x[band], fit.sigma[band], 0.0,
                                                       upper=fit.upper_of(band))
    report = FitReport("steering", [estimates[name] for name in NAMES], samples=int((spans.scored & ~held_out).sum()),
                       t=t, measured=measured, modelled=modelled, held_out=held_out & spans.scored)
    report.nrmse_train = nrmse(measured, modelled, spans.scored & ~held_out)
    report.nrmse_held_out = nrmse(measured, modelled, spans.scored & held_out)
    report.details["noise_floor_nrmse"] = noise_floor(measured) / max(float(np.std(measured)), 1e-12)
    summary = {"nrmse_held_out": report.nrmse_held_out, "nrmse_train": report.nrmse_train,
               "values": {name: e.value for name, e in estimates.items()}}
    return report, summary


def fit_servo(signals: AngleSignals) -> FitReport:
    """The servo of an angle-commanded steering: both lag orders fitted, the one with the lower
    held-out NRMSE reported (the other's figures in its notes and identify.json)."""
    spans = _spans(signals)
    travel = sum(float(np.sum(np.abs(np.diff(np.concatenate([before[-1:], u])))))  # the step at the engage counts
                 for (_, u, _, _), (before, _) in zip(spans.grids, spans.primes))
    if travel < MIN_TRAVEL:
        return FitReport("steering", _not_identified(NAMES, (
            f"the commanded angle hardly moved on the engaged spans (travel {math.degrees(travel):.2f} deg): "
            "command steps and a sweep of the angle (docs/real_logs.md)")))
    measured = signals.steer_angle[spans.index]
    fastest = _fastest_rate(signals.joint_t[spans.index], measured, spans.scored, spans.h)
    train = spans.scored & ~hold_out_mask(signals.joint_t[spans.index])

    def cost(fit: _Fit) -> float:
        return float(np.sum((simulate(signals, spans, _servo_of(fit.x, False))[0] - measured)[train] ** 2))

    # The measured fastest motion is a lower bound of the limit: the first order is fitted from
    # a start at it and one above it (from either alone the fit can stay in a valley), the better kept.
    trials = [_fit_order(signals, spans, False, AngleServo(0.05, 0.15, 0.0, max(share * fastest, 2.0 * MIN_LIMITED_RATE),
                                                           0.0005, 0.0)) for share in RATE_STARTS]
    first_fit, held_out = min(trials, key=lambda trial: cost(trial[0]))
    first, first_summary = _order_report(signals, spans, first_fit, held_out, False)
    second_fit = _second_order(signals, spans, _servo_of(first_fit.x, False))
    second, second_summary = _order_report(signals, spans, second_fit, held_out, True)
    a, b = first.nrmse_held_out, second.nrmse_held_out
    chosen, other = (second, "first") if (a is not None and b is not None and b < a * (1.0 - CHOICE_MARGIN)) else (first, "second")
    order = "second" if chosen is second else "first"
    chosen.notes.append(
        f"steering servo: {order}-order lag chosen (held-out NRMSE {_shown(a)} first order, {_shown(b)} second order); "
        f"the {other} order's values are in identify.json")
    chosen.details = {**chosen.details, "order": order, "orders": {"first": first_summary, "second": second_summary},
                      "sample_period_s": spans.h, "spans": len(spans.grids)}
    return chosen


def noise_floor(angle: np.ndarray) -> float:
    """The angle sensor's noise floor [rad], the RMS error no model can go below: its resolution's
    q / sqrt(12) (q: the step between the values it gives, when they lie on a grid) or its
    noise measured by the second differences (var(x_k+1 - 2 x_k + x_k-1) = 6 sigma^2 for white
    noise; the largest tenth, where the steering accelerates, left out), the larger."""
    values = np.unique(np.round(angle, 9))
    steps = np.diff(values)
    q = float(steps[steps > 1e-9].min()) if np.any(steps > 1e-9) else 0.0
    jumps = np.abs(np.diff(angle))
    on_grid = q > 0.0 and np.mean(np.abs(jumps / q - np.round(jumps / q)) < 0.01) > 0.9
    second = np.abs(angle[2:] - 2.0 * angle[1:-1] + angle[:-2])
    calm = second[second <= np.percentile(second, 90)] if second.size else second
    sigma = float(np.sqrt(np.mean(calm ** 2) / 6.0)) if calm.size else 0.0
    return max(q / math.sqrt(12.0) if on_grid else 0.0, sigma)


def _shown(value: float | None) -> str:
    return "-" if value is None else f"{value:.4f}"
