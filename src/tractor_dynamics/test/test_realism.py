"""Each piece of the real world on its own (docs/plant.md): sensor noise, bias, latency, the
RTK-float episode; steering dead time, lag, backlash, offset; slip on a slope; model mismatch."""

import math
import statistics

import pytest

from tractor_common.params import defaults
from tractor_common.samples import OdometrySample
from tractor_common.scenario import Pose2D
from tractor_dynamics.dynamics_logic import PARAMETERS, DynamicsConfig, DynamicsLogic
from tractor_dynamics.model import PlantParams, TerrainParams, TractorParams, sideslip_angles
from tractor_dynamics.realism import ActuatorParams, Actuators, LocalisationSensor, SensorParams

MS = 1_000_000


def truth(k: int) -> OdometrySample:
    return OdometrySample(k * 20 * MS, 1.0 * k, 2.0, 0.5, 1.0, 0.1)


def test_white_noise_has_the_configured_spread_and_the_covariance_says_so():
    sensor = LocalisationSensor(SensorParams(position_noise=0.02, heading_noise=0.0035, speed_noise=0.03, seed=4))
    measured = [sensor.measure(truth(k)) for k in range(20000)]
    dx = [m.x - truth(k).x for k, m in enumerate(measured)]
    dyaw = [m.yaw - 0.5 for m in measured]
    assert statistics.pstdev(dx) == pytest.approx(0.02, rel=0.03)
    assert abs(statistics.fmean(dx)) < 0.001
    assert statistics.pstdev(dyaw) == pytest.approx(0.0035, rel=0.03)
    assert statistics.pstdev([m.speed - 1.0 for m in measured]) == pytest.approx(0.03, rel=0.03)
    assert measured[0].position_variance == pytest.approx(0.02**2) and measured[0].yaw_variance == pytest.approx(0.0035**2)


def test_the_bias_wanders_slowly_with_its_steady_spread():
    walk, tau = 0.002, 60.0
    sensor = LocalisationSensor(SensorParams(position_bias_walk=walk, bias_time_constant=tau, seed=2))
    errors = [sensor.measure(truth(k)).x - truth(k).x for k in range(200_000)]  # 4000 s at 50 Hz
    assert statistics.pstdev(errors) == pytest.approx(walk * math.sqrt(tau / 2.0), rel=0.25)
    assert max(abs(b - a) for a, b in zip(errors, errors[1:])) < 5 * walk * math.sqrt(0.02)  # no jumps


def test_latency_is_exactly_as_configured_and_the_stamp_is_the_instant_described():
    sensor = LocalisationSensor(SensorParams(latency=0.06))
    delivered = {}
    for step in range(0, 300):  # a 100 Hz physics clock, a 50 Hz sensor
        now = step * 10 * MS
        if step % 2 == 0:
            sensor.push(truth(step // 2))
        for sample in sensor.due(now):
            delivered[sample.stamp_ns] = now
    assert delivered and all(now - stamp == 60 * MS for stamp, now in delivered.items())


def test_the_rtk_float_episode_raises_the_noise_for_its_duration_only():
    sensor = LocalisationSensor(SensorParams(position_noise=0.01, float_start=2.0, float_duration=1.0,
                                             float_position_noise=0.15, seed=1))
    measured = [sensor.measure(truth(k)) for k in range(250)]  # 0-5 s
    during = [m for m in measured if 2.0 <= m.stamp_ns / 1e9 < 3.0]
    outside = [m for m in measured if not 2.0 <= m.stamp_ns / 1e9 < 3.0]
    assert statistics.pstdev([m.y - 2.0 for m in during]) > 0.08
    assert statistics.pstdev([m.y - 2.0 for m in outside]) < 0.015
    assert all(m.position_variance == pytest.approx(0.15**2) for m in during)


def test_the_ideal_sensor_and_actuators_are_the_identity():
    sensor, actuators = LocalisationSensor(SensorParams()), Actuators(ActuatorParams(), 0.01)
    assert sensor.measure(truth(3)) == truth(3)
    assert actuators.apply((1.25, -0.3)) == (1.25, -0.3)


def test_steering_dead_time_and_lag_step_responses():
    dt = 0.01
    dead = Actuators(ActuatorParams(steer_dead_time=0.05), dt)
    out = [dead.apply((0.0, 1.0))[1] for _ in range(10)]
    assert out[:5] == [0.0] * 5 and out[5:] == [1.0] * 5  # exactly 5 steps late
    lag = Actuators(ActuatorParams(steer_lag=0.2), dt)
    out = [lag.apply((0.0, 1.0))[1] for _ in range(100)]
    assert out[19] == pytest.approx(1.0 - math.exp(-1.0), abs=1e-12)  # 63 % after one time constant
    drive = Actuators(ActuatorParams(drive_lag=0.3), dt)
    assert [drive.apply((1.0, 0.0))[0] for _ in range(30)][-1] == pytest.approx(1.0 - math.exp(-1.0))


def test_backlash_swallows_the_play_after_a_reversal():
    dt, play = 0.01, 0.02
    actuators = Actuators(ActuatorParams(steer_backlash=play), dt)
    moved = sum(actuators.apply((0.0, 1.0))[1] * dt for _ in range(100))  # 1 rad commanded
    assert moved == pytest.approx(1.0 - play / 2)  # starting mid-play: half of it first
    back = sum(actuators.apply((0.0, -1.0))[1] * dt for _ in range(100))
    assert back == pytest.approx(-(1.0 - play))  # a reversal: the whole play


def plant(**terrain) -> PlantParams:
    return PlantParams(TractorParams(), model="kinematic", terrain=TerrainParams(**terrain))


def test_slip_on_a_side_slope_gives_the_documented_steady_drift_open_loop():
    """Steering straight along the contour line, the tractor drifts downhill at
    v sin(beta_R) and yaws downhill at v cos(beta_R)(tan beta_F - tan beta_R)/L."""
    slope, c = math.radians(8.0), 30000.0
    params = plant(slope=slope, downhill_azimuth=-math.pi / 2, cornering_stiffness_front=c, cornering_stiffness_rear=c)
    beta_f, beta_r = sideslip_angles(0.0, 0.0, 1.0, params)
    tractor = params.tractor
    mass = tractor.m_p + 4 * tractor.m_w
    force = mass * 9.81 * math.sin(slope)  # the slope's pull, held by the tyres
    assert beta_r == pytest.approx(-(1 - tractor.L_r / tractor.L) * force / c)
    assert beta_f == pytest.approx(-(tractor.L_r / tractor.L) * force / c)
    values = defaults(PARAMETERS)
    values.update(model="kinematic", slope=slope, slope_downhill_azimuth=-math.pi / 2,
                  cornering_stiffness_front=c, cornering_stiffness_rear=c)
    logic = DynamicsLogic(DynamicsConfig.from_parameters(values), Pose2D(0.0, 0.0, 0.0))
    for _ in range(100):  # 1 s at 1 m/s, steering held straight
        logic.on_drive(1.0, logic.time_ns)
        logic.on_steer(0.0, logic.time_ns)
        logic.step()
    x, y, theta = logic.state[:3]
    assert y < 0.0  # downhill (the field falls towards -y)
    assert y == pytest.approx(math.sin(beta_r) * 1.0 + 0.5 * (math.tan(beta_f) - math.tan(beta_r)) / tractor.L, rel=0.05)
    assert theta == pytest.approx(math.cos(beta_r) * (math.tan(beta_f) - math.tan(beta_r)) / tractor.L, rel=0.02)


def test_no_slip_on_flat_ground_at_rest_and_the_centripetal_slip_grows_with_speed():
    params = plant(cornering_stiffness_front=30000.0, cornering_stiffness_rear=30000.0)
    assert all(beta == 0.0 for beta in sideslip_angles(0.0, 0.0, 1.0, params))
    slow, fast = (abs(sideslip_angles(0.0, 0.3, v, params)[1]) for v in (1.0, 2.0))
    assert fast == pytest.approx(4 * slow)


def test_model_mismatch_changes_the_plant_only():
    values = defaults(PARAMETERS)
    values.update(plant_mass_scale=1.3, plant_inertia_scale=1.3, plant_wheelbase_scale=1.1, steer_offset=0.01)
    config = DynamicsConfig.from_parameters(values)
    tractor = config.plant.tractor
    assert tractor.m_p == pytest.approx(595.0 * 1.3) and tractor.I_theta == pytest.approx(247.5 * 1.3)
    assert tractor.L == pytest.approx(2.2) and config.plant.steer_offset == 0.01
    assert values["wheelbase"] == 2.0  # the configured tractor (what planner and controller get) is untouched


def test_realism_parameters_are_validated_like_every_other(tmp_path):
    from tractor_common.errors import ConfigError
    from tractor_sil.config.realism import load_realism

    path = tmp_path / "bad.yaml"
    path.write_text("dynamics_node:\n  ros__parameters:\n    sensor_latency: -0.1\n")
    with pytest.raises(ConfigError, match=r"bad.yaml: dynamics_node: parameter 'sensor_latency': expected a number in \[0, 5\] s"):
        load_realism(path)
    path.write_text("dynamics_node:\n  ros__parameters:\n    m_p: 700.0\n")  # not a realism parameter
    with pytest.raises(ConfigError, match="unknown parameter 'm_p'"):
        load_realism(path)
    path.write_text("controller_node:\n  ros__parameters:\n    lateral_kp0: 9.0\n")  # the world cannot retune the controller
    with pytest.raises(ConfigError, match="unknown parameter 'lateral_kp0'"):
        load_realism(path)


def test_the_steering_angle_sensor_has_its_noise_and_resolution():
    from tractor_dynamics.realism import SteeringAngleSensor, SteeringSensorParams

    q = math.radians(0.1)
    sensor = SteeringAngleSensor(SteeringSensorParams(noise=0.0017, resolution=q, seed=3))
    true = 0.123456
    readings = [sensor.measure(true) for _ in range(20000)]
    assert all(abs(r / q - round(r / q)) < 1e-9 for r in readings)  # whole steps of 0.1 deg
    assert statistics.fmean(readings) == pytest.approx(true, abs=0.0001)  # no bias
    assert statistics.pstdev(readings) == pytest.approx(math.sqrt(0.0017**2 + q**2 / 12), rel=0.05)
    coarse = SteeringAngleSensor(SteeringSensorParams(resolution=q))
    assert coarse.measure(true) == pytest.approx(q * round(true / q)) and coarse.measure(true) != true


def test_the_joint_reports_the_sensed_angle_and_the_ideal_sensor_the_true_one():
    values = defaults(PARAMETERS)
    ideal = DynamicsLogic(DynamicsConfig.from_parameters(values), Pose2D(0.0, 0.0, 0.0))
    noisy = DynamicsLogic(DynamicsConfig.from_parameters({**values, "steer_sensor_noise": 0.01}), Pose2D(0.0, 0.0, 0.0))
    for logic in (ideal, noisy):
        logic.state = (0.0, 0.0, 0.0, 0.2) + logic.state[4:]
    assert ideal.joints().steer_angle == 0.2
    readings = [noisy.joints().steer_angle for _ in range(2000)]
    assert statistics.pstdev(readings) == pytest.approx(0.01, rel=0.1)
    assert noisy.state[3] == 0.2  # the plant is untouched


def test_the_drive_dead_time_delays_the_speed_command_by_whole_steps():
    actuators = Actuators(ActuatorParams(drive_dead_time=0.05), 0.01)
    out = [actuators.apply((1.0, 0.0))[0] for _ in range(10)]
    assert out == [0.0] * 5 + [1.0] * 5
