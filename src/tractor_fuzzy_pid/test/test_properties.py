"""Property-based tests of the fuzzy inference and the self-tuning PID (hypothesis)."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from tractor_fuzzy_pid.fuzzy import infer
from tractor_fuzzy_pid.pid import FuzzyPidParams, SelfTuningFuzzyPid
from tractor_fuzzy_pid.tracking import PAPER_HEADING_LOOP

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)


@settings(max_examples=500, deadline=None)
@given(finite, finite)
def test_inference_is_finite_and_bounded_for_any_finite_input(e, e_dot):
    out = infer(e, e_dot)
    for value in (out.kp, out.ki, out.kd):
        assert math.isfinite(value)
        # The centroid of sets on [-1, 1]; N or P alone peaks at -/+2/3.
        assert -2.0 / 3.0 - 1e-12 <= value <= 2.0 / 3.0 + 1e-12


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(min_value=-1e6, max_value=1e6, allow_nan=False), min_size=1, max_size=50))
def test_pid_output_stays_within_its_limit(errors):
    loop: FuzzyPidParams = PAPER_HEADING_LOOP
    pid = SelfTuningFuzzyPid(loop)
    for error in errors:
        out = pid.step(error, 0.02)
        assert math.isfinite(out.u) and abs(out.u) <= loop.output_limit
        assert abs(pid.integral) <= loop.integral_limit
