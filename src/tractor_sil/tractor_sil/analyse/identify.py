"""Identification of a tractor from its own bag (docs/identification.md): bag -> aligned signals
-> grey-box fits -> a realism profile.

Only what a real tractor's bag holds is used: the commands (``/tractor/cmd/drive`` [m/s],
``/tractor/cmd/steer`` [rad/s], at the controller's clock from the command log, else at the
times they were recorded: :func:`command_times`), ``/tractor/joint_states``
(the measured steering angle and the rear-wheel speed) and ``/tractor/odom`` (yaw and yaw
rate); never the ground truth. Three models, each fitted with ``scipy.optimize.least_squares``:

* **steering** (output error on the measured angle): the rate command, delayed by the dead time
  ``T_s`` (sub-sample: the command's average over each step, shifted), through the first-order
  lag ``tau_s`` (exact discretisation), the linkage's play ``b`` (the wheels move once the play
  is taken up), the simulator's steering servo (so that the profile, replayed through it, gives
  back the response), the rate limit on the wheels (the plant's cylinder, after the servo),
  integrated from a free initial angle:
  ``phi(t) = phi_0 + int limit(servo(play(lag(u(t - T_s)))))``;
* **drive** (output error on the wheel speed): ``v = servo(lag(u(t - T_d)))``;
* **yaw** (equation error on the yaw rate, eq. 1 with the sideslip at both axles, docs/plant.md):
  ``r L / v = g cos(beta_R) (tan(phi + delta + beta_F) - tan(beta_R))`` with the net slip
  ``n = beta_F - beta_R = -K v^2 tan(phi + delta) + A cos(psi) + B sin(psi)`` shared as
  ``beta_F = f n``, ``beta_R = (f - 1) n`` -- ``g`` the yaw gain, ``K`` the understeer gradient
  (tyre slip, needs several speeds), ``delta`` the steering offset, ``(A, B)`` the constant side
  slip of a slope (fixed in the field's frame; needs headings over a wide arc to be told from the
  offset), ``f`` the front axle's share of the slip (a turn at a steady angle over the slope's
  headings tells it: the front slip acts inside the tangent). Its regressor is the *measured*
  angle, whose noise would bias least squares (errors in variables): the fit solves the
  corrected score instead, with the noise's variance measured in the bag.

The 95 % intervals come from the fit's covariance ``s^2 (J^T J)^-1`` (for the yaw fit the
sandwich of its corrected score), widened for the residuals' correlation (an AR(1) effective
sample size); a parameter at its lower bound gets a one-sided interval from the fit's profile.
Every fifth block of 5 s is held out of the fits and the model's NRMSE on it is the fit quality. A parameter the bag does not constrain (its
interval wider than :data:`USEFUL_HALF_WIDTH`, or no excitation at all) is reported with the
reason instead of a number.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from tractor_common.errors import BagError

HOLD_OUT_BLOCK = 5.0  # [s] every fifth block of this length is held out of the fits
HOLD_OUT_EVERY = 5
CLOCKS_APART = 3600.0  # [s] commands and joint stamps further apart than this are on different clocks
GOOD_NRMSE = 0.05  # the steering and drive models' held-out NRMSE on a good bag stays below this
GRID_STEP = 0.01  # [s] the models' step (the simulator's physics step)
RATE_WINDOW = 0.1  # [s] the measured angle's rate is taken over this window (the sensor's steps average out)
RATE_SHORTFALL = 0.9  # the rate limit is fitted where the wheels moved slower than this share of what was asked
MIN_LIMITED_RATE = 0.02  # [rad/s] the slowest steering limit looked for
MIN_SPEED_STEP = 0.2  # [m/s] within a second: the least speed step that shows the drive's lag
MIN_YAW_SPEED = 0.5  # [m/s] below this the yaw rate says little about the steering
SERVO_SPEED_LEAD = 0.04  # [s] the speed servo's own share of improved_speed_lead (ImprovedParams' default)
CONFIDENCE_Z = 1.959964  # two-sided 95 % of the normal distribution
RESOLUTION = 1e-4  # the narrowest interval, as a share of USEFUL_HALF_WIDTH
# Half-widths of a 95 % interval beyond which a parameter counts as not identified [SI units].
USEFUL_HALF_WIDTH = {
    "steer_dead_time": 0.05, "steer_lag": 0.1, "steer_backlash": math.radians(0.5), "steer_offset": math.radians(0.3),
    "steer_rate_limit": 0.2, "drive_dead_time": 0.1, "drive_lag": 0.15, "yaw_gain": 0.1,
    "understeer_gradient": 0.02, "side_slip": math.radians(0.5), "front_slip_share": 1.0,
}
UNITS = {
    "steer_dead_time": "s", "steer_lag": "s", "steer_backlash": "rad", "steer_offset": "rad", "steer_rate_limit": "rad/s",
    "drive_dead_time": "s", "drive_lag": "s", "yaw_gain": "", "understeer_gradient": "s^2/m^2", "side_slip": "rad",
    "side_slip_downhill_azimuth": "rad", "front_slip_share": "",
}


@dataclass(frozen=True)
class Servo:
    """The simulator's PI velocity servo between the actuator and the plant (model.py's
    ServoParams): ``x' = k (u - x) + k_i z, z' = u - x``; None where the plant has none."""

    k: float  # [1/s]
    ki: float  # [1/s^2]


@dataclass
class Signals:
    """What a bag says, as arrays on the bag's clock [s from its first command]."""

    cmd_t: np.ndarray
    drive_cmd: np.ndarray  # [m/s]
    steer_cmd: np.ndarray  # [rad/s]
    joint_t: np.ndarray
    steer_angle: np.ndarray  # measured [rad]
    speed: np.ndarray  # measured rear-wheel speed [m/s]
    odom_t: np.ndarray
    yaw: np.ndarray  # [rad]
    yaw_rate: np.ndarray  # [rad/s]
    wheelbase: float  # [m] the configured one
    max_steer_rate: float  # [rad/s] the plant's configured limit
    steer_servo: Servo | None
    drive_servo: Servo | None
    notes: list[str] = field(default_factory=list)

    @property
    def duration(self) -> float:
        return float(max(self.joint_t[-1], self.cmd_t[-1]) - min(self.joint_t[0], self.cmd_t[0]))


@dataclass(frozen=True)
class Estimate:
    """One identified parameter: its value and 95 % interval, or why it has none."""

    name: str
    value: float | None
    low: float | None = None
    high: float | None = None
    reason: str = ""

    @property
    def identified(self) -> bool:
        return self.value is not None

    def as_json(self) -> dict[str, Any]:
        if self.value is None:
            return {"identified": False, "reason": self.reason, "unit": UNITS.get(self.name, "")}
        out: dict[str, Any] = {"identified": True, "value": self.value, "interval_95": [self.low, self.high],
                               "unit": UNITS.get(self.name, "")}
        if self.reason:
            out["note"] = self.reason
        return out


@dataclass
class FitReport:
    """One model's fit: its estimates, quality and the traces for the figure."""

    name: str
    estimates: list[Estimate]
    nrmse_train: float | None = None
    nrmse_held_out: float | None = None
    samples: int = 0
    t: np.ndarray | None = None
    measured: np.ndarray | None = None
    modelled: np.ndarray | None = None
    held_out: np.ndarray | None = None
    notes: list[str] = field(default_factory=list)

    def as_json(self) -> dict[str, Any]:
        return {"nrmse_train": self.nrmse_train, "nrmse_held_out": self.nrmse_held_out, "samples": self.samples,
                "notes": self.notes}


# --- reading a bag ---------------------------------------------------------------------------


def signals_from_bag(bag: Path) -> Signals:
    """The aligned signals of ``bag``; :class:`BagError` naming the topic if one is missing."""
    from tractor_common.messages import (
        MessageError,
        command_record_from_msg,
        joint_names,
        joint_state_from_msg,
        odometry_from_msg,
        parameters_from_msg,
        status_from_msg,
    )
    from tractor_common.topics import TOPIC_BY_KEY
    from tractor_sil.analyse.metrics import PROGRAMME_STATUS, programme_end
    from tractor_sil.config.parameters import load_parameters
    from tractor_sil.record.bag import read_bag
    from tractor_sil.record.identity import bag_identity, resolve_bag

    bag = resolve_bag(bag)
    names = {key: TOPIC_BY_KEY[key].name
             for key in ("cmd_drive", "cmd_steer", "joint_states", "odom", "parameters", "command_log", "clock", "status")}
    opened = read_bag(bag, names.values())
    logged = names["command_log"] in opened.topic_types  # the commands on the controller's own clock
    for key in ("joint_states", "cmd_steer", "cmd_drive", "odom"):
        if names[key] not in opened.topic_types and not (logged and key.startswith("cmd_")):
            what = {"joint_states": "the measured steering angle and wheel speed",
                    "cmd_steer": "the steering commands", "cmd_drive": "the drive commands",
                    "odom": "the yaw rate and heading"}[key]
            raise BagError(f"{bag}: topic {names[key]} is missing; identify needs it ({what})")
    drive: list[tuple[int, float]] = []
    steer: list[tuple[int, float]] = []
    joints: list[tuple[int, float, float]] = []
    joint_messages: list[Any] = []
    odom: list[tuple[int, float, float]] = []
    records: list[tuple[int, float, float]] = []  # the command log's (controller clock, drive, steer)
    clock: list[tuple[int, int]] = []  # (the recorder's receive time, /clock's time)
    programme: list[tuple[float, float, float]] = []  # an excitation programme's statuses (metrics.programme_end)
    documents: dict[str, dict[str, Any]] = {}
    malformed = 0
    for message in opened.messages:
        topic, msg = message.topic, message.message
        try:
            if topic == names["cmd_drive"]:
                drive.append((message.log_time_ns, float(msg.data)))
            elif topic == names["cmd_steer"]:
                steer.append((message.log_time_ns, float(msg.data)))
            elif topic == names["command_log"]:
                record = command_record_from_msg(msg)
                records.append((record.receive_ns, record.command.drive, record.command.steer))
            elif topic == names["clock"]:
                clock.append((message.log_time_ns, int(msg.clock.sec) * 1_000_000_000 + int(msg.clock.nanosec)))
            elif topic == names["status"]:
                values = status_from_msg(msg, topic).values
                if "programme_ended" in values:  # an excitation programme's status
                    programme.append(tuple(float(values.get(key, math.nan)) for key in PROGRAMME_STATUS))
            elif topic == names["joint_states"]:
                joint_messages.append(msg)  # decoded below, by the controller's joint names
            elif topic == names["odom"]:
                o = odometry_from_msg(msg)
                odom.append((o.stamp_ns, o.yaw, o.yaw_rate))
            elif topic == names["parameters"]:
                document = parameters_from_msg(msg)
                documents.setdefault(document["node"], document)
        except (MessageError, AttributeError, TypeError, ValueError):
            malformed += 1
    names_of_joints = joint_names(documents.get("controller_node", {}).get("parameters", {}))
    for msg in joint_messages:
        try:
            j = joint_state_from_msg(msg, *names_of_joints)
            joints.append((j.stamp_ns, j.steer_angle, j.wheel_speed))
        except (MessageError, AttributeError, TypeError, ValueError):
            malformed += 1
    notes = list(opened.notes)
    end = programme_end(programme)
    at = f"{end['programme_time_s']:.1f} s" if end and end["programme_time_s"] is not None else "some time"
    if end and end["ended"] == "area bound":
        notes.append(f"the excitation programme stopped at its area bound after {at}: its later steps are not in "
                     "this bag (widen `area` in the programme file)")
    elif end and end["ended"] == "playing":
        notes.append(f"the excitation programme was still playing when the bag ends ({at} into it): its later "
                     "steps are not in this bag")
    drive, steer = command_times(drive, steer, records, clock, notes)
    for key, rows in (("joint_states", joints), ("cmd_steer", steer), ("cmd_drive", drive), ("odom", odom)):
        if len(rows) < 10:
            raise BagError(f"{bag}: topic {names[key]} has {len(rows)} messages; identify needs at least 10")
    check_one_clock(bag, steer, joints, names["joint_states"])
    if malformed:
        notes.append(f"{malformed} messages could not be read and were left out")
    identity = bag_identity(documents, opened.custom_data, bag)
    defaults = load_parameters(None)
    dynamics = {**defaults["dynamics_node"], **identity.parameters.get("dynamics_node", {})}
    if "dynamics_node" not in identity.parameters:
        notes.append("the bag carries no dynamics_node parameters: wheel radius, wheelbase and the simulator's servos "
                     "are the default parameter file's")
    controller = {**defaults["controller_node"], **identity.parameters.get("controller_node", {})}
    dynamic = str(dynamics.get("model", "dynamic")) == "dynamic"
    t0 = min(drive[0][0], steer[0][0])

    def seconds(values: Sequence[int]) -> np.ndarray:
        return (np.asarray(values, dtype=np.int64) - t0) / 1e9

    j = np.asarray(joints, dtype=float)
    o = np.asarray(odom, dtype=float)
    order_j, order_o = np.argsort(j[:, 0], kind="stable"), np.argsort(o[:, 0], kind="stable")
    d, s = np.asarray(drive, dtype=float), np.asarray(steer, dtype=float)
    return Signals(
        cmd_t=seconds([int(t) for t, _ in steer]), drive_cmd=_align_commands(d, s), steer_cmd=s[:, 1],
        joint_t=seconds([joints[i][0] for i in order_j]), steer_angle=j[order_j, 1],
        speed=j[order_j, 2] * float(dynamics["wheel_radius"]),
        odom_t=seconds([odom[i][0] for i in order_o]), yaw=np.unwrap(o[order_o, 1]), yaw_rate=o[order_o, 2],
        wheelbase=float(controller.get("wheelbase", dynamics["wheelbase"])),
        max_steer_rate=float(dynamics["max_steer_rate"]),
        steer_servo=Servo(float(dynamics["servo_k_sigma"]), float(dynamics["servo_ki_sigma"])) if dynamic else None,
        drive_servo=Servo(float(dynamics["servo_k_v"]), float(dynamics["servo_ki_v"])) if dynamic else None,
        notes=notes,
    )


def command_times(drive: list[tuple[int, float]], steer: list[tuple[int, float]], records: list[tuple[int, float, float]],
                  clock: list[tuple[int, int]], notes: list[str]) -> tuple[list[tuple[int, float]], list[tuple[int, float]]]:
    """The commands, each at its time on the clock of the joints' and the odometry's stamps.

    ``std_msgs/Float64`` commands carry no stamp, so a bag gives only the times a recorder got
    them. The runner records them at the simulated instant they were sent; ``ros2 bag record``
    at its wall clock, while a graph on ``/clock`` stamps its joints and odometry in simulated
    time. The command log (each command with the controller's clock when it computed it) gives
    them on the stamps' clock either way, so it is used where the bag has it; otherwise the
    recorder's times are mapped onto ``/clock`` through the bag's clock messages (when the
    recorder got each), or taken as they are (a tractor's own clock)."""
    if len(records) >= 10:
        records = sorted(records, key=lambda r: r[0])
        return [(t, d) for t, d, _ in records], [(t, s) for t, _, s in records]
    if len(clock) >= 2:
        received, simulated = (np.asarray(c, dtype=float) for c in zip(*sorted(clock)))
        if float(np.ptp(simulated)) > 0.0:

            def on_clock(rows: list[tuple[int, float]]) -> list[tuple[int, float]]:
                times = np.interp([t for t, _ in rows], received, simulated)
                return [(int(t), value) for t, (_, value) in zip(times, rows)]

            notes.append("the commands' times are the recorder's, mapped onto /clock (the bag has no command log): "
                         "their jitter is in the dead time's and the lag's intervals")
            return on_clock(drive), on_clock(steer)
    return drive, steer


def check_one_clock(bag: Path, steer: list[tuple[int, float]], joints: list[tuple[int, float, float]], topic: str) -> None:
    """:class:`BagError` if the commands' times and the joints' stamps cannot be on one clock
    (no overlap within an hour: e.g. a wall-clock recording of a graph on simulated time)."""
    commands = (min(t for t, _ in steer), max(t for t, _ in steer))
    stamps = (min(j[0] for j in joints), max(j[0] for j in joints))
    apart = CLOCKS_APART * 1e9
    if commands[0] > stamps[1] + apart or stamps[0] > commands[1] + apart:
        raise BagError(f"{bag}: the commands' times ({commands[0] / 1e9:.3f}-{commands[1] / 1e9:.3f} s) and the stamps "
                       f"of {topic} ({stamps[0] / 1e9:.3f}-{stamps[1] / 1e9:.3f} s) are on different clocks: record "
                       "/tractor/controller/command_log (or /clock) with them")


def _align_commands(drive: np.ndarray, steer: np.ndarray) -> np.ndarray:
    """The drive command in force at each steering command's time (they are published in pairs)."""
    index = np.searchsorted(drive[:, 0], steer[:, 0], side="right") - 1
    return np.where(index >= 0, drive[np.clip(index, 0, None), 1], 0.0)


# --- the models' building blocks --------------------------------------------------------------


class Grid:
    """The models' time grid and the commands on it."""

    def __init__(self, cmd_t: np.ndarray, values: np.ndarray, t_end: float, h: float = GRID_STEP) -> None:
        self.h = h
        self.t0 = float(cmd_t[0])
        self.n = int(math.ceil((t_end - self.t0) / h)) + 1
        self.t = self.t0 + h * np.arange(self.n)
        # The command's integral at each command time: U(t) is piecewise linear (ZOH command).
        self._cmd_t = np.append(cmd_t, cmd_t[-1] + 1e3)
        self._values = values
        self._integral = np.concatenate([[0.0], np.cumsum(values * np.diff(self._cmd_t))])

    def integral(self, t: np.ndarray) -> np.ndarray:
        return np.interp(t, self._cmd_t, self._integral, left=0.0)

    def delayed(self, delay: float) -> np.ndarray:
        """The command's average over each step ``[t_k - delay, t_k - delay + h]``: a dead time
        of any length, smooth in ``delay`` (whole steps give the FIFO's values exactly)."""
        start = self.t - delay
        return (self.integral(start + self.h) - self.integral(start)) / self.h


def first_order_lag(u: np.ndarray, tau: float, h: float) -> np.ndarray:
    """y_k = y_{k-1} + (u_k - y_{k-1}) (1 - exp(-h / tau)) (the actuator's exact step)."""
    from scipy.signal import lfilter

    if tau <= 0.0:
        return u
    alpha = 1.0 - math.exp(-h / tau)
    return lfilter([alpha], [1.0, alpha - 1.0], u)


def play(rate: np.ndarray, backlash: float, h: float, gap: float = 0.0) -> np.ndarray:
    """The wheels' rate behind a linkage with ``backlash`` of play (realism.Actuators)."""
    if backlash <= 0.0:
        return rate
    half = 0.5 * backlash
    out = np.empty_like(rate)
    moved_all = (rate * h).tolist()
    for k, moved in enumerate(moved_all):
        new = gap + moved
        new = half if new > half else (-half if new < -half else new)
        out[k] = moved - (new - gap)
        gap = new
    return out / h


@functools.lru_cache(maxsize=16)
def _servo_filter(servo: Servo, h: float, integrate: bool) -> tuple[np.ndarray, np.ndarray]:
    """The servo's exact zero-order-hold discretisation as a transfer function from the held
    input to its output x (or, with ``integrate``, to the integral of x)."""
    from scipy.signal import cont2discrete, ss2tf

    a = np.array([[-servo.k, servo.ki, 0.0], [-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    b = np.array([[servo.k], [1.0], [0.0]])
    c = np.array([[0.0, 0.0, 1.0]]) if integrate else np.array([[1.0, 0.0, 0.0]])
    ad, bd, cd, dd, _ = cont2discrete((a, b, c, np.zeros((1, 1))), h, method="zoh")
    num, den = ss2tf(ad, bd, cd, dd)
    return num[0], den


def servo_response(u: np.ndarray, servo: Servo | None, h: float, integrate: bool = False) -> np.ndarray:
    """x_k of the PI servo ``x' = k (u - x) + k_i z, z' = u - x`` at the grid's instants, from
    rest, under ``u_k`` held over each step (exact); with ``integrate`` the integral of x.
    Without a servo, x is ``u`` itself."""
    from scipy.signal import lfilter

    if servo is None:
        return np.concatenate([[0.0], np.cumsum(u[:-1]) * h]) if integrate else u
    num, den = _servo_filter(servo, h, integrate)
    return lfilter(num, den, u)  # strictly proper: the output at k is the state entering step k


def hold_out_mask(t: np.ndarray) -> np.ndarray:
    """True where a sample is held out of the fits (every fifth block of HOLD_OUT_BLOCK s)."""
    return (np.floor(t / HOLD_OUT_BLOCK).astype(int) % HOLD_OUT_EVERY) == HOLD_OUT_EVERY - 1


def nrmse(measured: np.ndarray, modelled: np.ndarray, where: np.ndarray) -> float | None:
    """RMS of the error on the samples ``where`` over the measured signal's standard deviation
    on all of them (0: perfect; 1: no better than its mean)."""
    spread = float(np.std(measured))
    if not where.any() or spread <= 0.0:
        return None
    return float(np.sqrt(np.mean((measured[where] - modelled[where]) ** 2)) / spread)


@dataclass(frozen=True)
class _Fit:
    x: np.ndarray
    sigma: np.ndarray  # 1-sigma, widened for correlated residuals; inf where unconstrained
    covariance: np.ndarray | None = None  # of x, where the fit gives it whole
    upper: np.ndarray | None = None  # one-sided 95 % upper ends of parameters at their lower bound (else nan)

    def upper_of(self, i: int) -> float | None:
        return None if self.upper is None or not math.isfinite(self.upper[i]) else float(self.upper[i])


def correlation_inflation(residuals: np.ndarray) -> float:
    """``(1 + rho) / (1 - rho)`` for the residuals' lag-1 correlation ``rho`` (0 to 0.99): the
    variance of a mean of AR(1) samples over that of white ones. Residuals of a step response
    are correlated, and then their information is that of fewer samples."""
    r = residuals
    rho = float(np.clip(np.corrcoef(r[:-1], r[1:])[0, 1], 0.0, 0.99)) if r.size > 3 and np.std(r) > 0 else 0.0
    return (1.0 + rho) / (1.0 - rho)


def _least_squares(residuals: Callable[[np.ndarray], np.ndarray], x0: Sequence[float],
                   bounds: tuple[Sequence[float], Sequence[float]], x_scale: Sequence[float],
                   diff_step: Sequence[float] | None = None) -> _Fit:
    """scipy's trust-region least squares, and the covariance of its solution. ``diff_step`` is
    each forward difference's step relative to the parameter, but never below that share of its
    ``x_scale``: scipy's own relative step is ``diff_step |x|``, which for a parameter at its bound
    0 (no play) is a step of ~1e-18, rounding noise, and a Jacobian that breaks the covariance."""
    from scipy.optimize import least_squares

    scale = np.asarray(x_scale, float)
    jac: Any = "2-point"
    if diff_step is not None:
        low, high = (np.broadcast_to(np.asarray(b, float), scale.shape) for b in bounds)
        relative = np.asarray(diff_step, float)

        def jac(x: np.ndarray) -> np.ndarray:  # scipy's forward differences, with the step's floor
            f0 = residuals(x)
            columns = []
            for j in range(x.size):
                step = relative[j] * max(abs(float(x[j])), scale[j])
                if x[j] + step > high[j]:
                    step = -step  # backwards at the upper bound, as scipy does
                shifted = x.copy()
                shifted[j] = x[j] + step
                columns.append((residuals(shifted) - f0) / (shifted[j] - x[j]))
            return np.stack(columns, axis=1)

    start = np.clip(np.asarray(x0, float), *bounds)  # a first guess from the data (the angle's first reading) may lie beyond
    result = least_squares(residuals, start, jac=jac, bounds=bounds, x_scale=scale, method="trf")
    r = result.fun
    n, p = r.size, result.x.size
    s2 = float(r @ r) / max(1, n - p)
    inflation = correlation_inflation(r)
    jac = np.asarray(result.jac, dtype=float)
    norms = np.linalg.norm(jac, axis=0)
    # A parameter the residuals do not depend on (no reversal for the play, say) is unconstrained.
    free = norms > 1e-9 * max(float(norms.max()), 1e-300)

    def sigmas(used: np.ndarray) -> np.ndarray:
        sigma = np.full(p, np.inf)
        if used.any():
            jtj = jac[:, used].T @ jac[:, used]
            if np.linalg.cond(jtj) < 1e14:
                sigma[used] = np.sqrt(np.clip(np.diag(np.linalg.inv(jtj)), 0.0, None) * s2 * inflation)
        return sigma

    sigma = sigmas(free)
    # A parameter at its lower bound gets a one-sided interval from the fit's profile: where the
    # model is flat there (a lag far below the grid's step behaves as none) the slope gives no
    # sigma, or a meaningless one, but the data still bound the parameter from above.
    low, high = (np.broadcast_to(np.asarray(b, float), scale.shape) for b in bounds)
    upper = np.full(p, np.nan)
    at_bound = (result.x <= low + FLAT_NEAR_BOUND * scale) & ~(result.x - CONFIDENCE_Z * sigma >= low)
    flat = at_bound & ~(sigma <= scale)  # its slope says nothing: sigma beyond its scale
    for j in np.flatnonzero(at_bound):
        others = free & ~flat & (np.arange(p) != j)
        upper[j] = profile_upper_end(residuals, result.x, j, jac[:, others], float(high[j]),
                                     ONE_SIDED_CHI2 * s2 * inflation)
    # The others' sigmas then let a flat parameter range over its one-sided interval (as a
    # normal of that 95 % half-width about the bound) instead of over its slope's seconds:
    # tight where the data hold it at the bound, wide where they only bound it loosely.
    ranged = flat & np.isfinite(upper)
    if ranged.any():
        used = free | ranged
        columns = jac[:, used]
        precision = columns.T @ columns / (s2 * inflation)
        spread = (upper[ranged] - low[ranged]) / CONFIDENCE_Z
        where = np.flatnonzero(ranged[used])
        precision[where, where] += 1.0 / spread**2
        if np.linalg.cond(precision) < 1e14:
            ranged_sigma = np.full(p, np.inf)
            ranged_sigma[used] = np.sqrt(np.clip(np.diag(np.linalg.inv(precision)), 0.0, None))
            sigma = np.where(flat, sigma, ranged_sigma)
    return _Fit(result.x, sigma, upper=upper)


ONE_SIDED_CHI2 = 2.705543  # chi-square (1 degree of freedom) at 0.90: the rise at a one-sided 95 % bound
FLAT_NEAR_BOUND = 0.05  # a parameter within this share of its scale of its lower bound is at the bound


def profile_upper_end(residuals: Callable[[np.ndarray], np.ndarray], x: np.ndarray, j: int, others: np.ndarray,
                      high: float, rise: float, steps: int = 40) -> float:
    """The one-sided upper end of parameter ``j`` (fitted to its lower bound): the least value
    at which the residuals' sum of squares, the other parameters refitted to first order (the
    residuals' part outside the span of their Jacobian ``others``), has risen by ``rise``
    (a profile likelihood bound); inf if it has not by ``high``. Bisection: the rise grows with
    the distance from the bound."""
    basis = np.linalg.qr(others)[0] if others.shape[1] else None

    def risen(value: float) -> float:
        shifted = x.copy()
        shifted[j] = value
        r = residuals(shifted)
        if basis is not None:
            r = r - basis @ (basis.T @ r)
        return float(r @ r)

    floor = risen(float(x[j]))
    if risen(high) - floor < rise:
        return math.inf
    below, above = float(x[j]), high
    for _ in range(steps):
        middle = 0.5 * (below + above)
        below, above = (middle, above) if risen(middle) - floor < rise else (below, middle)
    return above


def _estimate(name: str, value: float, sigma: float, lower: float = -math.inf, reason_if_wide: str = "",
              upper: float | None = None) -> Estimate:
    """The estimate with its 95 % interval ``value +- z sigma`` (not below ``lower``), or with
    ``upper`` (a value at its lower bound, :func:`profile_upper_end`) the one-sided ``[lower, upper]``."""
    unit, factor = DISPLAY.get(UNITS[name], (UNITS[name], 1.0))
    if upper is not None:
        if 0.5 * (upper - value) > USEFUL_HALF_WIDTH[name]:
            return Estimate(name, None, reason=f"the bag bounds it only to below {upper * factor:.3g} {unit} "
                                               f"(95 %){reason_if_wide}".replace("  ", " "))
        return Estimate(name, float(value), float(lower if math.isfinite(lower) else value), float(upper), reason=(
            "at its bound: a one-sided 95 % interval (the fit's profile)"))
    # Never narrower than the optimiser's resolution (a noise-free bag fits to its tolerance only).
    half = max(CONFIDENCE_Z * sigma, RESOLUTION * USEFUL_HALF_WIDTH[name])
    if not math.isfinite(half):
        return Estimate(name, None, reason=f"the bag does not constrain it (its 95 % interval is unbounded){reason_if_wide}")
    if half > USEFUL_HALF_WIDTH[name]:
        width = f"+-{half * factor:.3g} {unit}".strip()
        return Estimate(name, None, reason=f"the bag constrains it only to {width} (95 %){reason_if_wide}")
    return Estimate(name, float(value), float(max(lower, value - half)), float(value + half))


def _not_identified(names: Sequence[str], reason: str) -> list[Estimate]:
    return [Estimate(name, None, reason=reason) for name in names]


# --- steering ------------------------------------------------------------------------------------


def steering_angle_model(grid: Grid, dead_time: float, lag: float, backlash: float, phi0: float,
                         rate_limit: float, servo: Servo | None) -> np.ndarray:
    """The modelled steering angle on ``grid`` [rad] (module docstring)."""
    rate = first_order_lag(grid.delayed(dead_time), lag, grid.h)
    rate = play(rate, backlash, grid.h)
    angle = phi0 + servo_response(rate, servo, grid.h, integrate=True)
    # The limit acts on the wheels' rate, after the servo (the plant's steering cylinder), so
    # a servo's overshoot of a step to the limit is cut too: the excess is taken off the angle.
    wheels = servo_response(rate, servo, grid.h)
    excess = wheels - np.clip(wheels, -rate_limit, rate_limit)
    if excess.any():
        angle = angle - np.concatenate([[0.0], np.cumsum(excess[:-1])]) * grid.h
    return angle


def fit_steering(signals: Signals) -> FitReport:
    names = ("steer_dead_time", "steer_lag", "steer_backlash")
    cmd = signals.steer_cmd
    moving = np.abs(cmd) > 1e-4
    travel = float(np.sum(np.abs(cmd[:-1]) * np.diff(signals.cmd_t)))
    if not moving.any() or travel < math.radians(2.0):
        reason = (f"the steering hardly moved (commanded travel {math.degrees(travel):.2f} deg): drive an "
                  "excitation programme with steering steps (config/excitation/steering.yaml)")
        return FitReport("steering", _not_identified((*names, "steer_rate_limit"), reason))
    grid = Grid(signals.cmd_t, cmd, float(signals.joint_t[-1]))
    index = np.clip(np.round((signals.joint_t - grid.t0) / grid.h).astype(int), 0, grid.n - 1)
    # Scored from the end of the first steering move on: before it, where the play stood is unknown.
    first_move_end = float(signals.cmd_t[np.argmax(moving)]) + 1.0
    while first_move_end < signals.cmd_t[-1] and moving[np.searchsorted(signals.cmd_t, first_move_end)]:
        first_move_end += 0.1
    scored = signals.joint_t >= first_move_end
    held = hold_out_mask(signals.joint_t)
    train = scored & ~held
    measured = signals.steer_angle
    reversals = int(np.sum(np.diff(np.sign(cmd[moving])) != 0))
    limit = signals.max_steer_rate

    def model(x: np.ndarray) -> np.ndarray:
        return steering_angle_model(grid, x[0], x[1], x[2], x[3], limit, signals.steer_servo)[index]

    phi0 = float(measured[0])
    fit = _least_squares(lambda x: (model(x) - measured)[train], (0.05, 0.1, math.radians(0.2), phi0),
                         ((0.0, 0.0, 0.0, -1.0), (1.0, 2.0, 0.2, 1.0)), (0.05, 0.1, 0.005, 0.01),
                         diff_step=(1e-3, 1e-3, 1e-2, 1e-3))
    modelled = model(fit.x)
    estimates = [
        _estimate("steer_dead_time", fit.x[0], fit.sigma[0], 0.0, upper=fit.upper_of(0)),
        _estimate("steer_lag", fit.x[1], fit.sigma[1], 0.0, upper=fit.upper_of(1)),
        _estimate("steer_backlash", fit.x[2], fit.sigma[2], 0.0,
                  "" if reversals >= 2 else f"; the steering reversed {reversals} times", upper=fit.upper_of(2)),
    ]
    # The rate limit shows only where the actuator was asked for more than it gave: then the
    # angle's fastest motion falls short of what the unlimited model asks, and the limit is fitted.
    asking = np.abs(play(first_order_lag(grid.delayed(fit.x[0]), fit.x[1], grid.h), fit.x[2], grid.h))
    asked = float(asking[grid.t >= first_move_end].max()) if (grid.t >= first_move_end).any() else 0.0
    window = max(1, round(RATE_WINDOW / float(np.median(np.diff(signals.joint_t)))))

    def fastest_rate(angle: np.ndarray) -> float:
        """The angle's fastest motion over RATE_WINDOW on the scored samples [rad/s]."""
        moved = np.abs(angle[window:] - angle[:-window]) / (signals.joint_t[window:] - signals.joint_t[:-window])
        return float(moved[scored[window:]].max()) if scored[window:].any() else 0.0

    fastest = fastest_rate(measured)
    # Compared with the unlimited model's fastest motion over the same window and samples: the
    # servo and the window round off a short pulse's peak, which is no limit (a fast actuator's
    # peaks fall short of what was asked by more than the noise, limit or not).
    rate_limit = None
    if MIN_LIMITED_RATE < fastest < RATE_SHORTFALL * min(fastest_rate(modelled), limit, asked):
        limited = _least_squares(
            lambda x: (steering_angle_model(grid, x[0], x[1], x[2], x[3], x[4], signals.steer_servo)[index] - measured)[train],
            (*fit.x, fastest), ((0.0, 0.0, 0.0, -1.0, MIN_LIMITED_RATE), (1.0, 2.0, 0.2, 1.0, min(asked, limit))),
            (0.05, 0.1, 0.005, 0.01, 0.05), diff_step=(1e-3, 1e-3, 1e-2, 1e-3, 1e-3))
        rate_limit = _estimate("steer_rate_limit", limited.x[4], limited.sigma[4], 0.0)
        if rate_limit.identified:  # the limit acts: the other values are those of the limited model
            fit = limited
            modelled = steering_angle_model(grid, *fit.x, signals.steer_servo)[index]
            estimates = [_estimate(name, fit.x[i], fit.sigma[i], 0.0, upper=fit.upper_of(i)) for i, name in enumerate(names)]
    estimates.append(rate_limit if rate_limit is not None and rate_limit.identified else Estimate(
        "steer_rate_limit", None, reason=(
            f"never reached: the actuator was asked for at most {asked:.3g} rad/s and the wheels followed "
            f"(up to {fastest:.3g} rad/s over {RATE_WINDOW:g} s; the configured limit is {limit:g} rad/s, which a "
            "programme keeps), so the limit is at least that")))
    report = FitReport("steering", estimates, samples=int(train.sum()), t=signals.joint_t, measured=measured,
                       modelled=modelled, held_out=held & scored)
    report.nrmse_train = nrmse(measured, modelled, train)
    report.nrmse_held_out = nrmse(measured, modelled, held & scored)
    return report


# --- drive ---------------------------------------------------------------------------------------


def speed_model(grid: Grid, dead_time: float, lag: float, servo: Servo | None) -> np.ndarray:
    """The modelled rear-wheel speed on ``grid`` [m/s] (module docstring)."""
    return servo_response(first_order_lag(grid.delayed(dead_time), lag, grid.h), servo, grid.h)


def fit_drive(signals: Signals) -> FitReport:
    names = ("drive_dead_time", "drive_lag")
    # A speed step (or a steep ramp): the command changing by MIN_SPEED_STEP within a second.
    every = np.arange(signals.cmd_t[0], signals.cmd_t[-1], 0.1)
    command = np.interp(every, signals.cmd_t, signals.drive_cmd)
    change = float(np.abs(command[10:] - command[:-10]).max()) if command.size > 10 else 0.0
    if change < MIN_SPEED_STEP:
        return FitReport("drive", _not_identified(names, (
            f"the drive command never stepped (largest change within 1 s: {change:.3g} m/s, needs {MIN_SPEED_STEP:g}): "
            "drive a programme with speed steps (config/excitation/drive.yaml)")))
    grid = Grid(signals.cmd_t, signals.drive_cmd, float(signals.joint_t[-1]))
    index = np.clip(np.round((signals.joint_t - grid.t0) / grid.h).astype(int), 0, grid.n - 1)
    held = hold_out_mask(signals.joint_t)
    measured = signals.speed

    def model(x: np.ndarray) -> np.ndarray:
        return speed_model(grid, x[0], x[1], signals.drive_servo)[index]

    fit = _least_squares(lambda x: (model(x) - measured)[~held], (0.05, 0.2), ((0.0, 0.0), (1.0, 5.0)),
                         (0.05, 0.1), diff_step=(1e-3, 1e-3))
    modelled = model(fit.x)
    report = FitReport("drive", [_estimate("drive_dead_time", fit.x[0], fit.sigma[0], 0.0, upper=fit.upper_of(0)),
                                 _estimate("drive_lag", fit.x[1], fit.sigma[1], 0.0, upper=fit.upper_of(1))],
                       samples=int((~held).sum()), t=signals.joint_t, measured=measured, modelled=modelled, held_out=held)
    report.nrmse_train = nrmse(measured, modelled, ~held)
    report.nrmse_held_out = nrmse(measured, modelled, held)
    return report


# --- yaw -------------------------------------------------------------------------------------------


MIN_HEADING_SPAN = math.radians(120.0)  # headings needed to tell a slope's side slip from the offset
MIN_SPEED_RATIO = 1.2  # fastest over slowest speed (95th / 5th percentile) to fit the understeer gradient
FRONT_SLIP_SHARE_BOUND = 20.0  # |beta_F / (beta_F - beta_R)|: 1.5 for equal tyres and 3/4 of the load in front
QUIET_AFTER_STEERING = 0.5  # [s] the angle's error is measured where no steering was commanded for this long
MIN_QUIET_SAMPLES = 200  # fewer such samples: measured on all of them
YAW_STEP_SHARE = 1e-4  # the yaw fit's difference steps, as a share of each parameter's scale


def yaw_rate_of(x: np.ndarray, phi: np.ndarray, v: np.ndarray, psi: np.ndarray, wheelbase: float) -> np.ndarray:
    """The yaw rate eq. 1 gives with the sideslip at both axles (docs/plant.md) [rad/s]: the net slip
    n = beta_F - beta_R of the turn's tyre force and the slope's pull, shared as beta_F = f n,
    beta_R = (f - 1) n; ``x`` = (gain, offset, understeer, A, B, f)."""
    gain, offset, understeer, a, b, share = x
    steered = np.tan(phi + offset)
    net = -understeer * v**2 * steered + a * np.cos(psi) + b * np.sin(psi)
    front, rear = share * net, (share - 1.0) * net
    return v * gain * np.cos(rear) * (np.tan(phi + offset + front) - np.tan(rear)) / wheelbase


def angle_error_variance(signals: Signals) -> float:
    """The variance of the measured steering angle's error [rad^2] (the sensor's noise and its
    rounding), from the bag itself: the second differences ``w_{k+1} - 2 w_k + w_{k-1}`` of white
    errors have 6 times their variance, and the angle's own curvature hardly adds to them where the
    steering stood still (no steering command since QUIET_AFTER_STEERING before; all samples if the
    bag has too few such, as in a closed loop that steers all the time)."""
    w, t = signals.steer_angle, signals.joint_t
    if w.size < 3:
        return 0.0
    second = w[2:] - 2.0 * w[1:-1] + w[:-2]
    moves = signals.cmd_t[signals.steer_cmd != 0.0]
    quiet = np.ones(second.size, bool)
    if moves.size:
        last = np.searchsorted(moves, t[2:], side="right") - 1  # the last steering command up to each difference's end
        quiet = (last < 0) | (moves[np.maximum(last, 0)] < t[:-2] - QUIET_AFTER_STEERING)
    chosen = second[quiet] if quiet.sum() >= MIN_QUIET_SAMPLES else second
    return float(np.mean(chosen**2) / 6.0)


def interpolation_variance_share(t_from: np.ndarray, t_to: np.ndarray) -> np.ndarray:
    """The share of a white error's variance left in ``np.interp(t_to, t_from, w)``: (1 - a)^2 + a^2
    for an instant a of the way between two samples (1 on the samples themselves)."""
    if t_from.size < 2:
        return np.ones_like(t_to)
    i = np.clip(np.searchsorted(t_from, t_to, side="right") - 1, 0, t_from.size - 2)
    gap = np.diff(t_from)[i]
    a = np.clip((t_to - t_from[i]) / np.where(gap > 0, gap, 1.0), 0.0, 1.0)
    return (1.0 - a) ** 2 + a**2


def central_jacobian(model: Callable[[np.ndarray], np.ndarray], x: np.ndarray, step: np.ndarray) -> np.ndarray:
    """d model / d x by central differences, one column per parameter."""
    columns = []
    for j, h in enumerate(step):
        e = np.zeros_like(x)
        e[j] = h
        columns.append((model(x + e) - model(x - e)) / (2.0 * h))
    return np.stack(columns, axis=1)


def corrected_score(model: Callable[[np.ndarray, np.ndarray], np.ndarray], x: np.ndarray, w: np.ndarray,
                    y: np.ndarray, variance: np.ndarray, step: np.ndarray, dw: float = 1e-3,
                    iterations: int = 20) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Least squares of ``y`` on ``model(x, w)`` with an error of ``variance`` in the regressor
    ``w`` (errors in variables), corrected to first order in the variance, from the naive
    solution ``x``. The naive estimating equation ``sum_i e_i J_i`` (``e = f(w) - y``,
    ``J = df/dx``) has the expected value ``sum_i c_i``, ``c = var (f_w J_w + f_ww J / 2)``,
    instead of 0 (expand ``f(w + u)`` to second order in ``u``); the corrected score
    ``sum_i (e_i J_i - c_i) = 0`` is solved by Gauss-Newton steps (Carroll et al., Measurement
    Error in Nonlinear Models, ch. 7; for a straight line it is the classical correction of
    ``X^T X`` by ``n var``). Returns the solution, ``J`` there and the per-sample estimating
    functions ``e_i J_i - c_i`` (rows) for the covariance."""
    for _ in range(iterations):
        jac = central_jacobian(lambda p: model(p, w), x, step)
        ahead, behind, here = model(x, w + dw), model(x, w - dw), model(x, w)
        slope, curvature = (ahead - behind) / (2.0 * dw), (ahead - 2.0 * here + behind) / dw**2
        cross = (central_jacobian(lambda p: model(p, w + dw), x, step)
                 - central_jacobian(lambda p: model(p, w - dw), x, step)) / (2.0 * dw)
        scores = jac * (here - y)[:, None] - variance[:, None] * (slope[:, None] * cross + 0.5 * curvature[:, None] * jac)
        shift = -np.linalg.solve(jac.T @ jac, scores.sum(axis=0))
        x = x + shift
        if np.all(np.abs(shift) <= 1e-3 * step):
            break
    return x, jac, scores


def sandwich_covariance(jac: np.ndarray, scores: np.ndarray) -> np.ndarray:
    """The sandwich ``(J^T J)^-1 (sum_i s_i s_i^T) (J^T J)^-1 n / (n - p)`` of an estimator whose
    per-sample estimating functions ``s_i`` are the rows of ``scores``: honest where the
    residuals' variance changes from sample to sample (White 1980, HC1), as the angle error's
    share of the yaw fit's residuals does with speed and angle."""
    n, p = scores.shape
    centred = scores - scores.mean(axis=0)
    bread = np.linalg.inv(jac.T @ jac)
    return bread @ (centred.T @ centred) @ bread * n / max(1, n - p)


def fit_yaw(signals: Signals) -> FitReport:
    names = FIT_PARAMETERS["yaw"]
    phi = np.interp(signals.odom_t, signals.joint_t, signals.steer_angle)
    v = np.interp(signals.odom_t, signals.joint_t, signals.speed)
    psi, r, L = signals.yaw, signals.yaw_rate, signals.wheelbase
    use = v > MIN_YAW_SPEED
    if use.sum() < 50:
        return FitReport("yaw", _not_identified(names, f"the tractor drove faster than {MIN_YAW_SPEED:g} m/s for "
                                                       f"only {int(use.sum())} odometry samples"))
    span = float(np.ptp(psi[use]))
    with_slope = span >= MIN_HEADING_SPAN
    # The understeer term is fitted wherever the speed varied (the offset's curvature alone shows it);
    # it is reported only if turns at several speeds pin it down (its interval).
    driven = v[use]
    with_understeer = float(np.percentile(driven, 95) / max(np.percentile(driven, 5), 1e-3)) >= MIN_SPEED_RATIO
    held = hold_out_mask(signals.odom_t)
    train = use & ~held
    notes = []

    # The share shows where the slope's pull, the same at a steady angle over many headings, acts
    # inside the front tangent; a turn's slip alone hardly tells it (it is then taken as 1).
    with_share = with_slope

    def unpack(x: np.ndarray) -> np.ndarray:
        full = [x[0], x[1], 0.0, 0.0, 0.0, 1.0]
        i = 2
        if with_understeer:
            full[2] = x[i]
            i += 1
        if with_slope:
            full[3], full[4] = x[i], x[i + 1]
            i += 2
        if with_share:
            full[5] = x[i]
        return np.asarray(full)

    x0 = [1.0, 0.0] + ([0.0] if with_understeer else []) + ([0.0, 0.0] if with_slope else []) + ([1.0] if with_share else [])
    lower = ([0.3, -0.2] + ([-0.5] if with_understeer else []) + ([-0.3, -0.3] if with_slope else [])
             + ([-FRONT_SLIP_SHARE_BOUND] if with_share else []))
    upper = ([3.0, 0.2] + ([0.5] if with_understeer else []) + ([0.3, 0.3] if with_slope else [])
             + ([FRONT_SLIP_SHARE_BOUND] if with_share else []))
    # Residual in yaw rate [rad/s]: the odometry's noise is in yaw rate.
    scale = [0.1, 0.005] + ([0.01] if with_understeer else []) + ([0.01, 0.01] if with_slope else []) + ([0.5] if with_share else [])

    def model(x: np.ndarray, angle: np.ndarray) -> np.ndarray:
        return yaw_rate_of(unpack(x), angle, v[train], psi[train], L)

    naive = _least_squares(lambda x: model(x, phi[train]) - r[train], x0, (lower, upper), scale)
    # The measured angle is a regressor here, and its error biases least squares (errors in
    # variables): corrected with the error's variance measured in the bag (docs/identification.md, 3).
    angle_variance = angle_error_variance(signals)
    fit = replace(naive, covariance=np.diag(naive.sigma**2))
    corrected = bool(np.isfinite(naive.sigma).all())  # a parameter the data leave free keeps its infinite sigma
    if corrected:
        variance = angle_variance * interpolation_variance_share(signals.joint_t, signals.odom_t)[train]
        fitted, jac, scores = corrected_score(model, naive.x, phi[train], r[train], variance,
                                              YAW_STEP_SHARE * np.asarray(scale))
        fitted = np.clip(fitted, lower, upper)
        # Its covariance: the sandwich of the corrected estimating functions.
        covariance = sandwich_covariance(jac, scores) * correlation_inflation(model(fitted, phi[train]) - r[train])
        fit = _Fit(fitted, np.sqrt(np.clip(np.diag(covariance), 0.0, None)), covariance)
    if angle_variance > 0.0 and corrected:
        notes.append(f"steering-angle error {math.degrees(math.sqrt(angle_variance)):.3g} deg (1 sigma, from the bag): "
                     f"the yaw fit's offset corrected by {math.degrees(fitted[1] - naive.x[1]):+.2g} deg for it")
    x, sigma = unpack(fit.x), np.zeros(6)
    sigma[:2] = fit.sigma[:2]
    estimates = [_estimate("steer_offset", x[1], sigma[1]), _estimate("yaw_gain", x[0], sigma[0])]
    i = 2
    if with_understeer:
        sigma[2] = fit.sigma[i]
        estimates.append(_estimate("understeer_gradient", x[2], sigma[2]))
        i += 1
    else:
        estimates.append(Estimate("understeer_gradient", None, reason=(
            f"the tractor drove at one speed only (within a factor {MIN_SPEED_RATIO:g}): drive "
            "config/excitation/drive.yaml; the yaw gain holds it at this speed")))
    if with_slope:
        a, b = x[3], x[4]
        s = math.hypot(a, b)
        # The (A, B) covariance, propagated to the magnitude and the azimuth (first order).
        ab = fit.covariance[i:i + 2, i:i + 2]
        s_sigma = math.sqrt(max(float(np.array([a, b]) @ ab @ np.array([a, b])), 0.0)) / s if s > 0 else float(
            np.sqrt(ab.diagonal().max()))
        slip = _estimate("side_slip", s, s_sigma, 0.0)
        estimates.append(slip)
        if slip.identified and s > CONFIDENCE_Z * s_sigma:
            azimuth = math.atan2(a, -b)  # s sin(psi_d - psi) = A cos(psi) + B sin(psi)
            turn = np.array([-b, a]) / (s * s)  # d azimuth / d (A, B)
            az_sigma = math.sqrt(max(float(turn @ ab @ turn), 0.0))
            estimates.append(Estimate("side_slip_downhill_azimuth", azimuth, azimuth - CONFIDENCE_Z * az_sigma,
                                      azimuth + CONFIDENCE_Z * az_sigma))
        else:
            estimates.append(Estimate("side_slip_downhill_azimuth", None, reason="no side slip to give a direction to"))
        i += 2
    else:
        reason = (f"the headings spanned only {math.degrees(span):.0f} deg (needs {math.degrees(MIN_HEADING_SPAN):.0f}, "
                  "e.g. the programme's U-turn)")
        estimates += _not_identified(("side_slip", "side_slip_downhill_azimuth"), reason)
        notes.append(f"{reason}: the offset is taken on level ground and includes any constant side slip")
        if estimates[0].identified:  # say so beside the number too
            estimates[0] = replace(estimates[0], reason="on level ground: includes any side slip of a slope")
    if with_share:
        estimates.append(_estimate("front_slip_share", x[5], fit.sigma[i], reason_if_wide=(
            ": its slip shows only through the front axle's tan(phi + beta_F) in turns, and a slope's pull")))
    else:
        estimates.append(Estimate("front_slip_share", None, reason=(
            "needs a slope's side slip over headings of 120 deg: taken as 1 (all the slip at the front axle)")))
    modelled = yaw_rate_of(x, phi, v, psi, L)
    report = FitReport("yaw", estimates, samples=int(train.sum()), t=signals.odom_t, measured=r, modelled=modelled,
                       held_out=held & use, notes=notes)
    report.nrmse_train = nrmse(r, modelled, train)
    report.nrmse_held_out = nrmse(r, modelled, held & use)
    return report


# --- the whole ----------------------------------------------------------------------------------


@dataclass
class Identification:
    """Everything ``identify`` found in one bag."""

    bag: str
    fits: list[FitReport]
    notes: list[str]
    duration_s: float
    wall_time_s: float = 0.0  # reading the bag and fitting
    cpu_time_s: float = 0.0  # the same in CPU time of this process

    @property
    def estimates(self) -> dict[str, Estimate]:
        return {e.name: e for fit in self.fits for e in fit.estimates}

    def value(self, name: str) -> float | None:
        estimate = self.estimates.get(name)
        return None if estimate is None else estimate.value

    def controller_numbers(self) -> dict[str, float]:
        """The improved controller's two numbers from what was identified (docs/plant.md): the
        steering's delay (dead time plus lag) and the speed look-ahead (drive dead time plus lag
        plus the servo's share)."""
        out = {}
        dead, lag = self.value("steer_dead_time"), self.value("steer_lag")
        if dead is not None and lag is not None:
            out["improved_actuation_delay"] = round(dead + lag, 4)
        drive_dead, drive_lag = self.value("drive_dead_time"), self.value("drive_lag")
        if drive_lag is not None:
            out["improved_speed_lead"] = round((drive_dead or 0.0) + drive_lag + SERVO_SPEED_LEAD, 4)
        return out

    def profile_values(self) -> dict[str, float]:
        """The realism parameters (dynamics_node) this identification gives."""
        out = {}
        for name in ("steer_dead_time", "steer_lag", "steer_backlash", "steer_offset", "drive_dead_time", "drive_lag"):
            value = self.value(name)
            if value is not None:
                limit = 0.2 if name in ("steer_backlash", "steer_offset") else 2.0
                out[name] = round(float(min(max(value, -limit if name == "steer_offset" else 0.0), limit)), 5)
        return out

    def as_json(self) -> dict[str, Any]:
        return {
            "bag": self.bag,
            "duration_s": self.duration_s,
            "wall_time_s": self.wall_time_s,
            "cpu_time_s": self.cpu_time_s,
            "parameters": {name: e.as_json() for name, e in self.estimates.items()},
            "fits": {fit.name: fit.as_json() for fit in self.fits},
            "controller_node": self.controller_numbers(),
            "notes": self.notes,
        }


FIT_PARAMETERS = {
    "steering": ("steer_dead_time", "steer_lag", "steer_backlash", "steer_rate_limit"),
    "drive": ("drive_dead_time", "drive_lag"),
    "yaw": ("steer_offset", "yaw_gain", "understeer_gradient", "side_slip", "side_slip_downhill_azimuth",
            "front_slip_share"),
}


def _guarded(name: str, fit: Callable[[Signals], FitReport], signals: Signals) -> FitReport:
    """One model's fit; a fit the optimiser cannot do (degenerate data) names its parameters
    as not identified instead of ending the whole identification."""
    try:
        return fit(signals)
    except (ValueError, FloatingPointError, np.linalg.LinAlgError) as exc:
        return FitReport(name, _not_identified(FIT_PARAMETERS[name], f"the {name} fit failed on this bag: {exc}"))


def identify_signals(signals: Signals, bag: str = "<signals>") -> Identification:
    started = time.perf_counter()
    fits = [_guarded(name, fit, signals) for name, fit in (("steering", fit_steering), ("drive", fit_drive), ("yaw", fit_yaw))]
    notes = list(signals.notes) + [note for fit in fits for note in fit.notes]
    notes += [f"the {fit.name} model leaves NRMSE {fit.nrmse_held_out:.3f} on the held-out blocks (a good bag: below "
              f"{GOOD_NRMSE:g}): it does not explain this bag well, so its values are doubtful (docs/identification.md, 2)"
              for fit in fits if fit.name in ("steering", "drive") and (fit.nrmse_held_out or 0.0) > GOOD_NRMSE]
    result = Identification(bag, fits, notes, signals.duration)
    result.wall_time_s = time.perf_counter() - started
    return result


def identify_bag(bag: Path, out_dir: Path | None = None, plots: bool = True) -> Identification:
    """Identify the tractor of ``bag``; with ``out_dir`` write identified.yaml, identify.json and
    identify.png there."""
    started, cpu = time.perf_counter(), time.process_time()
    signals = signals_from_bag(bag)
    result = identify_signals(signals, str(bag))
    result.wall_time_s, result.cpu_time_s = time.perf_counter() - started, time.process_time() - cpu
    if out_dir is not None:
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        (out_dir / "identified.yaml").write_text(profile_text(result), encoding="utf-8")
        import json

        (out_dir / "identify.json").write_text(json.dumps(result.as_json(), indent=2) + "\n", encoding="utf-8")
        if plots:
            write_figure(result, out_dir / "identify.png")
    return result


DISPLAY = {"rad": ("deg", math.degrees(1.0)), "rad/s": ("deg/s", math.degrees(1.0))}


def summary_lines(result: Identification) -> list[str]:
    """The table ``tractor-sil identify`` prints: each parameter, its 95 % interval or why not."""
    lines = [f"identified from {result.duration_s:.1f} s of bag in {result.wall_time_s:.1f} s "
             f"({result.cpu_time_s:.1f} s CPU)",
             f"{'parameter':28s} {'value':>10s} {'95 % interval':>23s}  unit"]
    for name, e in result.estimates.items():
        unit, scale = DISPLAY.get(UNITS.get(name, ""), (UNITS.get(name, ""), 1.0))
        if name == "side_slip_downhill_azimuth":
            unit, scale = "deg", math.degrees(1.0)
        if e.identified:
            assert e.value is not None and e.low is not None and e.high is not None
            lines.append(f"{name:28s} {e.value * scale:10.4g} [{e.low * scale:10.4g}, {e.high * scale:10.4g}]  {unit}"
                         + (f"  ({e.reason})" if e.reason else ""))
        else:
            lines.append(f"{name:28s} {'-':>10s} not identified: {e.reason}")
    for fit in result.fits:
        if fit.nrmse_held_out is not None:
            lines.append(f"{fit.name} model: NRMSE {fit.nrmse_held_out:.4f} on the held-out blocks "
                         f"({fit.nrmse_train:.4f} on the fitted ones)")
    numbers = result.controller_numbers()
    if numbers:
        lines.append("controller: " + ", ".join(f"{k} {v:g} s" for k, v in numbers.items()))
    return lines


def _yaml_number(value: float) -> str:
    """``value`` as YAML reads a float: PyYAML takes ``9e-05`` (no dot) for a string."""
    text = repr(float(value))
    if "e" in text:
        text = f"{value:.12f}".rstrip("0")
    return text + "0" if text.endswith(".") else text


def profile_text(result: Identification) -> str:
    """identified.yaml: a realism profile (config/realism format) of the identified tractor."""
    values, numbers = result.profile_values(), result.controller_numbers()
    lines = [
        f"# Identified by `tractor-sil identify` from {result.bag}",
        "# (docs/identification.md). Only the actuators and the steering offset are identified; the",
        "# localisation's noise, the slope and the tyres are not (add them from your receiver's and",
        "# field's figures: docs/plant.md).",
    ]
    for name, estimate in result.estimates.items():
        if not estimate.identified:
            lines.append(f"# {name}: not identified: {estimate.reason}")
    lines += ["dynamics_node:", "  ros__parameters:"]
    for name, value in values.items():
        e = result.estimates[name]
        lines.append(f"    {name}: {_yaml_number(value)}  # [{UNITS[name]}] 95 % interval [{e.low:.5g}, {e.high:.5g}]"
                     + (f"; {e.reason}" if e.reason else ""))
    if not values:
        lines[-1] = "  ros__parameters: {}"
    lines += ["controller_node:", "  ros__parameters:"]
    for name, value in numbers.items():
        lines.append(f"    {name}: {_yaml_number(value)}  # [s]")
    if not numbers:
        lines[-1] = "  ros__parameters: {}"
    return "\n".join(lines) + "\n"


def write_figure(result: Identification, path: Path) -> None:
    """identify.png: each model's measured and modelled response, and the residuals."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fits = [fit for fit in result.fits if fit.t is not None]
    labels = {"steering": ("steering angle [deg]", math.degrees(1.0)), "drive": ("wheel speed [m/s]", 1.0),
              "yaw": ("yaw rate [deg/s]", math.degrees(1.0))}
    fig, axes = plt.subplots(max(1, len(fits)), 2, figsize=(13, 3.2 * max(1, len(fits))), squeeze=False,
                             gridspec_kw={"width_ratios": [3, 1.4]})
    for row, fit in zip(axes, fits):
        assert fit.t is not None and fit.measured is not None and fit.modelled is not None
        label, scale = labels[fit.name]
        row[0].plot(fit.t, fit.measured * scale, lw=0.8, label="measured")
        row[0].plot(fit.t, fit.modelled * scale, lw=0.8, label="model")
        if fit.held_out is not None and fit.held_out.any():
            row[0].fill_between(fit.t, 0, 1, where=fit.held_out, color="0.9", transform=row[0].get_xaxis_transform(),
                                label="held out")
        quality = f"NRMSE held out {fit.nrmse_held_out:.3f}" if fit.nrmse_held_out is not None else ""
        row[0].set(ylabel=label, title=f"{fit.name}: {quality}")
        row[0].legend(loc="upper right", fontsize=7)
        row[1].plot(fit.t, (fit.measured - fit.modelled) * scale, lw=0.5, color="C3")
        row[1].set(title="residual", ylabel=label)
    axes[-1][0].set_xlabel("time [s]")
    axes[-1][1].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
