"""Farm data between a farm file and a field: lon/lat shapes, projected and made into keep-outs.

The readers (:mod:`.isoxml_file` for ISOXML task data, :mod:`.gis_file` for shapefiles, KML/KMZ
and GeoPackages) give a :class:`FarmShapes` in WGS84 longitude/latitude; :func:`project_shapes`
maps it into the field's tangent frame (:class:`~tractor_path_planner.field_file.Origin`), where
sizes are metres:

* a **point obstacle** (a pylon, a post, a stone) becomes a disc of ``POINT_OBSTACLE_RADIUS``;
* a **line obstacle** (a fence, a ditch) a band of half its width (ISOXML's ``LSG`` width, else
  ``LINE_OBSTACLE_HALF_WIDTH``) each side;
* an obstacle polygon smaller than ``TINY_OBSTACLE_M2`` (a post surveyed as a few points
  centimetres apart, or collinear ones) is a point obstacle around it: the planner's keep-out
  around an obstacle is sized from the obstacle's extent, and a sliver would give none;
* overlapping obstacles are merged (a buffered post inside a pond), an obstacle outside the
  boundary is dropped and one across it cut out of the boundary, each with a warning;
* an **A+** guidance line (a point and a heading, degrees clockwise from north) gets its second
  point 100 m along the geodesic of that heading, so both kinds are two points in the frame.
"""

from __future__ import annotations

import importlib
import math
import sys
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import shapely
from shapely.geometry import Point, Polygon
from shapely.geometry.base import BaseGeometry

from tractor_path_planner.field_file import Field, FieldError, GuidanceLine, Origin, _field, _ring, at_sea_warnings

POINT_OBSTACLE_RADIUS = 1.0  # [m] a point obstacle's keep-out radius (the turns' clearance comes on top)
LINE_OBSTACLE_HALF_WIDTH = 0.5  # [m] each side of a line obstacle without a width
TINY_OBSTACLE_M2 = 1.0  # [m^2] an obstacle polygon below this is taken as a point obstacle
A_PLUS_LENGTH = 100.0  # [m] where an A+ line's second point is put
ZIP_MEMBER_LIMIT = 256 * 2**20  # [bytes] the largest file read out of a zip (a zip bomb is refused)
GIS_SUFFIXES = (".shp", ".kml", ".kmz", ".gpkg")


@dataclass(frozen=True)
class Obstacle:
    """An obstacle of a farm file in lon/lat: a Point, LineString or Polygon, with the half-width
    [m] it is buffered by when it is a point or a line (or a tiny polygon)."""

    what: str  # for messages: "PNT 'pylon'", "feature 3"
    geometry: BaseGeometry
    radius: float = POINT_OBSTACLE_RADIUS
    name: str = ""  # the file's own name of it, where it has one

    @property
    def kind(self) -> str:
        """"point", "line" or "polygon"."""
        return {"Point": "point", "LineString": "line"}.get(self.geometry.geom_type, "polygon")


@dataclass(frozen=True)
class RawGuidance:
    """A guidance line in lon/lat: ``b`` for an AB line, ``heading`` [deg clockwise from north] for A+."""

    name: str
    ident: str
    kind: str  # "AB" or "A+"
    a: tuple[float, float]
    b: tuple[float, float] | None
    heading: float | None = None
    spacing: float | None = None  # [m]


@dataclass(frozen=True)
class FarmShapes:
    """One field of a farm file in WGS84 lon/lat: the boundary's rings (closed; the first the
    exterior, the others obstacles), further obstacles, the headland polygon, the guidance."""

    name: str
    label: str  # names the field in messages: "partfield PFD1 'North'"
    rings: tuple[tuple[tuple[float, float], ...], ...]
    obstacles: tuple[Obstacle, ...] = ()
    headland: Polygon | None = None
    guidance: tuple[RawGuidance, ...] = ()
    warnings: tuple[str, ...] = ()
    order: str = "gis"  # how the format orders a position (field_file.COORDINATE_ORDER), for hints
    farm_links: tuple[tuple[str, tuple[tuple[str, Any], ...]], ...] = ()  # ISOXML: Field.farm_links


@dataclass(frozen=True)
class Projected:
    boundary: Polygon
    obstacles: tuple[Polygon, ...]
    obstacle_names: tuple[str, ...]  # beside obstacles: the file's names of what each merges
    headland: Polygon | None
    guidance: tuple[GuidanceLine, ...]
    warnings: tuple[str, ...]


def farm_kind(path: Path) -> str | None:
    """"isoxml", "gis" or None (GeoJSON, YAML: read by :mod:`.field_file` itself) by the path."""
    suffix = path.suffix.lower()
    if path.is_dir() or suffix == ".xml":
        return "isoxml"
    if suffix in GIS_SUFFIXES:
        return "gis"
    if suffix == ".zip":
        import zipfile

        try:
            with zipfile.ZipFile(path) as archive:
                names = [n.rsplit("/", 1)[-1].upper() for n in archive.namelist()]
        except (OSError, zipfile.BadZipFile) as exc:
            raise FieldError(f"{path}: not a readable zip file: {exc}") from None
        if "TASKDATA.XML" in names:
            return "isoxml"
        if any(n.endswith(".SHP") for n in names):
            return "gis"
        raise FieldError(f"{path}: the zip holds neither ISOXML task data (TASKDATA.XML) nor a shapefile (.shp)")
    return None


def need_module(module: str, where: str, what: str) -> Any:
    """Import ``module`` for reading ``what``, or refuse in one line saying how to install it."""
    from tractor_common.dependencies import install_hint

    try:
        return importlib.import_module(module)
    except ImportError:
        raise FieldError(f"{where}: reading {what} needs the Python module '{module}', which {sys.executable} "
                         f"lacks: {install_hint(module)} (all farm formats: pip install "
                         "'tractor_path_planner[farmdata]')") from None


def field_from_shapes(shapes: FarmShapes, where: str) -> Field:
    """A farm file's lon/lat shapes as a field: projected like a GeoJSON field (its boundary's
    rings checked the same way), point and line obstacles and tiny obstacle polygons buffered
    into keep-outs in metres, overlapping obstacles merged, an obstacle reaching over the
    boundary cut out of it, the headland polygon and the guidance lines projected too."""
    rings = [_ring(list(r), where, f"{shapes.label}: ring {k}", geographic=True) for k, r in enumerate(shapes.rings)]
    lonlat = Polygon(rings[0])
    centre = lonlat.centroid
    origin = Origin(round(centre.x, 7), round(centre.y, 7))
    projected = project_shapes(shapes, rings, origin, where)
    field_ = _field(shapes.name, list(projected.boundary.exterior.coords),
                    [list(o.exterior.coords) for o in projected.obstacles], origin, where)
    return replace(field_, warnings=at_sea_warnings(rings[0], where, shapes.order) + projected.warnings,
                   headland=projected.headland, guidance=projected.guidance,
                   obstacle_names=projected.obstacle_names, notes=obstacle_notes(shapes),
                   farm_links=shapes.farm_links)


def obstacle_notes(shapes: FarmShapes) -> tuple[str, ...]:
    """The summary's line of the obstacles read from the file: how many of each kind, their names,
    and how a line became one (and how it would be guidance instead)."""
    kinds = [("polygon", "") for _ in shapes.rings[1:]] + [(o.kind, o.name) for o in shapes.obstacles]
    if not kinds:
        return ()
    parts = []
    for kind in ("polygon", "point", "line"):
        names = [n for k, n in kinds if k == kind]
        if names:
            named = ", ".join(repr(n) for n in names if n)
            parts.append(f"{len(names)} {kind}{'s' if len(names) > 1 else ''}" + (f" ({named})" if named else ""))
    notes = [f"obstacles read from the file: {len(kinds)}: " + ", ".join(parts)]
    if any(k == "line" for k, _ in kinds):
        notes.append(f"a line feature is an obstacle kept out {LINE_OBSTACLE_HALF_WIDTH:g} m each side (or its file's "
                     "width); one whose name says AB (or guidance) is read as a guidance line for --guidance instead")
    return tuple(notes)


def project_shapes(shapes: FarmShapes, rings: list[list[tuple[float, float]]], origin: Origin,
                   where: str) -> Projected:
    """``shapes`` (with its boundary ``rings`` checked) in the frame of ``origin`` (module docstring)."""
    forward = origin.transformer()

    def xy(points: Any) -> list[tuple[float, float]]:
        x, y = forward.transform(*zip(*[(float(p[0]), float(p[1])) for p in points]))
        return list(zip(x, y))

    def polygon(geometry: Polygon) -> Polygon:
        return Polygon(xy(geometry.exterior.coords), [xy(r.coords) for r in geometry.interiors])

    boundary = shapely.normalize(Polygon(xy(rings[0])))
    keep_outs = [Polygon(xy(r)) for r in rings[1:]]
    names = ["" for _ in keep_outs] + [f"{o.kind} {o.name!r}" if o.name else o.kind for o in shapes.obstacles]
    for obstacle in shapes.obstacles:
        keep_outs.append(_keep_out(obstacle, xy))
    named: list[str] = []
    warnings: list[str] = []
    obstacles: list[Polygon] = []
    merged = shapely.union_all(keep_outs) if keep_outs else Polygon()
    for part in getattr(merged, "geoms", [merged]):
        if part.is_empty:
            continue
        centre = f"centre {part.centroid.x:.1f}, {part.centroid.y:.1f} m"
        if part.intersection(boundary).area <= 1e-6:  # outside, or only touching it
            warnings.append(f"{where}: {shapes.label}: an obstacle outside the boundary ({centre}) is left out")
        elif boundary.contains(part) and not part.exterior.intersects(boundary.exterior):
            obstacles.append(shapely.normalize(Polygon(part.exterior.coords)))
            named.append(", ".join(n for n, k in zip(names, keep_outs) if n and k.intersects(part)))
        else:
            cut = boundary.difference(part)
            if not isinstance(cut, Polygon):
                raise FieldError(f"{where}: {shapes.label}: an obstacle across the boundary ({centre}) splits the "
                                 "field in two; plan each part as its own field")
            warnings.append(f"{where}: {shapes.label}: an obstacle reaching over the boundary ({centre}) is cut "
                            f"out of the field ({part.intersection(boundary).area:.1f} m^2)")
            boundary = shapely.normalize(Polygon(cut.exterior.coords))
            obstacles.extend(Polygon(r.coords) for r in cut.interiors)
            named.extend("" for _ in cut.interiors)
    headland = polygon(shapes.headland) if shapes.headland is not None else None
    guidance = tuple(_guidance_line(g, xy) for g in shapes.guidance)
    return Projected(boundary, tuple(obstacles), tuple(named), headland, guidance, shapes.warnings + tuple(warnings))


def _keep_out(obstacle: Obstacle, xy: Any) -> Polygon:
    """An obstacle's keep-out polygon [m] (module docstring)."""
    geometry = obstacle.geometry
    if isinstance(geometry, Point):
        return Point(xy([(geometry.x, geometry.y)])[0]).buffer(obstacle.radius, quad_segs=4)
    if geometry.geom_type == "LineString":
        return shapely.LineString(xy(geometry.coords)).buffer(obstacle.radius, quad_segs=4)
    metric = Polygon(xy(geometry.exterior.coords), [xy(r.coords) for r in geometry.interiors])
    if not metric.is_valid:
        metric = shapely.make_valid(metric).buffer(0.0)
    if metric.area < TINY_OBSTACLE_M2:
        return shapely.convex_hull(shapely.MultiPoint(xy(geometry.exterior.coords))).buffer(obstacle.radius, quad_segs=4)
    return Polygon(metric.exterior.coords) if isinstance(metric, Polygon) else metric.convex_hull


def _guidance_line(raw: RawGuidance, xy: Any) -> GuidanceLine:
    b = raw.b
    if b is None:  # A+: the second point along the heading's geodesic
        from pyproj import Geod

        lon, lat, _ = Geod(ellps="WGS84").fwd(raw.a[0], raw.a[1], raw.heading, A_PLUS_LENGTH)
        b = (lon, lat)
    a_xy, b_xy = xy([raw.a, b])
    return GuidanceLine(raw.name, raw.ident, raw.kind, a_xy, b_xy, raw.spacing)


def headland_width_of(boundary: Polygon, headland: Polygon) -> float:
    """[m] The mean width of a file's headland polygon: its ring's area over the mean of the
    ring's outer and inner perimeters (exact for a ring of constant width along straight
    edges). A polygon with a hole is the ring itself; one without is the area inside it."""
    inner = Polygon(headland.interiors[0].coords) if headland.interiors else headland
    ring = boundary.difference(inner)
    perimeter = 0.5 * (boundary.exterior.length + inner.exterior.length)
    return ring.area / perimeter if perimeter > 0.0 else 0.0


def guidance_angle_offset(line: GuidanceLine) -> tuple[float, float]:
    """The swath angle [rad] of ``line`` and where one swath's centre line lies across it: the
    line's y in the swath frame (the odom frame turned by -angle) [m]."""
    angle = line.angle
    return angle, -math.sin(angle) * line.a[0] + math.cos(angle) * line.a[1]
