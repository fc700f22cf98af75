"""The log's commands played open-loop through the simulated tractor, window by window.

Each window starts from the log's state at its start (pose, heading and speed from the
odometry, the steering angle from the joints) and plays the log's steering command and drive
command (or imposes the logged speed) through :class:`~tractor_dynamics.dynamics_logic.DynamicsLogic`,
the dynamics node's own logic, with the profile's realism and the bag's tractor.

What the log cannot give, the hidden states of the actuators and servos (the commands inside a
dead time, a lag's output, the velocity servo's integrators), comes from a warm-up: the
commands of up to :data:`WARM_UP` before the window are played with the pose and the steering
angle held on the log (the angle a planned move or an angle servo works from) and the speed and
the servos free, so the window starts with the command history the tractor had, not with an
actuator at rest (a servo's integrator held against a speed pinned to the log would wind up).

The state a window starts from is a parabola fitted through the log's samples within
:data:`START_FIT` of its start, evaluated there: the sensors' white noise (and a steering
sensor's rounding) would otherwise start every window off by that much, and an angle servo's
dead band or a rate command would keep the offset for the window (a parabola, not a line: a
line's value at the centre is off by the signal's curvature).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from tractor_common.driver_commands import AckermannCommand
from tractor_common.errors import ConfigError
from tractor_common.scenario import Pose2D
from tractor_dynamics.dynamics_logic import REALISM_PARAMETERS, DynamicsConfig, DynamicsLogic
from tractor_sil.analyse.validate.log import ANGLE, Series, ValidationLog

WARM_UP = 2.0  # [s] of commands played into the actuators, plant held on the log, before each window
START_FIT = 0.15  # [s] half-width of the parabola fitted through the log's samples about a window's start


@dataclass(frozen=True)
class Window:
    """One stretch of the log the simulator is restarted on: [start, end] [ns], and the start of
    its warm-up (the engaged segment's start at the most)."""

    start_ns: int
    end_ns: int
    warm_start_ns: int


@dataclass
class Simulated:
    """The simulated tractor on the physics grid of one window [ns; rad, m, rad/s]."""

    t_ns: np.ndarray
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    angle: np.ndarray  # the steering angle as its sensor reads it, without the sensor's noise
    yaw_rate: np.ndarray


def simulator_config(log: ValidationLog, profile: dict[str, dict[str, Any]], where: str) -> tuple[DynamicsConfig, list[str]]:
    """The simulated tractor: the bag's tractor (its dynamics parameters but its world) in the
    profile's world (every realism parameter the profile's, the ideal world's where it says
    nothing), obeying the log's kind of steering command; and what to know about playing the
    log's commands open loop through it."""
    realism = {spec.name: spec.default for spec in REALISM_PARAMETERS}
    values = {**log.dynamics, **realism, **profile.get("dynamics_node", {})}
    values["command_interface"] = "ackermann" if log.steering_kind == ANGLE else "float64"
    values["driver_sensors"] = False
    # The drive clips its speed command to max_speed; a log faster than that is of a tractor
    # with another limit (an imported log's tractor is config/tractor.yaml's, 3 m/s): clipped,
    # the imposed speed would be pulled down within every physics step and the simulated
    # tractor fall behind along the track (0.7 % at 3.1 m/s).
    top = float(np.max(np.abs(log.odom.values["speed"]))) if log.odom.values["speed"].size else 0.0
    raised = top > float(values["max_speed"])
    if raised:
        limit = float(values["max_speed"])
        values["max_speed"] = math.ceil(top * 1.05 * 10.0) / 10.0
    try:
        config = DynamicsConfig.from_parameters(values)
    except (ConfigError, ValueError, TypeError) as exc:
        raise ConfigError(f"{where}: the simulated tractor cannot be built with this profile: {exc}") from exc
    notes = []
    if raised:
        notes.append(f"{where}: the log drives at up to {top:.2f} m/s, faster than the simulated tractor's "
                     f"max_speed {limit:g} m/s: raised to {values['max_speed']:g} m/s (the drive would clip the "
                     "speed and the tractor fall behind the log)")
    delayed = float(values["steer_dead_time"]) > 0.0 or float(values["steer_lag"]) > 0.0
    if log.steering_kind == ANGLE and delayed and not float(values.get("steer_servo_time_constant", 0.0)) > 0.0:
        notes.append(f"{where}: angle targets without an angle servo (steer_servo_time_constant 0) but with the rate "
                     "actuator's steer_dead_time/steer_lag: each target is a move planned from the angle now, which "
                     "the dead time has not moved yet, so played open loop the simulated steering overshoots and "
                     "may oscillate (a controller in the loop corrects it); give the profile the servo "
                     "(docs/plant.md) for a tractor whose ECU follows angle targets")
    return config, notes


def simulate_window(config: DynamicsConfig, log: ValidationLog, window: Window) -> Simulated:
    """The log's commands of ``window`` through the simulated tractor, from the log's state at
    its start (after the warm-up, during which the pose and the steering angle are held on the log)."""
    dt = config.physics_dt_ns
    warm_steps = max(0, (window.start_ns - window.warm_start_ns) // dt)
    steps = warm_steps + max(1, -(-(window.end_ns - window.start_ns) // dt))
    grid = window.start_ns + (np.arange(steps + 1, dtype=np.int64) - warm_steps) * dt
    origin = log.origin_ns
    held = {name: log.odom.at(name, grid, origin) for name in ("x", "y", "yaw", "speed")}
    held["angle"] = log.joints.at("angle", grid, origin)
    start = {name: local_fit(log.odom, name, window.start_ns) for name in ("x", "y", "yaw", "speed")}
    start["angle"] = local_fit(log.joints, "angle", window.start_ns)
    imposed = log.drive is None
    logic = DynamicsLogic(config, Pose2D(held["x"][0], held["y"][0], held["yaw"][0]), start_ns=int(grid[0]))
    deliver = _command_player(logic, log)
    out = np.empty((steps + 1 - warm_steps, 5))
    for k, now in enumerate(grid):
        if k < warm_steps:  # the warm-up: pose and steering angle held on the log, the speed from it at first
            v1 = held["speed"][k] if k == 0 or imposed else logic.state[4]
            logic.state = (held["x"][k], held["y"][k], held["yaw"][k], held["angle"][k], v1, *logic.state[5:])
        elif k == warm_steps:  # the window's start: the log's state, the servos' as the warm-up left them
            logic.state = (start["x"], start["y"], start["yaw"], start["angle"], start["speed"], *logic.state[5:])
        elif imposed:
            logic.state = (*logic.state[:4], held["speed"][k], *logic.state[5:])
        if k >= warm_steps:
            truth = logic.odometry()
            out[k - warm_steps] = (truth.x, truth.y, truth.yaw, logic.state[3], truth.yaw_rate)
        if k == steps:
            break
        deliver(int(now), held["speed"][k] if imposed else None)
        logic.step()
    t = grid[warm_steps:]
    return Simulated(t, out[:, 0], out[:, 1], out[:, 2], out[:, 3], out[:, 4])


def _command_player(logic: DynamicsLogic, log: ValidationLog) -> Callable[[int, float | None], None]:
    """What hands the log's commands to the simulated tractor: every command sent by ``now``
    (the latest one before the first call: the one in force), as the runner delivers them
    before the physics step; with ``imposed`` speed the drive command is that speed."""
    steering, drive, angle = log.steering, log.drive, log.steering_kind == ANGLE
    state: dict[str, int | None] = {"steer": None, "drive": None}  # the last command delivered of each

    def send_steering(i: int, now: int) -> None:
        v = steering.values
        if angle:
            speed = float(v["speed"][i]) if drive is not None else logic.drive
            logic.on_ackermann(AckermannCommand(now, speed, float(v["target"][i]), float(v["velocity"][i])), now)
        else:
            logic.on_steer(float(v["rate"][i]), now)

    def deliver(now: int, imposed: float | None) -> None:
        if imposed is not None:
            logic.on_drive(float(imposed), now)
        if drive is not None and not angle:
            last = int(np.searchsorted(drive.t_ns, now, side="right")) - 1
            first = last if state["drive"] is None else state["drive"] + 1
            for i in range(max(first, 0), last + 1):
                logic.on_drive(float(drive.values["speed"][i]), now)
            state["drive"] = last
        last = int(np.searchsorted(steering.t_ns, now, side="right")) - 1
        first = last if state["steer"] is None else state["steer"] + 1
        for i in range(max(first, 0), last + 1):
            send_steering(i, now)
        state["steer"] = last

    return deliver


def local_fit(series: Series, name: str, at_ns: int, half_width: float = START_FIT) -> float:
    """``name`` at ``at_ns`` from a least-squares parabola through the samples within
    ``half_width`` [s] of it (interpolated where fewer than five are)."""
    t = (series.t_ns - at_ns) / 1e9
    near = np.abs(t) <= half_width
    if np.count_nonzero(near) < 5:
        return float(np.interp(0.0, t, series.values[name]))
    return float(np.polyfit(t[near], series.values[name][near], 2)[-1])


def wrap(angle: np.ndarray) -> np.ndarray:
    """Angles to [-pi, pi)."""
    return (np.asarray(angle) + math.pi) % (2.0 * math.pi) - math.pi
