"""Reversing: runs that never reverse unchanged, the trackers in reverse, cusps, the paper
controller's refusal, the per-turn metrics of forward and reverse parts."""

import hashlib
import math

import numpy as np
import pytest

from tractor_common.scenario import load_scenario
from tractor_dynamics.model import PlantParams, TerrainParams, TractorState, plant_stepper
from tractor_sil.config.files import scenario_path
from tractor_sil.run.runner import Simulation
from tractor_sil.run.session import prepare_parameters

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


def reverse_run(legs, controller, start=(0.0, 0.0, 0.0), realism=None, overrides=None, offset=(0.0, 0.0, 0.0),
                **profile):
    reference = Legs(start, legs, **profile)
    path = scenario_path("straight")
    parameters = prepare_parameters(None, path, controller=controller, realism=realism, seed=1)
    for key, value in (overrides or {}).items():
        node, name = key.split(".")
        parameters[node][name] = value
    scenario = load_scenario(path)
    from dataclasses import replace

    from tractor_common.scenario import Pose2D

    scenario = replace(scenario, initial_pose=Pose2D(*(a + b for a, b in zip(start, offset))))
    simulation = Simulation(parameters, scenario)
    simulation.planner.trajectory = reference
    builder = simulation.run().trace_builder
    return builder.build(), reference, simulation


def path_errors(trace, reference):
    """Distance of the true rear axle from the planned path, at each odometry stamp [m]."""
    from shapely.geometry import LineString, Point

    line = LineString(reference.geometric_path())
    return np.array([line.distance(Point(x, y)) for x, y in zip(trace.x, trace.y)])


@pytest.mark.parametrize("controller, start_max, settled_max", [("improved", 0.2, 0.005), ("pure_pursuit", 0.2, 0.01)])
def test_a_straight_line_backwards_is_tracked_from_an_offset(controller, start_max, settled_max):
    # 15 m backwards along +x's opposite, the tractor starting 0.2 m left of the line and 3 deg off.
    trace, reference, _ = reverse_run([(15.0, 0.0, -1)], controller, offset=(0.0, 0.2, 0.05))
    errors = path_errors(trace, reference)
    end = reference.poses[-1]
    settled = trace.t > 12.0  # after about 10 m
    print(f"{controller} straight backwards: max {errors.max():.4f} m, after 10 m {errors[settled].max():.4f} m")
    assert trace.speed.min() < -0.9  # it reversed, at the reference's 1 m/s
    assert np.all(trace.x[trace.t > 3.0] < 0.0)
    assert errors.max() <= start_max + 1e-6  # no overshoot beyond the start's offset
    assert errors[settled].max() < settled_max
    assert math.hypot(trace.x[-1] - end[0], trace.y[-1] - end[1]) < 0.05


REVERSE_ARC = [(2.0, 0.0, -1), (4.0 * math.pi / 2, 0.25, -1), (5.0, 0.0, -1)]  # 90 deg backwards on R = 4 m


@pytest.mark.parametrize("controller, realism, bound", [
    ("improved", None, 0.005), ("improved", "rtk", 0.01), ("pure_pursuit", None, 0.06)])
def test_a_reverse_arc_is_tracked_with_a_small_error(controller, realism, bound):
    trace, reference, _ = reverse_run(REVERSE_ARC, controller, realism=realism)
    errors = path_errors(trace, reference)
    end = reference.poses[-1]
    print(f"{controller} reverse arc ({realism}): max path error {errors.max():.4f} m")
    assert end[2] == pytest.approx(-math.pi / 2)  # steering left backwards turns the heading right
    assert trace.speed.min() < -0.9
    assert errors.max() < bound
    assert math.hypot(trace.x[-1] - end[0], trace.y[-1] - end[1]) < 0.05
    assert trace.yaw[-1] == pytest.approx(end[2], abs=0.02)


# --- Through the planner's timed path: a K-turn of clothoids and arcs ------------------------

KTURN_PIECES = [(10.0, 0.0, 0.0, 1), (2.0, 0.0, 0.25, 1), (2.0, 0.25, 0.25, 1), (4.0, -0.25, -0.25, -1),
                (2.0, 0.25, 0.25, 1), (2.0, 0.25, 0.0, 1), (8.0, 0.0, 0.0, 1)]


def kturn_scenario(tmp_path, pieces=KTURN_PIECES, name="kturn"):
    """A scenario file whose segments drive ``pieces`` [(length, k0, k1, direction)]."""
    from tractor_path_planner.segments import chain

    segments = chain("turn", 0, (0.0, 0.0, 0.0), [tuple(p) for p in pieces], 1.0)
    end = segments[-1].end()
    rows = "\n".join(f"  - [turn, 0, {s.x!r}, {s.y!r}, {s.yaw!r}, {s.length!r}, {s.k0!r}, {s.k1!r}, {s.speed!r}, {s.direction}]"
                     for s in segments)
    path = tmp_path / f"{name}.yaml"
    path.write_text(f"name: {name}\nv_max: 1.0\na_max: 0.5\ninitial_pose: {{x: 0.0, y: 0.0, yaw: 0.0}}\n"
                    f"waypoints: [[0.0, 0.0], [{end[0]!r}, {end[1]!r}]]\ncusp_steering: {{wheelbase: 2.0, steer_rate: 0.5}}\n"
                    f"segments:\n{rows}\n", encoding="utf-8")
    return path


def kturn_run(tmp_path, controller, realism=None, overrides=None):
    path = kturn_scenario(tmp_path)
    parameters = prepare_parameters(None, path, controller=controller, realism=realism, seed=1)
    for key, value in (overrides or {}).items():
        node, name = key.split(".")
        parameters[node][name] = value
    simulation = Simulation(parameters, load_scenario(path))
    return simulation.run().trace_builder.build(), simulation


@pytest.mark.parametrize("controller, realism", [("improved", None), ("improved", "field"), ("pure_pursuit", "rtk")])
def test_at_each_cusp_the_tractor_stops_and_steers_to_the_next_angle_before_driving_on(tmp_path, controller, realism):
    from shapely.geometry import LineString, Point

    trace, simulation = kturn_run(tmp_path, controller, realism)
    path = simulation.planner.trajectory
    cusps = path.cusps
    assert len(cusps) == 2
    status, status_t = trace.status, trace.status_t
    assert np.nanmax(status["cusps_passed"]) == 2 and np.nanmax(status["cusps_stuck"]) == 0
    angle = np.interp(trace.t, trace.steer_angle_t, trace.steer_angle)
    for cusp in cusps:
        target = math.atan(2.0 * cusp.kappa_after)
        # The wait: from the arrival to its release (the status's at_cusp back to 0).
        waiting = (status_t > cusp.t_arrive) & (status["at_cusp"] == 1)
        assert waiting.any()
        released = status_t[(status_t > status_t[waiting][0]) & (status["at_cusp"] == 0)][0]
        at_release = int(np.searchsorted(trace.t, released))
        during = (trace.t > status_t[waiting][0] + 0.5) & (trace.t < released)
        moved = (trace.t > cusp.t_arrive) & (trace.speed * cusp.direction_after > 0.1)
        print(f"{controller} cusp at {cusp.t_arrive:.1f} s: released at {released:.2f} s (dwell ends {cusp.t_leave:.2f} s), "
              f"steering {math.degrees(angle[at_release]):+.2f} deg for {math.degrees(target):+.2f} deg")
        assert released >= cusp.t_leave - 0.05  # not before the planner's dwell ends
        assert abs(angle[at_release] - target) < 0.025  # within the tolerance (plus the sensor's 0.1 deg)
        assert np.max(np.abs(trace.speed[during])) < 0.15  # stood still while waiting
        assert trace.t[np.argmax(moved)] >= released - 0.05  # and drove on only after the release
    line = LineString(simulation.planner.planned_path()[:, :2])
    errors = np.array([line.distance(Point(x, y)) for x, y in zip(trace.x, trace.y)])
    print(f"{controller} ({realism}) K-turn: max path error {errors.max():.4f} m")
    assert errors.max() < (0.06 if controller == "improved" else 0.2)
    assert simulation.controller.mode == "at_goal"


def test_a_cusp_the_steering_cannot_reach_is_a_stuck_mode_and_a_failed_check(tmp_path):
    # The plant's steering stops at 12 deg (a fault: the end stops of a damaged linkage), the
    # controller and planner think 35 deg: the K-turn's second cusp wants +26.6 deg.
    trace, simulation = kturn_run(tmp_path, "improved", overrides={"dynamics_node.max_steer_angle": math.radians(12.0)})
    status = trace.status
    assert np.nanmax(status["cusps_stuck"]) >= 1
    assert np.nanmax(status["cusps_passed"]) < 2
    logic = simulation.controller
    assert logic.mode == "stuck_at_cusp"
    report = logic.status(0)
    assert report.level == "error" and "stuck at cusp" in report.message
    # Not a hang: the run ended on time, the tractor standing at the cusp.
    assert trace.t[-1] == pytest.approx(simulation.planner.run_duration, abs=0.1)
    assert abs(trace.speed[-1]) < 0.1


@pytest.mark.parametrize("controller", ["paper", "stanley"])
def test_a_controller_without_reverse_refuses_a_reversing_plan_in_one_line(tmp_path, capsys, controller):
    from tractor_sil.cli.main import main

    path = kturn_scenario(tmp_path)
    out = tmp_path / "run"
    assert main(["run", "--scenario", str(path), "--controller", controller, "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert str(path) in err and f"controller '{controller}' cannot reverse" in err and "from segment 3" in err
    assert not (out / "bag").exists()  # refused before anything ran
    backwards = kturn_scenario(tmp_path, [(5.0, 0.0, 0.0, -1)], name="backwards")
    assert main(["run", "--scenario", str(backwards), "--controller", controller, "--quiet"]) == 2
    assert "the plan reverses at its start" in capsys.readouterr().err


def test_a_controller_without_reverse_stops_on_a_reference_moving_backwards():
    # The ROS graph has no plan to check beforehand: the controller node refuses at run time.
    from tractor_common.params import defaults
    from tractor_common.samples import JointSample, OdometrySample, ReferenceSample
    from tractor_fuzzy_pid.controller_logic import PARAMETERS, ControllerConfig, ControllerLogic

    logic = ControllerLogic(ControllerConfig.from_parameters(dict(defaults(PARAMETERS), controller="paper")))
    logic.on_reference(ReferenceSample(0, -0.01, 0.0, 0.0, -0.5, 0.0), 0)
    logic.on_joints(JointSample(0, 0.0, 0.0, 0.0), 0)
    record = logic.answer_odometry(OdometrySample(0, 0.0, 0.0, 0.0, 0.0, 0.0), 0)
    assert record is not None and record.command == (0.0, 0.0)
    assert logic.mode == "cannot_reverse"
    report = logic.status(0)
    assert report.level == "error" and "cannot reverse" in report.message


def test_a_k_turn_plan_runs_and_its_metrics_split_forward_and_reverse_parts(tmp_path, capsys):
    import json

    from tractor_sil.cli.main import main

    field = tmp_path / "small.yaml"
    field.write_text("boundary: [[0, 0], [40, 0], [40, 24], [0, 24]]\n", encoding="utf-8")
    assert main(["plan", str(field), "--out", str(tmp_path / "plan"), "--headland", "6", "--angle", "0",
                 "--allow-reverse", "--turn", "k_turn", "--no-plot"]) == 0
    capsys.readouterr()
    scenario = tmp_path / "plan" / "scenario.yaml"
    assert main(["run", "--scenario", str(scenario), "--controller", "improved", "--out", str(tmp_path / "run"),
                 "--no-plots"]) == 0
    out = capsys.readouterr().out
    assert "turns reverse: path error max forward" in out
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["reached_goal"] and metrics["failed_checks"] == []
    turns = metrics["field"]["turns"]
    cusps = sum(t["cusps"] for t in turns)
    assert cusps >= 2 * len(turns) and metrics["cusps"]["passed"] == cusps and metrics["cusps"]["stuck"] == 0
    for turn in turns:
        assert turn["max_path_error_forward"] is not None and turn["max_path_error_reverse"] is not None
        assert max(turn["max_path_error_forward"], turn["max_path_error_reverse"]) == turn["max_path_error"]
        assert turn["max_path_error"] < 0.05
        assert 0.5 < turn["cusp_stop_s"] < turn["duration_s"]  # it stood at its cusps
    # A report of the bag splits the turns again, from the plan in the bag's identity.
    assert main(["report", str(tmp_path / "run"), "--out", str(tmp_path / "report")]) == 0
    again = json.loads((tmp_path / "report" / "metrics.json").read_text())["field"]["turns"]
    assert [t["max_path_error_reverse"] for t in again] == pytest.approx([t["max_path_error_reverse"] for t in turns])


def test_the_bench_reports_the_k_turn_tracking_with_its_targets():
    from tractor_sil.study.bench.field_report import field_targets, markdown_lines

    row = {"realism": "rtk", "controller": "improved", "reached_goal": True, "swath_max": 0.019, "turn_max": 0.016,
           "turn_forward_max": 0.016, "turn_reverse_max": 0.2, "cusps": 32, "stuck": 0, "cusp_stop_s": 4.6,
           "turn_time_s": 20.8, "covered_pct": 100.0, "failed_checks": []}
    plan = {"field": "rectangle.yaml", "swaths": 17, "turns": 16, "outside": 0, "headland_m": 6.0, "angle_deg": 0.0,
            "planned_covered_pct": 100.0, "planned_time_s": 1100.0}
    section = {"plans": [plan], "tracking": [], "planning": {"wall_s": 1.0, "area_ha": 60.0, "swaths": 10},
               "k_turn_tracking": [row, dict(row, controller="pure_pursuit"), dict(row, realism="field", turn_max=0.31)]}
    results = field_targets(section, lambda name, value, limit, met: (name, met))
    k_turn = {name: met for name, met in results if "K-turns" in name}
    assert k_turn["fields: rectangle K-turns, improved, rtk: max turn path error, forward parts"]
    assert not k_turn["fields: rectangle K-turns, improved, rtk: max turn path error, reverse parts"]  # 0.2 > 0.15
    assert not k_turn["fields: rectangle K-turns, improved, field: max turn path error"]  # 0.31 > 0.30
    assert not any("pure_pursuit" in name for name in k_turn)  # reported beside, no target
    table = "\n".join(markdown_lines(section))
    assert "| rtk | pure_pursuit | 0.0160 | 0.2000 | 0.0190 | 32 | 0 | 4.6 | 20.8 | yes |" in table
