"""The world between the plant and the controller: what a real tractor adds to the paper's
perfect one (docs/plant.md).

* :class:`LocalisationSensor` -- an RTK-GNSS/INS as the controller sees it: white noise and a
  slowly wandering bias on position and heading, noise on speed and yaw rate, an RTK-float
  episode (decimetre noise for some seconds), a latency (each message carries the stamp of the
  instant it describes and is delivered later), and the covariance a real driver reports.
* :class:`SteeringAngleSensor` -- the steering angle as ``/tractor/joint_states`` reports it:
  white noise and the sensor's resolution.
* :class:`Actuators` -- steering dead time, first-order lag and backlash; drive-speed dead
  time and lag.
  The rate and angle limits stay in the plant (model.py), which never exceeds them.
* Terrain (side slope, tyre cornering stiffness) and model mismatch (the plant's true mass,
  inertia, wheelbase, steering offset) are parameters of the plant itself
  (:class:`tractor_dynamics.model.PlantParams`).

Everything is seeded: the same parameters and seed give the same numbers. With every value at
its default (the ``ideal`` profile) each piece is the identity, bit for bit.
"""

from __future__ import annotations

import math
import random
from collections import deque
from dataclasses import dataclass

from tractor_common.samples import OdometrySample


@dataclass(frozen=True)
class SensorParams:
    """The localisation source (all standard deviations are 1 sigma).

    Attributes:
        position_noise: White noise on x and y [m].
        heading_noise: White noise on yaw [rad].
        position_bias_walk: Random walk of the position bias [m / sqrt(s)].
        heading_bias_walk: Random walk of the heading bias [rad / sqrt(s)].
        bias_time_constant: The biases return to zero with this time constant [s] (Gauss-Markov).
        speed_noise: White noise on the speed v1 [m/s].
        yaw_rate_noise: White noise on the yaw rate [rad/s].
        latency: Delay from the instant a message describes to its delivery [s].
        float_start: Start of an RTK-float episode [s of simulated time]; negative: none.
        float_duration: Its length [s].
        float_position_noise: White position noise during it [m].
        seed: Seed of every random draw of the sensor.
    """

    position_noise: float = 0.0
    heading_noise: float = 0.0
    position_bias_walk: float = 0.0
    heading_bias_walk: float = 0.0
    bias_time_constant: float = 60.0
    speed_noise: float = 0.0
    yaw_rate_noise: float = 0.0
    latency: float = 0.0
    float_start: float = -1.0
    float_duration: float = 0.0
    float_position_noise: float = 0.0
    seed: int = 0

    @property
    def ideal(self) -> bool:
        return self == SensorParams(seed=self.seed)

    def in_float(self, t: float) -> bool:
        return self.float_start >= 0.0 and self.float_start <= t < self.float_start + self.float_duration


class LocalisationSensor:
    """Turns the plant's true odometry into what the localisation publishes, and delays it."""

    def __init__(self, params: SensorParams) -> None:
        self.params = params
        self._ideal = params.ideal  # once: measure() runs at every output
        self._rng = random.Random(params.seed)
        self._bias = [0.0, 0.0, 0.0]  # x, y [m], yaw [rad]
        self._last_t: float | None = None
        self._queue: deque[tuple[int, OdometrySample]] = deque()
        self._latency_ns = round(params.latency * 1e9)

    def measure(self, truth: OdometrySample) -> OdometrySample:
        """The measurement of ``truth`` (same stamp), with noise, bias and covariance."""
        if self._ideal:
            return truth
        p = self.params
        t = truth.stamp_ns / 1e9
        dt = 0.0 if self._last_t is None else max(0.0, t - self._last_t)
        self._last_t = t
        gauss = self._rng.gauss
        decay = math.exp(-dt / p.bias_time_constant) if p.bias_time_constant > 0.0 else 1.0
        walks = (p.position_bias_walk, p.position_bias_walk, p.heading_bias_walk)
        self._bias = [b * decay + gauss(0.0, w * math.sqrt(dt)) if w > 0.0 else b * decay
                      for b, w in zip(self._bias, walks)]
        sigma = p.float_position_noise if p.in_float(t) else p.position_noise
        noise = [gauss(0.0, s) if s > 0.0 else 0.0 for s in (sigma, sigma, p.heading_noise, p.speed_noise, p.yaw_rate_noise)]
        # The covariance a driver would report: the white noise plus the bias' steady spread.
        bias_var = p.position_bias_walk**2 * p.bias_time_constant / 2.0
        heading_bias_var = p.heading_bias_walk**2 * p.bias_time_constant / 2.0
        return OdometrySample(
            truth.stamp_ns,
            truth.x + self._bias[0] + noise[0],
            truth.y + self._bias[1] + noise[1],
            truth.yaw + self._bias[2] + noise[2],
            truth.speed + noise[3],
            truth.yaw_rate + noise[4],
            sigma**2 + bias_var,  # position variance
            p.heading_noise**2 + heading_bias_var,  # yaw variance
        )

    def push(self, truth: OdometrySample) -> None:
        """Measure ``truth`` now; it is delivered ``latency`` after its stamp."""
        self._queue.append((truth.stamp_ns + self._latency_ns, self.measure(truth)))

    def due(self, now_ns: int) -> tuple[OdometrySample, ...]:
        """The measurements delivered by ``now_ns``, oldest first."""
        queue = self._queue
        if not queue or queue[0][0] > now_ns:
            return ()  # most physics steps
        if len(queue) == 1:  # the others: one measurement
            return (queue.popleft()[1],)
        out = []
        while queue and queue[0][0] <= now_ns:
            out.append(queue.popleft()[1])
        return tuple(out)


@dataclass(frozen=True)
class ActuatorParams:
    """Steering and drive actuators between the commands and the plant.

    Attributes:
        steer_dead_time: Time before a steering-rate command starts to act [s].
        steer_lag: First-order time constant of the steering-rate response [s].
        steer_backlash: Play in the steering linkage [rad] (total): after a reversal the
            actuator moves this far before the wheels follow.
        drive_lag: First-order time constant of the drive-speed command [s].
        drive_dead_time: Time before a drive-speed command starts to act [s].
    """

    steer_dead_time: float = 0.0
    steer_lag: float = 0.0
    steer_backlash: float = 0.0
    drive_lag: float = 0.0
    drive_dead_time: float = 0.0

    @property
    def ideal(self) -> bool:
        return self == ActuatorParams()


class Actuators:
    """Applied each physics step: the (v1, v2) command in, what reaches the plant out."""

    def __init__(self, params: ActuatorParams, dt: float, initial_speed: float = 0.0) -> None:
        """``initial_speed`` [m/s]: the drive command held until now (a flying start)."""
        self.params = params
        self._ideal = params.ideal  # once: apply() runs at every physics step
        self.dt = dt
        steps = max(0, round(params.steer_dead_time / dt))
        self._pipeline: deque[float] = deque([0.0] * steps)
        self._drive_pipeline: deque[float] = deque([initial_speed] * max(0, round(params.drive_dead_time / dt)))
        self._steer_rate = 0.0  # after the lag [rad/s]
        self._drive = initial_speed  # after the lag [m/s]
        self._gap = 0.0  # position within the backlash, [-b/2, b/2] [rad]

    def steer_in_flight(self) -> float:
        """How far the steering will still turn on the rate commands already given [rad]: those
        inside the dead time, and what the lag has yet to let through (rate x time constant);
        the backlash's play aside."""
        if self._ideal:
            return 0.0
        return sum(self._pipeline) * self.dt + self._steer_rate * self.params.steer_lag

    def apply(self, command: tuple[float, float]) -> tuple[float, float]:
        p = self.params
        if self._ideal:
            return command
        drive, steer = command
        if self._pipeline:  # dead time: the command of `steps` steps ago
            self._pipeline.append(steer)
            steer = self._pipeline.popleft()
        if p.steer_lag > 0.0:
            self._steer_rate += (steer - self._steer_rate) * (1.0 - math.exp(-self.dt / p.steer_lag))
            steer = self._steer_rate
        if self._drive_pipeline:  # the drive's dead time, the same way
            self._drive_pipeline.append(drive)
            drive = self._drive_pipeline.popleft()
        if p.drive_lag > 0.0:
            self._drive += (drive - self._drive) * (1.0 - math.exp(-self.dt / p.drive_lag))
            drive = self._drive
        if p.steer_backlash > 0.0:
            half = 0.5 * p.steer_backlash
            moved = steer * self.dt
            gap = min(max(self._gap + moved, -half), half)
            steer = (moved - (gap - self._gap)) / self.dt  # what is left after the play is taken up
            self._gap = gap
        return drive, steer


@dataclass(frozen=True)
class SteeringSensorParams:
    """The steering-angle sensor of ``/tractor/joint_states``.

    Attributes:
        noise: White noise on the angle (1 sigma) [rad].
        resolution: The smallest step it reports [rad]; 0: continuous.
        seed: Seed of its noise.
    """

    noise: float = 0.0
    resolution: float = 0.0
    seed: int = 0

    @property
    def ideal(self) -> bool:
        return self.noise == 0.0 and self.resolution == 0.0


class SteeringAngleSensor:
    """phi_m = q round((phi + n) / q), n ~ N(0, noise^2), q the resolution (none if 0)."""

    def __init__(self, params: SteeringSensorParams) -> None:
        self.params = params
        self._rng = random.Random(f"steering angle {params.seed}")  # its own stream: the localisation's is unchanged

    def measure(self, angle: float) -> float:
        p = self.params
        if p.noise > 0.0:
            angle += self._rng.gauss(0.0, p.noise)
        if p.resolution > 0.0:
            angle = p.resolution * round(angle / p.resolution)
        return angle
