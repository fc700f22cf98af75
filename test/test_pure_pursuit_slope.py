"""Pure pursuit on a side slope, closed loop through the dynamic plant: the tractor crabs
downhill and the classic law leaves a steady cross-track offset, which the integral
correction (controller_node.baseline_integral_gain) removes; at its default 0 nothing changes."""

import math

import numpy as np
import pytest

from tractor_sil.analyse.metrics import signed_cross_track
from tractor_sil.run.session import prepare_simulation

# The first leg of the N runs along +y for 100 m, across a field that falls towards +x
# (slope_downhill_azimuth 0): the full side slope, on soil (config/realism/field.yaml's tyres).
SLOPE = {
    "dynamics_node.slope": math.radians(8.0),
    "dynamics_node.cornering_stiffness_front": 30000.0,
    "dynamics_node.cornering_stiffness_rear": 30000.0,
}
DURATION = 60.0  # [s]


def _steady_error(**controller: float) -> np.ndarray:
    """The true rear axle's signed cross-track error [m] over the run's last 20 s."""
    overrides = {**SLOPE, **{f"controller_node.{k}": v for k, v in controller.items()}}
    simulation = prepare_simulation("n_shape", controller="pure_pursuit", feasible_blends=True, overrides=overrides)
    trace = simulation.run(None, DURATION).trace_builder.build()
    errors = signed_cross_track(np.column_stack([trace.x, trace.y]), trace.path)
    return errors[trace.t >= trace.t[0] + DURATION - 20.0]


@pytest.fixture(scope="module")
def classic() -> np.ndarray:
    return _steady_error()


def test_the_classic_law_leaves_a_steady_downhill_offset_on_a_side_slope(classic):
    # downhill is +x, to the right of a tractor heading +y: a negative (right) error, steady
    assert np.all(classic < -0.02)  # [m] (2.9 cm here: l_d 1.5 m times the crab angle)
    assert np.ptp(classic) < 0.005


def test_the_integral_removes_the_slopes_steady_offset(classic):
    corrected = _steady_error(baseline_integral_gain=0.3)
    assert np.max(np.abs(corrected)) < 0.001  # [m]: under a millimetre, against 2.9 cm


def test_gain_zero_written_out_is_the_default_run(classic):
    assert np.array_equal(_steady_error(baseline_integral_gain=0.0), classic)
