"""The estimators and their covariances. ``scipy.optimize.least_squares`` with the covariance
``s^2 (J^T J)^-1``, widened for the residuals' correlation (an AR(1) effective sample size); a
parameter at its lower bound gets a one-sided interval from the fit's profile. For a regressor
measured with noise (errors in variables): the corrected score and its sandwich covariance.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from tractor_sil.analyse.identify.estimates import CONFIDENCE_Z

ONE_SIDED_CHI2 = 2.705543  # chi-square (1 degree of freedom) at 0.90: the rise at a one-sided 95 % bound
FLAT_NEAR_BOUND = 0.05  # a parameter within this share of its scale of its lower bound is at the bound


@dataclass(frozen=True)
class _Fit:
    x: np.ndarray
    sigma: np.ndarray  # 1-sigma, widened for correlated residuals; inf where unconstrained
    covariance: np.ndarray | None = None  # of x, where the fit gives it whole
    upper: np.ndarray | None = None  # one-sided 95 % upper ends of parameters at their lower bound (else nan)

    def upper_of(self, i: int) -> float | None:
        return None if self.upper is None or not math.isfinite(self.upper[i]) else float(self.upper[i])


def correlation_inflation(residuals: np.ndarray) -> float:
    """``(1 + rho) / (1 - rho)`` for the residuals' lag-1 correlation ``rho`` (0 to 0.99): the
    variance of a mean of AR(1) samples over that of white ones. Residuals of a step response
    are correlated, and then their information is that of fewer samples."""
    r = residuals
    rho = float(np.clip(np.corrcoef(r[:-1], r[1:])[0, 1], 0.0, 0.99)) if r.size > 3 and np.std(r) > 0 else 0.0
    return (1.0 + rho) / (1.0 - rho)


def _least_squares(residuals: Callable[[np.ndarray], np.ndarray], x0: Sequence[float],
                   bounds: tuple[Sequence[float], Sequence[float]], x_scale: Sequence[float],
                   diff_step: Sequence[float] | None = None) -> _Fit:
    """scipy's trust-region least squares, and the covariance of its solution. ``diff_step`` is
    each forward difference's step relative to the parameter, but never below that share of its
    ``x_scale``: scipy's own relative step is ``diff_step |x|``, which for a parameter at its bound
    0 (no play) is a step of ~1e-18, rounding noise, and a Jacobian that breaks the covariance."""
    from scipy.optimize import least_squares

    scale = np.asarray(x_scale, float)
    jac: Any = "2-point"
    if diff_step is not None:
        low, high = (np.broadcast_to(np.asarray(b, float), scale.shape) for b in bounds)
        relative = np.asarray(diff_step, float)

        def jac(x: np.ndarray) -> np.ndarray:  # scipy's forward differences, with the step's floor
            f0 = residuals(x)
            columns = []
            for j in range(x.size):
                step = relative[j] * max(abs(float(x[j])), scale[j])
                if x[j] + step > high[j]:
                    step = -step  # backwards at the upper bound, as scipy does
                shifted = x.copy()
                shifted[j] = x[j] + step
                columns.append((residuals(shifted) - f0) / (shifted[j] - x[j]))
            return np.stack(columns, axis=1)

    start = np.clip(np.asarray(x0, float), *bounds)  # a first guess from the data (the angle's first reading) may lie beyond
    result = least_squares(residuals, start, jac=jac, bounds=bounds, x_scale=scale, method="trf")
    r = result.fun
    n, p = r.size, result.x.size
    s2 = float(r @ r) / max(1, n - p)
    inflation = correlation_inflation(r)
    jac = np.asarray(result.jac, dtype=float)
    norms = np.linalg.norm(jac, axis=0)
    # A parameter the residuals do not depend on (no reversal for the play, say) is unconstrained.
    free = norms > 1e-9 * max(float(norms.max()), 1e-300)

    def sigmas(used: np.ndarray) -> np.ndarray:
        sigma = np.full(p, np.inf)
        if used.any():
            jtj = jac[:, used].T @ jac[:, used]
            if np.linalg.cond(jtj) < 1e14:
                sigma[used] = np.sqrt(np.clip(np.diag(np.linalg.inv(jtj)), 0.0, None) * s2 * inflation)
        return sigma

    sigma = sigmas(free)
    # A parameter at its lower bound gets a one-sided interval from the fit's profile: where the
    # model is flat there (a lag far below the grid's step behaves as none) the slope gives no
    # sigma, or a meaningless one, but the data still bound the parameter from above.
    low, high = (np.broadcast_to(np.asarray(b, float), scale.shape) for b in bounds)
    upper = np.full(p, np.nan)
    at_bound = (result.x <= low + FLAT_NEAR_BOUND * scale) & ~(result.x - CONFIDENCE_Z * sigma >= low)
    flat = at_bound & ~(sigma <= scale)  # its slope says nothing: sigma beyond its scale
    for j in np.flatnonzero(at_bound):
        others = free & ~flat & (np.arange(p) != j)
        upper[j] = profile_upper_end(residuals, result.x, j, jac[:, others], float(high[j]),
                                     ONE_SIDED_CHI2 * s2 * inflation)
    # The others' sigmas then let a flat parameter range over its one-sided interval (as a
    # normal of that 95 % half-width about the bound) instead of over its slope's seconds:
    # tight where the data hold it at the bound, wide where they only bound it loosely.
    ranged = flat & np.isfinite(upper)
    if ranged.any():
        used = free | ranged
        columns = jac[:, used]
        precision = columns.T @ columns / (s2 * inflation)
        spread = (upper[ranged] - low[ranged]) / CONFIDENCE_Z
        where = np.flatnonzero(ranged[used])
        precision[where, where] += 1.0 / spread**2
        if np.linalg.cond(precision) < 1e14:
            ranged_sigma = np.full(p, np.inf)
            ranged_sigma[used] = np.sqrt(np.clip(np.diag(np.linalg.inv(precision)), 0.0, None))
            sigma = np.where(flat, sigma, ranged_sigma)
    return _Fit(result.x, sigma, upper=upper)


def profile_upper_end(residuals: Callable[[np.ndarray], np.ndarray], x: np.ndarray, j: int, others: np.ndarray,
                      high: float, rise: float, steps: int = 40) -> float:
    """The one-sided upper end of parameter ``j`` (fitted to its lower bound): the least value
    at which the residuals' sum of squares, the other parameters refitted to first order (the
    residuals' part outside the span of their Jacobian ``others``), has risen by ``rise``
    (a profile likelihood bound); inf if it has not by ``high``. Bisection: the rise grows with
    the distance from the bound."""
    basis = np.linalg.qr(others)[0] if others.shape[1] else None

    def risen(value: float) -> float:
        shifted = x.copy()
        shifted[j] = value
        r = residuals(shifted)
        if basis is not None:
            r = r - basis @ (basis.T @ r)
        return float(r @ r)

    floor = risen(float(x[j]))
    if risen(high) - floor < rise:
        return math.inf
    below, above = float(x[j]), high
    for _ in range(steps):
        middle = 0.5 * (below + above)
        below, above = (middle, above) if risen(middle) - floor < rise else (below, middle)
    return above


def central_jacobian(model: Callable[[np.ndarray], np.ndarray], x: np.ndarray, step: np.ndarray) -> np.ndarray:
    """d model / d x by central differences, one column per parameter."""
    columns = []
    for j, h in enumerate(step):
        e = np.zeros_like(x)
        e[j] = h
        columns.append((model(x + e) - model(x - e)) / (2.0 * h))
    return np.stack(columns, axis=1)


def corrected_score(model: Callable[[np.ndarray, np.ndarray], np.ndarray], x: np.ndarray, w: np.ndarray,
                    y: np.ndarray, variance: np.ndarray, step: np.ndarray, dw: float = 1e-3,
                    iterations: int = 20) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Least squares of ``y`` on ``model(x, w)`` with an error of ``variance`` in the regressor
    ``w`` (errors in variables), corrected to first order in the variance, from the naive
    solution ``x``. The naive estimating equation ``sum_i e_i J_i`` (``e = f(w) - y``,
    ``J = df/dx``) has the expected value ``sum_i c_i``, ``c = var (f_w J_w + f_ww J / 2)``,
    instead of 0 (expand ``f(w + u)`` to second order in ``u``); the corrected score
    ``sum_i (e_i J_i - c_i) = 0`` is solved by Gauss-Newton steps (Carroll et al., Measurement
    Error in Nonlinear Models, ch. 7; for a straight line it is the classical correction of
    ``X^T X`` by ``n var``). Returns the solution, ``J`` there and the per-sample estimating
    functions ``e_i J_i - c_i`` (rows) for the covariance."""
    for _ in range(iterations):
        jac = central_jacobian(lambda p: model(p, w), x, step)
        ahead, behind, here = model(x, w + dw), model(x, w - dw), model(x, w)
        slope, curvature = (ahead - behind) / (2.0 * dw), (ahead - 2.0 * here + behind) / dw**2
        cross = (central_jacobian(lambda p: model(p, w + dw), x, step)
                 - central_jacobian(lambda p: model(p, w - dw), x, step)) / (2.0 * dw)
        scores = jac * (here - y)[:, None] - variance[:, None] * (slope[:, None] * cross + 0.5 * curvature[:, None] * jac)
        shift = -np.linalg.solve(jac.T @ jac, scores.sum(axis=0))
        x = x + shift
        if np.all(np.abs(shift) <= 1e-3 * step):
            break
    return x, jac, scores


def sandwich_covariance(jac: np.ndarray, scores: np.ndarray) -> np.ndarray:
    """The sandwich ``(J^T J)^-1 (sum_i s_i s_i^T) (J^T J)^-1 n / (n - p)`` of an estimator whose
    per-sample estimating functions ``s_i`` are the rows of ``scores``: honest where the
    residuals' variance changes from sample to sample (White 1980, HC1), as the angle error's
    share of the yaw fit's residuals does with speed and angle."""
    n, p = scores.shape
    centred = scores - scores.mean(axis=0)
    bread = np.linalg.inv(jac.T @ jac)
    return bread @ (centred.T @ centred) @ bread * n / max(1, n - p)
