"""Headland and swaths: the workable area and the parallel passes that cover it.

The **headland** is the ring of width W inside the boundary (and around every obstacle) where
the tractor turns; the **workable area** is what is left. Swaths run at ``angle`` (radians,
counter-clockwise from the odom x axis, i.e. from east), ``spacing = width - overlap`` apart,
centred so that the outermost bars just reach across the workable area. A swath is where the
implement bar -- a strip of the working width around the line -- meets the workable area, so a
swath reaches as far as any part of the bar still works (at a slanted edge the line itself runs
a little into the headland); a line crossing an obstacle or a bay of a concave field gives one
swath per piece. The best angle (``auto``) is searched by brute force over whole degrees with
an objective: fewest swaths (each costs a turn), then the least total swath length; or the least
estimated time (swaths at working speed, a turn's time per turn).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from shapely import affinity
from shapely.geometry import LineString, Polygon

from tractor_path_planner.field_file import Field, FieldError

MIN_SWATH_LENGTH = 1.0  # [m] shorter pieces are not worth a turn


@dataclass(frozen=True)
class SwathLines:
    """Swath pieces in the swath frame (the odom frame turned by -angle: swaths along +x)."""

    angle: float  # [rad] swath direction in the odom frame
    ys: tuple[float, ...]  # [m] each line's y in the swath frame
    pieces: tuple[tuple[tuple[float, float], ...], ...]  # per line: (x start, x end) of each piece

    @property
    def count(self) -> int:
        return sum(len(p) for p in self.pieces)

    @property
    def length(self) -> float:
        return sum(b - a for line in self.pieces for a, b in line)


def workable_area(field: Field, headland_width: float, obstacle_headland: float | None = None,
                  angle: float | None = None, clearance: float = 0.0) -> Polygon:
    """The area inside the headland and outside the obstacles' headlands (``obstacle_headland``
    wide; default: the field's). With a swath ``angle`` an obstacle's headland is only where the
    lane change around it needs room: ``obstacle_headland`` before and after it along the swaths,
    ``clearance`` beside it, so the lines that miss the obstacle are worked right past it."""
    inner = field.boundary.buffer(-headland_width, join_style="mitre")
    around = headland_width if obstacle_headland is None else obstacle_headland
    for obstacle in field.obstacles:
        if angle is None:
            keep_out = obstacle.buffer(around, join_style="mitre")
        else:
            c, s = math.cos(angle), math.sin(angle)
            near = obstacle.buffer(clearance, join_style="mitre")
            keep_out = shapely.union_all([affinity.translate(near, k * around * c, k * around * s)
                                          for k in (-1.0, 1.0)] + [near]).convex_hull
        inner = inner.difference(keep_out)
    return inner


def to_swath_frame(geometry, angle: float):  # noqa: ANN001, ANN201 - shapely geometries
    return affinity.rotate(geometry, -angle, origin=(0.0, 0.0), use_radians=True)


def from_swath_frame(x: float, y: float, angle: float) -> tuple[float, float]:
    c, s = math.cos(angle), math.sin(angle)
    return c * x - s * y, s * x + c * y


def line_count(height: float, width: float, spacing: float) -> int:
    """How many lines ``spacing`` apart a bar of ``width`` needs to cover ``height`` [m]."""
    return max(1, math.ceil((height - width) / spacing - 1e-9) + 1)


def guided_lines(y0: float, y1: float, width: float, spacing: float, offset: float) -> tuple[float, int]:
    """The first line and the count of lines ``offset + k spacing`` [m] (a guidance line's place
    across the swaths) whose bars cover [y0, y1]: from the last line whose bar still reaches
    y0 to the first whose bar reaches y1."""
    k0 = math.floor((y0 + 0.5 * width - offset) / spacing + 1e-9)
    k1 = math.ceil((y1 - 0.5 * width - offset) / spacing - 1e-9)
    return offset + k0 * spacing, max(k1 - k0 + 1, 1)


def swath_lines(workable: Polygon, angle: float, width: float, overlap: float,
                offset: float | None = None) -> SwathLines:
    """The swaths at ``angle`` covering ``workable`` (module docstring); with ``offset`` [m] one
    line of the set lies at that y of the swath frame (a guidance line's), else the set is
    centred across the area."""
    area = to_swath_frame(workable, angle)
    if area.is_empty:
        return SwathLines(angle, (), ())
    x0, y0, x1, y1 = area.bounds
    spacing = width - overlap
    height = y1 - y0
    if offset is None:
        n = line_count(height, width, spacing)
        first = y0 + 0.5 * (height - ((n - 1) * spacing + width)) + 0.5 * width
    else:
        first, n = guided_lines(y0, y1, width, spacing, offset)
    ys = first + spacing * np.arange(n)
    strips = shapely.box(x0 - 1.0, ys - 0.5 * width, x1 + 1.0, ys + 0.5 * width)
    shapely.prepare(area)
    parts, line_of = shapely.get_parts(shapely.intersection(strips, area), return_index=True)
    keep = shapely.area(parts) > 0.0
    bounds = shapely.bounds(parts[keep])
    line_of = line_of[keep]
    # an obstacle's headland (a hole) cuts a line that runs through it, even where part of the
    # bar could pass beside it (the bar's part beside it still works the line's neighbourhood)
    holes = [Polygon(ring) for part in getattr(area, "geoms", [area]) for ring in part.interiors]
    hole_ys = [hole.bounds[1::2] for hole in holes]  # a line outside a hole's y range cannot cross it
    # the parts come in the strips' order: line k's rows are one slice (not a mask over all rows per line)
    cuts = np.searchsorted(line_of, np.arange(n + 1))
    pieces = []
    for line in range(n):
        merged: list[tuple[float, float]] = []
        rows = bounds[cuts[line]:cuts[line + 1]]
        for a, b in sorted(zip(rows[:, 0].tolist(), rows[:, 2].tolist())):
            if merged and a <= merged[-1][1]:  # parts of one bar that overlap along x are one swath
                merged[-1] = (merged[-1][0], max(b, merged[-1][1]))
            else:
                merged.append((a, b))
        for hole, (hole_y0, hole_y1) in zip(holes, hole_ys):
            if not hole_y0 <= ys[line] <= hole_y1:
                continue
            cut = hole.intersection(LineString([(x0 - 1.0, ys[line]), (x1 + 1.0, ys[line])]))
            if not cut.is_empty:
                h0, _, h1, _ = cut.bounds
                merged = [part for a, b in merged for part in ((a, min(b, h0)), (max(a, h1), b)) if part[1] > part[0]]
        pieces.append(tuple((a, b) for a, b in merged if b - a >= MIN_SWATH_LENGTH))
    return SwathLines(angle, tuple(float(y) for y in ys), tuple(pieces))


def bay_splits(inner: Polygon, angle: float, width: float, overlap: float) -> int:
    """How many swath lines at ``angle`` leave the field inside the headland (a bay of a concave
    field) and come back: ``inner`` is the field inside its headland, obstacles left in."""
    return sum(len(p) > 1 for p in swath_lines(inner, angle, width, overlap).pieces)


def fewest_swaths(lines: SwathLines) -> tuple[float, ...]:
    """Objective: fewest swaths (each costs a turn), then the least swath length."""
    return (lines.count, round(lines.length, 3))


def least_time(working_speed: float, turn_time: float):  # noqa: ANN201 - an objective
    """Objective: the least estimated time, swaths at ``working_speed`` [m/s] plus ``turn_time``
    [s] per turn."""
    def objective(lines: SwathLines) -> tuple[float, ...]:
        return (round(lines.length / working_speed + max(lines.count - 1, 0) * turn_time, 3),)

    return objective


def best_angle(workable: Polygon, width: float, overlap: float, coarse: int = 5,
               inner: Polygon | None = None, objective=fewest_swaths) -> SwathLines:  # noqa: ANN001
    """The swaths of the best whole-degree angle in [0, 180) by ``objective`` (default: fewest
    swaths, then shortest); with ``inner`` (a concave field inside its headland), first the fewest lines split by a bay
    (which the route cannot join: :func:`bay_splits`).

    Brute force in two passes: every ``coarse`` degrees, then every degree around the three best
    (the number of swaths follows the field's width across the swaths, which changes slowly with
    the angle)."""
    scores: dict[int, tuple[tuple[float, ...], SwathLines]] = {}
    convex = (objective is fewest_swaths and inner is None
              and workable.convex_hull.area <= workable.area * (1.0 + 1e-9))

    def score(degrees: int) -> tuple[float, ...]:
        degrees %= 180
        if degrees not in scores:
            lines = swath_lines(workable, math.radians(degrees), width, overlap)
            bays = bay_splits(inner, math.radians(degrees), width, overlap) if inner is not None else 0
            key = (bays, *objective(lines)) if lines.count else (math.inf, math.inf)
            scores[degrees] = (key, lines)
        return scores[degrees][0]

    def rough(degrees: int) -> tuple[float, ...]:
        # a convex area has one swath per line: the coarse pass of fewest swaths only needs the lines' count
        if not convex:
            return score(degrees)
        x0, y0, x1, y1 = to_swath_frame(workable, math.radians(degrees)).bounds
        return (line_count(y1 - y0, width, width - overlap),)

    ranked = sorted(range(0, 180, coarse), key=rough)
    for centre in ranked[:3]:
        for degrees in range(centre - coarse + 1, centre + coarse):
            score(degrees)
    best = min(scores, key=lambda d: (score(d), d))
    return scores[best][1]


def check_wide_enough(field: Field, workable: Polygon, width: float, headland_width: float) -> None:
    """Refuse a field the implement cannot work: nothing of the bar's width fits inside the headland."""
    if workable.is_empty or workable.buffer(-0.5 * width + 1e-9).is_empty:
        minimum = field.boundary.minimum_rotated_rectangle
        sides = sorted(math.dist(a, b) for a, b in zip(minimum.exterior.coords, minimum.exterior.coords[1:]))
        raise FieldError(
            f"{field.source}: the field is too narrow for the implement: {sides[0]:.2f} m at its narrowest, where a "
            f"{width:g} m implement with a {headland_width:.2f} m headland on each side needs "
            f"{width + 2.0 * headland_width:.2f} m"
        )
