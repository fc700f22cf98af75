"""A coverage plan of curved swaths: offsets of a reference curve (:mod:`.curved_swaths`), the
route, forward headland turns between them, one timed path -- the chain of :mod:`.field_plan`
for swaths that are not straight.

:func:`plan_curved` takes the reference as a shapely ``LineString`` (a boundary edge, or a
guidance curve from elsewhere). Swaths are driven at the working speed along their smoothed
curves (segments of kind ``swath``, one index per swath, many clothoids each). A curved swath
ends with some curvature and the next starts with some, at headings that are not exactly
opposite and at ends that are not abreast: the turn between them is the forward U or Omega of
:func:`~tractor_path_planner.turns.turn_pieces` for the lateral distance, with a clothoid off
the swath's end curvature to straight and one onto the next swath's start curvature (at the
turn speed's sharpness), a straight before and after, and its straights' and arcs' lengths
solved (``least_squares``, as the K-turns are) so the chain ends exactly on the next swath's
start. Every turn is checked inside the field with its clearance (:func:`.field_plan.check_inside`);
``--headland auto`` widens the headland from the turns' reach until they fit, as for straight
swaths. Not planned with curved swaths (refused in one line): obstacles, bays that split a line,
K-turns, headland passes.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from shapely.geometry import LineString

from tractor_path_planner import route, turns
from tractor_path_planner.curved_swaths import CurvedLines, curved_lines, offset_pieces, smooth_reference
from tractor_path_planner.field_file import Field, FieldError
from tractor_path_planner.field_plan import (
    HEADLAND_STEP,
    HEADLAND_TRIES,
    FieldPlan,
    Manoeuvre,
    PlanOptions,
    PlanRefused,
    check_inside,
)
from tractor_path_planner.segments import Segment, chain, driven_backwards
from tractor_path_planner.swaths import SwathLines, check_wide_enough, workable_area

MAX_SKEW = math.radians(45.0)  # [rad] how far from opposite two swath ends' headings may be for a turn
TURN_TOLERANCE = 1e-9  # [m], [rad] how close a turn must end to the next swath's start


def working_limits(limits: turns.TurnLimits, working_speed: float) -> turns.TurnLimits:
    """The limits at the working speed: the same curvature, the sharpness scaled by
    ``v_turn / v_work`` (``dkappa/ds = dphi/dt / (L v)``)."""
    return replace(limits, sharpness=limits.sharpness * limits.speed / working_speed, speed=working_speed)


def turn_between(start: tuple[float, float, float], end: tuple[float, float, float],
                 limits: turns.TurnLimits) -> tuple[list[turns.Piece], str]:
    """A forward turn from ``start`` to ``end`` (x, y, yaw; curvature 0 at both), about opposite
    headings: the U or Omega for the lateral distance with straights before and after, its
    straights' and arcs' lengths solved so it ends on ``end`` (module docstring)."""
    from scipy.optimize import least_squares

    x0, y0, yaw0 = start
    c, s = math.cos(yaw0), math.sin(yaw0)
    dx, dy = end[0] - x0, end[1] - y0
    bx, by, byaw = c * dx + s * dy, -s * dx + c * dy, math.remainder(end[2] - yaw0, math.tau)
    if abs(math.remainder(byaw - math.pi, math.tau)) > MAX_SKEW or abs(by) < 1e-6:
        raise ValueError(f"no forward turn: the next swath starts {by:.2f} m aside heading "
                         f"{math.degrees(byaw):.0f} deg from this one's end")
    base, kind = turns.turn_pieces(abs(by), limits)
    if by < 0.0:
        base = turns.mirrored(base)
    free = [k for k, p in enumerate(base) if p[1] == p[2] and p[1] != 0.0]

    def pieces(v: np.ndarray) -> list[turns.Piece]:
        lengths = dict(zip(free, v[2:]))
        return ([(float(v[0]), 0.0, 0.0)] + [(float(lengths.get(k, p[0])), p[1], p[2]) for k, p in enumerate(base)]
                + [(float(v[1]), 0.0, 0.0)])

    def miss(v: np.ndarray) -> list[float]:
        x, y, yaw = turns.end_pose(pieces(v))
        return [x - bx, y - by, math.remainder(yaw - byaw, math.tau)]

    guess = np.array([max(bx, 0.0), max(-bx, 0.0)] + [base[k][0] for k in free])
    fit = least_squares(miss, guess, bounds=(0.0, math.inf), xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=2000)
    if max(abs(v) for v in miss(fit.x)) > TURN_TOLERANCE:
        raise ValueError(f"no forward turn reaches the next swath ({bx:.2f} m ahead, {by:.2f} m aside, heading "
                         f"{math.degrees(byaw):.0f} deg)")
    return [p for p in pieces(fit.x) if p[0] > 1e-9], kind


def _swath_segments(lines: CurvedLines, line: int, index: int, speed: float, backwards: bool) -> list[Segment]:
    s0, s1 = lines.pieces[line][0]
    start, pieces = offset_pieces(lines.reference, lines.offsets[line], s0, s1)
    forward = chain("swath", index, start, pieces, speed)
    return driven_backwards(forward) if backwards else forward


def _onto(start: Segment, sharpness: float) -> tuple[tuple[float, float, float], list[turns.Piece]]:
    """Where a clothoid from straight onto ``start``'s curvature begins, and its piece."""
    length = abs(start.k0) / sharpness
    if length <= 1e-9:
        return (start.x, start.y, start.yaw), []
    back = Segment("turn", 0, start.x, start.y, start.yaw + math.pi, length, -start.k0, 0.0, 1.0).end()
    return (back[0], back[1], math.remainder(back[2] - math.pi, math.tau)), [(length, 0.0, start.k0)]


def _assemble(field_: Field, options: PlanOptions, lines: CurvedLines, limits: turns.TurnLimits,
              work: turns.TurnLimits) -> tuple[list[Segment], list[Segment], list[Manoeuvre]]:
    order = [k for k in route.visit_order(len(lines.offsets), route.parse_order(options.order)) if lines.pieces[k]]
    segments: list[Segment] = []
    firsts: list[Segment] = []
    manoeuvres: list[Manoeuvre] = []
    for visit, line in enumerate(order):
        swath = _swath_segments(lines, line, visit, options.working_speed, visit % 2 == 1)
        if segments:
            turn = visit - 1
            end = segments[-1]
            off = abs(end.k1) / limits.sharpness
            out = [(off, end.k1, 0.0)] if off > 1e-9 else []
            leave = chain("turn", turn, end.end(), out, options.turn_speed)[-1].end() if out else end.end()
            arrive, onto = _onto(swath[0], limits.sharpness)
            try:
                shape, kind = turn_between(leave, arrive, limits)
            except ValueError as exc:
                raise FieldError(f"{field_.source}: turn {turn} after curved swath {visit - 1}: {exc}") from None
            new = chain("turn", turn, end.end(), out + shape + onto, options.turn_speed)
            segments.extend(new)
            manoeuvres.append(Manoeuvre(kind, turn, visit - 1, tuple(new)))
        _check_drivable(field_, swath, work, visit, lines.offsets[line])
        segments.extend(swath)
        firsts.append(swath[0])
    return segments, firsts, manoeuvres


def _check_drivable(field_: Field, swath: list[Segment], work: turns.TurnLimits, index: int, offset: float) -> None:
    """Refuse a swath tighter than the tractor steers at working speed (an inward offset)."""
    kappa = max(max(abs(s.k0), abs(s.k1)) for s in swath)
    rate = max(abs(s.sharpness) for s in swath)
    if kappa > work.kappa_max * (1.0 + 1e-9) or rate > work.sharpness * (1.0 + 1e-6):
        raise FieldError(
            f"{field_.source}: curved swath {index} ({offset:.2f} m from the reference) turns with radius "
            f"{1.0 / max(kappa, 1e-12):.1f} m and curvature rate {rate:.4f} 1/m^2; the tractor steers at most "
            f"{work.kappa_max:.4f} 1/m and {work.sharpness:.4f} 1/m^2 at {work.speed:g} m/s: use a lower "
            f"--working-speed or another --reference")


def plan_curved(field_: Field, options: PlanOptions, limits: turns.TurnLimits, reference: LineString,
                name: str = "the reference curve") -> FieldPlan:
    """The coverage plan of ``field_`` with swaths parallel to ``reference`` (module docstring)."""
    options.check(field_.source)
    if field_.obstacles:
        raise FieldError(f"{field_.source}: --swaths curved: fields with obstacles are not planned with curved swaths "
                         f"yet (no lane change round them); use --swaths straight")
    if options.allow_reverse or options.turn not in ("auto", "u", "omega"):
        raise FieldError(f"{field_.source}: --swaths curved: turns are forward only (no --allow-reverse, --turn k_turn)")
    work = working_limits(limits, options.working_speed)
    size = math.dist(*np.reshape(field_.boundary.bounds, (2, 2)))
    smooth = smooth_reference(reference, work.kappa_max, work.sharpness, size + 10.0)
    clearance = options.clearance_m
    if options.headland_width is not None:
        return _plan_with(field_, options, limits, work, smooth, options.headland_width, clearance, name)
    reach = turns.extent(turns.turn_pieces(options.spacing, limits)[0])
    width = math.ceil((reach + clearance) / HEADLAND_STEP) * HEADLAND_STEP
    last: PlanRefused | None = None
    for _ in range(HEADLAND_TRIES):
        try:
            return _plan_with(field_, options, limits, work, smooth, width, clearance, name)
        except PlanRefused as refused:
            last = refused
            width = max(width + HEADLAND_STEP, math.ceil(refused.needed / HEADLAND_STEP) * HEADLAND_STEP)
    assert last is not None
    raise last


def _plan_with(field_: Field, options: PlanOptions, limits: turns.TurnLimits, work: turns.TurnLimits,
               smooth, headland: float, clearance: float, name: str) -> FieldPlan:  # noqa: ANN001
    workable = workable_area(field_, headland)
    check_wide_enough(field_, workable, options.width, headland)
    lines = curved_lines(workable, smooth, options.width, options.overlap, field_.source)
    if not lines.count:
        raise FieldError(f"{field_.source}: no curved swath of {options.width:g} m fits inside a {headland:.2f} m headland")
    segments, firsts, manoeuvres = _assemble(field_, options, lines, limits, work)
    check_inside(field_, manoeuvres, headland, clearance)
    straight = SwathLines(smooth.start[2], lines.offsets, tuple(() for _ in lines.offsets))
    plan = FieldPlan(field_, options, headland, straight, workable, segments, firsts, manoeuvres, limits)
    plan.curved = lines  # type: ignore[attr-defined]  # read by plan_files and the metrics' frame
    plan.reference_name = name  # type: ignore[attr-defined]
    return plan
