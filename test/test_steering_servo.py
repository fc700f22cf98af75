"""The steering ECU's angle servo (tractor_dynamics.steering_servo, docs/plant.md "The angle
servo"): its step response against the model's closed form (the lag, the dead time and its
sub-step interpolation, the rate limit, the dead band, the offset, the second order), the servo
in the simulated tractor (an Ackermann command's velocity cap, the refusal beside the rate
actuator's lag), every run without it bit for bit as before, and the closed loop through it."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from tractor_common.driver_commands import AckermannCommand
from tractor_common.errors import ConfigError
from tractor_common.scenario import Pose2D, load_scenario
from tractor_dynamics.dynamics_logic import DynamicsConfig, DynamicsLogic
from tractor_dynamics.steering_servo import SteeringServo, SteeringServoParams, split_dead_time
from tractor_sil.analyse.metrics import compute_metrics
from tractor_sil.cli.main import main
from tractor_sil.config.files import scenario_path
from tractor_sil.config.parameters import load_parameters
from tractor_sil.config.realism import load_realism
from tractor_sil.run.runner import Simulation
from tractor_sil.run.session import prepare_parameters

DT = 0.01  # [s] the physics step
STEP = 0.1  # [rad] the target's step


def respond(params, steps, target=STEP, dt=DT, before=0, angle=0.0, max_rate=10.0):
    """The servo alone, integrating its own rate (phi_k+1 = phi_k + phi' dt, what the kinematic
    plant does within its limits): ``before`` steps holding 0, then ``steps`` holding ``target``.
    Returns the angles after each step of the target."""
    servo = SteeringServo(params, dt, max_rate)
    servo.hold(0.0)
    for _ in range(before):
        angle += servo.rate(angle) * dt
    servo.hold(target)
    angles = []
    for _ in range(steps):
        angle += servo.rate(angle) * dt
        angles.append(angle)
    return np.array(angles)


def times(steps, dt=DT):
    return dt * np.arange(1, steps + 1)


# --- the model's closed form ----------------------------------------------------------------


def test_first_order_follows_its_exponential_exactly_at_every_step():
    tau = 0.13
    angles = respond(SteeringServoParams(time_constant=tau), 100)
    assert np.allclose(angles, STEP * (1.0 - np.exp(-times(100) / tau)), rtol=0.0, atol=1e-12)


def test_the_dead_time_holds_the_wheels_then_the_same_exponential_starts():
    tau, dead = 0.13, 0.1
    angles = respond(SteeringServoParams(time_constant=tau, dead_time=dead), 100, before=5)
    t = times(100)
    assert np.all(angles[t <= dead - DT / 2] == 0.0)  # 10 steps: nothing moves
    expected = np.where(t > dead, STEP * (1.0 - np.exp(-(t - dead) / tau)), 0.0)
    assert np.allclose(angles, expected, rtol=0.0, atol=1e-12)


@pytest.mark.parametrize("dead", [0.103, 0.105, 0.1075])
def test_a_dead_time_between_steps_is_the_interpolation_of_its_two_neighbours(dead):
    """Linear in its target, the lag turns the interpolated delay into the interpolated response:
    Td = (n + f) dt responds as (1 - f) x (n dt) + f x ((n + 1) dt), between the two."""
    whole, fraction = split_dead_time(dead, DT)
    assert whole == 10 and 0.0 < fraction < 1.0
    response = {d: respond(SteeringServoParams(time_constant=0.13, dead_time=d), 80, before=20)
                for d in (dead, whole * DT, (whole + 1) * DT)}
    blended = (1.0 - fraction) * response[whole * DT] + fraction * response[(whole + 1) * DT]
    assert np.allclose(response[dead], blended, rtol=0.0, atol=1e-12)
    assert np.all(response[(whole + 1) * DT] <= response[dead]) and np.all(response[dead] <= response[whole * DT])
    assert response[dead][whole] > 0.0 and response[(whole + 1) * DT][whole] == 0.0  # it moves a step earlier


def test_an_exact_multiple_of_the_step_is_whole_steps():
    assert split_dead_time(0.1, 0.01) == (10, 0.0) and split_dead_time(0.3, 0.01) == (30, 0.0)
    assert split_dead_time(0.0, 0.01) == (0, 0.0)


def test_the_rate_limit_is_the_slope_of_a_large_step_then_the_lag_takes_over():
    tau, limit, step = 0.13, math.radians(30.0), 0.4
    angles = respond(SteeringServoParams(time_constant=tau, rate_limit=limit), 200, target=step)
    slopes = np.diff(np.concatenate([[0.0], angles])) / DT
    # Saturated while the lag's rate e (1 - exp(-dt/tau)) / dt exceeds R: the angle is a ramp.
    gain = (1.0 - math.exp(-DT / tau)) / DT
    saturated = (step - np.concatenate([[0.0], angles[:-1]])) * gain > limit
    assert saturated[:40].all() and not saturated[-1]
    assert np.allclose(slopes[saturated], limit, rtol=1e-12)
    assert np.all(slopes[~saturated] < limit) and angles[-1] == pytest.approx(step, abs=1e-4)


def test_the_dead_band_leaves_the_angle_within_its_half_width_and_still():
    band = math.radians(0.1)
    params = SteeringServoParams(time_constant=0.13, dead_band=band)
    assert np.all(respond(params, 50, target=0.9 * band) == 0.0)  # inside the band: the valve stays shut
    angles = respond(params, 300)
    error = STEP - angles[-1]
    assert 0.0 < error <= band  # it stops on entering the band, short of the target
    assert error > band * math.exp(-DT / 0.13) - 1e-15  # at the first step within it
    assert np.all(angles[-100:] == angles[-1])  # and holds there


@pytest.mark.parametrize("offset", [math.radians(0.5), -math.radians(1.0)])
def test_the_offset_is_where_the_servo_settles_minus_its_target(offset):
    angles = respond(SteeringServoParams(time_constant=0.13, offset=offset), 200)
    assert angles[-1] == pytest.approx(STEP + offset, abs=1e-6)
    assert np.allclose(angles, (STEP + offset) * (1.0 - np.exp(-times(200) / 0.13)), rtol=0.0, atol=1e-12)


@pytest.mark.parametrize("tau2", [0.02, 0.06])
def test_the_second_order_follows_its_two_time_constants(tau2):
    """phi' = r, tau2 r' = e / tau1 - r: tau1 tau2 phi'' + tau1 phi' + phi = u, the closed
    form of that ODE's step (over- or underdamped as tau1 >< 4 tau2), to the step's O(dt)."""
    tau1, dt, steps = 0.13, 0.0005, 3000
    angles = respond(SteeringServoParams(time_constant=tau1, second_time_constant=tau2), steps, dt=dt)
    t = times(steps, dt)
    a, b = tau1 * tau2, tau1
    roots = np.roots([a, b, 1.0]).astype(complex)  # both in the left half-plane
    r1, r2 = roots
    expected = STEP * (1.0 + (r2 * np.exp(r1 * t) - r1 * np.exp(r2 * t)) / (r1 - r2)).real
    assert np.max(np.abs(angles - expected)) < 0.003 * STEP  # 0.12 % at dt = 0.5 ms
    first = respond(SteeringServoParams(time_constant=tau1), steps, dt=dt)
    assert np.all(angles[: int(0.05 / dt)] < first[: int(0.05 / dt)])  # the valve's lag delays the start
    if tau1 < 4.0 * tau2:
        assert angles.max() > 1.01 * STEP  # underdamped: it overshoots
    assert angles[-1] == pytest.approx(STEP, rel=1e-3)


def test_the_servo_holds_until_its_first_target_and_after_a_reset():
    servo = SteeringServo(SteeringServoParams(time_constant=0.13, dead_time=0.05), DT, 1.0)
    assert servo.rate(0.2) == 0.0
    servo.hold(0.3)
    assert [servo.rate(0.2) for _ in range(5)] == [0.0] * 5 and servo.rate(0.2) > 0.0
    servo.reset()
    assert servo.rate(0.2) == 0.0


# --- in the simulated tractor -----------------------------------------------------------------


def plant(interface="ackermann", **servo):
    values = load_parameters()["dynamics_node"] | {"command_interface": interface, "model": "kinematic"}
    values |= {f"steer_servo_{key}": value for key, value in servo.items()}
    return DynamicsLogic(DynamicsConfig.from_parameters(values), Pose2D(0.0, 0.0, 0.0))


def test_the_tractor_s_wheels_follow_an_ackermann_target_as_the_servo_s_closed_form():
    tau, dead = 0.13, 0.1
    logic = plant(time_constant=tau, dead_time=dead)
    angles = []
    for _ in range(40):  # 0.4 s, commands at 50 Hz within the command timeout
        if logic.time_ns % 20_000_000 == 0:
            logic.on_ackermann(AckermannCommand(logic.time_ns, 1.0, STEP, 0.0), logic.time_ns)
        logic.step()
        angles.append(logic.state[3])
    t = times(40)
    expected = np.where(t > dead, STEP * (1.0 - np.exp(-(t - dead) / tau)), 0.0)
    assert np.allclose(angles, expected, rtol=0.0, atol=1e-12)


def test_an_ackermann_steering_angle_velocity_caps_the_servo_s_rate():
    logic = plant(time_constant=0.13, rate_limit=0.5)
    rates = {}
    for velocity in (0.1, 0.0, 2.0):  # a cap, none (the servo's R), one above R (R stands)
        start = logic.state[3]
        for _ in range(10):
            logic.on_ackermann(AckermannCommand(logic.time_ns, 1.0, start + 0.3, velocity), logic.time_ns)
            logic.step()
        rates[velocity] = (logic.state[3] - start) / (10 * DT)
    assert rates[0.1] == pytest.approx(0.1, rel=1e-9)
    assert rates[0.0] == pytest.approx(0.5, rel=1e-9) and rates[2.0] == pytest.approx(0.5, rel=1e-9)


def test_the_rate_limit_defaults_to_the_tractor_s_and_the_plant_keeps_its_own():
    logic = plant(time_constant=0.13)
    assert logic.servo.rate_limit == logic.config.plant.tractor.max_steer_rate
    fast = plant(time_constant=0.01, rate_limit=5.0)  # faster than the steering can turn
    for _ in range(5):
        fast.on_ackermann(AckermannCommand(fast.time_ns, 1.0, 0.5, 0.0), fast.time_ns)
        fast.step()
    assert fast.state[3] == pytest.approx(5 * DT * fast.config.plant.tractor.max_steer_rate, rel=1e-9)


def test_float64_rate_commands_bypass_the_servo():
    assert plant("float64", time_constant=0.13).servo is None
    assert plant("isobus", time_constant=0.13).servo is not None and plant("twist", time_constant=0.13).servo is not None


def test_the_servo_beside_the_rate_actuator_s_dead_time_or_lag_is_refused_naming_both(tmp_path, capsys):
    values = load_parameters()["dynamics_node"] | {"steer_servo_time_constant": 0.13, "steer_lag": 0.1}
    with pytest.raises(ConfigError, match="steer_servo_time_constant.*steer_dead_time.*steer_lag"):
        DynamicsConfig.from_parameters(values)
    profile = tmp_path / "both.yaml"
    profile.write_text("dynamics_node:\n  ros__parameters:\n    steer_servo_time_constant: 0.13\n    steer_dead_time: 0.05\n")
    with pytest.raises(ConfigError, match="both.yaml: dynamics_node: steer_servo_time_constant"):
        load_realism(profile)
    out = tmp_path / "run"
    assert main(["run", "--scenario", "straight", "--realism", str(profile), "--quiet", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "steer_dead_time" in err[0] and "steer_lag" in err[0] and "Traceback" not in err[0]
    assert not out.exists() or not any(out.iterdir())  # nothing written


# --- without the servo: every run as before; with it: the closed loop ------------------------


def closed_loop(interface, realism, extra=None, scenario="curve", duration=None):
    parameters = prepare_parameters(None, scenario_path(scenario), controller="improved", feasible_blends=True,
                                    realism=realism, seed=1)
    for node in ("controller_node", "dynamics_node"):
        parameters[node]["command_interface"] = interface
    parameters["dynamics_node"].update(extra or {})
    loaded = load_scenario(scenario_path(scenario))
    result = Simulation(parameters, loaded).run(None, duration)
    trace = result.trace_builder.build()
    return trace, compute_metrics(trace, goal=loaded.waypoints[-1])


@pytest.mark.parametrize("interface", ["ackermann", "isobus"])
def test_without_its_time_constant_the_servo_changes_nothing_bit_for_bit(interface):
    """Every other servo key set, steer_servo_time_constant 0: the run is the rtk run exactly."""
    others = {"steer_servo_dead_time": 0.1, "steer_servo_rate_limit": 0.5, "steer_servo_dead_band": 0.002,
              "steer_servo_offset": 0.01, "steer_servo_second_time_constant": 0.05}
    plain, _ = closed_loop(interface, "rtk", duration=20.0)
    off, _ = closed_loop(interface, "rtk", others, duration=20.0)
    on, _ = closed_loop(interface, "rtk", {"steer_servo_time_constant": 0.13, "steer_dead_time": 0.0,
                                            "steer_lag": 0.0}, duration=20.0)
    for name in ("x", "y", "yaw", "steer_angle", "steer_cmd", "speed"):
        assert np.array_equal(getattr(plain, name), getattr(off, name)), name
    assert not np.array_equal(plain.steer_angle, on.steer_angle)  # the servo, when on, does act


@pytest.mark.parametrize("interface", ["ackermann", "isobus", "twist"])
def test_the_improved_mode_tracks_the_servo_tractor_as_the_rtk_one(interface):
    """The servo profile (0.1 s dead time, 0.13 s lag, 30 deg/s, 0.1 deg) told its delay
    Td + tau1: within the rtk targets of test_realism_closed_loop on the curve, to its goal."""
    _, metrics = closed_loop(interface, "servo")
    error = metrics["path_error"]
    print(f"servo {interface} curve: max {error['max_after_10s']:.4f} rms {error['rms_after_10s']:.4f} m")
    assert metrics["reached_goal"]
    assert error["max_after_10s"] <= 0.05 and error["rms_after_10s"] <= 0.02


def test_tractor_sil_run_with_the_servo_profile_under_ackermann_finishes_the_scenario(tmp_path, capsys):
    config = tmp_path / "ackermann.yaml"
    config.write_text("/**:\n  ros__parameters:\n    command_interface: \"ackermann\"\n")
    out = tmp_path / "run"
    assert main(["run", "--scenario", "straight", "--realism", "servo", "--config", str(config), "--controller", "improved",
                 "--feasible-blends", "--quiet", "--no-plots", "--out", str(out)]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["realism"] == "servo" and metrics["reached_goal"]
    assert metrics["path_error"]["max_after_10s"] <= 0.05
    assert "angle servo" not in capsys.readouterr().err  # an angle interface: no warning


def test_the_servo_profile_tells_the_controller_the_servo_s_delay():
    profile = load_realism(scenario_path("curve").parents[1] / "realism" / "servo.yaml")
    dynamics = profile["dynamics_node"]
    servo = SteeringServoParams(*(dynamics[f"steer_servo_{k}"] for k in (
        "time_constant", "second_time_constant", "dead_time", "rate_limit", "dead_band", "offset")))
    assert profile["controller_node"]["improved_actuation_delay"] == pytest.approx(servo.actuation_delay)
    assert profile["controller_node"]["angle_target_from"] == "commanded"
    assert dynamics["steer_dead_time"] == 0.0 and dynamics["steer_lag"] == 0.0
    # The servo's rate limit is the tractor's: every node is told it (its /** block).
    for node in ("dynamics_node", "controller_node", "planner_node"):
        assert profile[node]["max_steer_rate"] == dynamics["steer_servo_rate_limit"]


def test_a_profile_gives_the_tractor_one_steering_rate_or_is_refused(tmp_path):
    both = tmp_path / "two.yaml"
    both.write_text("controller_node:\n  ros__parameters:\n    max_steer_rate: 0.5\n"
                    "/**:\n  ros__parameters:\n    max_steer_rate: 0.6\n")
    with pytest.raises(ConfigError, match="two.yaml: max_steer_rate: 0.5 under controller_node, 0.6 under /\\*\\*"):
        load_realism(both)
    other = tmp_path / "other.yaml"
    other.write_text("/**:\n  ros__parameters:\n    max_steer_angle: 0.5\n")
    with pytest.raises(ConfigError, match="max_steer_angle"):
        load_realism(other)  # only the measured steering rate and the log's wheelbase, not the rest of the tractor
    stated = tmp_path / "stated.yaml"
    stated.write_text("/**:\n  ros__parameters:\n    wheelbase: 2.9\n")
    assert load_realism(stated)["controller_node"]["wheelbase"] == 2.9  # an imported log's tractor, for every node


def test_the_servo_tractor_acquires_a_line_without_overshoot():
    """0.85 m off a straight line at 1.35 m/s, the servo profile under ackermann and isobus:
    within 5 cm in at most 7 s and no overshoot beyond 5 cm (the 50 Hz log's autosteer
    settled within 5 cm about 7 s after engaging)."""
    scenario = Path(__file__).parent / "fixtures" / "servo_acquisition.yaml"
    for interface in ("ackermann", "isobus"):
        parameters = prepare_parameters(None, scenario, controller="improved", feasible_blends=True, realism="servo",
                                        seed=1)
        for node in ("controller_node", "dynamics_node"):
            parameters[node]["command_interface"] = interface
        trace = Simulation(parameters, load_scenario(scenario)).run(None, 20.0).trace_builder.build()
        outside = np.nonzero(np.abs(trace.y) > 0.05)[0]  # the line is y = 0, the tractor starts at y = -0.85
        within = trace.t[outside[-1] + 1]
        print(f"servo {interface}: within 5 cm after {within:.2f} s, overshoot {max(trace.y.max(), 0.0):.4f} m")
        assert within <= 7.0 and trace.y.max() <= 0.05


def test_the_controller_sends_a_servo_tractor_its_target_from_the_commanded_angle():
    """angle_target_from: commanded: phi* = phi_c + v2 T / 2 from the command log's commanded
    angle (the measured one before the first command); a twist still creeps on the rate's move."""
    from tractor_common.samples import CommandRecord, DriveCommand, JointSample
    from tractor_fuzzy_pid import controller_io
    from tractor_fuzzy_pid.controller_logic import ControllerConfig, ControllerLogic

    logic = ControllerLogic(ControllerConfig.from_parameters(load_parameters()["controller_node"]))
    logic.on_joints(JointSample(0, 0.25, 0.0, 0.0), 0)
    record = CommandRecord(DriveCommand(0.8, -0.5), "odometry", 10, 10, commanded_angle=0.3)
    _, command = controller_io.driver_command(logic, record, "ackermann", angle_from="commanded")
    assert command.steering_angle == pytest.approx(0.3 - 0.5 / 100.0) and command.steering_angle_velocity == 0.5
    _, measured = controller_io.driver_command(logic, record, "ackermann")
    assert measured.steering_angle == pytest.approx(0.25 - 0.5 / 50.0)  # the default, as before
    first = record._replace(commanded_angle=None)
    assert controller_io.driver_command(logic, first, "ackermann", angle_from="commanded")[1].steering_angle == \
        pytest.approx(0.25 - 0.5 / 100.0)
    slow = CommandRecord(DriveCommand(0.0, 0.0), "odometry", 10, 10, commanded_angle=0.3)  # no rate: no creep
    _, twist = controller_io.driver_command(logic, slow, "twist", 0.05, "commanded")
    assert twist.speed == 0.0
    turning = slow._replace(command=DriveCommand(0.0, 0.5))
    _, twist = controller_io.driver_command(logic, turning, "twist", 0.05, "commanded")
    assert twist.speed == 0.05 and twist.yaw_rate == pytest.approx(0.05 * math.tan(0.3 + 0.5 / 100.0) / 2.0)


def test_the_launchers_check_refuses_a_servo_profile_over_a_file_with_the_rate_actuator_s_lag(tmp_path):
    from tractor_sil.cli.launch_check import check_launch

    params = tmp_path / "lag.yaml"
    params.write_text("dynamics_node:\n  ros__parameters:\n    steer_lag: 0.1\n")
    profile = tmp_path / "servo_only.yaml"
    profile.write_text("dynamics_node:\n  ros__parameters:\n    steer_servo_time_constant: 0.13\n")
    straight = scenario_path("straight")
    with pytest.raises(ConfigError, match="servo_only.yaml over .*lag.yaml: dynamics_node: .*steer_lag 0.1"):
        check_launch(params, straight, "1", "0", profile)
    servo = scenario_path("curve").parents[1] / "realism" / "servo.yaml"  # it sets steer_lag 0 itself
    assert check_launch(params, straight, "1", "0", servo) == []
