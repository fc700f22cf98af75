"""The pose observer: covariance-weighted fixes, and the tyres' slip (crab angle and curvature
offset) estimated from them, so that a crabbing tractor's pose is not lagged behind."""

import math
import random

import pytest

from tractor_fuzzy_pid.observer import ObserverParams, Pose, PoseObserver

DT = 0.02  # [s] 50 Hz localisation
SPEED = 2.0  # [m/s]


def drive(observer, steps, crab, curvature_offset, kinematic_curvature=0.0, sigma=0.02, yaw_sigma=0.0035, seed=1):
    """A tractor that moves along its heading plus ``crab`` and turns at the kinematic curvature
    plus ``curvature_offset``; each fix is noisy and says so in its variance. Returns the last
    true pose."""
    rng = random.Random(seed)
    x = y = 0.0
    yaw = 0.3
    for k in range(steps):
        yaw += SPEED * (kinematic_curvature + curvature_offset) * DT
        x += SPEED * math.cos(yaw + crab) * DT
        y += SPEED * math.sin(yaw + crab) * DT
        fix = Pose(x + rng.gauss(0.0, sigma), y + rng.gauss(0.0, sigma), yaw + rng.gauss(0.0, yaw_sigma))
        observer.update(fix, k * DT, sigma**2, yaw_sigma**2, SPEED, kinematic_curvature)
    return Pose(x, y, yaw)


def lateral_lag(estimate, truth):
    """How far the estimate lies across the heading from the truth [m]."""
    return -math.sin(truth.yaw) * (estimate.x - truth.x) + math.cos(truth.yaw) * (estimate.y - truth.y)


def test_a_crabbing_tractor_is_estimated_without_lag():
    # The field profile on a side slope: rear sideslip 0.8 deg, curvature offset -0.01 1/m.
    crab, offset = math.radians(0.8), -0.01
    slip = PoseObserver(ObserverParams(crab_process_noise=0.01, curvature_process_noise=0.002))
    plain = PoseObserver(ObserverParams())
    truth = drive(slip, 2000, crab, offset)
    drive(plain, 2000, crab, offset)
    assert slip.crab == pytest.approx(crab, abs=0.004)
    assert slip.curvature_offset == pytest.approx(offset, abs=0.002)
    # Averaged over the noise: the kinematic prediction alone lags behind the crab, the
    # estimate with the slip does not.
    lags = {"slip": [], "plain": []}
    for seed in range(20):
        for name, params in (("slip", ObserverParams(crab_process_noise=0.01, curvature_process_noise=0.002)),
                             ("plain", ObserverParams())):
            observer = PoseObserver(params)
            truth = drive(observer, 1500, crab, offset, seed=seed)
            lags[name].append(lateral_lag(observer.pose, truth))
    mean = {name: sum(values) / len(values) for name, values in lags.items()}
    assert abs(mean["plain"]) > 0.005
    assert abs(mean["slip"]) < 0.002


def test_exact_fixes_are_taken_as_they_are_and_estimate_no_slip():
    observer = PoseObserver(ObserverParams(crab_process_noise=0.01, curvature_process_noise=0.002))
    truth = drive(observer, 500, math.radians(2.0), 0.02, sigma=0.0, yaw_sigma=0.0)
    assert observer.pose == truth  # bit for bit: the perfect world is unchanged
    assert observer.crab == 0.0 and observer.curvature_offset == 0.0


def test_without_slip_the_estimates_stay_near_zero():
    observer = PoseObserver(ObserverParams(crab_process_noise=0.01, curvature_process_noise=0.002))
    drive(observer, 3000, 0.0, 0.0, kinematic_curvature=0.05)
    assert abs(observer.crab) < 0.004 and abs(observer.curvature_offset) < 0.002
