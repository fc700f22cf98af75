"""The tractor of the paper: kinematic model (eqs. 1-3) and reduced dynamic model (eqs. 11-14).

State (one tuple, in this order; :class:`TractorState` names the fields)::

    x, y      rear-axle centre in odom [m]
    theta     yaw [rad]
    phi       front-wheel steering angle [rad]; curvature sigma = tan(phi) / L (eq. 2)
    v1        rear-wheel speed [m/s]
    sigma_dot rate of change of the curvature [1/(m s)]
    z_v, z_s  integrators of the velocity servo (dynamic model only)

Inputs are what the controller publishes: the commanded rear-wheel speed v1 [m/s] and the
commanded front-wheel steering rate v2 [rad/s]. The dynamic model of the paper takes torques
(eq. 10), so the plant adds the low-level velocity servo a real tractor has (in :func:`dynamic_derivatives`): a
computed-torque PI loop on V = [v1, sigma_dot] with torque limits and conditional-integration
anti-windup. The dynamics are pure functions ``f(t, x, u, params) -> dx`` integrated by a
fixed-step RK4 (:func:`rk4_step`; :func:`plant_stepper` is the same step unrolled for speed).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, fields

State = tuple[float, float, float, float, float, float, float, float]
Input = tuple[float, float]
MODELS = ("dynamic", "kinematic")


def require_finite(params: object, zero_allowed: tuple[str, ...] = (), skip: tuple[str, ...] = ()) -> None:
    """Raise ``ValueError`` naming the field unless every numeric field is finite and > 0
    (>= 0 for the fields in ``zero_allowed``)."""
    for f in fields(params):  # type: ignore[arg-type]
        if f.name in skip:
            continue
        value = getattr(params, f.name)
        allow_zero = f.name in zero_allowed
        number = not isinstance(value, bool) and isinstance(value, (int, float))
        if not (number and math.isfinite(value) and (value >= 0.0 if allow_zero else value > 0.0)):
            bound = ">= 0" if allow_zero else "> 0"
            raise ValueError(f"{type(params).__name__}.{f.name}: expected a finite number {bound}, got {value!r}")


@dataclass(frozen=True)
class TractorParams:
    """Physical parameters (Table 2 of the paper) and actuator limits.

    Attributes:
        m_p: Mass of the tractor [kg].
        m_w: Mass of one wheel [kg].
        I_w: Moment of inertia of a wheel [kg m^2].
        I_theta: Yaw moment of inertia [kg m^2] (Table 2; see ``inertia_from_formula``).
        L_r: Distance from the rear axle to the centre of mass [m].
        R: Distance between the wheels of an axle [m].
        L: Wheelbase, front to rear axle [m].
        wheel_radius: Rear-wheel radius [m] (the ``a`` of eq. 3; not in Table 2).
        max_steer_angle: Steering-angle limit |phi| [rad], < pi/2.
        max_steer_rate: Steering-rate limit |v2| [rad/s].
        max_speed: Speed-command limit |v1| [m/s].
        inertia_from_formula: Use the formula under eq. 5 for I_theta instead of Table 2.
    """

    m_p: float = 595.0
    m_w: float = 90.0
    I_w: float = 74.4
    I_theta: float = 247.5
    L_r: float = 1.5
    R: float = 1.0
    L: float = 2.0
    wheel_radius: float = 0.5
    max_steer_angle: float = math.radians(35.0)
    max_steer_rate: float = 1.0
    max_speed: float = 3.0
    inertia_from_formula: bool = False

    def __post_init__(self) -> None:
        require_finite(self, skip=("inertia_from_formula",))
        if self.max_steer_angle >= math.pi / 2:
            raise ValueError(
                f"TractorParams.max_steer_angle: expected < pi/2 rad (90 deg), got {self.max_steer_angle!r}"
            )

    @property
    def m(self) -> float:
        """Effective mass of eq. 5, as printed: m = m_p / 2 + 2 m_w [kg]."""
        return 0.5 * self.m_p + 2.0 * self.m_w

    @property
    def inertia(self) -> float:
        """The yaw inertia used by the model [kg m^2]."""
        if self.inertia_from_formula:
            # Formula under eq. 5: I_theta = m_p L_r^2 / 2 + 2 m_w R^2 + 2 I_w (998.2 for Table 2).
            return 0.5 * self.m_p * self.L_r**2 + 2.0 * self.m_w * self.R**2 + 2.0 * self.I_w
        return self.I_theta

    @property
    def min_turning_radius(self) -> float:
        """Radius of the tightest circle the rear axle can drive: L / tan(phi_max) [m]."""
        return self.L / math.tan(self.max_steer_angle)


@dataclass(frozen=True)
class ServoParams:
    """Low-level velocity servo that turns (v1, v2) commands into torques (eq. 10).

    The loop imposes ``dV/dt = k (V_cmd - V) + k_i z`` on V = [v1, sigma_dot] through the
    inverse dynamics of eq. 11, then saturates each torque.

    Attributes:
        k_v: Proportional gain of the speed loop [1/s].
        ki_v: Integral gain of the speed loop [1/s^2].
        k_sigma: Proportional gain of the curvature-rate loop [1/s].
        ki_sigma: Integral gain of the curvature-rate loop [1/s^2].
        tau_v_max: Drive torque limit |tau_v| (eq. 10 units, N for R = 1) [N m].
        tau_sigma_max: Steering torque limit |tau_sigma| [N m].
        steer_limit_gain: How fast the steering rate is cut near the angle limit [1/s].
    """

    k_v: float = 10.0
    ki_v: float = 25.0
    k_sigma: float = 40.0
    ki_sigma: float = 400.0
    tau_v_max: float = 2000.0
    tau_sigma_max: float = 5000.0
    steer_limit_gain: float = 10.0

    def __post_init__(self) -> None:
        require_finite(self, zero_allowed=("ki_v", "ki_sigma"))


GRAVITY = 9.81  # [m/s^2]


@dataclass(frozen=True)
class TerrainParams:
    """The ground: a side slope and the tyres' cornering stiffness (docs/plant.md).

    Attributes:
        slope: Inclination of the field plane [rad] (0: flat).
        downhill_azimuth: Direction in which the plane falls, in odom [rad].
        cornering_stiffness_front: Lateral force per rad of slip of the front axle [N/rad];
            0: the tyres do not slip (rolling without sliding, the paper's assumption).
        cornering_stiffness_rear: The same for the rear axle [N/rad].
    """

    slope: float = 0.0
    downhill_azimuth: float = 0.0
    cornering_stiffness_front: float = 0.0
    cornering_stiffness_rear: float = 0.0

    @property
    def slips(self) -> bool:
        return self.cornering_stiffness_front > 0.0 or self.cornering_stiffness_rear > 0.0


@dataclass(frozen=True)
class PlantParams:
    """Everything the plant's right-hand side needs.

    ``steer_offset`` [rad] is a calibration error: the wheels stand at the measured steering
    angle plus this (the joint reports the measured angle).
    """

    tractor: TractorParams = TractorParams()
    servo: ServoParams = ServoParams()
    model: str = "dynamic"
    terrain: TerrainParams = TerrainParams()
    steer_offset: float = 0.0

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise ValueError(f"PlantParams.model: expected one of {MODELS}, got {self.model!r}")


# [m/s] Reversing faster than this, the sideslip angles have their full (reversed) value;
# slower, they are blended linearly to 0 at standstill (docs/plant.md, "Reversing").
REVERSE_SLIP_BLEND_SPEED = 0.2


def sideslip_of(params: PlantParams) -> Callable[[float, float, float], tuple[float, float]]:
    """``beta(theta, phi, v1) -> (beta_F, beta_R)``: the front and rear sideslip angles [rad],
    quasi-static (docs/plant.md), for fixed ``params``.

    The tyres must supply the centripetal force of the turn and hold the tractor against the
    slope's pull: F = M (v^2 kappa - g sin(slope) sin(psi_down - theta)), shared between the
    axles as their loads (front L_r / L); each axle slips by beta = -F_axle / C_axle forwards,
    and by ``min(|v| / REVERSE_SLIP_BLEND_SPEED, 1) F_axle / C_axle`` in reverse (the tyre
    force opposes the sliding, whichever way the tractor rolls; kinematic at v = 0).
    """
    terrain, p = params.terrain, params.tractor
    mass, inv_L, offset = p.m_p + 4.0 * p.m_w, 1.0 / p.L, params.steer_offset
    pull, downhill = GRAVITY * math.sin(terrain.slope), terrain.downhill_azimuth
    front_share = p.L_r / p.L
    c_f, c_r = terrain.cornering_stiffness_front, terrain.cornering_stiffness_rear
    tan, sin = math.tan, math.sin

    def beta(theta: float, phi: float, v1: float) -> tuple[float, float]:
        curvature = tan(phi + offset) * inv_L
        lateral = mass * (v1 * v1 * curvature - pull * sin(downhill - theta))
        beta_f = -front_share * lateral / c_f if c_f > 0.0 else 0.0
        beta_r = -(1.0 - front_share) * lateral / c_r if c_r > 0.0 else 0.0
        if v1 < 0.0:
            # Reversing: a tyre's force opposes its lateral sliding, v sin(beta) = -|v| F / C,
            # so beta changes sign with v; blended in from the kinematic model (beta = 0) at
            # v = 0 to the full angle at -REVERSE_SLIP_BLEND_SPEED (docs/plant.md).
            scale = max(v1 / REVERSE_SLIP_BLEND_SPEED, -1.0)
            beta_f, beta_r = scale * beta_f, scale * beta_r
        return beta_f, beta_r

    return beta


def sideslip_angles(theta: float, phi: float, v1: float, params: PlantParams) -> tuple[float, float]:
    """:func:`sideslip_of` at one state."""
    return sideslip_of(params)(theta, phi, v1)


def planar_rates_of(params: PlantParams) -> Callable[[float, float, float], tuple[float, float, float]]:
    """``rates(theta, phi, v1) -> (x', y', theta')`` of the rear-axle centre for fixed ``params``:
    eq. 1 (rolling without sliding), or with slip the kinematic model extended by the sideslip
    angles (Lenain et al.): x' = v cos(theta + beta_R), y' = v sin(theta + beta_R),
    theta' = v cos(beta_R) (tan(phi + beta_F) - tan(beta_R)) / L."""
    inv_L, offset = 1.0 / params.tractor.L, params.steer_offset
    tan, cos, sin = math.tan, math.cos, math.sin
    if not params.terrain.slips:
        def rates(theta: float, phi: float, v1: float) -> tuple[float, float, float]:
            return cos(theta) * v1, sin(theta) * v1, tan(phi + offset) * inv_L * v1

        return rates
    beta = sideslip_of(params)

    def rates_with_slip(theta: float, phi: float, v1: float) -> tuple[float, float, float]:
        beta_f, beta_r = beta(theta, phi, v1)
        heading = theta + beta_r
        turn = cos(beta_r) * (tan(phi + offset + beta_f) - tan(beta_r)) * inv_L
        return cos(heading) * v1, sin(heading) * v1, turn * v1

    return rates_with_slip


@dataclass(frozen=True)
class TractorState:
    """Named view of the state tuple (see the module docstring for units)."""

    x: float = 0.0
    y: float = 0.0
    theta: float = 0.0
    phi: float = 0.0
    v1: float = 0.0
    sigma_dot: float = 0.0
    z_v: float = 0.0
    z_s: float = 0.0

    def as_tuple(self) -> State:
        return (self.x, self.y, self.theta, self.phi, self.v1, self.sigma_dot, self.z_v, self.z_s)

    @classmethod
    def from_tuple(cls, state: State) -> TractorState:
        return cls(*state)


def limited_inputs(state: State, command: Input, p: TractorParams, servo: ServoParams) -> Input:
    """The commands the actuators accept: speed and rate saturated, steering cut near its limit.

    Near the steering-angle limit the rate is bounded by ``steer_limit_gain * (phi_max - |phi|)``
    so the angle approaches its limit smoothly instead of hitting it.
    """
    v1_cmd, v2_cmd = command
    phi = state[3]
    v1 = min(max(v1_cmd, -p.max_speed), p.max_speed)
    v2 = min(max(v2_cmd, -p.max_steer_rate), p.max_steer_rate)
    v2 = min(v2, servo.steer_limit_gain * (p.max_steer_angle - phi))
    v2 = max(v2, servo.steer_limit_gain * (-p.max_steer_angle - phi))
    return v1, v2


def free_steering_band(gain: float, phi_max: float, rate_max: float) -> float:
    """The largest |phi| [rad] at which :func:`limited_inputs`' cut near the angle limit leaves
    every rate in [-rate_max, rate_max] as it is: both cuts ``gain (+-phi_max - phi)`` lie beyond
    the rates. The cuts fall monotonically with phi, in floating point too (rounding is
    monotonic), so checking them at the band's edges, with the very operations of the cut,
    proves it for every angle inside. Negative if there is no such band."""
    band = phi_max - rate_max / gain
    while band > 0.0 and not (gain * (phi_max - band) >= rate_max and gain * (-phi_max - -band) <= -rate_max):
        band = math.nextafter(band, 0.0)
    return band


def kinematic_derivatives(params: PlantParams) -> Callable[[State, Input], State]:
    """``rhs(state, command)`` of eq. 1 for fixed ``params``: x' = cos(theta) v1,
    y' = sin(theta) v1, theta' = tan(phi)/L v1 (with slip: :func:`planar_rates_of`), phi' = v2."""
    p, servo, rates = params.tractor, params.servo, planar_rates_of(params)

    def rhs(state: State, command: Input) -> State:
        v1, v2 = limited_inputs(state, command, p, servo)
        x_dot, y_dot, theta_dot = rates(state[2], state[3], v1)
        return (x_dot, y_dot, theta_dot, v2, 0.0, 0.0, 0.0, 0.0)

    return rhs


def kinematic_rhs(t: float, state: State, command: Input, params: PlantParams) -> State:
    """:func:`kinematic_derivatives` as ``f(t, x, u, params)``."""
    return kinematic_derivatives(params)(state, command)


def dynamic_derivatives(params: PlantParams) -> Callable[..., State]:
    """The right-hand side of the dynamic model for ``params``, with its constants folded.

    ``rhs(theta, phi, v1, sigma_dot, z_v, z_s, v1_cmd, v2_cmd)`` returns the state derivative;
    the commands are already saturated (:func:`limited_inputs` without the cut near the angle
    limit, which depends on the state and is applied here, outside :func:`free_steering_band`:
    inside it no saturated rate is cut). This is eq. 11 solved for
    V' = S-bar^-1 (Z-bar tau - V-bar_m V) under the servo's torques, with the kinematics of eq. 3.
    It is the plant's hot loop (four calls per RK4 step), hence one flat function of locals.
    """
    p, servo = params.tractor, params.servo
    L, I_w, I_th, m = p.L, p.I_w, p.inertia, p.m
    L2, inv_L = L * L, 1.0 / L
    # Constants of eqs. 12-13, folded once.
    c12, c22 = 2.0 * I_w * L, 2.0 * I_w * L2
    neg_c_v12, neg_c_v22 = -(4.0 * I_w * L2 * L), -(4.0 * I_w * L2 * L2)  # V-bar_m's two negative terms
    k_v, ki_v, k_s, ki_s = servo.k_v, servo.ki_v, servo.k_sigma, servo.ki_sigma
    tau_v_max, tau_s_max = servo.tau_v_max, servo.tau_sigma_max
    tau_v_min, tau_s_min = -tau_v_max, -tau_s_max
    limit_gain, phi_max, rate_max = servo.steer_limit_gain, p.max_steer_angle, p.max_steer_rate
    phi_min, rate_min = -phi_max, -rate_max
    band = free_steering_band(limit_gain, phi_max, rate_max)
    band_min = -band
    offset, slips = params.steer_offset, params.terrain.slips
    aligned = offset == 0.0  # the wheels stand at the measured angle: theta' = sigma v1
    slip_rates = planar_rates_of(params)
    tan, cos, sin = math.tan, math.cos, math.sin

    def rhs(theta: float, phi: float, v1: float, sigma_dot: float, z_v: float, z_s: float,
            v1_cmd: float, v2_cmd: float) -> State:
        # The steering rate is cut near the angle limit (limited_inputs); inside the free band
        # the cut leaves the (saturated) command as it is.
        v2 = v2_cmd
        if phi > band or phi < band_min:
            cut = limit_gain * (phi_max - phi)
            if v2 > cut:
                v2 = cut
            cut = limit_gain * (phi_min - phi)
            if v2 < cut:
                v2 = cut
        sigma = tan(phi) * inv_L  # eq. 2
        ss = sigma * sigma
        l2ss = L2 * ss
        g = 1.0 + l2ss
        inv_g = 1.0 / g
        rate_g = sigma_dot * inv_g
        s11 = m + I_th * ss  # eq. 12
        s12 = c12 * sigma * inv_g
        s22 = c22 * inv_g * inv_g
        v11 = I_th * sigma * sigma_dot  # eq. 13
        v12 = neg_c_v12 * ss * rate_g * inv_g
        v21 = c12 * rate_g
        v22 = neg_c_v22 * sigma * rate_g * inv_g * inv_g
        z11 = 1.0 + l2ss * inv_g  # eq. 14: (1 + 2 L^2 sigma^2) / (1 + L^2 sigma^2)
        z22 = L * inv_g
        # The servo: a computed-torque PI loop, tau = Z-bar^-1 (S-bar a + V-bar_m V).
        e_v = v1_cmd - v1
        e_s = v2 * g * inv_L - sigma_dot  # inverse of eq. 3, row 4: phi' = L sigma' / (1 + L^2 sigma^2)
        a_v = k_v * e_v + ki_v * z_v
        a_s = k_s * e_s + ki_s * z_s
        coriolis_v = v11 * v1 + v12 * sigma_dot
        coriolis_s = v21 * v1 + v22 * sigma_dot
        tau_v = (s11 * a_v + s12 * a_s + coriolis_v) / z11
        tau_s = (s12 * a_v + s22 * a_s + coriolis_s) / z22
        sat_v = tau_v > tau_v_max or tau_v < tau_v_min
        sat_s = tau_s > tau_s_max or tau_s < tau_s_min
        if sat_v or sat_s:  # eq. 11 under the saturated torques
            if sat_v:
                tau_v = tau_v_max if tau_v > 0.0 else -tau_v_max
            if sat_s:
                tau_s = tau_s_max if tau_s > 0.0 else -tau_s_max
            rhs1 = z11 * tau_v - coriolis_v
            rhs2 = z22 * tau_s - coriolis_s
            det = s11 * s22 - s12 * s12
            v1_dot = (s22 * rhs1 - s12 * rhs2) / det
            sigma_ddot = (s11 * rhs2 - s12 * rhs1) / det
        else:  # the torques are what the servo asked for, so eq. 11 gives V' = a exactly
            v1_dot, sigma_ddot = a_v, a_s
        # The steering cylinder cannot move faster than its rated speed, whatever the servo asks.
        phi_dot = L * rate_g  # eq. 3, row 4
        if phi_dot > rate_max:
            phi_dot = rate_max
        elif phi_dot < rate_min:
            phi_dot = rate_min
        if slips:  # the kinematic model extended by the sideslip angles
            x_dot, y_dot, theta_dot = slip_rates(theta, phi, v1)
        else:  # eq. 3, rows 1-3: planar_rates_of's, inline with sigma at hand (4 % of a run)
            x_dot, y_dot = cos(theta) * v1, sin(theta) * v1
            theta_dot = (sigma if aligned else tan(phi + offset) * inv_L) * v1
        # Servo integrators, held while the torque saturates (anti-windup).
        return (x_dot, y_dot, theta_dot, phi_dot, v1_dot, sigma_ddot,
                0.0 if sat_v else e_v, 0.0 if sat_s else e_s)

    return rhs


def dynamic_rhs(t: float, state: State, command: Input, params: PlantParams) -> State:
    """Eq. 11 with the servo and the kinematics of eq. 3, as ``f(t, x, u, params)`` (see
    :func:`dynamic_derivatives`)."""
    v1_cmd, v2_cmd = command
    p = params.tractor
    v1_cmd = min(max(v1_cmd, -p.max_speed), p.max_speed)
    v2_cmd = min(max(v2_cmd, -p.max_steer_rate), p.max_steer_rate)
    _, _, theta, phi, v1, sigma_dot, z_v, z_s = state
    return _folded_rhs(params)(theta, phi, v1, sigma_dot, z_v, z_s, v1_cmd, v2_cmd)


@functools.lru_cache(maxsize=64)
def _folded_rhs(params: PlantParams) -> Callable[..., State]:
    return dynamic_derivatives(params)


Rhs = Callable[[float, State, Input, PlantParams], State]


def rk4_step(rhs: Rhs, t: float, state: State, command: Input, dt: float, params: PlantParams) -> State:
    """One classical Runge-Kutta step of ``dt`` [s] with the command held constant."""
    h2 = 0.5 * dt
    k1 = rhs(t, state, command, params)
    k2 = rhs(t + h2, [s + h2 * k for s, k in zip(state, k1)], command, params)  # type: ignore[arg-type]
    k3 = rhs(t + h2, [s + h2 * k for s, k in zip(state, k2)], command, params)  # type: ignore[arg-type]
    k4 = rhs(t + dt, [s + dt * k for s, k in zip(state, k3)], command, params)  # type: ignore[arg-type]
    h6 = dt / 6.0
    return tuple(  # type: ignore[return-value]
        [s + h6 * (a + 2.0 * b + 2.0 * c + d) for s, a, b, c, d in zip(state, k1, k2, k3, k4)]
    )


def end_stops(p: TractorParams) -> Callable[[float, float], tuple[float, float]]:
    """``stops(phi, sigma_dot) -> (phi, sigma_dot)``, the hard limits after a step: the steering
    angle never exceeds its end stops and the steering rate never exceeds ``max_steer_rate``
    (the curvature rate is cut to match)."""
    rate_over_L, phi_max, tan = p.max_steer_rate / p.L, p.max_steer_angle, math.tan

    def stops(phi: float, sigma_dot: float) -> tuple[float, float]:
        t = tan(phi)
        limit = rate_over_L * (1.0 + t * t)  # phi' = L sigma' / (1 + L^2 sigma^2)
        if sigma_dot > limit:
            sigma_dot = limit
        elif sigma_dot < -limit:
            sigma_dot = -limit
        if phi > phi_max:
            return phi_max, (sigma_dot if sigma_dot < 0.0 else 0.0)
        if phi < -phi_max:
            return -phi_max, (sigma_dot if sigma_dot > 0.0 else 0.0)
        return phi, sigma_dot

    return stops


def enforce_limits(state: State, command: Input, params: PlantParams) -> State:
    """:func:`end_stops` on a state; for the kinematic model the algebraic states v1 and
    sigma_dot are set from the inputs first."""
    p = params.tractor
    x, y, theta, phi, v1, sigma_dot, z_v, z_s = state
    if params.model == "kinematic":
        v1, v2 = limited_inputs(state, command, p, params.servo)
        sigma_dot = v2 * (1.0 + math.tan(phi) ** 2) / p.L
    phi, sigma_dot = end_stops(p)(phi, sigma_dot)
    return (x, y, theta, phi, v1, sigma_dot, z_v, z_s)


Stepper = Callable[[State, Input], State]


def plant_stepper(params: PlantParams, dt: float) -> Stepper:
    """``step(state, command)``: the plant advanced by ``dt`` [s] under a constant command
    (RK4, then the end stops), for fixed ``params``. The dynamic model's RK4 is unrolled on
    :func:`dynamic_derivatives` (x and y do not feed back, so the stages skip them): the same
    arithmetic as :func:`rk4_step`, at a quarter of its cost."""
    if params.model != "dynamic":
        kinematic = kinematic_derivatives(params)

        def rhs_k(t: float, state: State, command: Input, _: PlantParams) -> State:
            return kinematic(state, command)

        return lambda state, command: enforce_limits(rk4_step(rhs_k, 0.0, state, command, dt, params), command, params)
    p = params.tractor
    rhs, stops = dynamic_derivatives(params), end_stops(p)
    v_max, rate_max = p.max_speed, p.max_steer_rate
    v_min, rate_min = -v_max, -rate_max
    h2, h6 = 0.5 * dt, dt / 6.0

    def step_dynamic(state: State, command: Input) -> State:
        x, y, th, ph, v, sd, zv, zs = state
        v1_cmd, v2_cmd = command
        v1_cmd = v_min if v1_cmd < v_min else (v_max if v1_cmd > v_max else v1_cmd)
        v2_cmd = rate_min if v2_cmd < rate_min else (rate_max if v2_cmd > rate_max else v2_cmd)
        # The four stages k1..k4 of rk4_step, one local per component (x' and y' only in the sum).
        a0, a1, a2, a3, a4, a5, a6, a7 = rhs(th, ph, v, sd, zv, zs, v1_cmd, v2_cmd)
        b0, b1, b2, b3, b4, b5, b6, b7 = rhs(th + h2 * a2, ph + h2 * a3, v + h2 * a4, sd + h2 * a5, zv + h2 * a6,
                                             zs + h2 * a7, v1_cmd, v2_cmd)
        c0, c1, c2, c3, c4, c5, c6, c7 = rhs(th + h2 * b2, ph + h2 * b3, v + h2 * b4, sd + h2 * b5, zv + h2 * b6,
                                             zs + h2 * b7, v1_cmd, v2_cmd)
        d0, d1, d2, d3, d4, d5, d6, d7 = rhs(th + dt * c2, ph + dt * c3, v + dt * c4, sd + dt * c5, zv + dt * c6,
                                             zs + dt * c7, v1_cmd, v2_cmd)
        ph, sd = stops(ph + h6 * (a3 + 2.0 * b3 + 2.0 * c3 + d3), sd + h6 * (a5 + 2.0 * b5 + 2.0 * c5 + d5))
        return (
            x + h6 * (a0 + 2.0 * b0 + 2.0 * c0 + d0),
            y + h6 * (a1 + 2.0 * b1 + 2.0 * c1 + d1),
            th + h6 * (a2 + 2.0 * b2 + 2.0 * c2 + d2),
            ph,
            v + h6 * (a4 + 2.0 * b4 + 2.0 * c4 + d4),
            sd,
            zv + h6 * (a6 + 2.0 * b6 + 2.0 * c6 + d6),
            zs + h6 * (a7 + 2.0 * b7 + 2.0 * c7 + d7),
        )

    return step_dynamic


def step(state: State, command: Input, dt: float, params: PlantParams, t: float = 0.0) -> State:
    """Advance the plant by ``dt`` [s] under a constant command (RK4, then the end stops)."""
    return _cached_stepper(params, dt)(state, command)


@functools.lru_cache(maxsize=64)
def _cached_stepper(params: PlantParams, dt: float) -> Stepper:
    return plant_stepper(params, dt)


def yaw_rate(state: State, p: TractorParams) -> float:
    """theta' = sigma v1 (eq. 3, row 3) [rad/s]."""
    return math.tan(state[3]) / p.L * state[4]


def yaw_rate_of(params: PlantParams) -> Callable[[float, float, float], float]:
    """``theta'(theta, phi, v1)`` [rad/s], the third of :func:`planar_rates_of`'s rates for fixed
    ``params``, without the other two (the odometry's yaw rate)."""
    if params.terrain.slips:
        rates = planar_rates_of(params)
        return lambda theta, phi, v1: rates(theta, phi, v1)[2]
    inv_L, offset, tan = 1.0 / params.tractor.L, params.steer_offset, math.tan
    return lambda theta, phi, v1: tan(phi + offset) * inv_L * v1  # eq. 1, row 3


def joint_rates_of(p: TractorParams) -> Callable[[float, float, float], tuple[float, float]]:
    """``rates(phi, sigma_dot, v1) -> (phi', omega')`` for fixed ``p``: the steering rate
    phi' = L sigma' / (1 + L^2 sigma^2) (eq. 3, row 4) and the rear-wheel speed omega' = v1 / a
    (eq. 3, row 5; a = wheel radius) [rad/s]."""
    L, L2, a, tan = p.L, p.L * p.L, p.wheel_radius, math.tan

    def rates(phi: float, sigma_dot: float, v1: float) -> tuple[float, float]:
        sigma = tan(phi) / L
        return L * sigma_dot / (1.0 + L2 * sigma * sigma), v1 / a

    return rates


def steering_rate(state: State, p: TractorParams) -> float:
    """phi' = L sigma' / (1 + L^2 sigma^2) (eq. 3, row 4) [rad/s] (see :func:`joint_rates_of`)."""
    return joint_rates_of(p)(state[3], state[5], state[4])[0]


def wheel_speed(state: State, p: TractorParams) -> float:
    """omega' = v1 / a (eq. 3, row 5; a = wheel radius) [rad/s] (see :func:`joint_rates_of`)."""
    return joint_rates_of(p)(state[3], state[5], state[4])[1]
