"""Curved swaths: passes laid as offset curves of a reference curve, smoothed to what the tractor steers.

The **reference** is a shapely ``LineString`` in the odom frame: a chain of the boundary's
vertices (:func:`boundary_edges`, :func:`reference_edge`), or any guidance curve. A polyline
turns at its vertices, which no tractor can follow; it is **smoothed** by spreading each
vertex's deflection ``alpha_i`` over a window ``W`` either side of it: the curvature becomes a
sum of triangles::

    kappa(s) = sum_i alpha_i max(0, W - |s - s_i|) / W^2

piecewise linear in arc length, so the smoothed reference is a chain of clothoids
(:class:`~tractor_path_planner.segments.Segment`), continuous in heading and curvature. Each
triangle turns by exactly its vertex's deflection, and a symmetric window keeps the heading's
mean (the curve leaves a corner on the line it would have, to first order in alpha). With the
vertices ``W`` apart (an arc sampled every ``W``) the triangles sum to a constant: the arc
itself. ``W`` starts at the median edge and grows by a quarter until the curvature and its
rate stay within the tractor's limits **at working speed** (``|kappa| <= kappa_max``,
``|dkappa/ds| <= 0.5 max_steer_rate / (L v_work)``: the turns' margins, at the speed the
swaths are driven). The reference is extended straight beyond its ends far enough to cross
the whole field.

Swath j is the offset curve at ``d_j`` to the left of the smoothed reference (spacing
``width - overlap``, centred on the workable area as the straight swaths are): exact offsets,
so neighbouring swaths are parallel everywhere. Between two knots of the reference (curvature
``kappa_a`` to ``kappa_b`` over ``ds``) the offset's curvature is ``kappa / (1 - d kappa)`` and its
length ``ds (1 - d (kappa_a + kappa_b) / 2)``: a clothoid piece again (its curvature is linear in
the reference's arc length, not quite in its own: where the reference's curvature changes, the
piece is cut in up to ``OFFSET_PARTS`` and each part's length is the one that turns it by the
reference's own heading change, so the swath's heading never drifts; it stays within a
millimetre of the exact offset, tested). Inward offsets tighten the curve (radius ``R - d``): a swath whose
curvature or rate exceeds the limits is refused naming it. A swath reaches as far as any part
of the implement bar (square to the curve) still works, as a straight swath does (bisected to
a millimetre).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import LineString, Polygon
from shapely.geometry.polygon import orient

from tractor_path_planner.field_file import Field, FieldError
from tractor_path_planner.segments import Segment, chain

CORNER_DEG = 30.0  # [deg] a boundary vertex turning more than this ends an edge
MIN_WINDOW = 2.0  # [m] the least smoothing half-width
WINDOW_GROWTH = 1.25
WINDOW_TRIES = 40
STATION_STEP = 0.25  # [m] along the reference: where the bar is tested against the workable area
END_TOLERANCE = 1e-3  # [m] a swath's ends bisected to this
MIN_SWATH_LENGTH = 1.0  # [m] as straight swaths
OFFSET_BEND = 1e-9  # [rad] how far a piece's linear curvature may bend off the offset's, about
OFFSET_PARTS = 128  # at most this many pieces per piece of the reference


@dataclass(frozen=True)
class Reference:
    """The smoothed reference: from ``start`` (x, y, yaw), curvature ``kappa[k]`` at arc length
    ``knots[k]``, linear between knots (a clothoid chain)."""

    start: tuple[float, float, float]
    knots: tuple[float, ...]  # [m] from 0 to the length
    kappa: tuple[float, ...]  # [1/m]
    window: float  # [m] the smoothing's half-width W

    @property
    def length(self) -> float:
        return self.knots[-1]

    def segments(self) -> list[Segment]:
        """The chain, a segment per knot interval (the knots are more than 1e-6 m apart)."""
        return list(self._segments)

    @functools.cached_property
    def _segments(self) -> tuple[Segment, ...]:
        pieces = [(b - a, ka, kb) for a, b, ka, kb in zip(self.knots, self.knots[1:], self.kappa, self.kappa[1:])]
        return tuple(chain("swath", 0, self.start, pieces, 1.0))

    def kappa_at(self, s: np.ndarray | float) -> np.ndarray:
        return np.interp(s, self.knots, self.kappa)

    def stations(self, s: np.ndarray) -> np.ndarray:
        """(N, 3) rows x, y, yaw of the smoothed reference at arc lengths ``s`` (ascending)."""
        out = np.empty((len(s), 3))
        segments = self._segments
        starts = np.asarray(self.knots[:-1])
        which = np.clip(np.searchsorted(starts, s, side="right") - 1, 0, len(segments) - 1)
        for k in np.unique(which):
            rows = which == k
            local = s[rows] - starts[k]
            x, y = segments[k].position(local)
            out[rows, 0], out[rows, 1], out[rows, 2] = x, y, segments[k].heading(local)
        return out

    def polyline(self, step: float = 0.5) -> np.ndarray:
        return self.stations(np.linspace(0.0, self.length, max(2, math.ceil(self.length / step) + 1)))[:, :2]


def boundary_edges(field_: Field) -> list[LineString]:
    """The boundary's edges: chains of vertices between corners (vertices turning more than
    ``CORNER_DEG``), counter-clockwise (the field on their left), numbered from the first corner
    after the ring's first vertex. A ring without corners is one edge from its first vertex."""
    ring = orient(Polygon(field_.boundary.exterior), 1.0)
    points = [tuple(p) for p in ring.exterior.coords[:-1]]
    n = len(points)

    def turn(k: int) -> float:
        a, p, b = points[k - 1], points[k], points[(k + 1) % n]
        return math.remainder(math.atan2(b[1] - p[1], b[0] - p[0]) - math.atan2(p[1] - a[1], p[0] - a[0]), math.tau)

    corners = [k for k in range(n) if abs(turn(k)) > math.radians(CORNER_DEG)]
    if not corners:
        return [LineString(points + [points[0]])]
    edges = []
    for a, b in zip(corners, corners[1:] + [corners[0] + n]):
        edges.append(LineString([points[k % n] for k in range(a, b + 1)]))
    return edges


def reference_edge(field_: Field, spec: str) -> tuple[LineString, str]:
    """The reference of ``--reference``: ``longest-curved`` (the longest edge of three or more
    vertices, else the longest edge) or ``edge:N`` (:func:`boundary_edges`' N); and a phrase
    naming it."""
    edges = boundary_edges(field_)
    if spec.startswith("edge:"):
        text = spec[5:]
        if not text.isdigit() or int(text) >= len(edges):
            raise FieldError(f"{field_.source}: --reference {spec}: expected edge:N with N in 0..{len(edges) - 1} "
                             f"(the field's {len(edges)} edges between corners of more than {CORNER_DEG:g} deg)")
        k = int(text)
    elif spec == "longest-curved":
        curved = [k for k, e in enumerate(edges) if len(e.coords) >= 3]
        k = max(curved or range(len(edges)), key=lambda i: edges[i].length)
    else:
        raise FieldError(f"{field_.source}: --reference: expected longest-curved or edge:N, got {spec!r}")
    edge = edges[k]
    return edge, f"edge {k} ({len(edge.coords)} vertices, {edge.length:.1f} m)"


def smooth_reference(line: LineString, kappa_max: float, sharpness: float, extend: float) -> Reference:
    """The reference ``line`` smoothed within ``kappa_max`` [1/m] and ``sharpness`` [1/m^2],
    extended straight by at least ``extend`` [m] beyond both ends (module docstring)."""
    points = np.asarray(line.coords, dtype=float)[:, :2]
    keep = np.concatenate([[True], np.hypot(*np.diff(points, axis=0).T) > 1e-9])
    points = points[keep]
    if len(points) < 2:
        raise FieldError("curved swaths: the reference curve needs two distinct points")
    steps = np.diff(points, axis=0)
    lengths = np.hypot(steps[:, 0], steps[:, 1])
    headings = np.arctan2(steps[:, 1], steps[:, 0])
    deflections = np.remainder(np.diff(headings) + math.pi, math.tau) - math.pi
    window = max(MIN_WINDOW, float(np.median(lengths)))
    for _ in range(WINDOW_TRIES):
        lead = max(extend, 2.0 * window)
        at = lead + np.cumsum(lengths)[:-1]  # the interior vertices' arc lengths
        total = lead + float(lengths.sum()) + lead
        knots = np.unique(np.clip(np.concatenate([[0.0, total], at - window, at, at + window]), 0.0, total))
        knots = knots[np.concatenate([[True], np.diff(knots) > 1e-6])]  # one knot where two nearly meet
        knots[-1] = total
        kappa = np.zeros_like(knots)
        for alpha, s_i in zip(deflections, at):
            kappa += alpha * np.maximum(0.0, window - np.abs(knots - s_i)) / (window * window)
        rate = np.abs(np.diff(kappa)) / np.maximum(np.diff(knots), 1e-12)
        if np.abs(kappa).max(initial=0.0) <= kappa_max and rate.max(initial=0.0) <= sharpness:
            x0 = points[0] - lead * np.array([math.cos(headings[0]), math.sin(headings[0])])
            return Reference((float(x0[0]), float(x0[1]), float(headings[0])), tuple(knots.tolist()),
                             tuple(kappa.tolist()), window)
        window *= WINDOW_GROWTH
    raise FieldError(f"curved swaths: the reference turns too sharply to smooth within the tractor's limits "
                     f"(a {window:.0f} m window still exceeds them); choose another --reference")


def lateral(reference: Reference, points: np.ndarray) -> np.ndarray:
    """Signed distance [m] of ``points`` (N, 2) from the smoothed reference (+: left of it)."""
    poly = reference.polyline()
    line = LineString(poly)
    at = shapely.line_locate_point(line, shapely.points(points))
    foot = shapely.get_coordinates(shapely.line_interpolate_point(line, at))
    ahead = shapely.get_coordinates(shapely.line_interpolate_point(line, np.minimum(at + 0.01, line.length)))
    behind = shapely.get_coordinates(shapely.line_interpolate_point(line, np.maximum(at - 0.01, 0.0)))
    tangent = ahead - behind
    side = np.sign(tangent[:, 0] * (points[:, 1] - foot[:, 1]) - tangent[:, 1] * (points[:, 0] - foot[:, 0]))
    return side * np.hypot(points[:, 0] - foot[:, 0], points[:, 1] - foot[:, 1])


@dataclass(frozen=True)
class CurvedLines:
    """The curved swaths' lines: offsets of the reference and, per line, its piece's arc lengths
    along the reference (s start, s end); a line without a piece has ()."""

    reference: Reference
    offsets: tuple[float, ...]  # [m] left of the reference
    pieces: tuple[tuple[tuple[float, float], ...], ...]

    @property
    def count(self) -> int:
        return sum(len(p) for p in self.pieces)


def _bars(reference: Reference, s: np.ndarray, offset: float, width: float) -> np.ndarray:
    rows = reference.stations(s)
    nx, ny = -np.sin(rows[:, 2]), np.cos(rows[:, 2])
    near, far = offset - 0.5 * width, offset + 0.5 * width
    ends = np.stack([np.column_stack([rows[:, 0] + near * nx, rows[:, 1] + near * ny]),
                     np.column_stack([rows[:, 0] + far * nx, rows[:, 1] + far * ny])], axis=1)
    return shapely.linestrings(ends)


def curved_lines(workable: Polygon, reference: Reference, width: float, overlap: float, where: str) -> CurvedLines:
    """The offsets of ``reference`` covering ``workable`` and where each one's bar works it."""
    spacing = width - overlap
    outline = shapely.get_coordinates(shapely.segmentize(shapely.boundary(workable), 1.0))
    d = lateral(reference, outline)
    low, high = float(d.min()), float(d.max())
    height = high - low
    n = max(1, math.ceil((height - width) / spacing - 1e-9) + 1)
    first = low + 0.5 * (height - ((n - 1) * spacing + width)) + 0.5 * width
    offsets = first + spacing * np.arange(n)
    shapely.prepare(workable)
    s = np.arange(0.0, reference.length, STATION_STEP)
    pieces = []
    for j, offset in enumerate(offsets):
        works = shapely.intersects(workable, _bars(reference, s, float(offset), width))
        edges = np.flatnonzero(np.diff(np.concatenate([[False], works, [False]]).astype(int)))
        runs = []
        for a, b in zip(edges[::2], edges[1::2] - 1):  # stations a..b work
            start = _bisect(workable, reference, float(offset), width, s[a], s[max(a - 1, 0)]) if a > 0 else s[a]
            end = _bisect(workable, reference, float(offset), width, s[b], s[min(b + 1, len(s) - 1)])
            if end - start >= MIN_SWATH_LENGTH:
                runs.append((start, end))
        if len(runs) > 1:
            raise FieldError(f"{where}: curved swath line {j} ({offset:.2f} m from the reference) leaves the workable "
                             f"area and comes back ({len(runs)} pieces: an obstacle or a bay); curved swaths round "
                             f"them are not planned yet: use --swaths straight or another --reference")
        pieces.append(tuple(runs))
    return CurvedLines(reference, tuple(float(o) for o in offsets), tuple(pieces))


def _bisect(workable: Polygon, reference: Reference, offset: float, width: float, inside: float, out: float) -> float:
    """The arc length between ``inside`` (the bar works) and ``out`` (it does not) where it stops."""
    while abs(out - inside) > END_TOLERANCE:
        middle = 0.5 * (inside + out)
        if shapely.intersects(workable, _bars(reference, np.array([middle]), offset, width))[0]:
            inside = middle
        else:
            out = middle
    return inside


def offset_pieces(reference: Reference, offset: float, s0: float, s1: float) -> tuple[tuple[float, float, float], list]:
    """The swath at ``offset`` [m] from arc length ``s0`` to ``s1`` of the reference: its start
    pose and its pieces (length, k0, k1) (module docstring); raises ValueError where the offset
    passes the reference's centre of curvature."""
    inner = [k for k in reference.knots if s0 < k < s1]
    knots = [s0, *inner, s1]
    s = [knots[0]]  # each ramp of the reference cut so that kappa / (1 - d kappa) is near linear on each piece
    for a, b in zip(knots, knots[1:]):
        ka, kb = (float(v) for v in reference.kappa_at(np.array([a, b])))
        bend = abs(offset) * (kb - ka) ** 2 * (b - a) / max(1.0 - offset * max(ka, kb), 1e-6) ** 3
        parts = int(min(OFFSET_PARTS, max(1, math.ceil(math.sqrt(bend / OFFSET_BEND)))))
        s += [a + (b - a) * (k + 1) / parts for k in range(parts)]
    s = np.array(s)
    kappa = reference.kappa_at(s)
    shrink = 1.0 - offset * kappa
    if shrink.min() <= 1e-6:
        raise ValueError(f"the offset {offset:.2f} m passes the reference's centre of curvature")
    k_off = kappa / shrink
    turn = np.diff(s) * 0.5 * (kappa[:-1] + kappa[1:])  # each piece's heading change, the offset's too
    exact = np.diff(s) - offset * turn  # the offset's arc length
    mean = 0.5 * (k_off[:-1] + k_off[1:])
    # the length that turns the piece's linear curvature by exactly the reference's heading change
    # (so the swath's heading never drifts from the reference's), where it is well defined
    with np.errstate(divide="ignore", invalid="ignore"):
        turning = turn / mean
    good = (np.abs(mean) * exact > 1e-9) & (np.abs(turning / exact - 1.0) < 0.1)
    lengths = np.where(good, turning, exact)
    x, y, yaw = reference.stations(np.array([s0]))[0]
    start = (float(x - offset * math.sin(yaw)), float(y + offset * math.cos(yaw)), float(yaw))
    return start, [(float(length), float(a), float(b)) for length, a, b in zip(lengths, k_off[:-1], k_off[1:])]
