"""Reversing: runs that never reverse unchanged, the trackers in reverse, cusps, the paper
controller's refusal, the per-turn metrics of forward and reverse parts."""

import hashlib
import math

import numpy as np
import pytest

from tractor_common.scenario import load_scenario
from tractor_dynamics.model import PlantParams, TerrainParams, TractorState, plant_stepper
from tractor_sil.config import scenario_path
from tractor_sil.runner import Simulation
from tractor_sil.session import prepare_parameters

# sha256 of the closed-loop traces (t, x, y, yaw, speed, steering angle, steering command, as
# little-endian doubles) of forward runs, measured before the plant and the controllers could
# reverse: a run that never reverses must stay bit for bit what it was.
FORWARD_DIGESTS = {
    ("straight", "paper"): "e4cf6fc7ddda2e5f77bc687ff14c3ce7651d2b77e8fd30b7956f17870b702e45",
    ("curve", "improved"): "511540989501b29caae130bb27ad1e0311779ebccefa0ec1c5c6f5b89a14c67e",
    ("n_shape", "pure_pursuit"): "644ca0c93af99480ade5cb677c569cc4fc8f5e200daf2a74ebde2399d4808c75",
    ("curve", "stanley"): "281456ed6538d75680ed9ec4315d53278befda080a272fe154b9b2a66bb14997",
}
# The dynamic plant on an 8 deg slope with slipping tyres, 20 s of a smooth forward command.
FORWARD_SLIP_DIGEST = "146e3682b4edddddd412cdfa066947489c10f642612c921969fedaa925855c2c"


def _trace_digest(*arrays) -> str:
    digest = hashlib.sha256()
    for array in arrays:
        digest.update(np.ascontiguousarray(array, dtype="<f8").tobytes())
    return digest.hexdigest()


@pytest.mark.parametrize("key", sorted(FORWARD_DIGESTS))
def test_runs_that_never_reverse_are_bit_identical_to_before(key):
    name, controller = key
    path = scenario_path(name)
    parameters = prepare_parameters(None, path, controller=controller, feasible_blends=True)
    trace = Simulation(parameters, load_scenario(path)).run().trace_builder.build()
    assert _trace_digest(trace.t, trace.x, trace.y, trace.yaw, trace.speed, trace.steer_angle,
                         trace.steer_cmd) == FORWARD_DIGESTS[key]


def test_the_slipping_plant_driven_forwards_is_bit_identical_to_before():
    terrain = TerrainParams(slope=math.radians(8.0), cornering_stiffness_front=30000.0,
                            cornering_stiffness_rear=30000.0)
    stepper = plant_stepper(PlantParams(model="dynamic", terrain=terrain), 0.01)
    state, digest = TractorState(theta=math.pi / 2).as_tuple(), hashlib.sha256()
    for k in range(2000):
        t = 0.01 * k
        state = stepper(state, (0.8 + 0.2 * math.sin(0.7 * t), 0.15 * math.sin(1.3 * t)))
        assert state[4] > 0.0  # never reverses
        digest.update(np.array(state, dtype="<f8").tobytes())
    assert digest.hexdigest() == FORWARD_SLIP_DIGEST
