"""What the planner node does, without ROS: build the trajectory and say where the reference is."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from tractor_common.angles import NS_PER_S, seconds_to_ns
from tractor_common.params import ParamSpec, ParamValue
from tractor_common.samples import ReferenceSample
from tractor_common.scenario import Scenario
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
    ParamSpec("wheelbase", 2.0, "Tractor wheelbase L, for the turning radius", "m", 0.0, 20.0, min_exclusive=True),
    ParamSpec("max_steer_angle", math.radians(35.0), "Tractor steering limit, for the turning radius", "rad", 0.0, 1.5, min_exclusive=True),
    ParamSpec("max_steer_rate", 1.0, "Tractor steering-rate limit, for the blend's entry curvature", "rad/s", 0.0, 20.0, min_exclusive=True),
    ParamSpec("blend_entry_time", 0.1, "Time the steering may take to reach a blend's entry curvature (0: no limit)", "s", 0.0, 10.0),
    ParamSpec("path_spacing", 0.5, "Spacing of /tractor/planned_path on straight parts", "m", 0.0, 100.0, min_exclusive=True),
    ParamSpec("blend_spacing", 0.02, "Spacing of /tractor/planned_path in blends", "m", 0.0, 10.0, min_exclusive=True),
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
        )

    @property
    def publish_period_ns(self) -> int:
        return seconds_to_ns(1.0 / self.publish_rate)


class PlannerLogic:
    """Publishes the reference of the trajectory, whose clock starts at the first tick."""

    def __init__(self, scenario: Scenario, config: PlannerConfig) -> None:
        self.scenario = scenario
        self.config = config
        self.trajectory: Trajectory
        self.trajectory, self.issues = build_trajectory(
            scenario,
            min_turning_radius=config.min_turning_radius,
            feasible_blends=config.feasible_blends,
            margin=config.feasibility_margin,
            curvature_step=config.max_curvature_step,
        )
        self.origin_ns: int | None = None

    @property
    def warnings(self) -> list[str]:
        """One sentence per corner the tractor cannot follow (empty when feasible)."""
        return [f"{self.scenario.source}: {issue.message}" for issue in self.issues]

    def start(self, now_ns: int) -> None:
        """Fix the trajectory's time origin (called by the first tick, or explicitly)."""
        if self.origin_ns is None:
            self.origin_ns = now_ns + seconds_to_ns(self.config.start_delay)

    def trajectory_time(self, now_ns: int) -> float:
        """Seconds since the trajectory started (negative before)."""
        self.start(now_ns)
        assert self.origin_ns is not None
        return (now_ns - self.origin_ns) / NS_PER_S

    def reference(self, now_ns: int) -> ReferenceSample:
        """The reference sample stamped ``now_ns``."""
        point = self.trajectory.reference_at(self.trajectory_time(now_ns))
        return ReferenceSample(now_ns, point.x, point.y, point.yaw, point.speed, point.curvature)

    def planned_path(self) -> np.ndarray:
        """(N, 3) rows of x, y, yaw for /tractor/planned_path."""
        return self.trajectory.geometric_path(self.config.path_spacing, self.config.blend_spacing)
