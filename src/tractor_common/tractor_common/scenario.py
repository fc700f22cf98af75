"""Scenario files: the waypoints, speed limits and initial pose of one run.

A scenario is one YAML file in ``config/scenarios/``; a user adds a scenario by adding a file::

    name: curve
    description: Two straight lines joined by a blended corner (paper, Fig. 12).
    initial_pose: {x: 0.0, y: 0.0, yaw: 1.5707963267948966}   # [m], [m], [rad]
    v_max: 1.0               # [m/s]
    a_max: 1.0               # [m/s^2]
    blend_half_length: 2.0   # [m], distance from a corner to where its blend starts
    waypoints: [[0, 0], [30, 20], [60, 0]]   # [m] in the odom frame

A start off the line (an acquisition: the engage of an autosteer beside its line) is given
relative to the path's first pose instead of ``initial_pose`` (one or the other)::

    start: {offset: 0.85, heading_error: 0.0, speed: 1.35}   # [m] left of the path, [rad], [m/s]

The tractor then starts ``offset`` to the left of the path's first point (negative: right),
heading ``heading_error`` from the path's first direction (positive: counter-clockwise), rolling
at ``speed`` with the controller engaged; the planner's reference starts at that speed too.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from dataclasses import field as dataclass_field
from pathlib import Path
from typing import Any

from tractor_common.errors import ScenarioError

Point = tuple[float, float]

_REQUIRED = ("waypoints", "v_max", "a_max")
_OPTIONAL = ("name", "description", "initial_pose", "start", "blend_half_length", "segments", "field", "cusp_steering")
_START_KEYS = ("offset", "heading_error", "speed")
# A planned path (``tractor-sil plan``): rows of a segment's kind, index, start x [m], y [m],
# yaw [rad], length [m], curvature at its start and end [1/m] and speed limit [m/s]
# (tractor_path_planner.segments); the waypoints are then the path's start and end. A plan that
# reverses adds a 10th column, the direction (+1 forward, -1 reverse), to every row, and
# ``cusp_steering: {wheelbase: m, steer_rate: rad/s}``, what sizes the stop at each cusp
# (tractor_path_planner.timed_path).
SEGMENT_KINDS = ("swath", "turn", "headland", "transition")
SegmentRow = tuple  # (kind, index, x, y, yaw, length, k0, k1, speed[, direction])
DEFAULT_BLEND_HALF_LENGTH = 2.0  # [m]


@dataclass(frozen=True)
class Pose2D:
    """A planar pose in the odom frame: position [m] and yaw [rad]."""

    x: float
    y: float
    yaw: float


@dataclass(frozen=True)
class StartOffset:
    """Where a run starts relative to the path's first pose (a line acquisition).

    Attributes:
        offset: Lateral offset [m], positive left of the path's start direction.
        heading_error: The tractor's yaw minus the path's start yaw [rad], positive CCW.
        speed: The tractor's speed at the start [m/s] (>= 0; the reference starts with it).
    """

    offset: float = 0.0
    heading_error: float = 0.0
    speed: float = 0.0

    def pose_from(self, path_start: Pose2D) -> Pose2D:
        """The start pose: ``offset`` along the left normal of ``path_start``, yaw turned by
        ``heading_error``."""
        normal_x, normal_y = -math.sin(path_start.yaw), math.cos(path_start.yaw)
        return Pose2D(path_start.x + self.offset * normal_x, path_start.y + self.offset * normal_y,
                      path_start.yaw + self.heading_error)


@dataclass(frozen=True)
class Scenario:
    """One validated scenario (see the module docstring for the file format)."""

    name: str
    waypoints: tuple[Point, ...]
    v_max: float  # [m/s]
    a_max: float  # [m/s^2]
    blend_half_length: float = DEFAULT_BLEND_HALF_LENGTH  # [m]
    initial_pose: Pose2D = Pose2D(0.0, 0.0, math.pi / 2)
    description: str = ""
    source: str = "<memory>"
    segments: tuple[SegmentRow, ...] = ()  # a planned path (empty: the paper's waypoint path)
    field: dict[str, Any] | None = dataclass_field(default=None, compare=False, hash=False)  # the plan's field
    cusp_steering: tuple[float, float] | None = None  # (wheelbase [m], steer_rate [rad/s]) of a plan that reverses
    start: StartOffset | None = None  # a start off the line; initial_pose is then its pose (with_start)

    def __post_init__(self) -> None:
        validate_geometry(self.waypoints, self.blend_half_length, self.source)
        for field in ("v_max", "a_max"):
            value = getattr(self, field)
            if not (math.isfinite(value) and value > 0.0):
                raise ScenarioError(f"{self.source}: '{field}': expected a number > 0, got {value!r}")
        if self.start is not None:
            check_start(self.start, self.v_max, lambda name: f"{self.source}: 'start.{name}'")

    @property
    def path_start(self) -> Pose2D:
        """The path's first pose: its first point and direction (a planned path's first segment)."""
        if self.segments:
            row = self.segments[0]
            return Pose2D(float(row[2]), float(row[3]), float(row[4]))
        (ax, ay), (bx, by) = self.waypoints[0], self.waypoints[1]
        return Pose2D(float(ax), float(ay), math.atan2(by - ay, bx - ax))

    def with_start(self, start: StartOffset) -> Scenario:
        """This scenario started at ``start`` (its initial pose replaced by the start's)."""
        return replace(self, start=start, initial_pose=start.pose_from(self.path_start))

    @property
    def start_speed(self) -> float:
        """The tractor's and the reference's speed at the start [m/s] (0: from rest)."""
        return 0.0 if self.start is None else self.start.speed

    @property
    def length(self) -> float:
        """Length of the waypoint polyline [m] (blends shorten the driven path a little), or of
        the planned path's segments."""
        if self.segments:
            return sum(row[5] for row in self.segments)
        return sum(math.dist(a, b) for a, b in zip(self.waypoints, self.waypoints[1:]))


def check_start(start: StartOffset, v_max: float, label: Callable[[str], str]) -> None:
    """Raise :class:`ScenarioError` unless ``start`` is finite, its heading error within
    +-90 deg and its speed in [0, v_max]; ``label(field)`` names the field in the message (a
    file's key, a command line's option)."""
    for name in _START_KEYS:
        value = getattr(start, name)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ScenarioError(f"{label(name)}: expected a finite number, got {value!r}")
    if abs(start.heading_error) >= math.pi / 2:
        raise ScenarioError(f"{label('heading_error')}: expected a number in (-pi/2, pi/2) [rad] "
                            f"(the tractor heads along its line), got {start.heading_error!r}")
    if not 0.0 <= start.speed <= v_max:
        raise ScenarioError(f"{label('speed')}: expected a number in [0, {v_max:g}] [m/s] (0 to the scenario's "
                            f"v_max), got {start.speed!r}")


def validate_geometry(waypoints: Sequence[Point], blend_half_length: float, where: str) -> None:
    """Raise :class:`ScenarioError` unless the waypoints and blend can form a path.

    A blend of half-length ``l1`` starts ``l1`` before a corner and ends ``l1`` after it
    (eqs. 18-21), so it must fit in half of each segment it touches (the whole of the first
    and last segment's free end), and two blends may not overlap.
    """
    if len(waypoints) < 2:
        raise ScenarioError(f"{where}: 'waypoints': expected at least 2 points, got {len(waypoints)}")
    for index, point in enumerate(waypoints):
        if len(point) != 2 or not all(
            isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c)
            for c in point
        ):
            raise ScenarioError(
                f"{where}: 'waypoints[{index}]': expected [x, y] with finite numbers [m], got {point!r}"
            )
    for index, (a, b) in enumerate(zip(waypoints, waypoints[1:])):
        if math.dist(a, b) < 1e-6:
            raise ScenarioError(
                f"{where}: 'waypoints[{index + 1}]': repeats waypoint {index} {tuple(a)}; "
                "consecutive waypoints must differ"
            )
    if not (math.isfinite(blend_half_length) and blend_half_length >= 0.0):
        raise ScenarioError(
            f"{where}: 'blend_half_length': expected a number >= 0 [m], got {blend_half_length!r}"
        )
    lengths = [math.dist(a, b) for a, b in zip(waypoints, waypoints[1:])]
    for corner in range(1, len(waypoints) - 1):
        (ax, ay), (bx, by), (cx, cy) = waypoints[corner - 1], waypoints[corner], waypoints[corner + 1]
        turn = abs(math.atan2((bx - ax) * (cy - by) - (by - ay) * (cx - bx), (bx - ax) * (cx - bx) + (by - ay) * (cy - by)))
        if turn > math.radians(179.0):
            raise ScenarioError(
                f"{where}: 'waypoints[{corner}]': the path turns back on itself there "
                f"({math.degrees(turn):.1f} deg); a blend cannot join opposite directions"
            )
        before, after = lengths[corner - 1], lengths[corner]
        room_before = before if corner == 1 else before / 2
        room_after = after if corner == len(waypoints) - 2 else after / 2
        if blend_half_length > min(room_before, room_after):
            raise ScenarioError(
                f"{where}: 'blend_half_length': {blend_half_length:g} m is longer than corner "
                f"{corner} at {tuple(waypoints[corner])} allows ({min(room_before, room_after):g} m)"
            )


def load_scenario(path: Path | str) -> Scenario:
    """Read and validate one scenario file; every problem names the file and the field."""
    from tractor_common.yaml_file import read_yaml

    path = Path(path)
    return _scenario_from_document(read_yaml(path, "scenario file", ScenarioError), str(path), path.stem)


def scenario_from_text(text: str, where: str, default_name: str = "scenario") -> Scenario:
    """A scenario from the text of a scenario file (e.g. the copy a bag carries)."""
    from tractor_common.yaml_file import parse_yaml

    return _scenario_from_document(parse_yaml(text, where, ScenarioError), where, default_name)


def _scenario_from_document(document: Any, where: str, default_name: str) -> Scenario:
    if not isinstance(document, dict):
        raise ScenarioError(f"{where}: expected a mapping with keys {', '.join(_REQUIRED)}")
    unknown = sorted(set(document) - set(_REQUIRED) - set(_OPTIONAL))
    if unknown:
        raise ScenarioError(
            f"{where}: unknown key '{unknown[0]}' (allowed: {', '.join(_REQUIRED + _OPTIONAL)})"
        )
    missing = [key for key in _REQUIRED if key not in document]
    if missing:
        raise ScenarioError(f"{where}: missing key '{missing[0]}'")
    raw_points = document["waypoints"]
    if not isinstance(raw_points, list):
        raise ScenarioError(f"{where}: 'waypoints': expected a list of [x, y] pairs [m]")
    points = []
    for index, point in enumerate(raw_points):
        if not isinstance(point, (list, tuple)):
            raise ScenarioError(f"{where}: 'waypoints[{index}]': expected [x, y], got {point!r}")
        points.append(tuple(point))
    scenario = Scenario(
        name=_string(document.get("name", default_name), "name", where),
        waypoints=tuple(points),  # type: ignore[arg-type]  # checked in __post_init__
        v_max=_number(document["v_max"], "v_max", where),
        a_max=_number(document["a_max"], "a_max", where),
        blend_half_length=_number(
            document.get("blend_half_length", DEFAULT_BLEND_HALF_LENGTH), "blend_half_length", where
        ),
        initial_pose=_pose(document.get("initial_pose"), where),
        start=_start(document, where),
        description=_string(document.get("description", ""), "description", where),
        source=where,
        segments=_segments(document.get("segments", []), where),
        field=_field_block(document.get("field"), where),
        cusp_steering=_cusp_steering(document.get("cusp_steering"), where),
    )
    return scenario if scenario.start is None else scenario.with_start(scenario.start)


def _start(document: dict[str, Any], where: str) -> StartOffset | None:
    raw = document.get("start")
    if raw is None:
        return None
    if "initial_pose" in document:
        raise ScenarioError(f"{where}: 'start' and 'initial_pose' both given: 'start' places the tractor relative "
                            "to the path's first pose, 'initial_pose' in odom; keep one")
    if not isinstance(raw, dict) or not raw or set(raw) - set(_START_KEYS):
        raise ScenarioError(f"{where}: 'start': expected a mapping with offset [m], heading_error [rad], "
                            f"speed [m/s], got {raw!r}")
    return StartOffset(*(_number(raw.get(k, 0.0), f"start.{k}", where) for k in _START_KEYS))


def _segments(raw: Any, where: str) -> tuple[SegmentRow, ...]:
    if not isinstance(raw, list):
        raise ScenarioError(f"{where}: 'segments': expected a list of [kind, index, x, y, yaw, length, k0, k1, speed]")
    rows = []
    for k, row in enumerate(raw):
        key = f"segments[{k}]"
        if not isinstance(row, list) or len(row) not in (9, 10) or row[0] not in SEGMENT_KINDS:
            raise ScenarioError(f"{where}: '{key}': expected [kind, index, x, y, yaw, length, k0, k1, speed] "
                                f"(and a direction, +1 or -1, in reverse) with kind one of {', '.join(SEGMENT_KINDS)}, "
                                f"got {row!r}")
        if isinstance(row[1], bool) or not isinstance(row[1], int) or row[1] < 0:
            raise ScenarioError(f"{where}: '{key}': index: expected an integer >= 0, got {row[1]!r}")
        numbers = [_number(v, f"{key}[{j}]", where) for j, v in enumerate(row[2:9], start=2)]
        if numbers[3] <= 0.0 or numbers[6] <= 0.0:
            raise ScenarioError(f"{where}: '{key}': length and speed must be > 0, got {numbers[3]!r}, {numbers[6]!r}")
        if len(row) == 10:
            if isinstance(row[9], bool) or row[9] not in (1, -1):
                raise ScenarioError(f"{where}: '{key}[9]': direction: expected 1 (forward) or -1 (reverse), "
                                    f"got {row[9]!r}")
            rows.append((row[0], row[1], *numbers, int(row[9])))
        else:
            rows.append((row[0], row[1], *numbers))
    return tuple(rows)


def _cusp_steering(raw: Any, where: str) -> tuple[float, float] | None:
    if raw is None:
        return None
    if not isinstance(raw, dict) or set(raw) != {"wheelbase", "steer_rate"}:
        raise ScenarioError(f"{where}: 'cusp_steering': expected a mapping with wheelbase [m] and steer_rate [rad/s], "
                            f"got {raw!r}")
    values = tuple(_number(raw[k], f"cusp_steering.{k}", where) for k in ("wheelbase", "steer_rate"))
    for name, value in zip(("wheelbase", "steer_rate"), values):
        if value <= 0.0:
            raise ScenarioError(f"{where}: 'cusp_steering.{name}': expected a number > 0, got {value!r}")
    return values  # type: ignore[return-value]


def _field_block(raw: Any, where: str) -> dict[str, Any] | None:
    if raw is not None and not isinstance(raw, dict):
        raise ScenarioError(f"{where}: 'field': expected a mapping (written by tractor-sil plan), got {raw!r}")
    return raw


def _number(value: Any, key: str, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ScenarioError(f"{where}: '{key}': expected a finite number, got {value!r}")
    return float(value)


def _string(value: Any, key: str, where: str) -> str:
    if not isinstance(value, str):
        raise ScenarioError(f"{where}: '{key}': expected a string, got {value!r}")
    return value


def _pose(value: Any, where: str) -> Pose2D:
    if value is None:
        return Pose2D(0.0, 0.0, math.pi / 2)
    if not isinstance(value, dict) or set(value) - {"x", "y", "yaw"}:
        raise ScenarioError(
            f"{where}: 'initial_pose': expected a mapping with x [m], y [m], yaw [rad], got {value!r}"
        )
    return Pose2D(
        *(_number(value.get(k, 0.0), f"initial_pose.{k}", where) for k in ("x", "y", "yaw"))
    )
