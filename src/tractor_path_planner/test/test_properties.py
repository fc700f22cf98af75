"""Property-based tests of the trajectory generator (hypothesis)."""

import math

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from tractor_common.scenario import Scenario
from tractor_path_planner.trajectory import build_trajectory

coordinate = st.floats(min_value=-200.0, max_value=200.0, allow_nan=False)


@st.composite
def scenarios(draw):
    start = (draw(coordinate), draw(coordinate))
    legs = draw(st.lists(st.tuples(st.floats(min_value=1.0, max_value=100.0), st.floats(min_value=-math.pi, max_value=math.pi)),
                         min_size=1, max_size=4))
    points = [start]
    for length, heading in legs:
        x, y = points[-1]
        points.append((x + length * math.cos(heading), y + length * math.sin(heading)))
    for previous, following in zip(legs, legs[1:]):  # a U-turn is rejected by the scenario check
        assume(abs(math.remainder(following[1] - previous[1], math.tau)) < math.radians(179.0))
    lengths = [length for length, _ in legs]
    room = min([lengths[0], lengths[-1]] + [length / 2 for length in lengths])
    blend = draw(st.floats(min_value=0.0, max_value=0.99)) * room
    v_max = draw(st.floats(min_value=0.1, max_value=5.0))
    a_max = draw(st.floats(min_value=0.1, max_value=3.0))
    return Scenario("random", tuple(points), v_max, a_max, blend)


@settings(max_examples=60, deadline=None)
@given(scenarios())
def test_reference_is_continuous_bounded_and_monotone(scenario):
    trajectory, _ = build_trajectory(scenario)
    dt = min(0.01, trajectory.duration / 2000)
    times = np.arange(-0.5, trajectory.duration + 0.5, dt)
    rows = np.array([(p.x, p.y, p.vx, p.vy, p.distance, p.speed) for p in map(trajectory.reference_at, times)])
    assert np.all(np.isfinite(rows))
    steps = np.hypot(*np.diff(rows[:, :2], axis=0).T)
    assert steps.max() <= scenario.v_max * dt * (1 + 1e-6) + 1e-12  # continuous, speed-bounded
    assert rows[:, 5].max() <= scenario.v_max * (1 + 1e-9)
    assert np.all(np.diff(rows[:, 4]) >= -1e-12)  # progress never goes back
    end = trajectory.reference_at(trajectory.duration + 1.0)
    assert math.hypot(end.x - scenario.waypoints[-1][0], end.y - scenario.waypoints[-1][1]) < 1e-6
    # Tangential acceleration bounded by a_max (the blend's normal part is checked in the scenarios).
    tangential = np.diff(rows[:, 4], n=2) / dt**2
    assert np.abs(tangential).max() <= scenario.a_max * (1 + 1e-6) + 1e-6
