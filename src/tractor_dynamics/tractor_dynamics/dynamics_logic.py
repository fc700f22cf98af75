"""What the dynamics node does, without ROS: take commands, step the plant, report its state.

The same object serves the rclpy node and the ROS-free runner. Time is passed in as integer
nanoseconds of the (simulated) clock; the logic owns no timers.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from tractor_common.angles import seconds_to_ns
from tractor_common.driver_commands import (
    SIL_CAN_GROUP,
    AckermannCommand,
    TwistCommand,
    can_bus_parameters,
    command_interface_parameter,
    steering_angle_of_twist,
)
from tractor_common.errors import ConfigError
from tractor_common.params import ParamSpec, ParamValue, tractor_parameter
from tractor_common.samples import JointSample, OdometrySample
from tractor_common.scenario import Pose2D
from tractor_dynamics.driver_sensors import DRIVER_SENSOR_PARAMETERS, GnssParams
from tractor_dynamics.model import (
    MODELS,
    PlantParams,
    ServoParams,
    State,
    TerrainParams,
    TractorParams,
    TractorState,
    joint_rates_of,
    plant_stepper,
    yaw_rate_of,
)
from tractor_dynamics.realism import (
    ActuatorParams,
    Actuators,
    LocalisationSensor,
    SensorParams,
    SteeringAngleSensor,
    SteeringSensorParams,
)
from tractor_dynamics.steering_servo import SteeringServo, SteeringServoParams

_TRACTOR = TractorParams()
_SERVO = ServoParams()

# The real world's imperfections (docs/plant.md); a realism profile in config/realism/ sets
# them. Every default is the paper's perfect world.
REALISM_PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec("sensor_position_noise", 0.0, "Localisation: white noise on x and y (1 sigma)", "m", 0.0, 10.0),
    ParamSpec("sensor_heading_noise", 0.0, "Localisation: white noise on yaw (1 sigma)", "rad", 0.0, 1.0),
    ParamSpec("sensor_position_bias_walk", 0.0, "Localisation: random walk of the position bias", "m/sqrt(s)", 0.0, 1.0),
    ParamSpec("sensor_heading_bias_walk", 0.0, "Localisation: random walk of the heading bias", "rad/sqrt(s)", 0.0, 1.0),
    ParamSpec("sensor_bias_time_constant", 60.0, "Localisation: the biases decay to zero with this time constant", "s", 0.0, 1e6, min_exclusive=True),
    ParamSpec("sensor_speed_noise", 0.0, "Localisation: white noise on the speed (1 sigma)", "m/s", 0.0, 10.0),
    ParamSpec("sensor_yaw_rate_noise", 0.0, "Localisation: white noise on the yaw rate (1 sigma)", "rad/s", 0.0, 10.0),
    ParamSpec("sensor_latency", 0.0, "Localisation: delivery delay after the instant a message describes", "s", 0.0, 5.0),
    ParamSpec("sensor_float_start", -1.0, "Localisation: start of an RTK-float episode (negative: none)", "s", -1.0, 1e6),
    ParamSpec("sensor_float_duration", 0.0, "Localisation: length of the RTK-float episode", "s", 0.0, 1e6),
    ParamSpec("sensor_float_position_noise", 0.0, "Localisation: white position noise during the RTK-float episode", "m", 0.0, 10.0),
    ParamSpec("sensor_seed", 0, "Seed of the localisation's noise (tractor-sil run --seed sets it)", "", 0, 2**31 - 1),
    ParamSpec("steer_sensor_noise", 0.0, "Steering-angle sensor: white noise on the angle in /tractor/joint_states (1 sigma)", "rad", 0.0, 0.1),
    ParamSpec("steer_sensor_resolution", 0.0, "Steering-angle sensor: the smallest step it reports (0: continuous)", "rad", 0.0, 0.1),
    ParamSpec("steer_dead_time", 0.0, "Steering actuator: dead time of the rate command", "s", 0.0, 2.0),
    ParamSpec("steer_lag", 0.0, "Steering actuator: first-order time constant", "s", 0.0, 5.0),
    ParamSpec("steer_backlash", 0.0, "Steering linkage play (total)", "rad", 0.0, 0.2),
    ParamSpec("steer_offset", 0.0, "Steering calibration error: the wheels stand at the measured angle plus this", "rad", -0.2, 0.2),
    ParamSpec("steer_servo_time_constant", 0.0, "Steering angle servo (ackermann, isobus, twist): first lag tau1 of the ECU's angle loop (0: no servo, an angle target is a move at the commanded angle velocity)", "s", 0.0, 5.0),
    ParamSpec("steer_servo_second_time_constant", 0.0, "Steering angle servo: second lag tau2 (0: first order)", "s", 0.0, 5.0),
    ParamSpec("steer_servo_dead_time", 0.0, "Steering angle servo: dead time Td from a target to the valve's response", "s", 0.0, 2.0),
    ParamSpec("steer_servo_rate_limit", 0.0, "Steering angle servo: rate limit R (0: the tractor's max_steer_rate)", "rad/s", 0.0, 10.0),
    ParamSpec("steer_servo_dead_band", 0.0, "Steering angle servo: dead band d, half-width (the valve stays closed while |error| <= d)", "rad", 0.0, 0.1),
    ParamSpec("steer_servo_offset", 0.0, "Steering angle servo: where it settles minus its target (the ECU's zero against the sensor's)", "rad", -0.2, 0.2),
    ParamSpec("drive_lag", 0.0, "Drive: first-order time constant of the speed command", "s", 0.0, 5.0),
    ParamSpec("drive_dead_time", 0.0, "Drive: dead time of the speed command", "s", 0.0, 2.0),
    ParamSpec("slope", 0.0, "Terrain: inclination of the field", "rad", 0.0, 0.6),
    ParamSpec("slope_downhill_azimuth", 0.0, "Terrain: direction in which the field falls, in odom", "rad", -6.3, 6.3),
    ParamSpec("cornering_stiffness_front", 0.0, "Tyres: front-axle cornering stiffness (0: no slip)", "N/rad", 0.0, 1e7),
    ParamSpec("cornering_stiffness_rear", 0.0, "Tyres: rear-axle cornering stiffness (0: no slip)", "N/rad", 0.0, 1e7),
    ParamSpec("plant_mass_scale", 1.0, "Model mismatch: the plant's true masses over the configured ones", "", 0.1, 10.0),
    ParamSpec("plant_inertia_scale", 1.0, "Model mismatch: the plant's true yaw inertia over the configured one", "", 0.1, 10.0),
    ParamSpec("plant_wheelbase_scale", 1.0, "Model mismatch: the plant's true wheelbase over the configured one", "", 0.5, 2.0),
)

PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec("scenario_file", "", "Scenario YAML whose initial_pose starts the tractor; empty: (0, 0), yaw pi/2"),
    ParamSpec("model", "dynamic", "Plant model: dynamic (eqs. 11-14 with servo) or kinematic (eq. 1)", choices=MODELS),
    ParamSpec("physics_dt", 0.01, "Fixed RK4 step", "s", 0.0, 0.1, min_exclusive=True),
    ParamSpec("publish_rate", 50.0, "Rate of /tractor/odom and /tractor/joint_states", "Hz", 0.0, 1000.0, min_exclusive=True),
    ParamSpec("real_time_factor", 1.0, "Simulated seconds per wall-clock second (ROS node only)", "", 0.0, 1000.0, min_exclusive=True),
    ParamSpec("publish_clock", True, "Publish /clock every physics step (the node owns simulated time)"),
    ParamSpec("wait_for_subscribers", 0, "ROS node: hold simulated time at its start until /tractor/odom, /tractor/joint_states and /tractor/reference each have this many subscribers (the controller, a recorder), so a bag misses nothing", "", 0, 100),
    ParamSpec("command_timeout", 0.5, "Commands older than this stop the tractor (watchdog)", "s", 0.0, 60.0, min_exclusive=True),
    ParamSpec("m_p", _TRACTOR.m_p, "Mass of the tractor (Table 2)", "kg", 0.0, 1e5, min_exclusive=True),
    ParamSpec("m_w", _TRACTOR.m_w, "Mass of one wheel (Table 2)", "kg", 0.0, 1e4, min_exclusive=True),
    ParamSpec("I_w", _TRACTOR.I_w, "Moment of inertia of a wheel (Table 2)", "kg m^2", 0.0, 1e4, min_exclusive=True),
    ParamSpec("I_theta", _TRACTOR.I_theta, "Yaw moment of inertia (Table 2)", "kg m^2", 0.0, 1e6, min_exclusive=True),
    ParamSpec("inertia_from_formula", False, "Use the formula under eq. 5 for I_theta instead of Table 2"),
    ParamSpec("L_r", _TRACTOR.L_r, "Rear axle to centre of mass (Table 2)", "m", 0.0, 20.0, min_exclusive=True),
    ParamSpec("R", _TRACTOR.R, "Distance between the wheels of an axle (Table 2)", "m", 0.0, 20.0, min_exclusive=True),
    tractor_parameter("wheelbase"),
    ParamSpec("wheel_radius", _TRACTOR.wheel_radius, "Rear-wheel radius (eq. 3's a)", "m", 0.0, 5.0, min_exclusive=True),
    tractor_parameter("max_steer_angle"),
    tractor_parameter("max_steer_rate"),
    tractor_parameter("max_speed"),
    ParamSpec("servo_k_v", _SERVO.k_v, "Speed servo proportional gain", "1/s", 0.0, 1e4, min_exclusive=True),
    ParamSpec("servo_ki_v", _SERVO.ki_v, "Speed servo integral gain", "1/s^2", 0.0, 1e6),
    ParamSpec("servo_k_sigma", _SERVO.k_sigma, "Curvature-rate servo proportional gain", "1/s", 0.0, 1e4, min_exclusive=True),
    ParamSpec("servo_ki_sigma", _SERVO.ki_sigma, "Curvature-rate servo integral gain", "1/s^2", 0.0, 1e6),
    ParamSpec("tau_v_max", _SERVO.tau_v_max, "Drive torque limit", "N m", 0.0, 1e6, min_exclusive=True),
    ParamSpec("tau_sigma_max", _SERVO.tau_sigma_max, "Steering torque limit", "N m", 0.0, 1e6, min_exclusive=True),
) + REALISM_PARAMETERS + (command_interface_parameter("dynamics"),) + DRIVER_SENSOR_PARAMETERS
# command_interface isobus, ROS node: the bus of its simulated steering ECU (the runner keeps
# the ECU on an in-process virtual bus).
ECU_BUS_PARAMETERS = can_bus_parameters("udp_multicast", SIL_CAN_GROUP)
PARAMETERS += ECU_BUS_PARAMETERS
# SteeringServoParams' fields in order, each the row steer_servo_<field>.
SERVO_FIELDS = ("time_constant", "second_time_constant", "dead_time", "rate_limit", "dead_band", "offset")


@dataclass(frozen=True)
class DynamicsConfig:
    """The dynamics node's parameters, validated."""

    plant: PlantParams
    physics_dt: float  # [s]
    publish_rate: float  # [Hz]
    real_time_factor: float
    publish_clock: bool
    command_timeout: float  # [s]
    scenario_file: str
    wait_for_subscribers: int = 0
    sensor: SensorParams = SensorParams()
    actuators: ActuatorParams = ActuatorParams()
    steering_sensor: SteeringSensorParams = SteeringSensorParams()
    steering_servo: SteeringServoParams = SteeringServoParams()  # the ECU's angle servo (off: time_constant 0)
    command_interface: str = "float64"  # float64 | ackermann | twist (tractor_common.driver_commands)
    driver_wheelbase: float = 2.0  # the wheelbase a twist driver is configured with [m] (the nominal one)
    driver_sensors: GnssParams | None = None  # a real tractor's raw sensors (driver_sensors: true)
    publish_odom_tf: bool = True  # false: the localisation publishes odom -> base_link

    @classmethod
    def from_parameters(cls, values: Mapping[str, ParamValue]) -> DynamicsConfig:
        v = dict(values)
        # The plant is the true tractor: the configured one, scaled by the model mismatch.
        mass, inertia, length = (float(v[k]) for k in ("plant_mass_scale", "plant_inertia_scale", "plant_wheelbase_scale"))
        tractor = TractorParams(
            m_p=v["m_p"] * mass, m_w=v["m_w"] * mass, I_w=v["I_w"], I_theta=v["I_theta"] * inertia, L_r=v["L_r"] * length,
            R=v["R"], L=v["wheelbase"] * length, wheel_radius=v["wheel_radius"], max_steer_angle=v["max_steer_angle"],
            max_steer_rate=v["max_steer_rate"], max_speed=v["max_speed"],
            inertia_from_formula=v["inertia_from_formula"],
        )  # type: ignore[arg-type]
        terrain = TerrainParams(float(v["slope"]), float(v["slope_downhill_azimuth"]),
                                float(v["cornering_stiffness_front"]), float(v["cornering_stiffness_rear"]))
        sensor = SensorParams(**{f: v[f"sensor_{f}"] for f in (
            "position_noise", "heading_noise", "position_bias_walk", "heading_bias_walk", "bias_time_constant",
            "speed_noise", "yaw_rate_noise", "latency", "float_start", "float_duration", "float_position_noise", "seed")})
        actuators = ActuatorParams(float(v["steer_dead_time"]), float(v["steer_lag"]), float(v["steer_backlash"]),
                                   float(v["drive_lag"]), float(v["drive_dead_time"]))
        conflict = servo_conflict(v)
        if conflict is not None:
            raise ConfigError(f"dynamics_node: {conflict}")
        steering_servo = SteeringServoParams(*(float(v[f"steer_servo_{f}"]) for f in SERVO_FIELDS))
        servo = ServoParams(
            k_v=v["servo_k_v"], ki_v=v["servo_ki_v"], k_sigma=v["servo_k_sigma"],
            ki_sigma=v["servo_ki_sigma"], tau_v_max=v["tau_v_max"], tau_sigma_max=v["tau_sigma_max"],
        )  # type: ignore[arg-type]
        return cls(
            plant=PlantParams(tractor, servo, str(v["model"]), terrain, float(v["steer_offset"])),
            physics_dt=float(v["physics_dt"]),
            publish_rate=float(v["publish_rate"]),
            real_time_factor=float(v["real_time_factor"]),
            publish_clock=bool(v["publish_clock"]),
            command_timeout=float(v["command_timeout"]),
            scenario_file=str(v["scenario_file"]),
            wait_for_subscribers=int(v["wait_for_subscribers"]),
            sensor=sensor,  # type: ignore[arg-type]
            actuators=actuators,
            steering_sensor=SteeringSensorParams(float(v["steer_sensor_noise"]), float(v["steer_sensor_resolution"]),
                                                 int(v["sensor_seed"])),
            steering_servo=steering_servo,
            command_interface=str(v.get("command_interface", "float64")),
            driver_wheelbase=float(v["wheelbase"]),
            driver_sensors=_driver_sensors(v, sensor) if v.get("driver_sensors") else None,
            publish_odom_tf=bool(v.get("publish_odom_tf", True)),
        )

    @property
    def physics_dt_ns(self) -> int:
        return seconds_to_ns(self.physics_dt)

    @property
    def publish_period_ns(self) -> int:
        return seconds_to_ns(1.0 / self.publish_rate)


def servo_conflict(values: Mapping[str, ParamValue]) -> str | None:
    """Why these dynamics parameters cannot go together, or None: the angle servo on
    (steer_servo_time_constant > 0) while the rate actuator has its own dead time or lag (the
    servo's dead time and time constants take their place; backlash and the rest stay)."""
    tau = float(values.get("steer_servo_time_constant", 0.0))
    dead, lag = (float(values.get(key, 0.0)) for key in ("steer_dead_time", "steer_lag"))
    if tau > 0.0 and (dead > 0.0 or lag > 0.0):
        return (f"steer_servo_time_constant {tau:g} s (the angle servo) with steer_dead_time {dead:g} s and steer_lag "
                f"{lag:g} s (the rate actuator's): expected steer_dead_time and steer_lag 0 while the servo is on")
    return None


def _driver_sensors(v: Mapping[str, ParamValue], sensor: SensorParams) -> GnssParams:
    """The raw sensors' parameters: their own rows, and the profile's noise (docs/plant.md)."""
    return GnssParams(
        rate=float(v["gnss_rate"]),
        antenna=(float(v["gnss_antenna_x"]), float(v["gnss_antenna_y"]), float(v["gnss_antenna_z"])),
        datum=(float(v["datum_latitude"]), float(v["datum_longitude"]), float(v["datum_altitude"])),
        position_noise=sensor.position_noise, float_start=sensor.float_start, float_duration=sensor.float_duration,
        float_position_noise=sensor.float_position_noise, dropout_start=float(v["gnss_dropout_start"]),
        dropout_duration=float(v["gnss_dropout_duration"]), heading_noise=sensor.heading_noise,
        heading_bias_walk=sensor.heading_bias_walk, bias_time_constant=sensor.bias_time_constant,
        yaw_rate_noise=sensor.yaw_rate_noise, speed_noise=sensor.speed_noise, seed=sensor.seed,
    )


class DynamicsLogic:
    """The simulated tractor: holds the plant state, the latest commands and the watchdog."""

    def __init__(self, config: DynamicsConfig, initial_pose: Pose2D, start_ns: int = 0,
                 initial_speed: float = 0.0) -> None:
        """``initial_speed`` [m/s]: a flying start (a line acquisition, the scenario's ``start``):
        the tractor rolls at that speed, as driven until then (the drive held at it until the
        controller's first command), its wheels straight."""
        self.config = config
        self.state: State = TractorState(initial_pose.x, initial_pose.y, initial_pose.yaw, v1=initial_speed).as_tuple()
        self.time_ns = start_ns
        self.drive = 0.0
        self.steer = 0.0
        self.last_drive_ns: int | None = None
        self.last_steer_ns: int | None = None
        self.rejected = 0
        self.watchdog_trips = 0
        self._stopped_by_watchdog = False
        if initial_speed != 0.0:  # the driver's last command before the engagement: keep rolling
            self.drive, self.last_drive_ns, self.last_steer_ns = initial_speed, start_ns, start_ns
        self.sensor = LocalisationSensor(config.sensor)
        self.actuators = Actuators(config.actuators, config.physics_dt, initial_speed)
        self._steering_sensor = None if config.steering_sensor.ideal else SteeringAngleSensor(config.steering_sensor)
        self._step_plant = plant_stepper(config.plant, config.physics_dt)
        self._actuated = not config.actuators.ideal  # ideal actuators pass the command through
        self._yaw_rate = yaw_rate_of(config.plant)
        self._joint_rates = joint_rates_of(config.plant.tractor)
        self._dt_ns = config.physics_dt_ns
        self._timeout_ns = seconds_to_ns(config.command_timeout)
        # A driver's steering-angle command (ackermann, twist) as the move it plans when the
        # command arrives: this rate [rad/s] until the angle left [rad] is covered (None: float64).
        self.steer_move: tuple[float, float] | None = None
        # With steer_servo_time_constant > 0 every angle target (ackermann, isobus's ECU, twist)
        # goes through the ECU's angle servo instead (steering_servo.py), which gives the rate
        # command of each step; float64's rate commands reach the plant as they are.
        servo = config.steering_servo
        self.servo = (SteeringServo(servo, config.physics_dt, config.plant.tractor.max_steer_rate)
                      if servo.enabled and config.command_interface != "float64" else None)

    def on_drive(self, value: float, now_ns: int) -> bool:
        """A new /tractor/cmd/drive value [m/s]; non-finite values are counted and ignored."""
        if not math.isfinite(value):
            self.rejected += 1
            return False
        self.drive, self.last_drive_ns = value, now_ns
        return True

    def on_steer(self, value: float, now_ns: int) -> bool:
        """A new /tractor/cmd/steer value [rad/s]; non-finite values are counted and ignored."""
        if not math.isfinite(value):
            self.rejected += 1
            return False
        self.steer, self.last_steer_ns = value, now_ns
        return True

    def on_ackermann(self, command: AckermannCommand, now_ns: int) -> bool:
        """A driver's Ackermann command: speed, and an angle target followed at its angle
        velocity (0: at the steering's rate limit). Non-finite values are counted and ignored."""
        limit = self.config.plant.tractor.max_steer_rate
        velocity = min(abs(command.steering_angle_velocity), limit) or limit
        return self.on_steering_target(command.steering_angle, velocity, now_ns,
                                       rate_cap=abs(command.steering_angle_velocity)) and self.on_drive(command.speed, now_ns)

    def on_twist(self, command: TwistCommand, now_ns: int) -> bool:
        """A steering controller's twist: phi* = atan(omega L / v), 0 at standstill
        (ros2_controllers), followed at the steering's rate limit (a position command)."""
        if not math.isfinite(command.speed):
            self.rejected += 1
            return False
        target = steering_angle_of_twist(command.speed, command.yaw_rate, self.config.driver_wheelbase)
        return self.on_steering_target(target, self.config.plant.tractor.max_steer_rate, now_ns) and self.on_drive(
            command.speed, now_ns)

    def on_steering_target(self, target: float, velocity: float, now_ns: int, in_flight: float = 0.0,
                           rate_cap: float = 0.0) -> bool:
        """A driver's steering-angle target [rad], moved to at ``velocity`` [rad/s] (the
        ISOBUS steering ECU's, an Ackermann or a twist command's) from the angle plus
        ``in_flight`` [rad] (what the actuator will still turn); non-finite: ignored. With the
        angle servo on, the servo follows the target instead, its rate limit lowered to
        ``rate_cap`` [rad/s] if that is > 0 (an Ackermann command's steering_angle_velocity)."""
        if not (math.isfinite(target) and math.isfinite(velocity)):
            self.rejected += 1
            return False
        limit = self.config.plant.tractor.max_steer_angle
        if self.servo is not None:  # the ECU's angle loop follows it
            self.servo.hold(min(max(target, -limit), limit), rate_cap)
            self.last_steer_ns = now_ns
            return True
        # From the measured angle to the target at the velocity, then hold: the move is planned
        # once (the controller closes the loop with its next command), so the actuator's dead
        # time and lag act on it as on a rate command.
        move = min(max(target, -limit), limit) - (self.state[3] + in_flight)
        self.steer_move = (math.copysign(velocity, move), abs(move))
        self.last_steer_ns = now_ns
        return True

    def on_ecu_target(self, target: float, now_ns: int) -> bool:
        """The ISOBUS steering ECU's angle target [rad], moved to at the steering's rate limit.
        The ECU closes a position loop on the wheel angle: it plans the move from where the
        valve's commands already given will take the wheels, so the wheels stop on the target
        (a move planned from the angle alone would overshoot by that much at every new target)."""
        return self.on_steering_target(target, self.config.plant.tractor.max_steer_rate, now_ns,
                                       self.actuators.steer_in_flight() if self._actuated else 0.0)

    def commands_stale(self, now_ns: int) -> bool:
        """True until both commands have arrived, and whenever one is older than the timeout."""
        limit = self._timeout_ns
        return (
            self.last_drive_ns is None
            or self.last_steer_ns is None
            or now_ns - self.last_drive_ns > limit
            or now_ns - self.last_steer_ns > limit
        )

    def effective_command(self, now_ns: int) -> tuple[float, float]:
        """The command the actuators get: the latest one, or a stop when the watchdog trips."""
        if self.commands_stale(now_ns):
            if not self._stopped_by_watchdog and self.last_drive_ns is not None:
                self.watchdog_trips += 1
            self._stopped_by_watchdog = True
            if self.servo is not None:
                self.servo.reset()  # the ECU disengages: the wheels hold, a new target starts afresh
            return 0.0, 0.0
        self._stopped_by_watchdog = False
        if self.servo is not None:
            return self.drive, self.servo.rate(self.state[3])
        if self.steer_move is not None:  # a driver's angle command: the next part of its move
            rate, left = self.steer_move
            step = min(abs(rate) * self.config.physics_dt, left)
            self.steer_move = (rate, left - step)
            return self.drive, math.copysign(step / self.config.physics_dt, rate)
        return self.drive, self.steer

    def step(self) -> int:
        """Advance the plant by one physics step; returns the new time [ns]."""
        command = self.effective_command(self.time_ns)
        if self._actuated:
            command = self.actuators.apply(command)
        self.state = self._step_plant(self.state, command)
        self.time_ns += self._dt_ns
        return self.time_ns

    def odometry(self) -> OdometrySample:
        """The plant's true state now (``/tractor/ground_truth/odom``)."""
        x, y, theta, phi, v1 = self.state[:5]
        return OdometrySample(self.time_ns, x, y, theta, v1, self._yaw_rate(theta, phi, v1))

    def sample_localisation(self) -> OdometrySample:
        """The true state now, handed to the localisation sensor (delivered by :meth:`localisation`)."""
        truth = self.odometry()
        self.sensor.push(truth)
        return truth

    def localisation(self) -> tuple[OdometrySample, ...]:
        """What the localisation delivers by now (``/tractor/odom``), stamped with the instants
        the measurements describe."""
        return self.sensor.due(self.time_ns)

    def joints(self) -> JointSample:
        """The joints now: the steering angle as its sensor reads it (noise, resolution), the
        steering rate and the rear-wheel speed."""
        _, _, _, phi, v1, sigma_dot, _, _ = self.state
        angle = phi if self._steering_sensor is None else self._steering_sensor.measure(phi)
        steer_rate, wheel = self._joint_rates(phi, sigma_dot, v1)
        return JointSample(self.time_ns, angle, steer_rate, wheel)
