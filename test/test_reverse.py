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


# --- A hand-made reversing reference (the planner's own comes with the K-turn plans) ---------


class Legs:
    """Legs of constant curvature driven one after the other, each from rest to rest with a
    trapezoid speed profile (``a`` [m/s^2], cruise ``v`` [m/s]) and ``dwell`` [s] at rest
    between legs. A leg is (length [m], steering curvature [1/m], direction +1 or -1). The
    contract of the timed path: yaw is the tractor's heading, the speed signed (negative in
    reverse), dyaw/ds = direction kappa, the tractor moves along direction (cos yaw, sin yaw)."""

    corners = ()

    def __init__(self, start, legs, v=1.0, a=0.5, dwell=1.5, lead=2.0):
        self.start, self.legs, self.v, self.a, self.dwell, self.lead = start, legs, v, a, dwell, lead
        self.poses = [start]
        self.times = [lead]
        for length, kappa, direction in legs:
            self.poses.append(self._along(self.poses[-1], length, kappa, direction))
            self.times.append(self.times[-1] + self._leg_time(length) + dwell)
        self.duration = self.times[-1]
        self.length = sum(leg[0] for leg in legs)

    def _leg_time(self, length):
        ramp = self.v / self.a
        if length >= self.v * ramp:
            return 2.0 * ramp + (length - self.v * ramp) / self.v
        return 2.0 * math.sqrt(length / self.a)

    def _distance(self, tau, length):
        """Arc length and speed tau [s] into a leg."""
        total = self._leg_time(length)
        tau = min(max(tau, 0.0), total)
        peak = min(self.v, math.sqrt(length * self.a))
        ramp = peak / self.a
        if tau < ramp:
            return 0.5 * self.a * tau * tau, self.a * tau
        if tau > total - ramp:
            left = total - tau
            return length - 0.5 * self.a * left * left, self.a * left
        return 0.5 * peak * ramp + peak * (tau - ramp), peak

    @staticmethod
    def _along(pose, s, kappa, direction):
        x, y, yaw = pose
        end = yaw + direction * kappa * s
        if abs(kappa) < 1e-12:
            return x + direction * s * math.cos(yaw), y + direction * s * math.sin(yaw), yaw
        return x + (math.sin(end) - math.sin(yaw)) / kappa, y - (math.cos(end) - math.cos(yaw)) / kappa, end

    def reference_at(self, t):
        from tractor_path_planner.trajectory import TrajectoryPoint

        k = 0
        while k + 1 < len(self.legs) and t >= self.times[k + 1]:
            k += 1
        length, kappa, direction = self.legs[k]
        s, speed = self._distance(t - self.times[k], length)
        x, y, yaw = self._along(self.poses[k], s, kappa, direction)
        speed *= direction
        return TrajectoryPoint(t, x, y, yaw, speed, kappa, speed * math.cos(yaw), speed * math.sin(yaw), 0.0, 0.0, s)

    def geometric_path(self, spacing=0.5, blend_spacing=0.02):
        rows = []
        for (length, kappa, direction), pose in zip(self.legs, self.poses):
            n = max(2, int(length / 0.05))
            rows += [self._along(pose, length * i / n, kappa, direction) for i in range(n + (pose is self.poses[-2]))]
        return np.array(rows)


def reverse_run(legs, controller, start=(0.0, 0.0, 0.0), realism=None, overrides=None, **profile):
    from tractor_sil.runner import Simulation

    reference = Legs(start, legs, **profile)
    path = scenario_path("straight")
    parameters = prepare_parameters(None, path, controller=controller, realism=realism, seed=1)
    for key, value in (overrides or {}).items():
        node, name = key.split(".")
        parameters[node][name] = value
    scenario = load_scenario(path)
    from dataclasses import replace

    from tractor_common.scenario import Pose2D

    scenario = replace(scenario, initial_pose=Pose2D(*start))
    simulation = Simulation(parameters, scenario)
    simulation.planner.trajectory = reference
    builder = simulation.run().trace_builder
    return builder.build(), reference, simulation


def path_errors(trace, reference):
    """Distance of the true rear axle from the planned path, at each odometry stamp [m]."""
    from shapely.geometry import LineString, Point

    line = LineString(reference.geometric_path())
    return np.array([line.distance(Point(x, y)) for x, y in zip(trace.x, trace.y)])


def test_improved_mode_tracks_a_straight_line_backwards():
    trace, reference, _ = reverse_run([(15.0, 0.0, -1)], "improved")
    errors = path_errors(trace, reference)
    end = reference.poses[-1]
    print(f"straight backwards: max path error {errors.max():.4f} m, final x {trace.x[-1]:.3f} m")
    assert trace.speed.min() < -0.9  # it did reverse, at the reference's 1 m/s
    assert errors.max() < 0.01
    assert math.hypot(trace.x[-1] - end[0], trace.y[-1] - end[1]) < 0.05
