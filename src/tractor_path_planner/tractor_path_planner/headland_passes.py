"""Headland passes: N passes of the implement round the field, inside the boundary, driven
after the swaths (or before them, the outermost first: :func:`passes_before`).

Pass j (0: the outermost) follows the boundary offset inwards by ``width / 2 + j * spacing``
(shapely ``buffer`` with a negative distance and mitre joins, so that every corner of the
field is one corner of the pass). The passes work a ring of ``count * spacing`` inside the
boundary; the innermost reaches ``overlap`` into the swaths' area, as neighbouring swaths
overlap. The headland must be at least that wide (``auto``: the wider of what the turns need
and the passes' ring).

Every corner is driven forward with continuous curvature (:func:`corner_pieces`: clothoid, arc,
clothoid; only clothoids where the corner turns less than the two clothoids would), within
the turn limits of :mod:`tractor_path_planner.turns`. A symmetric corner of deflection ``alpha``
replaces the vertex by a curve starting ``T`` before it on the incoming edge and ending ``T``
after it on the outgoing edge (``T = y_end / sin(alpha)``, the tangent length).

* A corner that turns **towards the field's inside** (a convex corner of the field) cuts the
  corner: the passes' corners are concentric (pass j turns with radius
  ``R + (count - 1 - j) * spacing``, R the tightest turn), so neighbouring passes stay one
  spacing apart round the corner; the outermost pass leaves the field's corner beyond its
  curve unworked (the gaps of :func:`corner_gaps`).
* A corner that turns **towards the boundary** (a reflex corner: the inner corner of an L)
  would swing the implement over the boundary where the passes outside it have not already
  worked; there the pass drives on past the corner and turns the other way round, a **forward
  loop** of ``2 pi - |alpha|`` over the field's inside (implement raised: a segment of kind
  ``turn``), and comes back onto the next edge.

A corner whose tangent lengths do not fit its edges (too sharp for the turning radius, or
edges too short) is refused in one line naming the pass and the corner. The last swath's end
is joined to a pass by one corner (a ``transition``: straight on to the pass, turn onto it),
and pass to pass by a lane change along an edge (:func:`turns.lane_change_pieces`).

Driven **before** the swaths, the passes are those same pieces planned from the first swath's
start turned round (only the innermost pass may be entered) and driven the other way round
(:func:`segments.driven_backwards`): outermost first, inwards, and from the innermost one
corner onto the first swath's line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import shapely
from shapely.geometry import LineString, Point, Polygon
from shapely.geometry.polygon import orient

from tractor_path_planner import turns
from tractor_path_planner.field_file import Field, FieldError
from tractor_path_planner.field_plan import HEADLAND_STEP, FieldPlan, Manoeuvre, PlanOptions, plan_field
from tractor_path_planner.segments import Segment, chain, driven_backwards

MITRE_LIMIT = 20.0  # shapely's mitre limit: keep the field's sharp corners as one vertex
COLLINEAR = 1e-6  # [rad] vertices turning less than this are not corners
EDGE_TOLERANCE = 1e-3  # [m] how far a pass's implement edge may reach over the boundary (numerics)


class HeadlandPassError(FieldError):
    """A headland pass that cannot be driven (one line naming the pass and the corner)."""


class NoWayOff(HeadlandPassError):
    """Passes driven first: no corner fits from the innermost pass onto the first swath;
    ``short`` [m]: how much room is missing."""

    def __init__(self, message: str, short: float) -> None:
        super().__init__(message)
        self.short = short


@dataclass(frozen=True)
class Corner:
    index: int  # the vertex of the pass's ring
    deflection: float  # [rad] the heading change at the vertex (+: left)
    pieces: tuple[turns.Piece, ...]
    tangent: float  # [m] where the curve leaves the incoming edge, before the vertex (< 0: after)
    loop: bool  # a forward loop (turning the other way round)


@dataclass(frozen=True)
class Ring:
    """One pass's line: vertices in the order driven, and its corners."""

    index: int  # pass number, 0 = outermost
    offset: float  # [m] from the boundary
    vertices: tuple[tuple[float, float], ...]
    corners: tuple[Corner, ...]  # corners[i] at vertices[i]

    def edge(self, i: int) -> tuple[tuple[float, float], tuple[float, float], float, float]:
        """Start, end, length and heading of the edge from vertex i to vertex i + 1."""
        a, b = self.vertices[i], self.vertices[(i + 1) % len(self.vertices)]
        return a, b, math.dist(a, b), math.atan2(b[1] - a[1], b[0] - a[0])

    def straight(self, i: int) -> tuple[float, float]:
        """The straight part of edge i: from, to [m] along it (after and before its corners)."""
        length = self.edge(i)[2]
        return self.corners[i].tangent, length - self.corners[(i + 1) % len(self.vertices)].tangent


def pass_ring_width(count: int, width: float, overlap: float) -> float:
    """The headland ring N passes work [m]: N spacings (the innermost reaches the overlap further)."""
    return count * (width - overlap)


def corner_pieces(alpha: float, limits: turns.TurnLimits) -> list[turns.Piece]:
    """A symmetric continuous-curvature corner turning by ``alpha`` [rad] (+: left): clothoid to
    kappa, arc, clothoid back (only the clothoids, to a lower peak, where they alone turn more)."""
    k, sigma = limits.kappa, limits.sharpness
    turn = abs(alpha)
    if turn >= k * k / sigma:
        pieces = [(k / sigma, 0.0, k), ((turn - k * k / sigma) / k, k, k), (k / sigma, k, 0.0)]
    else:
        peak = math.sqrt(turn * sigma)
        pieces = [(peak / sigma, 0.0, peak), (peak / sigma, peak, 0.0)]
    return pieces if alpha > 0.0 else turns.mirrored(pieces)


def tangent_length(alpha: float, pieces: list[turns.Piece]) -> float:
    """How far before the vertex the corner leaves the incoming edge [m] (negative: after it)."""
    _, y, _ = turns._end_of(pieces)
    return y / math.sin(alpha)


def with_radius(limits: turns.TurnLimits, radius: float) -> turns.TurnLimits:
    """The limits with curvature at most 1 / ``radius``."""
    return turns.TurnLimits(min(limits.kappa_max, 1.0 / radius), limits.sharpness, limits.speed)


def ring_of(field_: Field, index: int, offset: float, limits: turns.TurnLimits, count: int, spacing: float,
            width: float, direction: float = 1.0) -> Ring:
    """Pass ``index``'s line ``offset`` [m] inside the boundary, driven counter-clockwise
    (``direction`` +1) or clockwise (-1), with its corners (module docstring)."""
    outline = Polygon(field_.boundary.exterior)
    inner = outline.buffer(-offset, join_style="mitre", mitre_limit=MITRE_LIMIT)
    if inner.is_empty or inner.geom_type != "Polygon":
        raise HeadlandPassError(f"{field_.source}: headland pass {index}: the field is too narrow for a pass "
                                f"{offset:.2f} m inside its boundary (it falls apart); use fewer --headland-passes")
    ring = orient(inner, direction)
    points = list(ring.exterior.coords)[:-1]
    vertices = []  # without the collinear points
    for k, p in enumerate(points):
        a, b = points[k - 1], points[(k + 1) % len(points)]
        turn = math.remainder(math.atan2(b[1] - p[1], b[0] - p[0]) - math.atan2(p[1] - a[1], p[0] - a[0]), math.tau)
        if abs(turn) > COLLINEAR:
            vertices.append((float(p[0]), float(p[1])))
    boundary_line = outline.exterior
    corners = []
    radius = 1.0 / limits.kappa
    for k, v in enumerate(vertices):
        a, b = vertices[k - 1], vertices[(k + 1) % len(vertices)]
        alpha = math.remainder(math.atan2(b[1] - v[1], b[0] - v[0]) - math.atan2(v[1] - a[1], v[0] - a[0]), math.tau)
        if alpha * direction > 0.0:  # towards the inside: concentric with the passes inside it
            pieces = corner_pieces(alpha, with_radius(limits, radius + (count - 1 - index) * spacing))
            corners.append(Corner(k, alpha, tuple(pieces), tangent_length(alpha, pieces), False))
            continue
        # towards the boundary: cut the corner where the implement stays inside the field and
        # the cut leaves no more than the overlap to the pass (or swaths) inside it, else loop
        pieces = corner_pieces(alpha, limits)
        tangent = tangent_length(alpha, pieces)
        heading_in = math.atan2(v[1] - a[1], v[0] - a[0])
        start = (v[0] - tangent * math.cos(heading_in), v[1] - tangent * math.sin(heading_in), heading_in)
        points = shapely.points(np.concatenate([s.sample(0.05)[:, :2] for s in chain("headland", index, start, pieces, 1.0)]))
        reach = float(np.min(shapely.distance(points, boundary_line)))
        cut = float(np.min(shapely.distance(points, Point(v))))
        if reach >= 0.5 * width - EDGE_TOLERANCE and cut <= width - spacing:
            corners.append(Corner(k, alpha, tuple(pieces), tangent, False))
            continue
        loop_angle = alpha + direction * math.tau  # round the other way
        pieces = corner_pieces(loop_angle, limits)
        corners.append(Corner(k, alpha, tuple(pieces), tangent_length(loop_angle, pieces), True))
    result = Ring(index, offset, tuple(vertices), tuple(corners))
    for i in range(len(vertices)):
        lo, hi = result.straight(i)
        if hi < lo - 1e-9:
            first, second = result.corners[i], result.corners[(i + 1) % len(vertices)]
            raise HeadlandPassError(
                f"{field_.source}: headland pass {index}: corners {first.index} and {second.index} (turning "
                f"{math.degrees(first.deflection):.0f} and {math.degrees(second.deflection):.0f} deg) need "
                f"{max(first.tangent, 0.0) + max(second.tangent, 0.0):.2f} m of the {result.edge(i)[2]:.2f} m edge "
                f"between them: too sharp for a {1.0 / limits.kappa:.2f} m turning radius; use fewer --headland-passes"
            )
    return result


@dataclass(frozen=True)
class OnRing:
    """A place on a ring: edge ``edge``, ``along`` [m] from its start."""

    edge: int
    along: float


def loop_pieces(ring: Ring, start: OnRing) -> list[tuple[str, turns.Piece]]:
    """Once round ``ring`` from ``start`` back to it: (kind, piece) -- "headland", or "turn"
    for a forward loop's curve. ``start`` must lie on an edge's straight part."""
    n = len(ring.vertices)
    out: list[tuple[str, turns.Piece]] = []
    lo, hi = ring.straight(start.edge)
    out.append(("headland", (hi - start.along, 0.0, 0.0)))
    for step in range(1, n + 1):
        i = (start.edge + step) % n
        corner = ring.corners[i]
        out.extend(("turn" if corner.loop else "headland", p) for p in corner.pieces)
        lo, hi = ring.straight(i)
        out.append(("headland", ((hi if step < n else start.along) - lo, 0.0, 0.0)))
    return out


def locate(ring: Ring, point: tuple[float, float]) -> OnRing:
    """The place on ``ring`` nearest ``point``."""
    best = None
    for i in range(len(ring.vertices)):
        a, b, length, heading = ring.edge(i)
        c, s = math.cos(heading), math.sin(heading)
        along = min(max((point[0] - a[0]) * c + (point[1] - a[1]) * s, 0.0), length)
        gap = math.dist(point, (a[0] + along * c, a[1] + along * s))
        if best is None or gap < best[0]:
            best = (gap, OnRing(i, along))
    assert best is not None
    return best[1]


def pose_on(ring: Ring, place: OnRing) -> tuple[float, float, float]:
    a, _, _, heading = ring.edge(place.edge)
    return a[0] + place.along * math.cos(heading), a[1] + place.along * math.sin(heading), heading


def crossing(ring: Ring, pose: tuple[float, float, float]) -> tuple[float, int, float, float] | None:
    """Where the line straight ahead of ``pose`` first meets ``ring``: how far ahead [m], the
    edge, how far along it [m] and its heading [rad]; None if it never does."""
    x, y, yaw = pose
    ray = LineString([(x, y), (x + 1e4 * math.cos(yaw), y + 1e4 * math.sin(yaw))])
    best = None
    for i in range(len(ring.vertices)):
        a, b, length, heading = ring.edge(i)
        point = ray.intersection(LineString([a, b]))
        if point.is_empty or point.geom_type != "Point":
            continue
        ahead = math.dist((x, y), (point.x, point.y))
        if best is None or ahead < best[0]:
            best = (ahead, i, math.dist(a, (point.x, point.y)), heading)
    return best


def entry(ring: Ring, end: tuple[float, float, float], limits: turns.TurnLimits,
          room_after: float) -> tuple[list[turns.Piece], OnRing] | None:
    """From the pose ``end`` (the last swath's end) straight on to ``ring`` and one corner onto
    it: the pieces and where on the ring they end, or None if the corner does not fit (the
    pass must be at least the corner's tangent ahead, and the edge must have the corner's
    tangent plus ``room_after`` of straight after the crossing)."""
    best = crossing(ring, end)
    if best is None:
        return None
    ahead, i, at, heading = best
    alpha = math.remainder(heading - end[2], math.tau)
    if abs(alpha) < COLLINEAR or abs(alpha) > 0.9 * math.pi:
        return None
    pieces = corner_pieces(alpha, limits)
    tangent = tangent_length(alpha, pieces)
    lo, hi = ring.straight(i)
    if tangent < 0.0 or ahead < tangent or at + tangent + room_after > hi or at + tangent < lo:
        return None
    return [(ahead - tangent, 0.0, 0.0)] + pieces, OnRing(i, at + tangent)


def plan_passes(field_: Field, count: int, width: float, overlap: float, limits: turns.TurnLimits,
                last_end: tuple[float, float, float], last_swath: int,
                speed: float, first_turn: int, first_transition: int, before_swaths: bool = False) -> list[Segment]:
    """The segments of ``count`` headland passes driven from the pose ``last_end`` (the end of
    swath ``last_swath``): a transition onto the first pass that can be reached, round it, a
    lane change to the next pass, round it, ... (the passes outwards first, then any inside
    the first). Forward loops are turns numbered from ``first_turn``, the transitions from
    ``first_transition``.

    ``before_swaths``: ``last_end`` is the first swath's start turned round, and only the
    innermost pass may be entered, so that these passes driven backwards
    (:func:`passes_before`) go outermost first and end on the first swath."""
    spacing = width - overlap
    errors = []
    for direction in (1.0, -1.0):
        try:
            rings = [ring_of(field_, j, 0.5 * width + j * spacing, limits, count, spacing, width, direction)
                     for j in range(count)]
        except HeadlandPassError as error:
            errors.append(error)
            continue
        change = turns.extent(turns.lane_change_pieces(spacing, limits))
        # the innermost first: the nearest to the last swath
        for first in [count - 1] if before_swaths else reversed(range(count)):
            found = entry(rings[first], last_end, limits, change * count)
            if found is None:
                continue
            pieces, place = found
            order = list(range(first, -1, -1)) + list(range(first + 1, count))
            segments = chain("transition", first_transition, last_end, pieces, speed)
            transition, turn = first_transition + 1, first_turn
            for k, j in enumerate(order):
                if k > 0:  # a lane change along the edge to pass j
                    h = (rings[order[k - 1]].offset - rings[j].offset) * direction  # left of the heading: outwards
                    shape = turns.lane_change_pieces(-h, limits)
                    segments += chain("transition", transition, segments[-1].end(), shape, speed)
                    transition += 1
                    place = locate(rings[j], segments[-1].end()[:2])
                    lo, hi = rings[j].straight(place.edge)
                    if not lo <= place.along <= hi:
                        raise HeadlandPassError(
                            f"{field_.source}: headland pass {j}: the lane change from pass {order[k - 1]} ends on "
                            f"corner {place.edge} of its line: the edge is too short for the passes' lane changes")
                for kind, piece in loop_pieces(rings[j], place):
                    if kind == "turn" and segments[-1].kind != "turn":  # a forward loop begins
                        turn += 1
                    segments += chain(kind, j if kind == "headland" else turn - 1, segments[-1].end(), [piece], speed)
            return segments
        if before_swaths:
            errors.append(no_way_off(field_, rings[-1], last_end, last_swath, limits, change * count, -direction))
            continue
        errors.append(HeadlandPassError(
            f"{field_.source}: headland passes: the end of the last swath (swath {last_swath}) leads onto no pass "
            f"with room for a corner ({'counter-clockwise' if direction > 0 else 'clockwise'}); "
            f"try another --angle or --headland"))
    if before_swaths:  # the direction that came nearest to fitting
        raise min(errors, key=lambda e: e.short if isinstance(e, NoWayOff) else math.inf)
    raise errors[0]


def no_way_off(field_: Field, ring: Ring, back: tuple[float, float, float], first_swath: int,
               limits: turns.TurnLimits, room_before: float, direction: float) -> NoWayOff:
    """Why no corner leads from the innermost pass ``ring`` (driven ``direction``: +1
    counter-clockwise) onto the first swath, whose start turned round is ``back`` (one line)."""
    what = (f"{field_.source}: headland passes before the swaths: no corner fits from the innermost pass (pass "
            f"{ring.index}, {'counter-clockwise' if direction > 0 else 'clockwise'}) onto the first swath "
            f"(swath {first_swath}): ")
    met = crossing(ring, back)
    alpha = math.remainder(met[3] - back[2], math.tau) if met is not None else 0.0
    if met is None or abs(alpha) < COLLINEAR or abs(alpha) > 0.9 * math.pi:
        return NoWayOff(what + "the swath's line does not cross the pass; try another --angle", math.inf)
    ahead, edge, at, _ = met
    tangent = tangent_length(alpha, corner_pieces(alpha, limits))
    straight = ring.straight(edge)[1] - at  # driven backwards: the pass's straight up to the crossing
    return NoWayOff(what + (f"the swath starts {ahead:.2f} m from the pass, the corner needs {tangent:.2f} m; the "
                            f"pass's straight up to the swath's line is {straight:.2f} m, the corner and the lane "
                            f"changes need {tangent + room_before:.2f} m; use fewer --headland-passes or a wider "
                            f"--headland"),
                    max(tangent - ahead, 0.0) + max(tangent + room_before - straight, 0.0))


def passes_before(field_: Field, count: int, width: float, overlap: float, limits: turns.TurnLimits,
                  first_start: tuple[float, float, float], first_swath: int, speed: float,
                  first_turn: int, first_transition: int) -> list[Segment]:
    """The segments of ``count`` headland passes driven before the swaths, from the plan's
    start to ``first_start`` (the start of swath ``first_swath``): the outermost pass first,
    a lane change inwards to the next, ..., and from the innermost one corner onto the first
    swath's line and straight on to its start. These are :func:`plan_passes` from the first
    swath's start turned round, driven backwards (:func:`segments.driven_backwards`: the same
    curves, the same limits); forward loops and transitions are numbered in the order driven."""
    x, y, yaw = first_start
    back = (x, y, math.remainder(yaw + math.pi, math.tau))
    segments = driven_backwards(plan_passes(field_, count, width, overlap, limits, back, first_swath, speed, 0, 0,
                                            before_swaths=True))
    numbers: dict[tuple[str, int], int] = {}
    following = {"turn": first_turn, "transition": first_transition}
    for s in segments:
        if s.kind != "headland" and (s.kind, s.index) not in numbers:
            numbers[(s.kind, s.index)] = following[s.kind]
            following[s.kind] += 1
    return [s if s.kind == "headland" else replace(s, index=numbers[(s.kind, s.index)]) for s in segments]


def worked_ring(field_: Field, count: int, width: float, overlap: float) -> Polygon:
    """The ring the passes work: from the boundary to ``count`` spacings inside it, out of the obstacles."""
    outline = Polygon(field_.boundary.exterior)
    inner = outline.buffer(-pass_ring_width(count, width, overlap), join_style="mitre", mitre_limit=MITRE_LIMIT)
    return outline.difference(inner).intersection(field_.area)


def check_passes(field_: Field, segments: list[Segment], width: float, clearance: float) -> None:
    """Refuse passes whose implement leaves the field or touches an obstacle, and forward loops
    or transitions that do (with ``clearance``)."""
    allowed = field_.area
    band_room = allowed.buffer(-(0.5 * width - EDGE_TOLERANCE))
    # a transition ends on a pass and a loop drives along one: they need no more room than the pass
    turn_room = allowed.buffer(-(min(clearance, 0.5 * width) - EDGE_TOLERANCE))
    for segment in segments:
        rows = segment.sample(math.inf if segment.k0 == segment.k1 == 0.0 else 0.1)[:, :2]
        room = band_room if segment.kind == "headland" else turn_room
        if not room.covers(LineString(rows)):
            depth = max(float(np.max(shapely.distance(shapely.points(rows), room))), 0.0)
            what = f"headland pass {segment.index}" if segment.kind == "headland" else f"{segment.kind} {segment.index}"
            hits = any(LineString(rows).buffer(0.5 * width).intersects(o) for o in field_.obstacles)
            raise HeadlandPassError(
                f"{field_.source}: {what} at ({segment.x:.1f}, {segment.y:.1f}) "
                f"{'touches an obstacle' if hits else 'leaves the field'} by {depth:.2f} m; use fewer --headland-passes")


def corner_gaps(field_: Field, segments: list[Segment], width: float, ring: Polygon) -> Polygon:
    """What the passes leave unworked of their ring (the field's corners beyond the outermost
    pass's curves)."""
    swept = [LineString(np.concatenate([s.sample(0.1)[:, :2] for s in run])).buffer(0.5 * width, cap_style="flat")
             for run in headland_runs(segments)]
    return ring.difference(shapely.union_all(swept)) if swept else ring


def headland_runs(segments: list[Segment]) -> list[list[Segment]]:
    """Consecutive headland segments of one pass, each run once."""
    runs: list[list[Segment]] = []
    previous = None
    for segment in segments:
        if segment.kind == "headland":
            if previous is not None and previous.kind == "headland" and previous.index == segment.index:
                runs[-1].append(segment)
            else:
                runs.append([segment])
        previous = segment
    return runs



@dataclass
class PlanWithPasses(FieldPlan):
    """A field plan whose headland is worked by ``passes`` passes after the swaths (before
    them with ``passes_first``)."""

    passes: int = 0
    passes_first: bool = False  # the passes driven before the swaths
    pass_ring: Polygon | None = None  # the ring the passes work
    pass_gaps: Polygon | None = None  # what they leave of it (the field's corners)


def plan_with_passes(field_: Field, options: PlanOptions, limits: turns.TurnLimits, count: int,
                     first: bool = False) -> FieldPlan:
    """:func:`plan_field` and ``count`` headland passes after its swaths (``first``: before
    them, :func:`passes_before`); ``count`` 0 gives :func:`plan_field`'s plan itself. The
    headland is at least the passes' ring wide: with ``auto``, the wider of what the turns
    need and the ring; a fixed one narrower is refused."""
    if isinstance(count, bool) or not isinstance(count, int) or count < 0:
        raise FieldError(f"{field_.source}: --headland-passes: expected a whole number >= 0, got {count!r}")
    if first and count == 0:
        raise FieldError(f"{field_.source}: --headland-first: there are no headland passes to drive first; "
                         f"add --headland-passes N (N >= 1)")
    if count == 0:
        return plan_field(field_, options, limits)
    options.check(field_.source)
    ring_width = pass_ring_width(count, options.width, options.overlap)
    if options.headland_width is not None and options.headland_width < ring_width - 1e-9:
        raise FieldError(
            f"{field_.source}: --headland {options.headland_width:g}: {count} headland passes of a {options.width:g} m "
            f"implement ({options.overlap:g} m overlap) need a headland of at least {ring_width:.2f} m")
    plan = plan_field(field_, options, limits)
    if plan.headland_width < ring_width - 1e-9:  # auto: the turns need less than the passes' ring
        plan = plan_field(field_, replace(options, headland_width=ring_width), limits)
    last = plan.swaths[-1]
    numbers = [m.index for m in plan.manoeuvres] + [-1]
    if first:
        while True:
            start = plan.segments[0]
            try:
                passes = passes_before(field_, count, options.width, options.overlap, limits,
                                       (start.x, start.y, start.yaw), plan.swaths[0].index, options.turn_speed,
                                       max(numbers) + 1, max(numbers) + 1)
                break
            except NoWayOff:
                # auto: a wider headland moves the swaths' starts away from the innermost pass, as
                # long as it leaves less than one pass's spacing unworked inside the passes
                wider = plan.headland_width + HEADLAND_STEP
                if options.headland_width is not None or wider > ring_width + options.spacing:
                    raise
                plan = plan_field(field_, replace(options, headland_width=wider), limits)
                last = plan.swaths[-1]
                numbers = [m.index for m in plan.manoeuvres] + [-1]
        joins = [s.index for s in passes if s.kind == "transition"]
        join, after = (max(joins) if joins else None), -1  # the last transition leads onto the first swath
    else:
        passes = plan_passes(field_, count, options.width, options.overlap, limits, plan.segments[-1].end(),
                             last.index, options.turn_speed, max(numbers) + 1, max(numbers) + 1)
        join, after = max(numbers) + 1, last.index
    check_passes(field_, passes, options.width, options.clearance_m)
    manoeuvres = list(plan.manoeuvres)
    for kind, index in dict.fromkeys((s.kind, s.index) for s in passes if s.kind != "headland"):
        what = "loop" if kind == "turn" else "pass change"
        if kind == "transition" and index == join:
            what = "onto the swaths" if first else "onto the headland"
        manoeuvres.append(Manoeuvre(what, index, after, tuple(s for s in passes if (s.kind, s.index) == (kind, index))))
    ring = worked_ring(field_, count, options.width, options.overlap)
    segments = passes + plan.segments if first else plan.segments + passes
    return PlanWithPasses(field_, options, plan.headland_width, plan.lines, plan.workable, segments,
                          plan.swaths, manoeuvres, limits, plan.obstacle_headland, passes=count, pass_ring=ring,
                          pass_gaps=corner_gaps(field_, passes, options.width, ring), passes_first=first)
