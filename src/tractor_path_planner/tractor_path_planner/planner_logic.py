"""What the planner node does, without ROS: build the trajectory and say where the reference is."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from tractor_common.angles import NS_PER_S, seconds_to_ns
from tractor_common.errors import ScenarioError
from tractor_common.params import ParamSpec, ParamValue, tractor_parameter
from tractor_common.samples import ReferenceSample
from tractor_common.scenario import Scenario
from tractor_path_planner.timed_path import TimedPath, timed_path
from tractor_path_planner.trajectory import (
    DEFAULT_FEASIBILITY_MARGIN,
    Trajectory,
    build_trajectory,
    max_curvature_step,
)

PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec("scenario_file", "", "Scenario YAML (waypoints, v_max, a_max, blend); required"),
    ParamSpec("publish_rate", 50.0, "Rate of /tractor/reference", "Hz", 0.0, 1000.0, min_exclusive=True),
    ParamSpec("start_delay", 0.0, "Time from the planner's first tick to the trajectory's start", "s", 0.0, 3600.0),
    ParamSpec("feasible_blends", False, "Lengthen every blend until the tractor can follow it"),
    ParamSpec("feasibility_margin", DEFAULT_FEASIBILITY_MARGIN, "Share of the curvature limit feasible blends may use", "", 0.0, 1.0, min_exclusive=True),
    tractor_parameter("wheelbase"),
    tractor_parameter("max_steer_angle"),
    tractor_parameter("max_steer_rate"),
    tractor_parameter("max_speed"),
    ParamSpec("blend_entry_time", 0.1, "Time the steering may take to reach a blend's entry curvature (0: no limit)", "s", 0.0, 10.0),
    ParamSpec("path_spacing", 0.5, "Spacing of /tractor/planned_path on straight parts", "m", 0.0, 100.0, min_exclusive=True),
    ParamSpec("blend_spacing", 0.02, "Spacing of /tractor/planned_path in blends", "m", 0.0, 10.0, min_exclusive=True),
    ParamSpec("settle_time", 10.0, "Time after the trajectory's end for the tractor to arrive and stop (the run's end)", "s", 0.0, 3600.0),
    ParamSpec("run_duration", 0.0, "Length of the run from the planner's start (0: trajectory + settle_time)", "s", 0.0, 1e6),
    ParamSpec("wait_for_subscribers", 0, "ROS node: publish nothing (and start no trajectory) until /tractor/reference and /tractor/reference_twist each have this many subscribers", "", 0, 100),
    ParamSpec("exit_when_done", False, "ROS node: exit (status 0) when the run is over, so a launcher can stop and close the bag"),
    ParamSpec("wait_for_engage", False, "Start the reference's clock when the controller is engaged (/tractor/engaged), not at the first tick; a disengagement holds the reference until the next engagement"),
)


@dataclass(frozen=True)
class PlannerConfig:
    publish_rate: float  # [Hz]
    start_delay: float  # [s]
    feasible_blends: bool
    feasibility_margin: float
    min_turning_radius: float  # [m]
    max_curvature_step: float  # [1/m]
    path_spacing: float  # [m]
    blend_spacing: float  # [m]
    scenario_file: str
    max_speed: float = 3.0  # [m/s] the tractor's, to refuse a faster scenario
    settle_time: float = 10.0  # [s]
    run_duration: float = 0.0  # [s], 0: trajectory + settle_time
    exit_when_done: bool = False
    wait_for_subscribers: int = 0
    wait_for_engage: bool = False

    @classmethod
    def from_parameters(cls, values: Mapping[str, ParamValue]) -> PlannerConfig:
        return cls(
            publish_rate=float(values["publish_rate"]),
            start_delay=float(values["start_delay"]),
            feasible_blends=bool(values["feasible_blends"]),
            feasibility_margin=float(values["feasibility_margin"]),
            min_turning_radius=float(values["wheelbase"]) / math.tan(float(values["max_steer_angle"])),
            max_curvature_step=max_curvature_step(
                float(values["wheelbase"]), float(values["max_steer_rate"]), float(values["blend_entry_time"])
            ),
            path_spacing=float(values["path_spacing"]),
            blend_spacing=float(values["blend_spacing"]),
            scenario_file=str(values["scenario_file"]),
            max_speed=float(values["max_speed"]),
            settle_time=float(values["settle_time"]),
            run_duration=float(values["run_duration"]),
            exit_when_done=bool(values["exit_when_done"]),
            wait_for_subscribers=int(values["wait_for_subscribers"]),
            wait_for_engage=bool(values.get("wait_for_engage", False)),  # absent from older bags' identity
        )

    @property
    def publish_period_ns(self) -> int:
        return seconds_to_ns(1.0 / self.publish_rate)


class PlannerLogic:
    """Publishes the reference of the trajectory, whose clock starts at the first tick (with
    ``wait_for_engage``: at the first tick after the controller's engagement)."""

    def __init__(self, scenario: Scenario, config: PlannerConfig) -> None:
        if scenario.v_max > config.max_speed:
            raise ScenarioError(
                f"{scenario.source}: 'v_max': {scenario.v_max:g} m/s is faster than the tractor's max_speed "
                f"{config.max_speed:g} m/s; lower v_max or raise max_speed (under /** in the parameter file)"
            )
        self.scenario = scenario
        self.config = config
        self.trajectory: Trajectory | TimedPath
        if scenario.segments:  # a planned field: the general timed path
            self.trajectory, self.issues = timed_path(scenario), []
        else:
            self.trajectory, self.issues = build_trajectory(
                scenario,
                min_turning_radius=config.min_turning_radius,
                feasible_blends=config.feasible_blends,
                margin=config.feasibility_margin,
                curvature_step=config.max_curvature_step,
            )
        self.origin_ns: int | None = None
        self.started_ns: int | None = None
        self.engaged = False  # the controller's last /tractor/engaged (read with wait_for_engage)
        self.paused_ns: int | None = None  # when a disengagement stopped the reference's clock

    @property
    def blend_half_lengths(self) -> list[float]:
        """The half-length of every corner's blend [m], as planned."""
        return [corner.half_length for corner in self.trajectory.corners]

    @property
    def warnings(self) -> list[str]:
        """One sentence per corner the tractor cannot follow (empty when feasible)."""
        return [f"{self.scenario.source}: {issue.message}" for issue in self.issues]

    def start(self, now_ns: int) -> None:
        """Fix the trajectory's time origin (called by the first tick, or explicitly). With
        ``wait_for_engage`` the origin is the first tick after the controller is engaged, and
        the clock stops while it is disengaged (the reference holds, at rest)."""
        if not self.config.wait_for_engage:
            if self.origin_ns is None:
                self._begin(now_ns)
            return
        if self.origin_ns is None:
            if self.engaged:
                self._begin(now_ns)
        elif self.engaged and self.paused_ns is not None:  # resume where the clock stopped
            self.origin_ns += now_ns - self.paused_ns
            assert self.started_ns is not None
            self.started_ns += now_ns - self.paused_ns
            self.paused_ns = None
        elif not self.engaged and self.paused_ns is None:
            self.paused_ns = now_ns

    def _begin(self, now_ns: int) -> None:
        self.started_ns = now_ns
        self.origin_ns = now_ns + seconds_to_ns(self.config.start_delay)

    def on_engaged(self, engaged: bool) -> None:
        """``/tractor/engaged``: the planner's next tick starts, stops or resumes the clock."""
        self.engaged = bool(engaged)

    def _clock_ns(self, now_ns: int) -> int:
        """``now_ns`` on the reference's clock: held at the pause while disengaged."""
        return now_ns if self.paused_ns is None else self.paused_ns

    @property
    def run_duration(self) -> float:
        """How long a run lasts from the planner's start [s]: ``run_duration``, or the start
        delay, the trajectory and ``settle_time`` for the tractor to arrive and stop."""
        if self.config.run_duration > 0.0:
            return self.config.run_duration
        return self.whole_run_duration

    @property
    def whole_run_duration(self) -> float:
        """The start delay, the trajectory and ``settle_time`` [s]: a run this long (or longer)
        is checked for reaching its goal."""
        return self.config.start_delay + self.trajectory.duration + self.config.settle_time

    def done(self, now_ns: int) -> bool:
        """True once the run is over (see :attr:`run_duration`)."""
        self.start(now_ns)
        if self.started_ns is None:
            return False  # waiting for the engagement
        return self._clock_ns(now_ns) - self.started_ns >= seconds_to_ns(self.run_duration)

    def trajectory_time(self, now_ns: int) -> float:
        """Seconds since the trajectory started (negative before), on the reference's clock."""
        self.start(now_ns)
        if self.origin_ns is None:
            return -self.config.start_delay  # waiting for the engagement: the start
        return (self._clock_ns(now_ns) - self.origin_ns) / NS_PER_S

    def reference(self, now_ns: int) -> ReferenceSample:
        """The reference sample stamped ``now_ns``."""
        point = self.trajectory.reference_at(self.trajectory_time(now_ns))
        speed = point.speed if self.paused_ns is None else 0.0  # held while disengaged
        return ReferenceSample(now_ns, point.x, point.y, point.yaw, speed, point.curvature)

    def planned_path(self) -> np.ndarray:
        """(N, 3) rows of x, y, yaw for /tractor/planned_path."""
        return self.trajectory.geometric_path(self.config.path_spacing, self.config.blend_spacing)
