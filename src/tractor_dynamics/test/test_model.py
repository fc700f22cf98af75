"""Tests of the tractor model (eqs. 1-14), its servo, limits and the RK4 integrator."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tractor_dynamics.model import (
    PlantParams,
    ServoParams,
    TerrainParams,
    TractorParams,
    TractorState,
    dynamic_rhs,
    enforce_limits,
    free_steering_band,
    joint_rates_of,
    kinematic_rhs,
    limited_inputs,
    planar_rates_of,
    plant_stepper,
    rk4_step,
    steering_rate,
    step,
    wheel_speed,
    yaw_rate_of,
)

DYNAMIC = PlantParams(model="dynamic")
KINEMATIC = PlantParams(model="kinematic")


def smooth_command(t: float) -> tuple[float, float]:
    """A command that never saturates a torque or the steering limits."""
    return 0.8 + 0.2 * math.sin(0.7 * t), 0.15 * math.sin(1.3 * t)


def simulate(params, dt, duration):
    """Integrate with the command a smooth function of time inside the right-hand side, so
    that the only error is the integrator's (a held command would add a sampling error)."""
    base = dynamic_rhs if params.model == "dynamic" else kinematic_rhs

    def rhs(t, x, u, p):
        return base(t, x, smooth_command(t), p)

    state = TractorState(theta=math.pi / 2, v1=0.8).as_tuple()  # no torque saturation
    for k in range(round(duration / dt)):
        state = rk4_step(rhs, k * dt, state, (0.0, 0.0), dt, params)
    return np.array(state)


def test_table_2_defaults():
    p = TractorParams()
    assert (p.m_p, p.m_w, p.I_w, p.I_theta, p.L_r, p.R, p.L) == (595.0, 90.0, 74.4, 247.5, 1.5, 1.0, 2.0)
    assert p.inertia == 247.5
    # The formula under eq. 5 disagrees with Table 2 (docs/paper_notes.md); it stays available.
    assert TractorParams(inertia_from_formula=True).inertia == pytest.approx(0.5 * 595 * 1.5**2 + 2 * 90 + 2 * 74.4)
    assert p.min_turning_radius == pytest.approx(2.0 / math.tan(math.radians(35)))


@pytest.mark.parametrize("field", ["m_p", "m_w", "I_w", "I_theta", "L_r", "R", "L", "wheel_radius", "max_steer_rate"])
@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf])
def test_invalid_parameters_name_the_field(field, bad):
    with pytest.raises(ValueError, match=rf"TractorParams\.{field}: expected a finite number > 0, got"):
        TractorParams(**{field: bad})


def test_steering_limit_must_be_below_90_degrees():
    with pytest.raises(ValueError, match="max_steer_angle"):
        TractorParams(max_steer_angle=math.pi / 2)


def test_invalid_servo_and_model():
    with pytest.raises(ValueError, match=r"ServoParams\.k_v"):
        ServoParams(k_v=0.0)
    with pytest.raises(ValueError, match=r"PlantParams\.model"):
        PlantParams(model="bicycle")


def matrix_form_rhs(state, command, params):
    """Eqs. 11-14 and the servo written as matrices and solved by numpy: an oracle for the
    folded right-hand side of the model."""
    p, servo = params.tractor, params.servo
    _, _, theta, phi, v1, sigma_dot, z_v, z_s = state
    v1_cmd = float(np.clip(command[0], -p.max_speed, p.max_speed))
    v2_cmd = float(np.clip(command[1], -p.max_steer_rate, p.max_steer_rate))
    v2_cmd = min(v2_cmd, servo.steer_limit_gain * (p.max_steer_angle - phi))
    v2_cmd = max(v2_cmd, servo.steer_limit_gain * (-p.max_steer_angle - phi))
    L, I_w, I_th = p.L, p.I_w, p.inertia
    sigma = math.tan(phi) / L
    g = 1 + L**2 * sigma**2
    S = np.array([[p.m + I_th * sigma**2, 2 * I_w * L * sigma / g], [2 * I_w * L * sigma / g, 2 * I_w * L**2 / g**2]])
    Vm = np.array([[I_th * sigma * sigma_dot, -4 * I_w * L**3 * sigma**2 * sigma_dot / g**2],
                   [2 * I_w * L * sigma_dot / g, -4 * I_w * L**4 * sigma * sigma_dot / g**3]])
    Z = np.diag([(1 + 2 * L**2 * sigma**2) / g, L / g])
    V = np.array([v1, sigma_dot])
    error = np.array([v1_cmd, v2_cmd * g / L]) - V
    a = np.array([servo.k_v, servo.k_sigma]) * error + np.array([servo.ki_v, servo.ki_sigma]) * [z_v, z_s]
    tau = np.linalg.solve(Z, S @ a + Vm @ V)
    limits = np.array([servo.tau_v_max, servo.tau_sigma_max])
    saturated = np.abs(tau) > limits
    V_dot = np.linalg.solve(S, Z @ np.clip(tau, -limits, limits) - Vm @ V)
    phi_dot = float(np.clip(L * sigma_dot / g, -p.max_steer_rate, p.max_steer_rate))
    integrators = np.where(saturated, 0.0, error)
    kinematics = (math.cos(theta) * v1, math.sin(theta) * v1, math.tan(phi) / L * v1)
    return np.array([*kinematics, phi_dot, *V_dot, *integrators])


def test_dynamic_rhs_matches_the_matrix_form_of_eq_11():
    rng = np.random.default_rng(3)
    saturated = 0
    for _ in range(400):
        state = (0.0, 0.0, rng.uniform(-3, 3), rng.uniform(-0.6, 0.6), rng.uniform(-3, 3), rng.uniform(-0.1, 0.1),
                 rng.uniform(-0.2, 0.2), rng.uniform(-0.05, 0.05))
        command = (state[4] + rng.uniform(-1, 1), rng.uniform(-0.5, 0.5))
        expected = matrix_form_rhs(state, command, DYNAMIC)
        saturated += int(expected[6] == 0.0 or expected[7] == 0.0)
        np.testing.assert_allclose(dynamic_rhs(0.0, state, command, DYNAMIC), expected, rtol=1e-9, atol=1e-9)
    assert 40 < saturated < 360  # both regimes, servo within its torques and saturated, were exercised


@pytest.mark.parametrize("params", [
    DYNAMIC,
    PlantParams(servo=ServoParams(tau_v_max=300.0, tau_sigma_max=800.0)),
    PlantParams(terrain=TerrainParams(slope=0.2, downhill_azimuth=1.0, cornering_stiffness_front=6e4,
                                      cornering_stiffness_rear=8e4), steer_offset=0.02),
], ids=["paper", "weak servo", "slip, slope and steering offset"])
def test_unrolled_step_is_the_generic_rk4_step_bit_for_bit(params):
    rng = np.random.default_rng(5)
    fast = plant_stepper(params, 0.01)
    state = generic = TractorState(theta=1.0).as_tuple()
    for k in range(3000):
        if k % 40 == 0:
            command = (float(rng.uniform(-4, 4)), float(rng.uniform(-3, 3)))
        state = fast(state, command)
        generic = enforce_limits(rk4_step(dynamic_rhs, 0.0, generic, command, 0.01, params), command, params)
        assert state == generic
    assert abs(state[3]) > 0.3 and abs(state[4]) > 0.5  # it steered and drove


@pytest.mark.parametrize("tractor, servo", [
    (TractorParams(), ServoParams()),
    (TractorParams(max_steer_rate=2.0), ServoParams(steer_limit_gain=3.0)),
    (TractorParams(max_steer_angle=0.3, max_steer_rate=5.0), ServoParams(steer_limit_gain=2.0)),
], ids=["paper", "wide cut", "no free band"])
def test_the_steering_cut_is_skipped_only_where_it_cannot_bind(tractor, servo):
    """The right-hand side skips the cut near the angle limit inside the free band: its result
    must be the one for the command already cut by limited_inputs, at every angle."""
    params = PlantParams(tractor, servo)
    phi_max, rate = tractor.max_steer_angle, tractor.max_steer_rate
    band = free_steering_band(servo.steer_limit_gain, phi_max, rate)
    rng = np.random.default_rng(11)
    edges = [band, -band, math.nextafter(band, math.inf), math.nextafter(-band, -math.inf), 0.0, phi_max, -phi_max]
    binding = 0
    for phi in edges + [float(a) for a in rng.uniform(-1.1 * phi_max, 1.1 * phi_max, 300)]:
        state = (0.0, 0.0, 0.3, phi, 1.0, 0.01, 0.0, 0.0)
        for v2 in (-rate, rate, float(rng.uniform(-rate, rate))):
            cut = limited_inputs(state, (1.0, v2), tractor, servo)
            binding += int(cut[1] != v2)
            assert dynamic_rhs(0.0, state, (1.0, v2), params) == dynamic_rhs(0.0, state, cut, params)
    assert binding > 50  # the cut did bind at angles outside the band
    if band > 0.0:
        assert band == pytest.approx(phi_max - rate / servo.steer_limit_gain, abs=1e-12)  # as wide as it can be
        assert limited_inputs((0.0, 0.0, 0.0, band, 0.0, 0.0, 0.0, 0.0), (0.0, rate), tractor, servo)[1] == rate


@pytest.mark.parametrize("params", [
    DYNAMIC, PlantParams(steer_offset=0.02),
    PlantParams(terrain=TerrainParams(slope=0.2, cornering_stiffness_front=6e4, cornering_stiffness_rear=8e4)),
], ids=["paper", "steering offset", "slip"])
def test_the_yaw_and_joint_rates_are_those_of_eqs_1_and_3(params):
    rates, yaw, joints, p = planar_rates_of(params), yaw_rate_of(params), joint_rates_of(params.tractor), params.tractor
    for theta, phi, v1, sigma_dot in [(0.3, 0.2, 1.5, 0.05), (-2.0, -0.5, -0.7, -0.2), (1.0, -0.0, 0.0, 0.0)]:
        assert yaw(theta, phi, v1) == rates(theta, phi, v1)[2]
        state = (0.0, 0.0, theta, phi, v1, sigma_dot, 0.0, 0.0)
        assert joints(phi, sigma_dot, v1) == (steering_rate(state, p), wheel_speed(state, p))
        sigma = math.tan(phi) / p.L
        assert steering_rate(state, p) == pytest.approx(p.L * sigma_dot / (1.0 + (p.L * sigma) ** 2), rel=1e-15)
        assert wheel_speed(state, p) == pytest.approx(v1 / p.wheel_radius, rel=1e-15)


def test_rk4_is_fourth_order():
    reference = simulate(DYNAMIC, 0.000625, 4.0)
    errors = [np.abs(simulate(DYNAMIC, dt, 4.0) - reference)[:6].max() for dt in (0.02, 0.01, 0.005)]
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    print("RK4 errors", errors, "ratios", ratios)
    for ratio in ratios:
        assert 13.0 < ratio < 19.0  # 2^4 = 16 for a fourth-order method


def test_rk4_matches_solve_ivp_on_a_closed_loop_like_sequence():
    # Commands change every 20 ms (a 50 Hz controller) and are held in between.
    rng = np.random.default_rng(7)
    commands = [(0.9 + 0.05 * rng.standard_normal(), 0.1 * rng.standard_normal()) for _ in range(100)]
    state = TractorState(theta=math.pi / 2, v1=0.9).as_tuple()
    ivp_state = np.array(state)
    dt = 0.0025  # RK4's own error then is ~1e-8 m over 2 s (the order test above measures it)
    for index, command in enumerate(commands):
        t0 = index * 0.02
        for k in range(8):
            state = rk4_step(dynamic_rhs, t0 + k * dt, state, command, dt, DYNAMIC)
        solution = solve_ivp(
            lambda t, x, u=command: dynamic_rhs(t, tuple(x), u, DYNAMIC),
            (t0, t0 + 0.02),
            ivp_state,
            method="DOP853",
            rtol=1e-11,
            atol=1e-12,
        )
        ivp_state = solution.y[:, -1]
    difference = np.abs(np.array(state) - ivp_state)[:6].max()
    print("max |RK4 - solve_ivp| after 2 s:", difference)
    assert difference < 2e-8


@pytest.mark.parametrize("params", [KINEMATIC, DYNAMIC], ids=["kinematic", "dynamic"])
def test_constant_steering_angle_drives_a_circle_of_radius_L_over_tan_phi(params):
    phi = math.radians(20)
    state = TractorState(phi=phi, v1=1.0 if params.model == "dynamic" else 0.0).as_tuple()
    points = []
    for _ in range(3000):
        state = step(state, (1.0, 0.0), 0.01, params)
        points.append(state[:2])
    xy = np.array(points[500:])  # after the servo settles
    # Algebraic circle fit: x^2 + y^2 + D x + E y + F = 0
    a = np.column_stack([xy[:, 0], xy[:, 1], np.ones(len(xy))])
    b = -(xy**2).sum(1)
    d, e, f = np.linalg.lstsq(a, b, rcond=None)[0]
    radius = math.sqrt(d * d / 4 + e * e / 4 - f)
    assert radius == pytest.approx(2.0 / math.tan(phi), rel=1e-4)


def test_dynamic_model_approaches_kinematic_as_the_servo_stiffens():
    def final(params):
        dt = 0.002  # small enough for the stiffest servo (k_sigma dt = 1.3 < RK4's limit 2.8)
        state = TractorState(theta=math.pi / 2).as_tuple()
        for k in range(5000):
            state = step(state, smooth_command(k * dt), dt, params)
        return np.array(state[:3])

    kinematic = final(KINEMATIC)
    gaps = []
    for scale in (1.0, 4.0, 16.0):
        servo = ServoParams(k_v=10.0 * scale, ki_v=0.0, k_sigma=40.0 * scale, ki_sigma=0.0, tau_v_max=1e9, tau_sigma_max=1e9)
        gaps.append(np.abs(final(PlantParams(servo=servo, model="dynamic")) - kinematic).max())
    print("dynamic - kinematic gap by servo stiffness:", gaps)
    assert gaps[0] > gaps[1] > gaps[2]
    # The servo is a first-order lag of time constant 1/k, so the gap shrinks like 1/k:
    # 16 times stiffer must bring the models at least 12.5 times closer (1/16 in theory).
    assert gaps[2] < 0.08 * gaps[0]


@pytest.mark.parametrize("params", [KINEMATIC, DYNAMIC], ids=["kinematic", "dynamic"])
def test_steering_angle_never_exceeds_its_limit(params):
    limit = params.tractor.max_steer_angle
    state = TractorState().as_tuple()
    worst = 0.0
    for k in range(2000):
        state = step(state, (1.0, 5.0 if (k // 300) % 2 == 0 else -5.0), 0.01, params)
        worst = max(worst, abs(state[3]))
    assert worst <= limit
    assert worst > 0.99 * limit  # the limit is reached, not just approached from far


def test_speed_servo_saturates_torque_without_winding_up():
    servo = ServoParams(tau_v_max=300.0)  # weak drive: a 3 m/s step saturates for a while
    params = PlantParams(servo=servo)
    state = TractorState().as_tuple()
    speeds = []
    for _ in range(1500):
        state = step(state, (3.0, 0.0), 0.01, params)
        speeds.append(state[4])
    speeds = np.array(speeds)
    accel = np.diff(speeds) / 0.01
    # The torque limit bounds the acceleration to tau_max / m (S-bar_11 at sigma = 0).
    assert accel.max() <= 300.0 / params.tractor.m + 1e-6
    # With the integrator held during saturation there is (almost) no overshoot.
    assert speeds.max() < 3.0 * 1.01
    assert speeds[-1] == pytest.approx(3.0, abs=1e-3)


# --- Reversing and standstill (docs/plant.md, "Reversing") -----------------------------------

SLIPPING = TerrainParams(slope=math.radians(8.0), downhill_azimuth=0.0,
                         cornering_stiffness_front=30000.0, cornering_stiffness_rear=30000.0)


def drive_open_loop(params, state, command, duration, dt=0.01):
    stepper = plant_stepper(params, dt)
    states = [state]
    for _ in range(round(duration / dt)):
        state = stepper(state, command)
        states.append(state)
    return np.array(states)


@pytest.mark.parametrize("model", ["dynamic", "kinematic"])
@pytest.mark.parametrize("terrain", [TerrainParams(), SLIPPING], ids=["flat", "slope_and_slip"])
def test_standstill_holds_and_stays_finite_in_both_models(model, terrain):
    # v = 0 commanded from v = 0, the steering turning: nothing moves but the steering, and
    # every state (the slip angles' at v = 0 included) stays finite.
    params = PlantParams(model=model, terrain=terrain)
    start = TractorState(x=1.0, y=2.0, theta=0.5).as_tuple()
    states = drive_open_loop(params, start, (0.0, 0.3), 2.0)
    assert np.all(np.isfinite(states))
    assert np.max(np.abs(states[:, :3] - np.array(start[:3]))) == 0.0
    assert np.max(np.abs(states[:, 4])) == 0.0  # v1
    assert states[-1, 3] == pytest.approx(0.6, abs=0.02)  # the steering turned at 0.3 rad/s


@pytest.mark.parametrize("model", ["dynamic", "kinematic"])
def test_straight_backwards_moves_along_minus_the_heading(model):
    heading = 0.7
    params = PlantParams(model=model)
    states = drive_open_loop(params, TractorState(theta=heading).as_tuple(), (-1.0, 0.0), 10.0)
    assert np.all(np.isfinite(states))
    x, y, theta, v1 = states[-1, 0], states[-1, 1], states[-1, 2], states[-1, 4]
    travelled = -(x * math.cos(heading) + y * math.sin(heading))  # along -(cos yaw, sin yaw)
    assert v1 == pytest.approx(-1.0, abs=1e-3)
    assert theta == heading  # no steering: the heading never changes
    assert abs(-x * math.sin(heading) + y * math.cos(heading)) < 1e-12  # no sideways motion
    if model == "kinematic":
        assert travelled == pytest.approx(10.0, abs=1e-9)
    else:  # from rest through the speed servo: the kinematic path at the model's own speed
        speeds = -states[:, 4]
        assert travelled == pytest.approx(float(np.sum(0.5 * (speeds[1:] + speeds[:-1])) * 0.01), abs=1e-3)
        assert 9.0 < travelled < 10.0  # the servo's lag from rest: a fraction of a metre short


@pytest.mark.parametrize("model", ["dynamic", "kinematic"])
def test_reverse_arc_is_the_kinematic_circle_run_backwards(model):
    # Steering held at phi, backwards at 1 m/s: the rear axle runs the circle of radius
    # L / tan(phi) clockwise for phi > 0 (theta' = v tan(phi) / L < 0), centre on the left.
    phi = 0.3
    params = PlantParams(model=model)
    p = params.tractor
    radius = p.L / math.tan(phi)
    start = TractorState(phi=phi, v1=-1.0 if model == "dynamic" else 0.0).as_tuple()
    states = drive_open_loop(params, start, (-1.0, 0.0), 8.0)
    assert np.all(np.isfinite(states))
    centre = np.array([0.0, radius])  # left of the heading 0 at the origin
    distances = np.hypot(states[:, 0] - centre[0], states[:, 1] - centre[1])
    assert np.max(np.abs(distances - radius)) < 1e-6
    assert states[-1, 2] == pytest.approx(-8.0 / radius, abs=1e-6)  # yawed clockwise by s / R
    assert states[-1, 0] < 0.0  # went backwards


def test_reverse_slip_opposes_the_slide_and_blends_to_kinematic_at_standstill():
    from tractor_dynamics.model import REVERSE_SLIP_BLEND_SPEED, sideslip_of

    params = PlantParams(model="dynamic", terrain=SLIPPING)
    beta = sideslip_of(params)
    forward = beta(math.pi / 2, 0.0, 1.0)
    assert forward[1] != 0.0
    # Reversing faster than the blend speed: the same force, the angle reversed, so that the
    # lateral velocity v sin(beta) is the same as forwards at the same |v| (it slides downhill).
    backward = beta(math.pi / 2, 0.0, -1.0)
    assert backward == pytest.approx((-forward[0], -forward[1]), rel=1e-12)
    assert beta(math.pi / 2, 0.0, -0.5 * REVERSE_SLIP_BLEND_SPEED) == pytest.approx(
        (-0.5 * forward[0], -0.5 * forward[1]), rel=1e-9)  # the slope's force alone: v-independent
    assert beta(math.pi / 2, 0.0, -1e-12)[1] == pytest.approx(0.0, abs=1e-9)  # kinematic at v -> 0-
    # Along the contour line (heading pi/2, the field falls towards +x), forwards and
    # backwards at the same |v|: each axle slides downhill at the same lateral velocity, so
    # the rear axle's body-frame lateral velocity and the yaw rate (the front sliding more
    # than the rear turns the nose downhill) are the same either way.
    from tractor_dynamics.model import planar_rates_of

    rates = planar_rates_of(params)
    theta = math.pi / 2
    lateral, yaw = [], []
    for v in (1.0, -1.0):
        x_dot, y_dot, theta_dot = rates(theta, 0.0, v)
        lateral.append(-math.sin(theta) * x_dot + math.cos(theta) * y_dot)
        yaw.append(theta_dot)
    assert lateral[0] < 0.0  # to the right of heading pi/2: downhill, +x
    assert lateral[1] == pytest.approx(lateral[0], rel=1e-12)
    assert yaw[1] == pytest.approx(yaw[0], rel=1e-12)
    for v in (1.0, -1.0):  # and integrated: finite, the first half second slides downhill
        start = TractorState(theta=theta, v1=v).as_tuple()
        states = drive_open_loop(params, start, (v, 0.0), 0.5)
        assert np.all(np.isfinite(states))
        assert states[-1, 0] > 0.0, v
