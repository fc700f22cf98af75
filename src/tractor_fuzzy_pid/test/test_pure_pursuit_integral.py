"""Pure pursuit's integral correction of the cross-track error: it removes the steady offset a
constant side pull leaves, is off (the classic law, bit for bit) at gain 0, and is gated,
clamped and reset as documented (docs/controller.md, "Baselines")."""

import math
from dataclasses import replace

import pytest

from tractor_fuzzy_pid.baselines import (
    INTEGRAL_LINE_CHANGE,
    INTEGRAL_MAX_POSITION_SIGMA,
    BaselineParams,
    PurePursuit,
)
from tractor_fuzzy_pid.tracking import Reference, VehicleState

DT = 0.02  # [s]
SPEED = 1.0  # [m/s]
CRAB = 0.03  # [rad] the tractor moves this far left of its heading: a side pull (a slope's crab angle)
STRAIGHT = [(0.0, 0.0), (400.0, 0.0)]
PARAMS = BaselineParams(lookahead_min=0.5, lookahead_gain=1.0)  # l_d = 1.5 m at 1 m/s


def _drive(params: BaselineParams, seconds: float, crab: float = CRAB, y0: float = 0.0) -> tuple[list[float], PurePursuit]:
    """Closed loop on a straight line along +x: kinematic rear axle whose velocity points
    ``crab`` left of its heading, the steering angle integrating the commanded rate. Returns
    the cross-track error y [m] at every step."""
    tracker = PurePursuit(params)
    tracker.set_path(STRAIGHT)
    x, y, yaw, phi = 0.0, y0, 0.0, 0.0
    errors = []
    for k in range(int(round(seconds / DT))):
        state = VehicleState(x, y, yaw, SPEED, phi)
        out = tracker.step(state, Reference(x, 0.0, 0.0, SPEED, 0.0, k * DT), DT)
        phi = min(max(phi + out.steer * DT, -params.max_steer_angle), params.max_steer_angle)
        x += SPEED * math.cos(yaw + crab) * DT
        y += SPEED * math.sin(yaw + crab) * DT
        yaw += SPEED * math.tan(phi) / params.wheelbase * DT
        errors.append(y)
    return errors, tracker


def test_without_the_integral_a_side_pull_leaves_a_steady_offset_of_the_look_ahead_times_the_crab():
    errors, tracker = _drive(PARAMS, 60.0)
    lookahead = PARAMS.lookahead_min + PARAMS.lookahead_gain * SPEED
    # alpha = -e / l_d + crab = 0 in the steady state: e = l_d crab (4.5 cm here), to the left
    assert errors[-1] == pytest.approx(lookahead * CRAB, rel=0.05)
    assert tracker.heading_offset == 0.0


def test_the_integral_removes_the_steady_offset_of_a_side_pull():
    params = replace(PARAMS, integral_gain=0.3)
    errors, tracker = _drive(params, 60.0)
    assert abs(errors[-1]) < 1e-3  # [m], against 4.5 cm without it
    assert max(abs(e) for e in errors[-500:]) < 2e-3  # settled over the last 10 s, not passing through
    # the tractor aims off the line by the crab angle: psi_i = -crab
    assert tracker.heading_offset == pytest.approx(-CRAB, abs=1e-3)


def test_gain_zero_is_the_classic_law_and_reports_no_offset():
    assert BaselineParams().integral_gain == 0.0
    tracker = PurePursuit(BaselineParams())
    tracker.set_path(STRAIGHT)
    state = VehicleState(1.0, 0.2, 0.1, SPEED, 0.05)
    out = tracker.step(state, Reference(1.0, 0.0, 0.0, SPEED, 0.0), DT)
    # the look-ahead point 1.5 m ahead on the path, 2.5 m along x; Coulter's law from it
    alpha = math.atan2(-0.2, 2.5 - 1.0) - 0.1
    expected = math.atan(2.0 * 2.0 * math.sin(alpha) / math.hypot(1.5, 0.2))
    assert out.values["steer_target"] == pytest.approx(expected, rel=1e-12)
    assert "integral_heading_offset" not in out.values and tracker.heading_offset == 0.0


def test_the_clamp_bounds_the_offset_and_it_does_not_wind_up():
    # a pull of 0.2 rad needs more than the 0.1 rad the clamp allows: the offset stops at the clamp,
    # so the error stays, smaller than without the integral, and the offset does not run on
    params = replace(PARAMS, integral_gain=0.5, integral_offset_limit=0.1)
    errors, tracker = _drive(params, 60.0, crab=0.2)
    assert tracker.heading_offset == -0.1
    lookahead = PARAMS.lookahead_min + PARAMS.lookahead_gain * SPEED
    assert errors[-1] == pytest.approx(lookahead * math.sin(0.2 - 0.1), rel=0.1)
    # the offset is the store itself: an error the other way unwinds it from the clamp at once
    tracker_state = tracker.heading_offset
    state = VehicleState(100.0, -0.05, 0.0, SPEED, 0.0)
    tracker.step(state, Reference(100.0, 0.0, 0.0, SPEED, 0.0), DT)
    assert tracker.heading_offset > tracker_state


def _learnt(tracker: PurePursuit, state: VehicleState, steps: int = 50) -> float:
    for _ in range(steps):
        tracker.step(state, Reference(state.x, 0.0, 0.0, max(state.speed, 0.0), 0.0), DT)
    return tracker.heading_offset


def _fresh(**changes) -> PurePursuit:
    tracker = PurePursuit(replace(PARAMS, integral_gain=0.5, **changes))
    tracker.set_path(STRAIGHT)
    return tracker


def test_the_integral_learns_only_near_the_line_forwards_and_on_a_good_fix():
    near = VehicleState(10.0, 0.1, 0.0, SPEED)
    assert _learnt(_fresh(), near) == pytest.approx(-0.5 * 0.1 * DT * 50)  # psi_i' = -k_i e_y
    assert _learnt(_fresh(integral_zone=0.05), near) == 0.0  # farther off than its zone
    assert _learnt(_fresh(), near._replace(speed=0.05)) == 0.0  # too slow
    assert _learnt(_fresh(), near._replace(speed=-SPEED)) == 0.0  # reversing
    degraded = (1.5 * INTEGRAL_MAX_POSITION_SIGMA) ** 2  # e.g. RTK float
    assert _learnt(_fresh(), near._replace(position_variance=degraded)) == 0.0
    good = (0.5 * INTEGRAL_MAX_POSITION_SIGMA) ** 2
    assert _learnt(_fresh(), near._replace(position_variance=good)) < 0.0


def test_it_holds_while_gated_off_and_does_not_wind_on_at_the_steering_lock():
    tracker = _fresh()
    learnt = _learnt(tracker, VehicleState(10.0, 0.1, 0.0, SPEED))
    assert _learnt(tracker, VehicleState(12.0, 0.1, 0.0, 0.0)) == learnt  # standing: held, not reset
    # far right of the line and heading away: the target sits at the left lock, where winding
    # the offset further left would only wind it up
    tracker = _fresh(integral_zone=0.5)
    locked = VehicleState(10.0, -0.4, -1.2, SPEED)
    out = tracker.step(locked, Reference(10.0, 0.0, 0.0, SPEED, 0.0), DT)
    assert out.values["steer_target"] == PARAMS.max_steer_angle
    assert _learnt(tracker, locked) == 0.0


def test_it_starts_afresh_on_a_new_path_a_reset_a_new_line_and_past_a_cusp():
    near = VehicleState(10.0, 0.1, 0.0, SPEED)
    tracker = _fresh()
    assert _learnt(tracker, near) < 0.0
    tracker.reset()  # the controller's: engaged again, stale inputs, moving off a cusp or the goal
    assert tracker.heading_offset == 0.0
    assert _learnt(tracker, near) < 0.0
    tracker.set_path(STRAIGHT)
    assert tracker.heading_offset == 0.0

    # a path that turns left by 90 deg in a wide arc: the offset learnt on the first line is
    # dropped once the path's heading has turned more than 20 deg
    arc = [(0.0, 0.0), (20.0, 0.0)] + [(20.0 + 10.0 * math.sin(a), 10.0 - 10.0 * math.cos(a))
                                       for a in (i * math.pi / 80 for i in range(1, 41))] + [(30.0, 40.0)]
    tracker = PurePursuit(replace(PARAMS, integral_gain=0.5))
    tracker.set_path(arc)
    assert _learnt(tracker, VehicleState(10.0, 0.1, 0.0, SPEED)) < 0.0
    turn = INTEGRAL_LINE_CHANGE + 0.1  # past the change, on the arc
    on_arc = VehicleState(20.0 + 10.0 * math.sin(turn), 10.0 - 10.0 * math.cos(turn), turn, SPEED)
    tracker.step(on_arc, Reference(on_arc.x, on_arc.y, turn, SPEED, 0.1), DT)
    assert abs(tracker.heading_offset) < 0.5 * 0.3 * DT  # one step's learning, from zero

    # a cusp: forwards along +x, then back along the same line
    tracker = PurePursuit(replace(PARAMS, integral_gain=0.5))
    tracker.set_path([(0.0, 0.0), (20.0, 0.0), (5.0, 0.0)])
    assert _learnt(tracker, VehicleState(10.0, 0.1, 0.0, SPEED)) < 0.0
    tracker.step(VehicleState(19.0, 0.1, 0.0, -0.05), Reference(19.0, 0.0, 0.0, -0.2, 0.0), DT)
    assert tracker.section == 1 and tracker.heading_offset == 0.0
