"""A field's coverage plan: headland -> swaths -> route -> turns -> one timed path.

:func:`plan_field` chains the stages (:mod:`.swaths`, :mod:`.route`, :mod:`.turns`) and checks
every turn, transition and lane change against the field: the path, widened by ``clearance``
on each side (half the implement by default), must stay inside the boundary and out of every
obstacle. A plan that cannot is refused with one line naming the swath, the turn and the
headland width it needs. ``headland_width=None`` (``auto``) tries widths from what the turns
reach ahead of a swath's end upwards, and keeps the narrowest that fits.

Between two pieces of one line (an obstacle in the way) the tractor changes lane around the
obstacle's headland and back (kind ``transition``); where a line's next swath starts further
than the turn, a straight ``transition`` joins them.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, replace

import numpy as np
import shapely
from shapely.geometry import LineString, Polygon

from tractor_path_planner import route, turns
from tractor_path_planner.field_file import Field, FieldError
from tractor_path_planner.segments import Segment, chain
from tractor_path_planner.swaths import (
    SwathLines,
    best_angle,
    check_wide_enough,
    fewest_swaths,
    from_swath_frame,
    least_time,
    swath_lines,
    workable_area,
)
from tractor_path_planner.timed_path import TimedPath, drive_time

HEADLAND_STEP = 0.25  # [m] auto headland: widths tried this far apart
HEADLAND_TRIES = 80
OBJECTIVES = ("swaths", "time")
TURNS = ("auto", "u", "omega", "k_turn")  # auto: forward (U or omega by distance), K-turn where that does not fit


@dataclass(frozen=True)
class PlanOptions:
    width: float = 3.0  # [m] working width of the implement
    overlap: float = 0.05  # [m] between neighbouring passes
    headland_width: float | None = None  # [m]; None: auto
    angle: float | None = None  # [rad] swath direction from the odom x axis; None: auto
    order: str = "boustrophedon"
    working_speed: float = 2.0  # [m/s]
    turn_speed: float = 1.0  # [m/s]
    a_max: float = 0.5  # [m/s^2]
    clearance: float | None = None  # [m] each side of a turn's path; None: half the width
    objective: str = "swaths"  # auto angle: "swaths" (fewest) or "time" (least estimated time)
    turn: str = "auto"  # one of TURNS
    allow_reverse: bool = False  # K-turns (reverse) where the forward turn does not fit, or with turn k_turn
    reverse_speed: float | None = None  # [m/s] on every reverse segment, in (0, turn_speed]; None: the turn speed
    guidance_offset: float | None = None  # [m] with ``angle``: one line at this y of the swath frame (a guidance line's)

    def check(self, where: str) -> None:
        for name in ("width", "working_speed", "turn_speed", "a_max"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise FieldError(f"{where}: --{name.replace('_', '-')}: expected a number > 0, got {value!r}")
        if self.reverse_speed is not None and not (math.isfinite(self.reverse_speed) and self.reverse_speed > 0.0):
            raise FieldError(f"{where}: --reverse-speed: expected a number > 0 m/s, got {self.reverse_speed!r}")
        if self.reverse_speed is not None and self.reverse_speed > self.turn_speed:
            raise FieldError(f"{where}: --reverse-speed: expected at most the turn speed {self.turn_speed:g} m/s "
                             f"(the turns' clothoids are sized for it), got {self.reverse_speed!r}")
        if not (0.0 <= self.overlap < self.width):
            raise FieldError(f"{where}: --overlap: expected a number in [0, width {self.width:g}) m, got {self.overlap!r}")
        if self.headland_width is not None and not (self.headland_width >= 0.0 and math.isfinite(self.headland_width)):
            raise FieldError(f"{where}: --headland: expected a width >= 0 m or auto, got {self.headland_width!r}")
        route.parse_order(self.order)
        if self.objective not in OBJECTIVES:
            raise FieldError(f"{where}: --objective: expected one of {', '.join(OBJECTIVES)}, got {self.objective!r}")
        if self.turn not in TURNS:
            raise FieldError(f"{where}: --turn: expected one of {', '.join(TURNS)}, got {self.turn!r}")
        if self.turn == "k_turn" and not self.allow_reverse:
            raise FieldError(f"{where}: --turn k_turn: a K-turn reverses; add --allow-reverse")

    @property
    def spacing(self) -> float:
        return self.width - self.overlap

    @property
    def reverse_speed_m_s(self) -> float:
        """The speed limit in reverse [m/s]: ``reverse_speed``, or the turn speed."""
        return self.turn_speed if self.reverse_speed is None else self.reverse_speed

    @property
    def clearance_m(self) -> float:
        """Room each side of a turn's path [m]."""
        return self.clearance if self.clearance is not None else 0.5 * self.width


@dataclass(frozen=True)
class Manoeuvre:
    """A turn or transition of the plan, for the report and the check."""

    kind: str  # "U", "omega", "k_turn", "lane change", "straight"
    index: int  # turn number
    after_swath: int
    segments: tuple[Segment, ...]


@dataclass
class FieldPlan:
    field: Field
    options: PlanOptions
    headland_width: float
    lines: SwathLines
    workable: Polygon
    segments: list[Segment]
    swaths: list[Segment]
    manoeuvres: list[Manoeuvre]
    limits: turns.TurnLimits
    obstacle_headland: float = 0.0  # [m]
    path: TimedPath = field(init=False)

    def __post_init__(self) -> None:
        steering = self.limits.cusp_steering() if self.reverses else None
        self.path = TimedPath(self.segments, self.options.a_max, self.field.source, steering)

    @property
    def reverses(self) -> bool:
        """True if any segment is driven in reverse (the plan has cusps)."""
        return any(s.direction < 0 for s in self.segments)

    def length_of(self, kind: str) -> float:
        return sum(s.length for s in self.segments if s.kind == kind)

    @property
    def n_turns(self) -> int:
        return sum(m.kind in ("U", "omega", "k_turn") for m in self.manoeuvres)


class PlanRefused(FieldError):
    """A turn leaves the field; carries the headland width it would need."""

    def __init__(self, message: str, needed: float) -> None:
        super().__init__(message)
        self.needed = needed


class _RefusedAt(Exception):
    """A refusal at a headland width, with the swath angle that was used (auto keeps it)."""

    def __init__(self, refused: PlanRefused, angle: float) -> None:
        super().__init__(str(refused))
        self.refused = refused
        self.angle = angle


def _pose(x: float, y: float, heading: float, angle: float) -> tuple[float, float, float]:
    px, py = from_swath_frame(x, y, angle)
    return px, py, math.remainder(heading + angle, math.tau)


def _assemble(field_: Field, options: PlanOptions, lines: SwathLines, limits: turns.TurnLimits,
              headland: float) -> tuple[list[Segment], list[Segment], list[Manoeuvre]]:
    angle = lines.angle
    order = [k for k in route.visit_order(len(lines.ys), route.parse_order(options.order)) if lines.pieces[k]]
    segments: list[Segment] = []
    swaths: list[Segment] = []
    manoeuvres: list[Manoeuvre] = []
    direction = 1.0
    pose_x: float | None = None
    n_swath = n_turn = 0

    def add(kind: str, index: int, pieces: list[turns.Piece], speed: float,
            first: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> list[Segment]:
        # from where the path is, so segments join exactly; ``first`` (swath frame) starts the path
        start = segments[-1].end() if segments else _pose(*first, angle)
        new = chain(kind, index, start, pieces, speed, options.reverse_speed_m_s)
        segments.extend(new)
        return new

    for visit, line in enumerate(order):
        y = lines.ys[line]
        pieces = lines.pieces[line] if direction > 0 else [(b, a) for a, b in reversed(lines.pieces[line])]
        heading = 0.0 if direction > 0 else math.pi
        if visit > 0:  # the turn from the previous line
            previous_y = lines.ys[order[visit - 1]]
            first_x = pieces[0][0]
            assert pose_x is not None
            # turn where both lines have ended/started: the farther of the two along the old heading
            turn_x = max(pose_x * -direction, first_x * -direction) * -direction
            lead = abs(turn_x - pose_x)
            if lead > 1e-9:
                new = add("transition", n_turn, [(lead, 0.0, 0.0)], options.turn_speed)
                manoeuvres.append(Manoeuvre("straight", n_turn, n_swath - 1, tuple(new)))
            lateral = (y - previous_y) * -direction  # left of the old heading (-direction now)
            shape, kind = _headland_turn(field_, options, limits, lateral, segments[-1].end(), n_turn, n_swath - 1)
            new = add("turn", n_turn, shape, options.turn_speed)
            manoeuvres.append(Manoeuvre(kind, n_turn, n_swath - 1, tuple(new)))
            tail = abs(turn_x - first_x)
            if tail > 1e-9:
                new = add("transition", n_turn, [(tail, 0.0, 0.0)], options.turn_speed)
                manoeuvres.append(Manoeuvre("straight", n_turn, n_swath - 1, tuple(new)))
            n_turn += 1
        for k, (a, b) in enumerate(pieces):
            if k > 0:  # around the obstacle between two pieces of the line
                gap_pieces = _lane_change_around(field_, lines, line, pose_x, a, direction, limits, headland, options,
                                                 segments[-1].end())
                new = add("transition", n_turn, gap_pieces, options.turn_speed)
                kind = "straight" if len(gap_pieces) == 1 else "lane change"  # only a headland in the way
                manoeuvres.append(Manoeuvre(kind, n_turn, n_swath - 1, tuple(new)))
                n_turn += 1
            new = add("swath", n_swath, [(abs(b - a), 0.0, 0.0)], options.working_speed, (a, y, heading))
            swaths.extend(new)
            n_swath += 1
            pose_x = b
        direction = -direction
    return segments, swaths, manoeuvres


def _headland_turn(field_: Field, options: PlanOptions, limits: turns.TurnLimits, lateral: float,
                   start: tuple[float, float, float], n_turn: int, after_swath: int) -> tuple[list[turns.Piece], str]:
    """The pieces and type of the turn onto a line ``lateral`` [m] to the left (right if < 0) from
    ``start`` (odom): ``--turn`` picks it; ``auto`` takes the forward turn, or with reverse allowed
    the K-turn where the forward turn's path would leave the field (or touch an obstacle)."""
    side = (lambda pieces: pieces) if lateral > 0 else turns.mirrored
    if options.turn == "k_turn":
        shape, kind = turns.k_turn_pieces(abs(lateral), limits)
        return side(shape), kind
    shape, kind = turns.turn_pieces(abs(lateral), limits)
    if options.turn in ("u", "omega") and kind.lower() != options.turn:
        raise PlanRefused(
            f"{field_.source}: turn {n_turn} after swath {after_swath}: a {options.turn} turn cannot reach the next "
            f"line {abs(lateral):.2f} m away (a U needs about {2.0 / limits.kappa:.2f} m, twice the turning radius, "
            f"an omega less); use --turn auto", math.inf)
    if options.turn == "auto" and options.allow_reverse:
        trial = Manoeuvre(kind, n_turn, after_swath, tuple(chain("turn", n_turn, start, side(shape), options.turn_speed)))
        if outside(field_, [trial], options.clearance_m, first_only=True):
            shape, kind = turns.k_turn_pieces(abs(lateral), limits)
    return side(shape), kind


def _lane_change_around(field_: Field, lines: SwathLines, line: int, from_x: float | None, to_x: float,
                        direction: float, limits: turns.TurnLimits, headland: float,
                        options: PlanOptions, start: tuple[float, float, float]) -> list[turns.Piece]:
    """Out to a parallel line clear of what lies between two swaths of a line (an obstacle, or a
    bay of a concave field), past it, and back: the pieces from ``from_x`` to ``to_x`` on line
    ``line`` (swath frame), starting at ``start`` (odom). The nearest passage whose path stays
    inside the field wins; the S swings out 45 deg, or 90 deg where that does not fit."""
    assert from_x is not None
    gap = abs(to_x - from_x)
    y = lines.ys[line]
    clearance = options.clearance_m
    lo, hi = sorted((from_x, to_x))
    blocking = [b for b in _blocking_bounds(field_, lines.angle) if b[0] < hi and b[2] > lo]
    # the passages by how far they swing out (nearest first, 45 deg before 90 deg): each S is only
    # solved when its turn comes (most lines pass on the first or second), the same one wins
    tried = [(0.0, 0.0, 0.0)]  # straight on, if only a headland is in the way
    for _, y0, _, y1 in blocking:
        for side in (y1 + clearance + 0.1 - y, y0 - clearance - 0.1 - y):  # pass left or right of it
            h = side * direction  # left of the heading
            tried += [(abs(h), swing, h) for swing in (0.25 * math.pi, 0.5 * math.pi)]
    fitting = 0  # passages whose two S fit lengthwise in the gap
    for _, swing, h in sorted(tried, key=lambda c: (c[0], c[1])):
        if swing == 0.0:
            pieces = [(gap, 0.0, 0.0)]
        else:
            shape = turns.lane_change_pieces(h, limits, swing)
            straight = gap - 2.0 * turns.extent(shape)
            if straight < 0.0:
                continue
            fitting += 1
            pieces = shape + [(straight, 0.0, 0.0)] + turns.lane_change_pieces(-h, limits, swing)
        passage = Manoeuvre("lane change", -1, -1, tuple(chain("transition", 0, start, pieces, 1.0)))
        if not outside(field_, [passage], clearance, first_only=True):
            return pieces
    fits_lengthwise = fitting > 0  # a wider headland gives an S more room; it cannot move the field's edge
    in_way = [k for k, o in enumerate(field_.obstacles)
              if _frame_bounds(o, lines.angle)[0] < hi and _frame_bounds(o, lines.angle)[2] > lo]
    names = [field_.obstacle_names[k] for k in in_way if k < len(field_.obstacle_names) and field_.obstacle_names[k]]
    what = ("obstacle" + (f" ({'; '.join(names)})" if names else "")) if in_way else "bay of the field"
    raise PlanRefused(
        f"{field_.source}: line {line} at {math.degrees(lines.angle):.0f} deg: no lane change around the {what} "
        f"between x = {lo:.1f} and {hi:.1f} m fits inside the field in the {gap:.2f} m between its swaths "
        f"(headland {headland:.2f} m); widen the headland or try another --angle",
        math.inf if fits_lengthwise or not blocking else headland + HEADLAND_STEP,
    )


@functools.lru_cache(maxsize=8)  # asked for every passage tried and every turn checked, of one field
def _room(field_: Field, clearance: float) -> tuple[Polygon, Polygon]:
    """The field less its obstacles, and that eroded by ``clearance`` (prepared): where a path may run."""
    allowed = field_.area
    room = allowed.buffer(-clearance) if clearance > 0 else allowed
    shapely.prepare(room)
    shapely.prepare(allowed)
    return allowed, room


@functools.lru_cache(maxsize=8)
def _bays(field_: Field) -> list[Polygon]:
    """The bays of a concave field: its convex hull less the field, each piece."""
    rest = field_.boundary.convex_hull.difference(field_.boundary)
    return [g for g in getattr(rest, "geoms", [rest]) if not g.is_empty and g.area > 1e-6]


@functools.lru_cache(maxsize=8)
def _blocking_bounds(field_: Field, angle: float) -> list[tuple[float, float, float, float]]:
    """The swath-frame bounds of what a line may have to pass round: the obstacles, then the bays."""
    return [_frame_bounds(g, angle) for g in (*field_.obstacles, *_bays(field_))]


def _frame_bounds(polygon: Polygon, angle: float) -> tuple[float, float, float, float]:
    from tractor_path_planner.swaths import to_swath_frame

    return to_swath_frame(polygon, angle).bounds


def _path_points(m: Manoeuvre) -> np.ndarray:
    """The manoeuvre's path as points: a line's two ends, curves every 0.1 m."""
    return np.concatenate([_points_of(s.x, s.y, s.yaw, s.length, s.k0, s.k1, s.direction) for s in m.segments])


@functools.lru_cache(maxsize=4096)  # a passage tried round an obstacle is checked again in the plan's check
def _points_of(x: float, y: float, yaw: float, length: float, k0: float, k1: float, direction: int) -> np.ndarray:
    """:func:`_path_points` of one segment, by its geometry (read-only: shared by the cache)."""
    segment = Segment("turn", 0, x, y, yaw, length, k0, k1, 1.0, direction)
    if k0 == k1 == 0.0:  # a line: its two ends, as Segment.sample(inf) computes them
        travelled = segment.travelled
        c, s = math.cos(travelled.yaw), math.sin(travelled.yaw)
        rows = np.array([[x + 0.0 * c, y + 0.0 * s], [x + length * c, y + length * s]])
    else:  # Segment.sample(0.1)'s points without its headings
        rows = np.column_stack(segment.position(np.linspace(0.0, length, max(1, math.ceil(length / 0.1)) + 1)))
    rows.flags.writeable = False
    return rows


def outside(field_: Field, manoeuvres: list[Manoeuvre], clearance: float,
            first_only: bool = False) -> list[tuple[Manoeuvre, float, str]]:
    """Every manoeuvre whose path, widened by ``clearance`` each side, is not inside the field
    and clear of its obstacles: (manoeuvre, how far out [m], what it hits).

    The path is tested against the field eroded by the clearance (one buffer per plan, not one
    per manoeuvre; at the path's two ends this asks a little more than a flat-capped band)."""
    allowed, room = _room(field_, clearance)
    found = []
    for m in manoeuvres:
        rows = _path_points(m)
        if room.covers(LineString(rows)):
            continue
        points = shapely.points(rows)
        inside = shapely.contains(allowed, points)
        reach = np.where(inside, clearance - shapely.distance(points, allowed.boundary),
                         clearance + shapely.distance(points, allowed))
        hits = any(LineString(rows).buffer(clearance).intersects(o) for o in field_.obstacles)
        found.append((m, float(max(reach.max(), 0.0)), "touches an obstacle" if hits else "leaves the field"))
        if first_only:
            break
    return found


def check_inside(field_: Field, manoeuvres: list[Manoeuvre], headland: float, clearance: float) -> None:
    """Refuse a plan whose turns leave the field or touch an obstacle (module docstring)."""
    for m, depth, where in outside(field_, manoeuvres, clearance, first_only=True):
        needed = headland + depth + 0.01
        raise PlanRefused(
            f"{field_.source}: turn {m.index} ({m.kind}) after swath {m.after_swath} {where} by {depth:.2f} m "
            f"(with {clearance:.2f} m clearance); it needs a headland of at least {needed:.2f} m, have {headland:.2f} m",
            needed,
        )


def plan_field(field_: Field, options: PlanOptions, limits: turns.TurnLimits) -> FieldPlan:
    """The coverage plan of ``field_`` (module docstring); raises :class:`PlanRefused`."""
    options.check(field_.source)
    clearance = options.clearance_m
    if options.headland_width is not None:
        try:
            return _plan_with(field_, options, limits, options.headland_width, clearance)
        except _RefusedAt as refused:
            works = narrowest_fixed_headland(field_, options, limits, refused.refused.needed)
            advice = (f"; a headland of {works:.2f} m plans (--headland {works:.2f}, or --headland auto)"
                      if works is not None else "")
            raise PlanRefused(f"{refused.refused}{advice}", refused.refused.needed) from None
    reverse = options.allow_reverse and options.turn in ("auto", "k_turn")
    pieces = (turns.k_turn_pieces if reverse else turns.turn_pieces)(options.spacing, limits)[0]
    reach = turns.extent(pieces)
    width = math.ceil((reach + clearance) / HEADLAND_STEP) * HEADLAND_STEP
    last: PlanRefused | None = None
    for _ in range(HEADLAND_TRIES):
        try:
            return _plan_with(field_, options, limits, width, clearance)
        except _RefusedAt as refused:  # keep the angle found at the first width
            if not math.isfinite(refused.refused.needed):  # no headland helps
                raise refused.refused from None
            options = replace(options, angle=refused.angle) if options.angle is None else options
            last = refused.refused
            width = max(width + HEADLAND_STEP, math.ceil(last.needed / HEADLAND_STEP) * HEADLAND_STEP)
    assert last is not None
    raise last


def narrowest_fixed_headland(field_: Field, options: PlanOptions, limits: turns.TurnLimits,
                             needed: float) -> float | None:
    """A ``--headland`` [m, whole cm] that plans, searched from a refusal's ``needed`` upwards:
    a wider headland shortens the swaths and moves every turn, so what one refusal says a turn
    needs is a lower bound only (following it by hand never ends). Each refusal's new bound is
    tried (at least 5 cm further) until a width plans, exactly as ``--headland`` that width
    would; None if no headland helps or none is found within ``HEADLAND_TRIES``."""
    clearance = options.clearance_m
    width = options.headland_width
    for _ in range(HEADLAND_TRIES):
        if not math.isfinite(needed):
            return None
        width = math.ceil(max(needed, width + 0.05) * 100.0 - 1e-6) / 100.0
        try:
            _plan_with(field_, replace(options, headland_width=width), limits, width, clearance)
            return width
        except _RefusedAt as refused:
            needed = refused.refused.needed
        except FieldError:  # no swath fits any more: wider does not help
            return None
    return None


def obstacle_headland(field_: Field, limits: turns.TurnLimits, clearance: float) -> float:
    """Room before and after an obstacle for the lane change around it [m]: what the shorter S
    (45 or 90 deg swing) to clear half the obstacle's largest extent plus the clearance reaches
    ahead, plus the clearance."""
    if not field_.obstacles:
        return 0.0
    sizes = []
    for obstacle in field_.obstacles:
        ring = obstacle.minimum_rotated_rectangle.exterior.coords
        sizes.append(max(math.dist(a, b) for a in ring for b in ring))
    offset = 0.5 * max(sizes) + clearance
    return min(turns.extent(turns.lane_change_pieces(offset, limits, swing))
               for swing in (0.25 * math.pi, 0.5 * math.pi)) + clearance


def estimated_turn_pieces(options: PlanOptions, limits: turns.TurnLimits, headland: float) -> list[turns.Piece]:
    """The turn between neighbouring lines the plan will drive in a ``headland`` [m] wide one:
    the K-turn with ``--turn k_turn``, or with ``--allow-reverse`` and ``--turn auto`` where the
    forward turn reaches further ahead of a swath's end than the headland leaves it (less the
    clearance); else the forward turn. An estimate: :func:`_headland_turn` checks each turn
    against the field itself (a turn at an edge oblique to the swaths may need more room)."""
    forward = turns.turn_pieces(options.spacing, limits)[0]
    if options.turn == "k_turn" or (options.turn == "auto" and options.allow_reverse
                                    and turns.extent(forward) + options.clearance_m > headland):
        return turns.k_turn_pieces(options.spacing, limits)[0]
    return forward


def estimated_turn_time(options: PlanOptions, limits: turns.TurnLimits, headland: float) -> float:
    """[s] What ``--objective time`` charges per turn: the turn of :func:`estimated_turn_pieces`
    timed by the timed path's own profile (:func:`~tractor_path_planner.timed_path.drive_time`),
    entered and left at the joint speed with the swaths (the lower of working and turn speed),
    its reverse legs at the reverse speed, each cusp's braking to rest, dwell and starting again
    included: on a plan of long swaths, exactly the time its timed path spends in such a turn."""
    pieces = estimated_turn_pieces(options, limits, headland)
    segments = chain("turn", 0, (0.0, 0.0, 0.0), pieces, options.turn_speed, options.reverse_speed_m_s)
    steering = limits.cusp_steering() if any(s.direction < 0 for s in segments) else None
    joint = min(options.working_speed, options.turn_speed)
    return drive_time(segments, options.a_max, steering, joint, joint)


def _plan_with(field_: Field, options: PlanOptions, limits: turns.TurnLimits, headland: float,
               clearance: float) -> FieldPlan:
    around = obstacle_headland(field_, limits, clearance)
    workable = workable_area(field_, headland, around)
    check_wide_enough(field_, workable, options.width, headland)
    if options.angle is None:
        concave = field_.boundary.convex_hull.area > field_.boundary.area * (1.0 + 1e-9)
        inner = field_.boundary.buffer(-headland, join_style="mitre") if concave else None
        objective = fewest_swaths
        if options.objective == "time":
            objective = least_time(options.working_speed, estimated_turn_time(options, limits, headland))
        lines = best_angle(workable, options.width, options.overlap, inner=inner, objective=objective)
        angle = lines.angle
    else:
        angle = options.angle
    if field_.obstacles:  # the obstacles' headlands along the swaths only, now that their angle is known
        workable = workable_area(field_, headland, around, angle, clearance)
    lines = swath_lines(workable, angle, options.width, options.overlap,
                        options.guidance_offset if options.angle is not None else None)
    if not lines.count:
        raise FieldError(f"{field_.source}: no swath of {options.width:g} m fits inside a {headland:.2f} m headland")
    try:
        segments, swaths, manoeuvres = _assemble(field_, options, lines, limits, headland)
        check_inside(field_, manoeuvres, headland, clearance)
    except PlanRefused as refused:
        raise _RefusedAt(refused, lines.angle) from None
    return FieldPlan(field_, options, headland, lines, workable, segments, swaths, manoeuvres, limits, around)
