"""Position control of the paper (Fig. 8): distance error (eq. 22) and heading error (eq. 23)
into two self-tuning fuzzy PID loops, distance -> drive speed v1, heading -> steering rate v2.
"""

from __future__ import annotations

import itertools
import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple, Protocol

from tractor_common.angles import wrap_angle
from tractor_fuzzy_pid.observer import ObserverParams, Pose, PoseObserver, predict
from tractor_fuzzy_pid.pid import FuzzyPidParams, SelfTuningFuzzyPid


class VehicleState(NamedTuple):
    """What the controller knows of the tractor: odometry plus the steering joint."""

    x: float  # [m]
    y: float  # [m]
    yaw: float  # [rad]
    speed: float = 0.0  # [m/s]
    steer_angle: float = 0.0  # [rad]
    stamp: float = 0.0  # [s] the instant the pose describes (the odometry's stamp)
    position_variance: float = 0.0  # [m^2] as the localisation reports it
    yaw_variance: float = 0.0  # [rad^2]
    steer_age: float = 0.0  # [s] how much older the steering angle is than the command being computed


class Reference(NamedTuple):
    """The reference the controller tracks at this instant."""

    x: float  # [m]
    y: float  # [m]
    yaw: float  # [rad]
    speed: float = 0.0  # [m/s]
    curvature: float = 0.0  # [1/m]
    stamp: float = 0.0  # [s] time the reference is for


class TrackingErrors(NamedTuple):
    """The errors of eqs. 22-23 and their path-relative decomposition."""

    distance: float  # eq. 22, >= 0 [m]
    heading: float  # eq. 23, wrapped to (-pi, pi] [rad]
    along_track: float  # reference ahead of the tractor along the reference heading [m]
    cross_track: float  # tractor left of the reference line (+) [m]
    heading_to_path: float  # reference yaw - tractor yaw, wrapped [rad]


def tracking_errors(state: VehicleState, ref: Reference) -> TrackingErrors:
    dx, dy = ref.x - state.x, ref.y - state.y
    distance = math.hypot(dx, dy)  # eq. 22
    heading = wrap_angle(math.atan2(dy, dx) - state.yaw)  # eq. 23
    c, s = math.cos(ref.yaw), math.sin(ref.yaw)
    # distance, heading, along_track, cross_track, heading_to_path (positional: made every tick)
    return TrackingErrors(distance, heading, c * dx + s * dy, -(-s * dx + c * dy), wrap_angle(ref.yaw - state.yaw))


class TrackerOutput(NamedTuple):
    """The two commands and what a status message should say about them."""

    drive: float  # v1 [m/s]
    steer: float  # v2 [rad/s]
    values: dict[str, float]


class Tracker(Protocol):
    """What every controller (the paper's, the improved one, the baselines) provides."""

    name: str
    needs_path: bool  # True if it steers along /tractor/planned_path
    needs_joints: bool  # True if it needs the steering angle (/tractor/joint_states)
    # True if it tracks a reference with negative speed (reversing, docs/controller.md); a
    # tracker without the attribute cannot.
    reverses: bool

    def reset(self) -> None: ...

    def set_path(self, points: Sequence[tuple[float, float]]) -> None: ...

    def step(self, state: VehicleState, ref: Reference, dt: float) -> TrackerOutput: ...


# Defaults of the paper's two loops (the paper gives no gains; these were tuned on the dynamic
# model so that its figures are met, see docs/paper_notes.md).
# The distance loop's error-rate range keeps e * dKp/de' below 1 at the steady lag (about
# 2.1 m): Table 1 raises Kp as a large error starts to fall, which acts as a negative
# derivative gain; at 1 m/s that gain was -2.2 and the cruise equilibrium unstable (a
# spontaneous surge after about a minute; docs/paper_notes.md, "the distance-loop surge").
PAPER_DISTANCE_LOOP = FuzzyPidParams(
    kp0=0.6, ki0=0.0, kd0=0.0, kp_scale=0.18, ki_scale=0.0, kd_scale=0.0,
    error_range=3.0, error_rate_range=5.0, output_limit=2.0, integral_limit=20.0,
)
PAPER_HEADING_LOOP = FuzzyPidParams(
    kp0=4.0, ki0=0.0, kd0=3.0, kp_scale=1.2, ki_scale=0.0, kd_scale=0.9,
    error_range=math.pi / 2, error_rate_range=1.0, output_limit=1.0, integral_limit=1.0,
)


class PaperTracker:
    """The paper's controller: eq. 22 -> fuzzy PID -> v1, eq. 23 -> fuzzy PID -> v2.

    Args:
        distance_loop, heading_loop: The two loops' parameters.
        signed_distance: Eq. 22 has no sign, so the paper's tractor can only speed up. With
            ``True`` the distance is negative when the reference is behind the tractor and the
            heading error is then taken to the reversed bearing (``docs/paper_notes.md``).
        near_radius: Within this distance [m] the bearing of eq. 23 is undefined (and flips as
            the tractor passes the reference), so the heading error becomes the reference yaw
            minus the tractor yaw. 0 keeps eq. 23 everywhere.
        use_fuzzy: ``False`` freezes the gains at K0 (a plain PID, for comparison).
    """

    name = "paper"
    needs_path = False
    needs_joints = False  # eqs. 22-23 use the pose alone
    reverses = False  # eq. 22's distance loop has no notion of a direction of travel

    def __init__(
        self,
        distance_loop: FuzzyPidParams = PAPER_DISTANCE_LOOP,
        heading_loop: FuzzyPidParams = PAPER_HEADING_LOOP,
        *,
        signed_distance: bool = True,
        near_radius: float = 0.5,
        use_fuzzy: bool = True,
    ) -> None:
        self.distance_pid = SelfTuningFuzzyPid(distance_loop, use_fuzzy)
        self.heading_pid = SelfTuningFuzzyPid(heading_loop, use_fuzzy)
        self.signed_distance = signed_distance
        self.near_radius = near_radius

    def reset(self) -> None:
        self.distance_pid.reset()
        self.heading_pid.reset()

    def set_path(self, points: Sequence[tuple[float, float]]) -> None:
        """The paper's controller chases the timed reference only."""

    def step(self, state: VehicleState, ref: Reference, dt: float) -> TrackerOutput:
        errors = tracking_errors(state, ref)
        distance, heading = errors.distance, errors.heading
        if self.signed_distance and abs(heading) > math.pi / 2:
            distance, heading = -distance, wrap_angle(heading + math.pi)
        if errors.distance < self.near_radius:
            heading = errors.heading_to_path
        drive = self.distance_pid.step(distance, dt)
        steer = self.heading_pid.step(heading, dt)
        return TrackerOutput(
            drive.u,
            steer.u,
            {
                "distance_error": errors.distance,
                "heading_error": heading,  # what the heading loop is given (eq. 23, or the reference yaw near it)
                "cross_track_error": errors.cross_track,
                "along_track_error": errors.along_track,
                "distance_kp": drive.kp,
                "distance_ki": drive.ki,
                "distance_kd": drive.kd,
                "heading_kp": steer.kp,
                "heading_ki": steer.ki,
                "heading_kd": steer.kd,
            },
        )


# --- The improved fuzzy PID tracker (docs/controller.md) ------------------------------------


@dataclass(frozen=True)
class ImprovedParams:
    """Feedforward and feedback design of :class:`ImprovedTracker` (see docs/controller.md).

    Attributes:
        wheelbase: L [m], for phi = atan(L kappa).
        max_steer_angle: Steering limit [rad]; the target angle is clipped to it.
        max_steer_rate: Steering-rate limit [rad/s]; the command is clipped to it.
        steer_gain: Gain of the steering-angle loop v2 = phi_ff' + k (phi_target - phi) [1/s].
        preview: Look-ahead on the reference curvature that cancels the steering lag [s].
        speed_lead: Look-ahead on the reference speed that cancels the speed servo lag [s].
        min_speed: Speed below which the lateral gains stop growing as 1/v^2 [m/s].
        position_process_noise, heading_process_noise: How far the pose observer trusts its
            kinematic prediction (observer.py) [m/sqrt(s), rad/sqrt(s)].
        crab_process_noise, curvature_process_noise: How fast the observer lets the tyres'
            slip change: the crab angle [rad/sqrt(s)] and the curvature offset [1/m/sqrt(s)]
            it estimates (observer.py); the steering corrects both. 0: not estimated.
        degraded_sigma: Reported position sigma above which localisation counts as degraded
            (an RTK-float episode): the status says so [m].
        actuation_delay: The steering's dead time plus its lag time constant, as identified on
            the tractor (a steering step) [s]. The errors are taken that far ahead (tractor and
            reference predicted, the steering angle expected once the rates already commanded
            have acted: a Smith predictor, whose window is the delay plus the age of the
            measured angle, ``VehicleState.steer_age``), and the steering-angle loop's gain is held below
            3 / delay, so a slow steering does not make the loops oscillate. 0 (the default):
            an ideal actuator, the paper's world; a hydraulic steering needs 0.1-0.3 s
            (docs/plant.md; the realism profiles give the value identified for their tractor).
    """

    wheelbase: float = 2.0
    max_steer_angle: float = math.radians(35.0)
    max_steer_rate: float = 1.0
    steer_gain: float = 20.0
    preview: float = 0.05
    speed_lead: float = 0.04
    min_speed: float = 0.3
    position_process_noise: float = 0.01
    heading_process_noise: float = 0.005
    crab_process_noise: float = 0.005
    curvature_process_noise: float = 0.001
    degraded_sigma: float = 0.05
    actuation_delay: float = 0.0


# Along-track loop: e_s [m] -> speed correction [m/s]. Lateral loop: the composite lateral
# error e_c [m] -> curvature correction times v^2 [1/s^2] (Kp0 = omega^2 of the lateral dynamics).
IMPROVED_ALONG_LOOP = FuzzyPidParams(
    kp0=4.0, ki0=0.1, kd0=0.5, kp_scale=1.0, ki_scale=0.02, kd_scale=0.1,
    error_range=0.2, error_rate_range=0.2, output_limit=1.0, integral_limit=0.05,
)
# No integral on the lateral loop by default: with perfect state it only adds a slow mode
# after the start-up transient; a real tractor on a side slope wants a small one.
IMPROVED_LATERAL_LOOP = FuzzyPidParams(
    kp0=2.0, ki0=0.0, kd0=0.0, kp_scale=0.5, ki_scale=0.0, kd_scale=0.0,
    error_range=0.2, error_rate_range=0.2, output_limit=3.0, integral_limit=0.5,
)
LATERAL_DAMPING = 1.0  # zeta of the lateral error dynamics
STEER_GAP_FREE = 0.05  # [rad] steering-angle gap below which the speed is not reduced
STEER_GAP_STOP = 0.25  # [rad] further gap at which the tractor waits for its steering
MAX_STEER_AGE = 0.5  # [s] the oldest steering angle whose in-flight commands are kept (past the joints' timeout)
STEER_GAIN_DELAY = 3.0  # steering-angle loop gain x actuation delay, at most (phase margin with the delay)
SPEED_POWER = 2  # v1 ~ cos^2(e_psi): slow while the heading is far off (see step)


class ImprovedTracker:
    """The self-tuning fuzzy PID kept at the core, with what removes the paper's lag.

    * Path-relative errors: along-track e_s, cross-track e_y, heading e_psi against the
      reference pose (instead of eq. 22's distance and eq. 23's bearing).
    * Speed: v1 = (v_ref(t + lead) + PID_s(e_s)) (1 - kappa e_y) cos^2(e_psi).
    * Steering: kappa = kappa_ref(t + preview) - PID_y(e_c) / v^2 with the composite error
      e_c = l (atan(e_y / l) + sin(e_psi + beta)), l = 2 zeta v / omega, so that the lateral
      error obeys e'' + 2 zeta omega e' + omega^2 e = 0 at every speed (gain scheduling,
      omega^2 = Kp0); then phi_target = atan(L (kappa - dkappa)) and
      v2 = phi_ref' + k (phi_target - phi). beta (crab) and dkappa (the slip's curvature) are
      the observer's estimates of the tyres' slip: 0 where nothing slips.
    """

    name = "improved"
    needs_path = False
    needs_joints = True
    reverses = True

    def __init__(
        self,
        params: ImprovedParams = ImprovedParams(),
        along_loop: FuzzyPidParams = IMPROVED_ALONG_LOOP,
        lateral_loop: FuzzyPidParams = IMPROVED_LATERAL_LOOP,
        use_fuzzy: bool = True,
    ) -> None:
        self.params = params
        self.observer = PoseObserver(ObserverParams(params.position_process_noise, params.heading_process_noise,
                                                    params.crab_process_noise, params.curvature_process_noise))
        self.along_pid = SelfTuningFuzzyPid(along_loop, use_fuzzy)
        self.lateral_pid = SelfTuningFuzzyPid(lateral_loop, use_fuzzy)
        self.omega = math.sqrt(lateral_loop.kp0) if lateral_loop.kp0 > 0 else 1.0
        self.direction = 1  # of travel: the sign of the last moving reference (-1: reversing)
        self.reset()

    def reset(self) -> None:
        self.along_pid.reset()
        self.lateral_pid.reset()
        self.observer.reset()
        self._sent: deque[float] = deque()  # steering rates commanded within the actuation delay
        self._previous: Reference | None = None
        self._curvature_rate = 0.0
        self._acceleration = 0.0

    def set_path(self, points: Sequence[tuple[float, float]]) -> None:
        """Tracks the timed reference; the path is not needed."""

    def _update_reference_rates(self, ref: Reference) -> None:
        previous = self._previous
        if previous is not None and ref.stamp > previous.stamp:
            elapsed = ref.stamp - previous.stamp
            self._curvature_rate = (ref.curvature - previous.curvature) / elapsed
            self._acceleration = (ref.speed - previous.speed) / elapsed
        if previous is None or ref.stamp != previous.stamp:
            self._previous = ref

    def estimate(self, state: VehicleState, ref: Reference) -> VehicleState:
        """The pose the errors are taken from: the observer's estimate at the odometry's stamp,
        weighed by the reported covariance, predicted to the reference's stamp (the latency)."""
        curvature = math.tan(state.steer_angle) / self.params.wheelbase
        self.observer.update(Pose(state.x, state.y, state.yaw), state.stamp, state.position_variance,
                             state.yaw_variance, state.speed, curvature)
        pose = self.observer.at(ref.stamp)
        # state._replace(x=pose.x, y=pose.y, yaw=pose.yaw), built directly (every tick); the
        # fields after the pose are passed on whatever they are, so none can be dropped
        return VehicleState(pose.x, pose.y, pose.yaw, *state[3:])

    def step(self, state: VehicleState, ref: Reference, dt: float) -> TrackerOutput:
        p = self.params
        self._update_reference_rates(ref)
        sigma = math.sqrt(max(state.position_variance, 0.0))
        # The cross-track error as the localisation measures it: what the lateral integral (off
        # by default) accumulates. Not e_c, which can be zero with an offset (a heading-like
        # bias turns into e_y = -l sin(bias)); not the observer's estimate, whose model errors
        # would be integrated too; the integral averages the noise. It holds while the
        # localisation is degraded (RTK float).
        measured_offset = (math.sin(ref.yaw) * (ref.x - state.x) - math.cos(ref.yaw) * (ref.y - state.y)
                           if sigma <= p.degraded_sigma else 0.0)
        state = self.estimate(state, ref)
        crab, curvature_offset = self.observer.crab, self.observer.curvature_offset  # the tyres' slip
        steer_gain = p.steer_gain
        if p.actuation_delay > 0.0:
            # A Smith predictor for the steering: the angle it will have once the rate
            # commands already sent have acted (their sum over the delay), and the tractor and
            # reference where they will be by then; the loops close on those, not on the past.
            # Rates sent within the delay before the angle was measured have not acted on it
            # either: the window reaches back the delay plus the measurement's age (a joint state
            # sent at 10 Hz, e.g. the ISOBUS machine info, is up to 0.1 s old).
            window = int((p.actuation_delay + max(state.steer_age, 0.0)) / dt + 1e-9)
            in_flight = sum(itertools.islice(reversed(self._sent), window)) * dt
            expected = state.steer_angle + in_flight
            ahead = predict(Pose(state.x, state.y, state.yaw), state.speed,
                            math.tan(expected) / p.wheelbase + curvature_offset, p.actuation_delay, crab)
            state = state._replace(x=ahead.x, y=ahead.y, yaw=ahead.yaw, steer_angle=expected)
            target = predict(Pose(ref.x, ref.y, ref.yaw), ref.speed, ref.curvature, p.actuation_delay)
            ref = ref._replace(x=target.x, y=target.y, yaw=target.yaw)
            steer_gain = min(steer_gain, STEER_GAIN_DELAY / p.actuation_delay)
        errors = tracking_errors(state, ref)
        e_s, e_y = errors.along_track, errors.cross_track
        e_psi = -errors.heading_to_path  # tractor yaw - reference yaw
        # Speed: feedforward of the reference speed a servo lag ahead, plus the along-track loop.
        along = self.along_pid.step(e_s, dt)
        v_ff = ref.speed + self._acceleration * p.speed_lead
        # Along the path the tractor progresses at v cos(e_psi) / (1 - kappa e_y); dividing by
        # cos(e_psi) would speed it up while it turns towards the path. Multiplying by cos^2
        # instead changes v only to second order in e_psi, and slows the tractor while its
        # heading is far off, so it drives less far before the steering has turned it.
        drive = (v_ff + along.u) * (1.0 - ref.curvature * e_y) * max(math.cos(e_psi), 0.0) ** SPEED_POWER
        # Steering: curvature feedforward with preview, lateral loop scheduled with 1/v^2.
        v = max(abs(ref.speed), abs(state.speed), p.min_speed)
        # Composite lateral error l (atan(e_y / l) + sin(e_psi)), l = 2 zeta v / omega: for small
        # errors e_y + l e_psi (the linear design); for large ones the approach angle to the path
        # stays below 90 deg, so a big initial offset does not end in saturated overshoot.
        look = 2.0 * LATERAL_DAMPING * v / self.omega
        if ref.speed != 0.0:
            self.direction = 1 if ref.speed > 0.0 else -1
        if self.direction < 0:
            # Reversing: e_y' = v sin(e_psi) with v < 0, so e_y + l e_psi damps e_y only with
            # l = 2 zeta v / omega signed; e_y'' = v^2 (kappa - kappa_ref) keeps its sign, so
            # the curvature law below is the same (docs/controller.md, "Reversing").
            look = -look
        # The heading term is the course error (heading plus crab): e_y' = v sin(course error),
        # so e_c = 0 means e_y -> 0 even while the tractor crabs on a slope.
        composite = look * (math.atan(e_y / look) + math.sin(e_psi + crab))
        lateral = self.lateral_pid.step(composite, dt, integrand=measured_offset)
        kappa_ff = ref.curvature + self._curvature_rate * p.preview
        kappa = kappa_ff - lateral.u / (v * v)
        phi_target = math.atan(p.wheelbase * (kappa - curvature_offset))  # the slip's curvature cancelled
        phi_target = min(max(phi_target, -p.max_steer_angle), p.max_steer_angle)
        L = p.wheelbase
        phi_rate_ff = L * self._curvature_rate / (1.0 + (L * ref.curvature) ** 2)
        steer = phi_rate_ff + steer_gain * (phi_target - state.steer_angle)
        steer = min(max(steer, -p.max_steer_rate), p.max_steer_rate)
        if p.actuation_delay > 0.0:
            self._sent.append(steer)
            while len(self._sent) * dt > p.actuation_delay + MAX_STEER_AGE + 1e-9:
                self._sent.popleft()
        # Do not outrun the steering: while the wheels are far from the angle the path needs
        # (start-up, a large correction), slow down; in normal tracking the gap is far below
        # STEER_GAP_FREE and the speed is untouched.
        gap = abs(phi_target - state.steer_angle) - STEER_GAP_FREE
        if gap > 0.0:
            drive *= max(0.0, 1.0 - gap / STEER_GAP_STOP)
        return TrackerOutput(
            drive,
            steer,
            {
                "distance_error": errors.distance,
                "heading_error": errors.heading_to_path,  # what this mode uses: reference yaw - yaw
                "cross_track_error": e_y,
                "along_track_error": e_s,
                "lateral_error": composite,  # e_c, the lateral loop's input
                "crab_angle": crab,
                "curvature_offset": curvature_offset,
                "along_kp": along.kp,
                "along_ki": along.ki,
                "along_kd": along.kd,
                "lateral_kp": lateral.kp,
                "lateral_ki": lateral.ki,
                "lateral_kd": lateral.kd,
                "position_sigma": sigma,
                "localisation_degraded": int(sigma > p.degraded_sigma),
            },
        )
