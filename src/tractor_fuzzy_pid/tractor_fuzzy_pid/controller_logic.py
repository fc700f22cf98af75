"""What the controller node does, without ROS: keep the latest inputs, check them, and answer
each accepted odometry message with one drive and one steer command from the selected tracker.

Control is event-driven: a command is computed from the odometry message it answers, the
moment it arrives (no timer phase between sensing and acting). A timer remains only as the
watchdog: while odometry is missing or stale it sends zero commands (no drive, no steering
motion) at ``control_rate``, and the status says why, until fresh odometry returns.
A reference older than ``reference_timeout`` (by its stamp, against the odometry's) gives a
zero command too.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields, replace
from math import isfinite
from typing import Any

from tractor_common.angles import NS_PER_S, seconds_to_ns
from tractor_common.driver_commands import (
    INTERFACE_DELAY,
    angle_target_parameter,
    command_interface_parameter,
    twist_creep_parameter,
)
from tractor_common.params import ParamSpec, ParamValue, tractor_parameter
from tractor_common.samples import (
    CommandRecord,
    DriveCommand,
    JointSample,
    OdometrySample,
    ReferenceSample,
    StatusReport,
)
from tractor_common.topics import STEER_JOINT, WHEEL_JOINT
from tractor_fuzzy_pid.baselines import BaselineParams, PurePursuit, Stanley
from tractor_fuzzy_pid.cusps import CuspLimits, CuspWatch
from tractor_fuzzy_pid.excitation import ExcitationTracker, load_programme
from tractor_fuzzy_pid.pid import FuzzyPidParams
from tractor_fuzzy_pid.tracking import (
    IMPROVED_ALONG_LOOP,
    IMPROVED_LATERAL_LOOP,
    PAPER_DISTANCE_LOOP,
    PAPER_HEADING_LOOP,
    ImprovedParams,
    ImprovedTracker,
    PaperTracker,
    Reference,
    Tracker,
    VehicleState,
)

CONTROLLERS = ("paper", "improved", "pure_pursuit", "stanley")  # the trackers
# Every mode of the controller node: a tracker, or the excitation programme that tracks nothing
# (tractor_fuzzy_pid/excitation.py; docs/identification.md).
CONTROLLER_MODES = CONTROLLERS + ("excitation",)
# The modes in which an input the controller needs is missing or too old (zero commands), and
# the topic each names.
GOAL_SETTLE_TIME = 0.5  # [s] near the goal: the shortest approach, and the low-pass of speed and drive
STALE_MODES = {"stale_odometry": "odom", "stale_reference": "reference", "stale_joints": "joint_states"}
STALE_EVENT_NAMES = {mode: f"{mode}_events" for mode in STALE_MODES}  # the status's count of entries into each
# Braking to a stop of the planned path (its end, a cusp), or resting at the goal:
# the steering is kept within STOP_ANGLE_BAND of the path's own angle. The lateral loops' gains
# grow as the speed falls, so near standstill the pose's noise would swing the wheels (to 19 deg
# on a straight under `field`), and a stopped tractor holds them wherever they are.
STOP_HOLD_SPEED = 0.8  # [m/s] of the braking reference: 2 deg from 0.3 m/s on needs the steering's delay to have passed
STOP_ANGLE_BAND = math.radians(1.0)  # [rad] (the play adds up to half its own)
COMMANDED_ANCHOR_TIME = 10.0  # [s] the commanded angle drifts back to the measured one this slowly
STOP_POINT_SLACK = 1.0  # [m] a braking reference this much beyond its stopping distance of a stop still stops there
MIN_STOP_DECELERATION = 0.05  # [m/s^2] slower "braking" is the bottom of a slowdown for a corner, not a stop

_FIELD_DOC = {
    # FuzzyPidParams
    "kp0": ("base proportional gain", ""),
    "ki0": ("base integral gain", ""),
    "kd0": ("base derivative gain", ""),
    "kp_scale": ("fuzzy correction range of Kp", ""),
    "ki_scale": ("fuzzy correction range of Ki", ""),
    "kd_scale": ("fuzzy correction range of Kd", ""),
    "error_range": ("error mapped to NB/PB", ""),
    "error_rate_range": ("error rate mapped to NB/PB", ""),
    "output_limit": ("output saturation", ""),
    "integral_limit": ("integral clamp (anti-windup)", ""),
    "derivative_tau": ("derivative filter time constant", "s"),
    # ImprovedParams
    "steer_gain": ("steering-angle loop gain", "1/s"),
    "preview": ("look-ahead on the reference curvature", "s"),
    "speed_lead": ("look-ahead on the reference speed", "s"),
    "min_speed": ("speed floor of the 1/v^2 gain scheduling", "m/s"),
    "position_process_noise": ("pose observer: trust in the kinematic prediction, position", "m/sqrt(s)"),
    "heading_process_noise": ("pose observer: trust in the kinematic prediction, heading", "rad/sqrt(s)"),
    "crab_process_noise": ("pose observer: how fast the crab angle (slip on a slope) may change", "rad/sqrt(s)"),
    "curvature_process_noise": ("pose observer: how fast the slip's curvature offset may change", "1/m/sqrt(s)"),
    "degraded_sigma": ("reported position sigma above which localisation is degraded", "m"),
    "actuation_delay": ("the steering's dead time plus lag, identified on the tractor (0: ideal)", "s"),
    # BaselineParams
    "speed_gain": ("along-track feedback gain", "1/s"),
    "lookahead_min": ("pure pursuit look-ahead at standstill", "m"),
    "lookahead_gain": ("pure pursuit look-ahead per m/s", "s"),
    "stanley_gain": ("Stanley cross-track gain", "1/s"),
    "stanley_softening": ("Stanley speed softening", "m/s"),
    "stanley_heading_gain": ("Stanley weight of the heading error (1: Hoffmann's law)", ""),
    "stanley_feedforward_gain": ("Stanley weight of the curvature feedforward atan(L kappa) (1: all of it)", ""),
    "integral_gain": ("pure pursuit integral gain on the cross-track error, as a heading offset per m of error and s (0: none)", "rad/(m s)"),
    "integral_offset_limit": ("pure pursuit clamp of the integral's heading offset (anti-windup)", "rad"),
    "integral_zone": ("pure pursuit integral learns only while the cross-track error is within this", "m"),
}
_GAIN_UNITS = {"kp0": "1/s", "kp_scale": "1/s", "ki0": "1/s^2", "ki_scale": "1/s^2", "kd0": "", "kd_scale": ""}
_LOOP_UNITS = {
    "distance": {**_GAIN_UNITS, "error_range": "m", "error_rate_range": "m/s", "output_limit": "m/s", "integral_limit": "m s"},
    "heading": {**_GAIN_UNITS, "error_range": "rad", "error_rate_range": "rad/s", "output_limit": "rad/s", "integral_limit": "rad s"},
    "along": {**_GAIN_UNITS, "error_range": "m", "error_rate_range": "m/s", "output_limit": "m/s", "integral_limit": "m s"},
    # The lateral loop's output is a curvature times v^2, so its gains carry one more 1/s.
    "lateral": {"kp0": "1/s^2", "kp_scale": "1/s^2", "ki0": "1/s^3", "ki_scale": "1/s^3", "kd0": "1/s", "kd_scale": "1/s",
                "error_range": "m", "error_rate_range": "m/s", "output_limit": "1/s^2", "integral_limit": "m s"},
}
_SHARED_GEOMETRY = ("wheelbase", "max_steer_angle", "max_steer_rate")  # declared once, below
_POSITIVE = {"error_range", "error_rate_range", "output_limit", "integral_limit", "steer_gain", "min_speed",
             "position_process_noise", "heading_process_noise", "degraded_sigma",
             "lookahead_min", "stanley_softening", "integral_offset_limit", "integral_zone"}
_UPPER = {("baseline", "integral_offset_limit"): 0.5}  # [rad] a heading offset: below 30 deg (default bound 1e6)


def _dataclass_specs(prefix: str, defaults: Any, label: str) -> tuple[ParamSpec, ...]:
    """Parameter rows ``<prefix>_<field>`` for every field of a parameter dataclass."""
    specs = []
    for f in fields(defaults):
        if f.name in _SHARED_GEOMETRY:
            continue
        text, unit = _FIELD_DOC[f.name]
        unit = _LOOP_UNITS.get(prefix, {}).get(f.name, unit)
        specs.append(
            ParamSpec(f"{prefix}_{f.name}", float(getattr(defaults, f.name)), f"{label}: {text}", unit, 0.0,
                      _UPPER.get((prefix, f.name), 1e6), min_exclusive=f.name in _POSITIVE)
        )
    return tuple(specs)


def _from_prefixed(cls: Any, prefix: str, values: Mapping[str, ParamValue], **extra: float) -> Any:
    return cls(**{f.name: float(values[f"{prefix}_{f.name}"]) for f in fields(cls) if f.name not in extra}, **extra)


PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec("controller", "paper", "Tracking controller, or excitation: play excitation_program", choices=CONTROLLER_MODES),
    ParamSpec("control_rate", 50.0, "Nominal control rate: the watchdog's rate of zero commands while odometry is stale (commands otherwise answer each odometry message)", "Hz", 0.0, 1000.0, min_exclusive=True),
    ParamSpec("status_rate", 10.0, "Rate of /tractor/controller/status", "Hz", 0.0, 1000.0, min_exclusive=True),
    ParamSpec("wait_for_subscribers", 0, "ROS node: subscribe /tractor/odom (and so answer nothing) only once /tractor/controller/command_log has this many subscribers and /tractor/cmd/drive and /tractor/cmd/steer this many besides the tractor (a recorder: 1), so a bag misses no command", "", 0, 100),
    ParamSpec("odom_timeout", 0.2, "Odometry older than this stops the tractor", "s", 0.0, 60.0, min_exclusive=True),
    ParamSpec("reference_timeout", 0.5, "A reference older than this stops the tractor", "s", 0.0, 60.0, min_exclusive=True),
    ParamSpec("max_reference_speed", 10.0, "A reference moving faster than this between samples is rejected", "m/s", 0.0, 1000.0, min_exclusive=True),
    ParamSpec("joints_timeout", 0.2, "Joint states older than this (by stamp, against the odometry's) stop a controller that needs the steering angle", "s", 0.0, 60.0, min_exclusive=True),
    ParamSpec("steering_joint", STEER_JOINT, "Name of the steering joint in /tractor/joint_states (its position: the steering angle)"),
    ParamSpec("wheel_joint", WHEEL_JOINT, "Name of the driven rear-wheel joint in /tractor/joint_states (its velocity: the wheel speed)"),
    ParamSpec("goal_tolerance", 0.25, "Once the reference rests at the goal, the steering holds within this distance of it (noise would make it hunt) while the drive finishes the approach", "m", 0.0, 100.0),
    ParamSpec("goal_stop_speed", 0.02, "At the goal: once the commanded and the measured speed are below this, the tractor stops (zero commands) until the reference moves again", "m/s", 0.0, 10.0),
    ParamSpec("use_fuzzy", True, "Self-tune the gains with Table 1 (false: plain PID at K0)"),
    ParamSpec("signed_distance", True, "paper: give eq. 22 a sign (negative when the reference is behind)"),
    ParamSpec("near_radius", 0.5, "paper: within this distance eq. 23 uses the reference yaw", "m", 0.0, 100.0),
    ParamSpec("engage_on_start", True, "Track from the start (false: zero commands until engaged with /tractor/controller/engage)"),
    tractor_parameter("wheelbase"),
    tractor_parameter("max_steer_angle"),
    tractor_parameter("max_steer_rate"),
    ParamSpec("excitation_program", "", "excitation: the programme file (config/excitation/*.yaml) the excitation controller plays"),
) + (
    _dataclass_specs("distance", PAPER_DISTANCE_LOOP, "paper distance loop")
    + _dataclass_specs("heading", PAPER_HEADING_LOOP, "paper heading loop")
    + _dataclass_specs("improved", ImprovedParams(), "improved")
    + _dataclass_specs("along", IMPROVED_ALONG_LOOP, "improved along-track loop")
    + _dataclass_specs("lateral", IMPROVED_LATERAL_LOOP, "improved lateral loop")
    + _dataclass_specs("baseline", BaselineParams(), "pure pursuit / Stanley")
    + (command_interface_parameter("controller"), twist_creep_parameter(),  # read by controller_io.driver_command
       angle_target_parameter())
)


@dataclass(frozen=True)
class ControllerConfig:
    controller: str
    control_rate: float  # [Hz]
    status_rate: float  # [Hz]
    wait_for_subscribers: int  # ROS node only
    odom_timeout: float  # [s]
    reference_timeout: float  # [s]
    max_reference_speed: float  # [m/s]
    joints_timeout: float  # [s]
    steering_joint: str
    wheel_joint: str
    goal_tolerance: float  # [m]
    goal_stop_speed: float  # [m/s]
    use_fuzzy: bool
    signed_distance: bool
    near_radius: float  # [m]
    distance_loop: FuzzyPidParams
    heading_loop: FuzzyPidParams
    improved: ImprovedParams
    along_loop: FuzzyPidParams
    lateral_loop: FuzzyPidParams
    baseline: BaselineParams
    engage_on_start: bool = True
    excitation_program: str = ""  # [path] the programme of the excitation controller
    max_steer_angle: float = math.radians(35.0)  # [rad] the tractor's limits an excitation programme must keep
    max_steer_rate: float = 1.0  # [rad/s]

    @classmethod
    def from_parameters(cls, values: Mapping[str, ParamValue]) -> ControllerConfig:
        geometry = {name: float(values[name]) for name in _SHARED_GEOMETRY}
        return cls(
            controller=str(values["controller"]),
            control_rate=float(values["control_rate"]),
            status_rate=float(values["status_rate"]),
            wait_for_subscribers=int(values["wait_for_subscribers"]),
            odom_timeout=float(values["odom_timeout"]),
            reference_timeout=float(values["reference_timeout"]),
            max_reference_speed=float(values["max_reference_speed"]),
            joints_timeout=float(values["joints_timeout"]),
            steering_joint=str(values["steering_joint"]),
            wheel_joint=str(values["wheel_joint"]),
            goal_tolerance=float(values["goal_tolerance"]),
            goal_stop_speed=float(values["goal_stop_speed"]),
            use_fuzzy=bool(values["use_fuzzy"]),
            signed_distance=bool(values["signed_distance"]),
            near_radius=float(values["near_radius"]),
            distance_loop=_from_prefixed(FuzzyPidParams, "distance", values),
            heading_loop=_from_prefixed(FuzzyPidParams, "heading", values),
            improved=_with_link_delay(_from_prefixed(ImprovedParams, "improved", values, **geometry),
                                      str(values.get("command_interface", "float64"))),
            along_loop=_from_prefixed(FuzzyPidParams, "along", values),
            lateral_loop=_from_prefixed(FuzzyPidParams, "lateral", values),
            baseline=_from_prefixed(BaselineParams, "baseline", values, **geometry),
            engage_on_start=bool(values.get("engage_on_start", True)),  # absent from older bags' identity
            excitation_program=str(values.get("excitation_program", "")),
            max_steer_angle=geometry["max_steer_angle"],
            max_steer_rate=geometry["max_steer_rate"],
        )

    @property
    def control_period_ns(self) -> int:
        return seconds_to_ns(1.0 / self.control_rate)

    @property
    def status_period_ns(self) -> int:
        return seconds_to_ns(1.0 / self.status_rate)


def _with_link_delay(improved: ImprovedParams, command_interface: str) -> ImprovedParams:
    """The improved mode's steering delay: the tractor's (``improved_actuation_delay``) plus what
    the command interface's link adds (tractor_common.driver_commands.INTERFACE_DELAY)."""
    extra = INTERFACE_DELAY.get(command_interface, 0.0)
    return replace(improved, actuation_delay=improved.actuation_delay + extra) if extra else improved


def build_tracker(config: ControllerConfig) -> Tracker:
    """The tracker named by ``config.controller``."""
    if config.controller == "paper":
        return PaperTracker(
            config.distance_loop,
            config.heading_loop,
            signed_distance=config.signed_distance,
            near_radius=config.near_radius,
            use_fuzzy=config.use_fuzzy,
        )
    if config.controller == "improved":
        return ImprovedTracker(config.improved, config.along_loop, config.lateral_loop, config.use_fuzzy)
    if config.controller == "pure_pursuit":
        return PurePursuit(config.baseline)
    if config.controller == "stanley":
        return Stanley(config.baseline)
    if config.controller == "excitation":
        programme = load_programme(config.excitation_program, max_steer_angle=config.max_steer_angle,
                                   max_steer_rate=config.max_steer_rate)
        return ExcitationTracker(programme)
    raise ValueError(f"controller: expected one of {CONTROLLER_MODES}, got {config.controller!r}")


# Attributes a tracker (or one of its parts: a PID loop, the pose observer) takes from its
# parameters; every other attribute is state (integrals, filters, the observer's estimate).
_PARAMETER_ATTRIBUTES = frozenset({"params", "use_fuzzy", "_tune", "omega", "signed_distance", "near_radius"})


def retuned_tracker(running: Tracker, config: ControllerConfig) -> Tracker:
    """The tracker of ``config`` (the same mode) carrying on from ``running``: its parameters
    are the new ones, its state (integrals, filters, observer, the planned path) the running
    one's, so a gain change is bumpless and takes effect at the next step."""
    fresh = build_tracker(config)
    if type(fresh) is not type(running):
        raise ValueError(f"controller: a running '{running.name}' tracker cannot become '{fresh.name}'")
    _carry_state(running, fresh)
    return fresh


def _carry_state(running: Any, fresh: Any) -> None:
    for name, value in vars(running).items():
        if name in _PARAMETER_ATTRIBUTES:
            continue
        own = getattr(fresh, name, None)
        if own is not None and type(own) is type(value) and hasattr(own, "reset") and hasattr(own, "params"):
            _carry_state(value, own)  # a part with parameters of its own (a PID loop, the observer)
        else:
            setattr(fresh, name, value)


DISENGAGED = "disengaged: zero commands until engaged (/tractor/controller/engage)"


@dataclass
class RejectCounts:
    """Inputs the controller refused, by reason (reported in the status)."""

    non_finite: int = 0
    stamp_backwards: int = 0
    reference_jump: int = 0
    malformed: int = 0

    @property
    def total(self) -> int:
        return self.non_finite + self.stamp_backwards + self.reference_jump + self.malformed


class ControllerLogic:
    """The controller: latest inputs in, one command per tick out, with watchdogs."""

    def __init__(self, config: ControllerConfig, tracker: Tracker | None = None,
                 values: Mapping[str, ParamValue] | None = None) -> None:
        self.config = config
        self.tracker = tracker or build_tracker(config)
        # The parameter values ``config`` was made from (for live changes, live_parameters.py),
        # and how many live changes have been applied; engaged: tracking, else zero commands.
        self.values: dict[str, ParamValue] | None = dict(values) if values is not None else None
        self.parameters_revision = 0
        self.engaged = config.engage_on_start
        self.odometry: OdometrySample | None = None
        self.joints: JointSample | None = None
        self.reference: ReferenceSample | None = None
        self.odom_received_ns: int | None = None
        self.last_answered_stamp_ns: int | None = None
        self.last_command_ns: int | None = None
        self.commands_sent = 0  # numbers the command log, so a bag that misses a command says so
        self.twist_stamp_ns = -1  # stamp of the twist in self.reference (-1: none yet)
        self.rejected = RejectCounts()
        self.mode = "waiting"  # waiting | tracking | at_goal | at_cusp | stuck_at_cusp | cannot_reverse | stale_odometry | stale_reference | stale_joints | disengaged
        self.reason = "waiting for odometry and reference"
        self.last_values: dict[str, float] = {}
        self.stale_events = 0
        self.stale_counts = dict.fromkeys(STALE_MODES, 0)  # entries into each stale mode
        self.first_odom_stamp_ns: int | None = None
        self.reference_moved = False  # the reference has moved since the start
        # The angle the steering rates sent ask for (every rate integrated, as a rate-following
        # steering does): unlike the measured angle, it includes what the steering's dead time
        # and lag have not delivered yet. None: re-anchored on the measured angle at the next step.
        self.commanded_angle: float | None = None
        self._previous_reference = (-1, 0.0)  # stamp [ns] and |speed| [m/s] of the last reference
        self._stopping = False  # the reference brakes to a stop of the planned path (its end, a cusp)
        self._stop_points: list[tuple[float, float]] = []  # where the planned path stops: its cusps and its end
        self._step_dt = 0.0  # [s] the last step's length
        self._settling: tuple[float, float, float] | None = None  # near the goal: time there [s], low-passed |speed|, |drive| [m/s]
        self.has_path = False
        # Reversing (cusps.py): the wait at each cusp of the plan.
        self.cusps = CuspWatch(CuspLimits(config.improved.wheelbase, config.max_steer_angle, config.max_steer_rate,
                                          config.goal_tolerance))
        if not self.engaged:
            self.mode, self.reason = "disengaged", DISENGAGED
        self._odom_timeout_ns = seconds_to_ns(config.odom_timeout)
        self._control_period = 1.0 / config.control_rate  # [s]

    # --- inputs -----------------------------------------------------------------------------

    def on_odometry(self, sample: OdometrySample, now_ns: int) -> bool:
        """Take an odometry sample; returns False (and counts it) if it is rejected."""
        if not sample.is_finite():
            self.rejected.non_finite += 1
            return False
        previous = self.odometry
        if previous is not None and sample.stamp_ns < previous.stamp_ns:
            self.rejected.stamp_backwards += 1
            return False
        # Freshness is the stamp moving on: a hung driver that republishes its last message
        # (same stamp) goes stale like one that has gone silent.
        if previous is None or sample.stamp_ns > previous.stamp_ns:
            self.odom_received_ns = now_ns
        if self.first_odom_stamp_ns is None:
            self.first_odom_stamp_ns = sample.stamp_ns
        self.odometry = sample
        return True

    def on_joints(self, sample: JointSample, now_ns: int) -> bool:
        if not (isfinite(sample.steer_angle) and isfinite(sample.steer_rate) and isfinite(sample.wheel_speed)):
            self.rejected.non_finite += 1
            return False
        self.joints = sample
        return True

    def on_reference(self, sample: ReferenceSample, now_ns: int) -> bool:
        """Take a reference sample; rejects non-finite values, old stamps and impossible jumps."""
        if not sample.is_finite():
            self.rejected.non_finite += 1
            return False
        previous = self.reference
        if previous is not None:
            if sample.stamp_ns < previous.stamp_ns:
                self.rejected.stamp_backwards += 1
                return False
            elapsed = (sample.stamp_ns - previous.stamp_ns) / NS_PER_S
            allowed = self.config.max_reference_speed * elapsed + 0.5  # 0.5 m: rounding of stamps
            if math.hypot(sample.x - previous.x, sample.y - previous.y) > allowed:
                self.rejected.reference_jump += 1
                return False
        self.reference = sample
        return True

    def on_reference_pose(self, sample: ReferenceSample, now_ns: int) -> bool:
        """A ``/tractor/reference`` pose whose twist comes separately: until it does, the last
        reference speed and curvature stand (a one-sample-old twist beats none at all)."""
        last = self.reference
        if last is not None:
            sample = ReferenceSample(sample.stamp_ns, sample.x, sample.y, sample.yaw, last.speed, last.curvature)
        return self.on_reference(sample, now_ns)

    def on_reference_twist(self, speed: float, yaw_rate: float, stamp_ns: int, now_ns: int) -> bool:
        """The reference's speed [m/s] and yaw rate [rad/s] (``/tractor/reference_twist``)."""
        if not (isfinite(speed) and isfinite(yaw_rate)):
            self.rejected.non_finite += 1
            return False
        if self.reference is not None and self.reference.stamp_ns == stamp_ns:
            curvature = yaw_rate / speed if abs(speed) > 1e-9 else 0.0
            pose = self.reference
            self.reference = ReferenceSample(pose.stamp_ns, pose.x, pose.y, pose.yaw, speed, curvature)
            self.twist_stamp_ns = stamp_ns
        return True

    def on_planned_path(self, points: Sequence[tuple[float, float]]) -> bool:
        """The geometric path (``/tractor/planned_path``), for the path-following baselines."""
        try:
            self.tracker.set_path(points)
            self.cusps.set_path(points)
        except ValueError:
            self.rejected.malformed += 1
            return False
        self.has_path = True
        self._stop_points = [(c[0], c[1]) for c in self.cusps.cusps] + ([tuple(points[-1])] if len(points) else [])
        return True

    def on_malformed(self) -> None:
        """A message that could not be converted (counted, otherwise ignored)."""
        self.rejected.malformed += 1

    # --- operator: engage / disengage, live parameter changes ----------------------------------

    def engage(self, engaged: bool) -> bool:
        """Start (True) or stop (False) tracking from the next control step; returns whether
        the state changed. Disengaged, every command is zero (the tractor stops and holds
        its steering); a new engagement starts the tracker afresh (no integral carried over)."""
        if engaged == self.engaged:
            return False
        self.engaged = engaged
        self.tracker.reset()
        self.commanded_angle = None  # a driver may have turned the wheels meanwhile
        if engaged:
            self.mode, self.reason = "waiting", "engaged: tracking from the next control step"
        else:
            self.mode, self.reason = "disengaged", DISENGAGED
        return True

    def reconfigure(self, config: ControllerConfig, values: Mapping[str, ParamValue], revision: int) -> None:
        """Take new parameter values (checked already: live_parameters.check_change) from the
        next control step on; the tracker keeps its state. ``revision`` numbers the change."""
        self.tracker = retuned_tracker(self.tracker, config)
        self.config = config
        self.values = dict(values)
        self.parameters_revision = revision
        self._odom_timeout_ns = seconds_to_ns(config.odom_timeout)

    # --- tick -------------------------------------------------------------------------------

    def _check_inputs(self, now_ns: int) -> str | None:
        """None if the inputs are fresh, else the mode that says what is missing."""
        needs_reference = getattr(self.tracker, "needs_reference", True)  # an excitation programme does not
        needs_path = self.tracker.needs_path and not self.has_path
        if self.odometry is None or (self.reference is None and needs_reference) or needs_path:
            missing = [name for name, value in (("odometry", self.odometry), ("reference", self.reference))
                       if value is None and (needs_reference or name != "reference")]
            if needs_path:
                missing.append("planned path")
            self.reason = "waiting for " + " and ".join(missing)
            return "waiting"
        assert self.odometry is not None and self.odom_received_ns is not None
        if self._odometry_stale(now_ns):
            odom_age = (now_ns - self.odom_received_ns) / NS_PER_S
            self.reason = f"odometry is {odom_age:.3f} s old (timeout {self.config.odom_timeout:g} s): stopped"
            return "stale_odometry"
        if self.reference is None or not needs_reference:  # a programme plays whatever the planner says
            return None
        # By stamps, so that the same bag gives the same decision whatever its receive times.
        reference_age = (self.odometry.stamp_ns - self.reference.stamp_ns) / NS_PER_S
        if reference_age > self.config.reference_timeout:
            self.reason = (
                f"reference is {reference_age:.3f} s old (timeout {self.config.reference_timeout:g} s): stopped"
            )
            return "stale_reference"
        if self.tracker.needs_joints:
            # Without the steering angle the tracker would steer blind; none yet counts from
            # the first odometry (the joints normally come with it).
            since = self.joints.stamp_ns if self.joints is not None else self.first_odom_stamp_ns
            assert since is not None
            joints_age = (self.odometry.stamp_ns - since) / NS_PER_S
            if joints_age > self.config.joints_timeout:
                what = f"are {joints_age:.3f} s old" if self.joints is not None else f"missing for {joints_age:.3f} s"
                self.reason = (
                    f"joint states (joint '{self.config.steering_joint}': the steering angle) {what} "
                    f"(timeout {self.config.joints_timeout:g} s): stopped"
                )
                return "stale_joints"
        return None

    def _near_goal(self, odom: OdometrySample, ref: ReferenceSample) -> bool:
        """The reference has come to rest after moving (the goal) and the tractor is within
        ``goal_tolerance`` of it. There the steering can no longer correct anything worth it,
        and the noise of the pose would only make it hunt (the lateral gains grow as the speed
        falls): the steering holds and the drive finishes the approach."""
        if ref.speed != 0.0:
            self.reference_moved = True
            return False
        if not self.reference_moved:
            return False  # a reference that has not started yet (a start delay)
        return self.mode == "at_goal" or math.hypot(ref.x - odom.x, ref.y - odom.y) <= self.config.goal_tolerance

    def _approach_goal(self, odom: OdometrySample, ref: ReferenceSample, drive: float, dt: float,
                       steer: float = 0.0) -> DriveCommand:
        """Near the goal: the tracker's drive with the steering held, until it has arrived.

        Arrived once the drive has had GOAL_SETTLE_TIME to finish the approach and the measured
        speed and the commanded drive, each low-passed over that time (a noisy pose and speed
        make both dither), are below ``goal_stop_speed``; stopping at once, while the drive
        still brakes, would let the plant's speed servo roll it on."""
        stop = self.config.goal_stop_speed
        distance = math.hypot(ref.x - odom.x, ref.y - odom.y)
        elapsed, speed, mean_drive = self._settling if self._settling is not None else (0.0, odom.speed, drive)
        alpha = dt / (GOAL_SETTLE_TIME + dt)
        speed, mean_drive = speed + alpha * (odom.speed - speed), mean_drive + alpha * (drive - mean_drive)
        self._settling = elapsed + dt, speed, mean_drive
        if elapsed >= GOAL_SETTLE_TIME and abs(speed) <= stop and abs(mean_drive) <= stop:
            self.mode, self.reason = "at_goal", f"at the goal ({distance:.3f} m from it): stopped, steering held"
            return DriveCommand(0.0, 0.0)
        self.reason = f"approaching the goal ({distance:.3f} m from it), steering held"
        return DriveCommand(drive, steer)

    def _held_while_stopping(self, steer_rate: float, steer_angle: float, ref: ReferenceSample, dt: float) -> float:
        """The steering rate, limited while the tractor brakes to a stop so that the angle the
        rates ask for (:attr:`commanded_angle`, which the wheels reach once the steering's delay
        has passed) stays within STOP_ANGLE_BAND of the path's angle at the reference
        (atan(L kappa)), whatever the tracker: while the reference brakes below
        STOP_HOLD_SPEED to a stop of the planned path (its end, a cusp: not a corner it only
        slows for), and from the moment it rests at its goal (a tractor that lags its reference
        stops on the path's angle too). Outside the band the wheels are brought back
        at up to the rate limit. Not while the reference keeps or gains speed (starting off,
        after a cusp, creeping), when the steering must act at low speed."""
        if ref.stamp_ns != self._previous_reference[0]:  # a new reference: is it braking to a stop?
            self._stopping = self._braking_to_a_stop(ref)
            self._previous_reference = (ref.stamp_ns, abs(ref.speed))
        if self.commanded_angle is None:
            self.commanded_angle = steer_angle
        resting = ref.speed == 0.0 and self.reference_moved
        if not (resting or self._stopping):
            return steer_rate
        path_angle = math.atan(self.config.improved.wheelbase * ref.curvature)
        step = max(dt, 1e-6)
        low = (path_angle - STOP_ANGLE_BAND - self.commanded_angle) / step
        high = (path_angle + STOP_ANGLE_BAND - self.commanded_angle) / step
        limit = self.config.max_steer_rate
        return min(max(min(max(steer_rate, low), high), -limit), limit)

    def command_now(self, now_ns: int) -> DriveCommand:
        """One control step as it is sent: :meth:`tick`, its steering rate integrated into
        :attr:`commanded_angle` (what every command the node sends goes through)."""
        return self._sent(self.tick(now_ns))

    def _braking_to_a_stop(self, ref: ReferenceSample) -> bool:
        """The reference's speed fell from its previous sample, below STOP_HOLD_SPEED, and at that
        deceleration it stops at a stop of the planned path (its end or a cusp, within
        STOP_POINT_SLACK): not where it only slows for a corner."""
        previous_ns, previous_speed = self._previous_reference
        speed = abs(ref.speed)
        if speed >= STOP_HOLD_SPEED or speed >= previous_speed - 1e-9 or previous_ns < 0 or ref.stamp_ns <= previous_ns:
            return False
        deceleration = (previous_speed - speed) / ((ref.stamp_ns - previous_ns) / NS_PER_S)
        if deceleration < MIN_STOP_DECELERATION:
            return False
        reach = speed * speed / (2.0 * deceleration) + STOP_POINT_SLACK
        return any(math.hypot(ref.x - x, ref.y - y) <= reach for x, y in self._stop_points)

    def _sent(self, command: DriveCommand) -> DriveCommand:
        """Integrate the steering rate sent into :attr:`commanded_angle` (within the steering's
        limit), drifting back to the measured angle over COMMANDED_ANCHOR_TIME (what the
        integral cannot know: play, a rate the steering could not reach)."""
        if self.commanded_angle is not None:
            dt = self._step_dt
            measured = self.joints.steer_angle if self.joints is not None else self.commanded_angle
            angle = self.commanded_angle + command.steer * dt
            angle += (measured - angle) * min(1.0, dt / COMMANDED_ANCHOR_TIME)
            limit = self.config.max_steer_angle
            self.commanded_angle = min(max(angle, -limit), limit)
        return command

    def _odometry_stale(self, now_ns: int) -> bool:
        """No odometry yet, or none with a new stamp for longer than ``odom_timeout``."""
        if self.odom_received_ns is None:
            return True
        return now_ns - self.odom_received_ns > self._odom_timeout_ns

    def answer_odometry(self, sample: OdometrySample, now_ns: int) -> CommandRecord | None:
        """Take an odometry message and answer it with a command computed from it; ``None``
        (no command) if the message is rejected."""
        if not self.on_odometry(sample, now_ns):
            return None
        before = self.commanded_angle
        command = self.command_now(now_ns)
        self.commands_sent += 1
        return CommandRecord(  # positional: one per odometry message (engaged, parameters_revision last)
            command, "odometry", now_ns, sample.stamp_ns,
            self.joints.stamp_ns if self.joints is not None else -1,
            self.reference.stamp_ns if self.reference is not None else -1,
            self.twist_stamp_ns, self.commands_sent - 1, self.engaged, self.parameters_revision, before,
        )

    def watchdog(self, now_ns: int) -> CommandRecord | None:
        """The watchdog timer: a zero command while odometry is missing or stale and no other
        command went out within the last control period; ``None`` otherwise."""
        if not self._odometry_stale(now_ns):
            return None
        if self.last_command_ns is not None and now_ns - self.last_command_ns < self.config.control_period_ns:
            return None
        before = self.commanded_angle
        command = self.command_now(now_ns)
        self.commands_sent += 1
        return CommandRecord(command, "watchdog", now_ns, sequence=self.commands_sent - 1, engaged=self.engaged,
                             parameters_revision=self.parameters_revision, commanded_angle=before)

    def tick(self, now_ns: int) -> DriveCommand:
        """One control step at ``now_ns`` on the latest inputs; always returns a command (zero
        when inputs are stale). The step length is the odometry stamps' interval."""
        period = dt = self._control_period
        self.last_command_ns = now_ns
        stamp = self.odometry.stamp_ns if self.odometry is not None else None
        if stamp is not None and self.last_answered_stamp_ns is not None:
            elapsed = (stamp - self.last_answered_stamp_ns) / NS_PER_S
            dt = elapsed if 0.0 < elapsed < 5.0 * period else period
        self._step_dt = dt
        if not self.engaged:
            self.mode, self.reason = "disengaged", DISENGAGED
            return DriveCommand(0.0, 0.0)
        problem = self._check_inputs(now_ns)
        if problem is not None:
            if problem != self.mode and problem in self.stale_counts:
                self.stale_events += 1
                self.stale_counts[problem] += 1
            if self.mode in ("tracking", "at_goal"):
                self.tracker.reset()  # resume without the integral wound up meanwhile
            self.commanded_angle = None
            self.mode = problem
            return DriveCommand(0.0, 0.0)
        odom, ref = self.odometry, self.reference or ReferenceSample(0, 0.0, 0.0, 0.0)  # excitation: none needed
        assert odom is not None
        # An excitation programme plays on whatever the planner's reference does.
        tracks_reference = getattr(self.tracker, "needs_reference", True)
        near_goal = tracks_reference and self._near_goal(odom, ref)
        if not near_goal:
            self._settling = None
        steer_angle = self.joints.steer_angle if self.joints is not None else 0.0
        if tracks_reference and ref.speed < 0.0 and not getattr(self.tracker, "reverses", False):
            self.mode = "cannot_reverse"  # docs/controller.md, "Reversing"
            self.reason = f"controller '{self.tracker.name}' cannot reverse: the reference moves backwards; stopped"
            self.last_answered_stamp_ns = stamp
            return DriveCommand(0.0, 0.0)
        cusp_steer = self.cusps.step(ref, odom, steer_angle) if tracks_reference else None
        if cusp_steer is not None:  # waiting at a cusp of the plan (cusps.py)
            self.mode, self.reason = self.cusps.mode, self.cusps.reason
            self.last_answered_stamp_ns = stamp
            return DriveCommand(0.0, cusp_steer)
        if near_goal and self.mode == "at_goal":
            self.last_answered_stamp_ns = stamp
            return DriveCommand(0.0, 0.0)  # arrived: held until the reference moves again
        if self.mode in ("at_goal", "at_cusp", "stuck_at_cusp"):
            self.tracker.reset()  # the reference moves again (or on past a cusp): start afresh
        self.mode, self.reason = "tracking", "tracking the reference"
        self.last_answered_stamp_ns = stamp
        steer_age = (now_ns - self.joints.stamp_ns) / NS_PER_S if self.joints is not None else 0.0
        out = self.tracker.step(
            VehicleState(odom.x, odom.y, odom.yaw, odom.speed, steer_angle, odom.stamp_ns / NS_PER_S,
                         odom.position_variance, odom.yaw_variance, steer_age),
            Reference(ref.x, ref.y, ref.yaw, ref.speed, ref.curvature, ref.stamp_ns / NS_PER_S),
            dt,
        )
        self.last_values = out.values
        # near the goal the steering holds (0 rate), but never out of the path angle's band
        steer = (self._held_while_stopping(0.0 if near_goal else out.steer, steer_angle, ref, dt)
                 if tracks_reference else out.steer)  # an excitation programme plays as it is
        if near_goal:
            return self._approach_goal(odom, ref, out.drive, dt, steer)
        if out.values.get("localisation_degraded"):
            # Keep tracking (the observer dead-reckons through it), and say so.
            self.reason = (
                f"tracking; localisation degraded (position sigma {out.values['position_sigma']:.3f} m, "
                "e.g. RTK float): weighing it by its covariance"
            )
        return DriveCommand(out.drive, steer)

    def status(self, now_ns: int) -> StatusReport:
        """The /tractor/controller/status content at ``now_ns``."""
        level = ("ok" if self.mode in ("tracking", "at_goal", "disengaged", "at_cusp")
                 else ("warn" if self.mode == "waiting" else "error"))
        if self.mode == "tracking" and self.last_values.get("localisation_degraded"):
            level = "warn"
        values: dict[str, float | int | str] = {"controller": self.tracker.name, "mode": self.mode}
        values.update(self.last_values)
        rejected = self.rejected
        values["rejected_total"] = rejected.total
        values["rejected_non_finite"] = rejected.non_finite
        values["rejected_stamp_backwards"] = rejected.stamp_backwards
        values["rejected_reference_jump"] = rejected.reference_jump
        values["rejected_malformed"] = rejected.malformed
        values["stale_events"] = self.stale_events
        for mode, count in self.stale_counts.items():
            values[STALE_EVENT_NAMES[mode]] = count
        if self.parameters_revision:
            values["parameters_revision"] = self.parameters_revision
        if self.cusps.seen:
            values.update(self.cusps.values())
        return StatusReport(now_ns, level, self.reason, values)
