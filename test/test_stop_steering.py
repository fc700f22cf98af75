"""At a stop every controller keeps its wheels on the path's angle: within 2 deg from 0.3 m/s to
standstill, in the field (noise, steering dead time, lag, play, a slope), and there they stay."""

from __future__ import annotations

import numpy as np
import pytest

from tractor_common.scenario import load_scenario
from tractor_sil.config.files import config_dir, scenario_path
from tractor_sil.config.parameters import layer_parameters
from tractor_sil.run.runner import Simulation
from tractor_sil.run.session import prepare_parameters


def field_run(controller: str, seed: int):
    path = scenario_path("straight")
    parameters = prepare_parameters(None, path, controller=controller, feasible_blends=True, realism="field", seed=seed)
    if controller in ("pure_pursuit", "stanley"):  # the baselines as the project runs them in the field: tuned there
        parameters = layer_parameters(parameters, [config_dir() / "tuned" / f"{controller}_field.yaml"])
    return Simulation(parameters, load_scenario(path)).run().trace_builder.build()


@pytest.mark.parametrize("seed", [1, 2])
@pytest.mark.parametrize("controller", ["improved", "paper", "pure_pursuit", "stanley"])
def test_the_wheels_stay_within_2_deg_of_the_paths_angle_from_0_3_m_s_to_standstill(controller, seed):
    trace = field_run(controller, seed)
    fast = np.flatnonzero(np.abs(trace.speed) >= 0.3)
    slowed_at = trace.t[fast[-1] + 1]  # from here on the true tractor is below 0.3 m/s, to the end
    after = trace.steer_angle_t >= slowed_at
    assert after.sum() > 100 and trace.t[-1] - slowed_at > 3.0  # the stop and the settle time after it
    angles = np.degrees(trace.steer_angle[after])  # a straight path: its angle is 0
    print(f"{controller}, seed {seed}: within {np.abs(angles).max():.2f} deg of the path from 0.3 m/s to standstill")
    assert np.abs(angles).max() <= 2.0


def test_the_wheels_are_free_while_the_tractor_starts_off():
    """Starting off (the reference gaining speed from rest, the tractor heading 45 deg off the
    straight's direction) the tracker steers as it must: the band holds only while the
    reference brakes, or rests at its goal."""
    trace = field_run("improved", 1)
    starting = (trace.steer_angle_t - trace.t[0]) < 2.0  # the reference is below 0.8 m/s and accelerating
    assert np.degrees(np.abs(trace.steer_angle[starting])).max() > 10.0
