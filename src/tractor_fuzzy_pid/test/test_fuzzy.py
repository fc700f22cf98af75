"""Tests of the fuzzy tuner (Figs. 6-7, Table 1) and of the self-tuning PID."""

import math

import numpy as np
import pytest

from tractor_fuzzy_pid.fuzzy import (
    INPUT_SETS,
    OUTPUT_SETS,
    RULES,
    centroid,
    fuzzify,
    infer,
    input_membership,
    output_membership,
    parse_rule_table,
)
from tractor_fuzzy_pid.pid import FuzzyPidParams, SelfTuningFuzzyPid
from tractor_fuzzy_pid.skfuzzy_reference import skfuzzy_infer, skfuzzy_tuner

# Table 1 rows (e' = ZE and e' = PB) retyped from the paper, as a check on the parsed table.
PRINTED_ZE = {"kp": "N N N Z N N N", "ki": "P P P Z P P P", "kd": "P P Z N Z P P"}
PRINTED_PB = {"kp": "N P P P N P N", "ki": "P Z N N P Z P", "kd": "P Z N N P Z P"}


def as_letters(rules_row):
    return " ".join(OUTPUT_SETS[i] for i in rules_row)


def test_table_1_has_49_rules_per_output_as_printed():
    for name in ("kp", "ki", "kd"):
        assert len(RULES[name]) == 7 and all(len(row) == 7 for row in RULES[name])
        assert as_letters(RULES[name][INPUT_SETS.index("ZE")]) == PRINTED_ZE[name]
        assert as_letters(RULES[name][INPUT_SETS.index("PB")]) == PRINTED_PB[name]
    # The text's worked example (e = NB, e' = ZE -> Kp P, Ki N, Kd P) disagrees with the table,
    # which gives N, P, P; the table wins (docs/paper_notes.md).
    row = INPUT_SETS.index("ZE")
    assert [OUTPUT_SETS[RULES[k][row][0]] for k in ("kp", "ki", "kd")] == ["N", "P", "P"]


def test_malformed_rule_table_is_rejected():
    with pytest.raises(ValueError, match="rule table"):
        parse_rule_table("NB kp: P Z N\n")


@pytest.mark.parametrize("x", np.linspace(-4.0, 4.0, 81))
def test_fuzzification_is_a_partition_of_unity(x):
    memberships = fuzzify(float(x))
    assert sum(m for _, m in memberships) == pytest.approx(1.0)
    for index, degree in memberships:
        assert degree == pytest.approx(input_membership(index, float(x)))


def test_centroid_is_exact():
    z = np.linspace(-1.0, 1.0, 400001)
    rng = np.random.default_rng(3)
    for clips in rng.uniform(0.0, 1.0, size=(50, 3)):
        aggregate = np.maximum.reduce([np.minimum(c, [output_membership(k, v) for v in z[::100]]) for k, c in enumerate(clips)])
        zz = z[::100]
        numeric = np.trapezoid(aggregate * zz, zz) / np.trapezoid(aggregate, zz) if hasattr(np, "trapezoid") else np.trapz(aggregate * zz, zz) / np.trapz(aggregate, zz)
        assert centroid(*clips) == pytest.approx(numeric, abs=2e-4)
    assert centroid(1.0, 0.0, 0.0) == pytest.approx(-2.0 / 3.0)  # centroid of N alone
    assert centroid(0.0, 1.0, 0.0) == pytest.approx(0.0)


def exact_centroid_by_breakpoints(clips):
    """The aggregate is linear between its breakpoints (where a set meets its clip level, or
    two sets cross), so the trapezoid rule on them integrates it exactly."""
    clip_n, clip_z, clip_p = clips
    half = [0.0, 0.5, 1.0, clip_z, 1.0 - clip_z, clip_n, 1.0 - clip_n, clip_p, 1.0 - clip_p]
    z = np.unique(np.clip(half + [-b for b in half], -1.0, 1.0))
    m = np.maximum.reduce([np.minimum(c, [output_membership(k, v) for v in z]) for k, c in enumerate(clips)])
    w = np.diff(z)
    area = np.sum(w * (m[:-1] + m[1:]) / 2)
    moment = np.sum(w / 6 * (z[:-1] * (2 * m[:-1] + m[1:]) + z[1:] * (m[:-1] + 2 * m[1:])))
    return moment / area


def test_closed_form_centroid_equals_the_breakpoint_integral():
    rng = np.random.default_rng(8)
    cases = list(rng.uniform(0.0, 1.0, size=(300, 3)))
    cases += [(0.0, 0.3, 0.7), (0.8, 0.0, 0.0), (0.5, 0.5, 0.5), (0.2, 1.0, 0.0), (1.0, 1.0, 1.0), (0.0, 0.6, 0.6)]
    for clips in cases:
        assert centroid(*clips) == pytest.approx(exact_centroid_by_breakpoints(clips), abs=1e-12)


def test_same_outputs_as_scikit_fuzzy_on_541_points():
    # scikit-fuzzy samples the output universe (here 2001 points, step h = 1e-3) and integrates
    # the sampled aggregate; our centroid is exact. A clip point falling between two samples
    # moves the sampled centroid by at most about h, so 2 h is the tolerance.
    simulation = skfuzzy_tuner(2001)
    tolerance = 2 * 2.0 / 2000
    worst = 0.0
    rng = np.random.default_rng(11)
    grid = [(e, de) for e in np.linspace(-3.0, 3.0, 21) for de in np.linspace(-3.0, 3.0, 21)]
    grid += [tuple(p) for p in rng.uniform(-3.5, 3.5, size=(100, 2))]  # off-grid points too
    for e, de in grid:
        theirs = skfuzzy_infer(simulation, float(e), float(de))
        ours = infer(float(e), float(de))
        worst = max(worst, *(abs(t - o) for t, o in zip(theirs, (ours.kp, ours.ki, ours.kd))))
    print("largest difference to scikit-fuzzy:", worst)
    assert worst <= tolerance


def test_inputs_beyond_the_universe_saturate():
    assert infer(10.0, -10.0) == infer(3.0, -3.0)


LOOP = FuzzyPidParams(kp0=1.0, ki0=0.5, kd0=0.1, kp_scale=0.3, ki_scale=0.1, kd_scale=0.05,
                      error_range=2.0, error_rate_range=1.0, output_limit=1.0, integral_limit=10.0)


def test_pid_gains_move_with_the_fuzzy_tuner_and_stay_within_scale():
    pid = SelfTuningFuzzyPid(LOOP)
    for error in np.linspace(-3, 3, 31):
        out = pid.step(float(error), 0.02)
        assert abs(out.kp - LOOP.kp0) <= LOOP.kp_scale + 1e-12
        assert abs(out.ki - LOOP.ki0) <= LOOP.ki_scale + 1e-12
        assert abs(out.kd - LOOP.kd0) <= LOOP.kd_scale + 1e-12
        assert abs(out.u) <= LOOP.output_limit


def test_plain_pid_when_fuzzy_is_off():
    pid = SelfTuningFuzzyPid(LOOP, use_fuzzy=False)
    out = pid.step(0.2, 0.02)
    assert (out.kp, out.ki, out.kd) == (1.0, 0.5, 0.1)
    assert out.u == pytest.approx(1.0 * 0.2 + 0.5 * 0.2 * 0.02)


def test_integral_does_not_wind_up_while_saturated():
    pid = SelfTuningFuzzyPid(LOOP, use_fuzzy=False)
    for _ in range(500):  # 10 s of a large error: the output saturates
        pid.step(5.0, 0.02)
    integral_when_saturated = pid.integral
    assert integral_when_saturated < 1.0  # conditional integration stopped it early
    out = pid.step(-0.1, 0.02)  # the error reverses: the output leaves saturation at once
    assert out.u < 0.0


def test_derivative_is_filtered():
    params = FuzzyPidParams(kp0=0.0, ki0=0.0, kd0=1.0, kp_scale=0, ki_scale=0, kd_scale=0, error_range=1, error_rate_range=1,
                            output_limit=1e9, derivative_tau=0.1)
    pid = SelfTuningFuzzyPid(params, use_fuzzy=False)
    pid.step(0.0, 0.01)
    first = pid.step(1.0, 0.01).u  # a step: raw derivative 100, filtered 100 * dt / (tau + dt)
    assert first == pytest.approx(100.0 * 0.01 / 0.11)


@pytest.mark.parametrize("bad", [{"output_limit": 0.0}, {"kp0": -1.0}, {"error_range": math.nan}])
def test_invalid_loop_parameters(bad):
    values = dict(kp0=1.0, ki0=0.0, kd0=0.0, kp_scale=0.0, ki_scale=0.0, kd_scale=0.0, error_range=1.0,
                  error_rate_range=1.0, output_limit=1.0)
    values.update(bad)
    with pytest.raises(ValueError, match=f"FuzzyPidParams.{next(iter(bad))}"):
        FuzzyPidParams(**values)
