"""Stanley's heading and feedforward weights: Hoffmann's law at 1, and the steady state they
shift from the front axle to the rear axle in a turn."""

import math

import pytest

from tractor_fuzzy_pid.baselines import BaselineParams, Stanley
from tractor_fuzzy_pid.tracking import Reference, VehicleState

RADIUS = 20.0  # [m] a circle, turning left, centred at the origin


def _circle() -> list[tuple[float, float]]:
    return [(RADIUS * math.cos(a), RADIUS * math.sin(a)) for a in (i * math.pi / 2000.0 for i in range(1001))]


def _target(params: BaselineParams, speed: float = 1.0) -> float:
    """phi* with the rear axle on the circle at 45 deg, its yaw the circle's tangent there."""
    stanley = Stanley(params)
    stanley.set_path(_circle())
    angle = math.pi / 4
    state = VehicleState(RADIUS * math.cos(angle), RADIUS * math.sin(angle), angle + math.pi / 2, speed)
    reference = Reference(state.x, state.y, state.yaw, speed, 1.0 / RADIUS)
    return stanley.step(state, reference, 0.02).values["steer_target"]


def test_unit_weights_are_hoffmanns_law():
    default = BaselineParams()
    assert (default.stanley_heading_gain, default.stanley_feedforward_gain) == (1.0, 1.0)
    # The rear axle on the circle: the front axle is outside it and about L/R ahead in heading,
    # so Hoffmann's law (and its feedforward) steers well past the turn's own angle atan(L/R).
    assert _target(default) > 2.0 * math.atan(default.wheelbase / RADIUS)


def test_the_weights_scale_the_heading_and_feedforward_terms():
    base = BaselineParams(stanley_gain=0.0)  # no cross-track term: phi* = k_psi psi_e + k_ff atan(L kappa)
    heading = _target(BaselineParams(stanley_gain=0.0, stanley_feedforward_gain=0.0))
    feedforward = _target(BaselineParams(stanley_gain=0.0, stanley_heading_gain=0.0))
    # the polyline's curvature of the circle through its vertices: within 1 % of 1/R
    assert feedforward == pytest.approx(math.atan(base.wheelbase / RADIUS), rel=1e-2)
    assert _target(BaselineParams(stanley_gain=0.0, stanley_heading_gain=0.5, stanley_feedforward_gain=0.25)) == \
        pytest.approx(0.5 * heading + 0.25 * feedforward, abs=1e-12)


def test_weights_that_balance_the_cross_track_term_hold_the_rear_axle_on_the_path():
    # k_psi + k_ff + k L / 2 (v_s + v) = 1: the rear axle on the circle is the steady state,
    # i.e. phi* is the angle that drives the rear axle round it, atan(L / R).
    k, softening, speed, wheelbase = 1.0, 1.0, 1.0, 2.0
    heading_gain = 1.0 - k * wheelbase / (2.0 * (softening + speed))
    params = BaselineParams(stanley_gain=k, stanley_softening=softening, stanley_heading_gain=heading_gain,
                            stanley_feedforward_gain=0.0)
    assert _target(params, speed) == pytest.approx(math.atan(wheelbase / RADIUS), rel=0.05)
    assert abs(_target(BaselineParams(stanley_gain=k, stanley_softening=softening), speed) - math.atan(wheelbase / RADIUS)) > \
        0.5 * math.atan(wheelbase / RADIUS)
