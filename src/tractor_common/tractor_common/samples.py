"""What travels on the topics, as small immutable records the node logic works with.

The message-conversion layer (:mod:`tractor_common.messages`) turns these into ROS messages
and back; the node logic never sees a message class. The records made at every step are
named tuples rather than frozen dataclasses: a run makes hundreds of thousands of them and a
named tuple is built three times faster (``_replace`` gives a changed copy).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, NamedTuple


class OdometrySample(NamedTuple):
    """Pose of the rear-axle centre in ``odom`` and its velocities (``/tractor/odom``)."""

    stamp_ns: int
    x: float  # [m]
    y: float  # [m]
    yaw: float  # [rad]
    speed: float  # rear-wheel speed v1 [m/s]
    yaw_rate: float  # [rad/s]
    position_variance: float = 0.0  # of x and of y, as the localisation reports it [m^2]
    yaw_variance: float = 0.0  # [rad^2]

    def is_finite(self) -> bool:
        isfinite = math.isfinite
        return isfinite(self.x) and isfinite(self.y) and isfinite(self.yaw) and isfinite(self.speed) and isfinite(self.yaw_rate)


class JointSample(NamedTuple):
    """Steering and wheel joints (``/tractor/joint_states``)."""

    stamp_ns: int
    steer_angle: float  # front-wheel steering angle phi [rad]
    steer_rate: float  # [rad/s]
    wheel_speed: float  # rear-wheel angular speed [rad/s]


class ReferenceSample(NamedTuple):
    """The timed reference of eqs. 15-21 at ``stamp_ns`` (``/tractor/reference`` and its twist)."""

    stamp_ns: int
    x: float  # [m]
    y: float  # [m]
    yaw: float  # path tangent heading [rad]
    speed: float = 0.0  # [m/s]
    curvature: float = 0.0  # [1/m], positive turning left

    def is_finite(self) -> bool:
        isfinite = math.isfinite
        return isfinite(self.x) and isfinite(self.y) and isfinite(self.yaw) and isfinite(self.speed) and isfinite(self.curvature)


class PathSample(NamedTuple):
    """The planned path (``/tractor/planned_path``): its stamp and (x, y, yaw) rows."""

    stamp_ns: int
    poses: Any  # (N, 3) rows of x [m], y [m], yaw [rad]


class DriveCommand(NamedTuple):
    """The controller's two outputs: rear-wheel speed and front-wheel steering rate."""

    drive: float  # v1 [m/s]
    steer: float  # v2 [rad/s]


@dataclass(frozen=True)
class StatusReport:
    """One ``/tractor/controller/status`` entry: a level, a sentence and named values."""

    stamp_ns: int
    level: str  # "ok", "warn" or "error"
    message: str
    values: dict[str, float | int | str] = field(default_factory=dict)


class CommandRecord(NamedTuple):
    """One command the controller published and what it was computed from
    (``/tractor/controller/command_log``): enough to recompute it exactly from a bag.

    ``source`` is ``"odometry"`` for the command that answers the odometry message stamped
    ``odom_stamp_ns``, or ``"watchdog"`` for a zero command sent while odometry is stale.
    A stamp of -1 means that input had not arrived. ``sequence`` counts the commands the
    controller computed before this one (0: its first), so a bag that misses some says so
    (-1: a log written before it was recorded). ``engaged`` and ``parameters_revision`` say
    which state of the controller computed it (engage / disengage, live parameter changes);
    ``commanded_angle`` the angle its earlier steering rates asked for, the one state of the
    controller that sums its whole history (so a replay after a gap in the log is exact).
    """

    command: DriveCommand
    source: str  # "odometry" | "watchdog"
    receive_ns: int  # controller clock when it was computed
    odom_stamp_ns: int = -1
    joints_stamp_ns: int = -1
    reference_stamp_ns: int = -1
    twist_stamp_ns: int = -1
    sequence: int = -1
    engaged: bool = True  # False: a zero command of the disengaged controller
    parameters_revision: int = 0  # the live parameter change it was computed under (0: start-up values)
    commanded_angle: float | None = None  # [rad] the steering angle the rates sent before it ask for (None: not anchored yet)

    @property
    def stamp_ns(self) -> int:
        """The header stamp: the odometry answered, or the controller clock for the watchdog."""
        return self.odom_stamp_ns if self.source == "odometry" else self.receive_ns
