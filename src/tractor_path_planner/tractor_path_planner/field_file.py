"""Field files: a boundary and its obstacles, in longitude/latitude (GeoJSON) or metres (YAML).

* ``*.geojson`` (RFC 7946): a Polygon (or a MultiPolygon of one polygon), in a Feature, a
  FeatureCollection of one Feature, or bare; WGS84 [longitude, latitude]; the exterior ring is
  the boundary, interior rings are obstacles (a pond, a pylon's square).
* ``*.yaml``: ``boundary: [[x, y], ...]`` and ``obstacles: [[[x, y], ...], ...]`` [m] in the odom
  frame, and optionally ``origin: {lon: DEG, lat: DEG}`` to place the frame on the Earth.
* farm data (:mod:`.field_formats`): ISOXML task data (``TASKDATA.XML``, its folder or a zip;
  :mod:`.isoxml_file`), a shapefile (``.shp`` or a zip), KML/KMZ or a GeoPackage
  (:mod:`.gis_file`): read into lon/lat shapes, then projected here like a GeoJSON field, with
  the file's headland polygon and guidance lines (AB, A+) kept beside the boundary
  (:mod:`.farm_shapes`).

A GeoJSON field is projected into a **local transverse Mercator frame centred on the field**
(pyproj; x east, y north, metres, REP-103/105's ENU). Why not the field's UTM zone: UTM scales
distances by up to 0.9996..1.0004 across a zone (40 cm per km), so implement widths and pass
spacings measured in UTM metres are not ground metres; a tangent frame at the field is within
1e-8 over a few km and is conformal, so headings are true too. The origin (its longitude and
latitude, and the projection's definition) is kept with the plan, so every swath, track and skip
maps back to longitude/latitude.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path
from typing import Any

import shapely
from shapely.geometry import LinearRing, Polygon
from shapely.validation import explain_validity

from tractor_common.errors import ScenarioError

FieldError = ScenarioError


@lru_cache(maxsize=16)
def _transformer(proj: str, inverse: bool) -> Any:
    from pyproj import Transformer

    src, dst = ("EPSG:4326", proj) if not inverse else (proj, "EPSG:4326")
    return Transformer.from_crs(src, dst, always_xy=True)


@dataclass(frozen=True)
class Origin:
    """Where the odom frame's (0, 0) is on the Earth, and the projection that maps to it."""

    lon: float  # [deg]
    lat: float  # [deg]

    @property
    def proj(self) -> str:
        return f"+proj=tmerc +lat_0={self.lat:.10f} +lon_0={self.lon:.10f} +k=1 +x_0=0 +y_0=0 +ellps=WGS84 +units=m +no_defs"

    def transformer(self, inverse: bool = False) -> Any:
        """The pyproj transformer to (or, ``inverse``, from) this frame; built once per origin
        (``Transformer.from_crs`` takes ~50 ms, and a plan maps hundreds of features back)."""
        return _transformer(self.proj, inverse)

    def to_lonlat(self, xy: Any) -> list[list[float]]:
        """[[lon, lat], ...] of points (N, 2) in the odom frame [m]."""
        import numpy as np

        points = np.asarray([(float(p[0]), float(p[1])) for p in xy], dtype=float).reshape(-1, 2)
        lon, lat = self.transformer(inverse=True).transform(points[:, 0], points[:, 1])
        return np.round(np.column_stack([lon, lat]), 9).tolist()


@dataclass(frozen=True)
class GuidanceLine:
    """A straight guidance line of a farm file (ISOXML AB or A+) in the odom frame [m]: through
    ``a`` towards ``b`` (an A+ line's ``b`` is 100 m along its heading); ``spacing`` [m] between
    the lines propagated from it, where the file says."""

    name: str
    ident: str
    kind: str  # "AB" or "A+"
    a: tuple[float, float]
    b: tuple[float, float]
    spacing: float | None = None

    @property
    def angle(self) -> float:
        """[rad] Its direction, counter-clockwise from east (the odom x axis), in [0, pi): a swath angle."""
        return math.atan2(self.b[1] - self.a[1], self.b[0] - self.a[0]) % math.pi


@dataclass(frozen=True)
class Field:
    """A field in the odom frame [m]: its boundary, obstacles, origin (None: metric file)."""

    name: str
    boundary: Polygon  # exterior only
    obstacles: tuple[Polygon, ...]
    origin: Origin | None
    source: str
    warnings: tuple[str, ...] = ()  # what the file's own geometry makes doubtful (e.g. a field at sea)
    headland: Polygon | None = None  # a farm file's own headland polygon (the ring inside the boundary)
    guidance: tuple[GuidanceLine, ...] = ()  # a farm file's guidance lines, in the odom frame
    obstacle_names: tuple[str, ...] = ()  # beside ``obstacles``: what of the file each is ("" unknown)
    notes: tuple[str, ...] = ()  # what was read from a farm file, for the plan's summary
    # an ISOXML source's customer and farm of the partfield (PFD E, F): ("CTR" | "FRM", ((attribute, value), ...))
    # by XML attribute ("A", "B", ...), written back by an ISOXML export
    farm_links: tuple[tuple[str, tuple[tuple[str, Any], ...]], ...] = ()

    @property
    def area(self) -> Polygon:
        """What the tractor may drive on: the boundary without the obstacles."""
        return Polygon(self.boundary.exterior.coords, [o.exterior.coords for o in self.obstacles])


FIELD_FILES = ".geojson or .yaml, ISOXML (TASKDATA.XML, its folder or a .zip), .shp (or a zipped shapefile), .kml, .kmz or .gpkg"


def load_field(path: Path | str) -> Field:
    """Read and validate a GeoJSON or metric YAML field file; every problem is one line naming
    the file (farm files: :func:`tractor_path_planner.field_formats.read_field`)."""
    path = Path(path)
    where = str(path)
    if not path.is_file():
        raise FieldError(f"{where}: no such field file (expected {FIELD_FILES})")
    if path.suffix.lower() in (".geojson", ".json"):
        try:
            document = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise FieldError(f"{where}: not valid JSON: {exc}") from None
        return field_from_geojson(document, where, _feature_name(document) or path.stem)
    from tractor_common.yaml_file import read_yaml

    return field_from_metric(read_yaml(path, "field file", FieldError), where, path.stem)


def _feature_name(document: Any) -> str | None:
    """The field's ``properties.name`` (a Feature, or the one Feature of a FeatureCollection)."""
    if isinstance(document, dict) and document.get("type") == "FeatureCollection":
        features = document.get("features") or []
        document = features[0] if len(features) == 1 else None
    properties = document.get("properties") if isinstance(document, dict) else None
    name = properties.get("name") if isinstance(properties, dict) else None
    return str(name).strip() or None if name is not None else None


def _polygon_coordinates(document: Any, where: str) -> list[Any]:
    if isinstance(document, dict) and document.get("type") == "FeatureCollection":
        features = document.get("features") or []
        if len(features) != 1:
            raise FieldError(f"{where}: expected a FeatureCollection of one field Feature, got {len(features)} features")
        document = features[0]
    if isinstance(document, dict) and document.get("type") == "Feature":
        document = document.get("geometry")
    if not isinstance(document, dict) or document.get("type") not in ("Polygon", "MultiPolygon"):
        kind = document.get("type") if isinstance(document, dict) else type(document).__name__
        raise FieldError(f"{where}: expected a GeoJSON Polygon or MultiPolygon (RFC 7946), got {kind!r}")
    coordinates = document.get("coordinates")
    if document["type"] == "MultiPolygon":
        if not isinstance(coordinates, list) or len(coordinates) != 1:
            raise FieldError(f"{where}: expected a MultiPolygon of one polygon (one field per file)")
        coordinates = coordinates[0]
    if not isinstance(coordinates, list) or not coordinates:
        raise FieldError(f"{where}: 'coordinates': expected a list of rings")
    return coordinates


def _ring(raw: Any, where: str, name: str, geographic: bool) -> list[tuple[float, float]]:
    if not isinstance(raw, list) or len(raw) < 4:
        raise FieldError(f"{where}: {name}: expected a closed ring of at least 4 positions (first = last)")
    points = []
    for k, point in enumerate(raw):
        if (not isinstance(point, (list, tuple)) or len(point) < 2 or not all(
                isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c) for c in point[:2])):
            raise FieldError(f"{where}: {name}[{k}]: expected [x, y] with finite numbers, got {point!r}")
        points.append((float(point[0]), float(point[1])))
    if geographic:
        for k, (lon, lat) in enumerate(points):
            if abs(lat) > 90.0 and abs(lon) <= 90.0:
                raise FieldError(f"{where}: {name}[{k}]: [{lon:g}, {lat:g}] looks like [latitude, longitude]; "
                                 "GeoJSON positions are [longitude, latitude]")
            if abs(lon) > 180.0 or abs(lat) > 90.0:
                raise FieldError(f"{where}: {name}[{k}]: [{lon:g}, {lat:g}] is out of range "
                                 "(longitude in [-180, 180], latitude in [-90, 90] degrees)")
    if points[0] != points[-1]:
        raise FieldError(f"{where}: {name}: the ring is open (its first position {list(points[0])} differs from "
                         f"its last {list(points[-1])}); repeat the first position at the end")
    ring = LinearRing(points)
    if not ring.is_simple:
        raise FieldError(f"{where}: {name}: the ring crosses itself ({explain_validity(Polygon(points))})")
    return points


def field_from_geojson(document: Any, where: str, name: str = "field") -> Field:
    rings = [_ring(raw, where, f"ring {k}", geographic=True) for k, raw in enumerate(_polygon_coordinates(document, where))]
    lonlat = Polygon(rings[0])
    centre = lonlat.centroid
    origin = Origin(round(centre.x, 7), round(centre.y, 7))
    forward = origin.transformer()

    def project(ring: list[tuple[float, float]]) -> list[tuple[float, float]]:
        x, y = forward.transform(*zip(*ring))
        return list(zip(x, y))

    field_ = _field(name, project(rings[0]), [project(r) for r in rings[1:]], origin, where)
    return replace(field_, warnings=at_sea_warnings(rings[0], where))


def _ocean(points: list[tuple[float, float]]) -> list[bool]:
    """Whether each point [lon, lat] lies at sea by ``global-land-mask``'s 1 km mask (21600 x 43200
    booleans, 2.5 MB compressed). Importing the package inflates all 933 MB (4 s of CPU); here the
    mask's rows are streamed out of its .npz only down to the southernmost row asked for (0.6 s at
    52 N), keeping the rows asked for. Falls back to the package's own lookup where its file
    differs from that layout. Raises ImportError where the package is not installed."""
    import importlib.util
    import zipfile

    import numpy as np

    spec = importlib.util.find_spec("global_land_mask")
    if spec is None or not spec.submodule_search_locations:
        raise ImportError("global_land_mask")
    rows_of = [min(21599, max(0, int((90.0 - lat) * 120.0))) for _, lat in points]
    cols_of = [min(43199, max(0, int((lon + 180.0) * 120.0))) for lon, _ in points]
    try:
        path = Path(next(iter(spec.submodule_search_locations))) / "globe_combined_mask_compressed.npz"
        with zipfile.ZipFile(path) as archive, archive.open("mask.npy") as stream:
            version = np.lib.format.read_magic(stream)
            shape, fortran, dtype = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                                     else np.lib.format.read_array_header_2_0)(stream)
            if tuple(shape) != (21600, 43200) or fortran or dtype != np.dtype(bool):
                raise ValueError("unexpected land mask layout")
            kept: dict[int, Any] = {}
            wanted, block = set(rows_of), 512  # rows read at a time (22 MB)
            for first in range(0, max(rows_of) + 1, block):
                rows = np.frombuffer(stream.read(43200 * block), dtype=bool).reshape(-1, 43200)
                kept.update({r: rows[r - first] for r in wanted if first <= r < first + len(rows)})
        return [bool(kept[r][c]) for r, c in zip(rows_of, cols_of)]
    except (OSError, ValueError, KeyError, zipfile.BadZipFile):
        from global_land_mask import globe

        return [bool(globe.is_ocean(lat, lon)) for lon, lat in points]


def at_sea_warnings(ring: list[tuple[float, float]], where: str, order: str = "geojson") -> tuple[str, ...]:
    """A warning where no vertex nor the centre of the ring [lon, lat] lies on land, by a coarse
    (1 km) global land mask (``global-land-mask``, read by :func:`_ocean`): most often longitude
    and latitude swapped, which in Europe or Africa still gives a valid position. Says whether the
    swapped reading lies on land, and the order the file's own format writes (``order``: a key of
    ``COORDINATE_ORDER``). None where the mask is not installed (the nodes' Python need not have it)."""
    centre = Polygon(ring).centroid
    points = [*ring, (centre.x, centre.y)]
    try:
        if not all(_ocean(points)):
            return ()
        swapped = [(lat, lon) for lon, lat in points if abs(lon) <= 90.0]
        swapped_ocean = _ocean(swapped) if len(swapped) == len(points) else [True]
    except ImportError:
        return ()
    said = COORDINATE_ORDER.get(order, COORDINATE_ORDER["geojson"])
    here = f"{abs(centre.y):.5f} {'N' if centre.y >= 0 else 'S'}, {abs(centre.x):.5f} {'E' if centre.x >= 0 else 'W'}"
    if not all(swapped_ocean):
        return (f"{where}: the field lies at sea ({here}); read the other way round it would lie on land "
                f"({abs(centre.x):.5f} {'N' if centre.x >= 0 else 'S'}, {abs(centre.y):.5f} "
                f"{'E' if centre.y >= 0 else 'W'}): {said}; swap them if so",)
    return (f"{where}: the field lies at sea ({here}) by a coarse land mask: check its coordinates ({said})",)


# How each format orders a position, for the swapped-coordinates hint.
COORDINATE_ORDER = {
    "geojson": "GeoJSON positions are [longitude, latitude], WGS84 degrees",
    "isoxml": "ISOXML points give C = latitude (north), D = longitude (east), WGS84 degrees",
    "kml": "KML coordinates are longitude,latitude[,altitude], WGS84 degrees",
    "gis": "the file's positions are read as x = longitude, y = latitude (WGS84 degrees, or its .prj's CRS)",
}


def field_from_metric(document: Any, where: str, name: str = "field") -> Field:
    if not isinstance(document, dict) or "boundary" not in document:
        raise FieldError(f"{where}: expected a mapping with 'boundary: [[x, y], ...]' [m] (and 'obstacles', 'origin')")
    unknown = sorted(set(document) - {"boundary", "obstacles", "origin", "name"})
    if unknown:
        raise FieldError(f"{where}: unknown key '{unknown[0]}' (allowed: boundary, obstacles, origin, name)")

    def closed(raw: Any, key: str) -> list[tuple[float, float]]:
        if isinstance(raw, list) and raw and raw[0] != raw[-1]:
            raw = list(raw) + [raw[0]]  # a metric ring may leave out the closing point
        return _ring(raw, where, key, geographic=False)

    obstacles = document.get("obstacles") or []
    if not isinstance(obstacles, list):
        raise FieldError(f"{where}: 'obstacles': expected a list of rings [[[x, y], ...], ...]")
    origin = None
    if document.get("origin") is not None:
        raw = document["origin"]
        if not isinstance(raw, dict) or set(raw) != {"lon", "lat"}:
            raise FieldError(f"{where}: 'origin': expected {{lon: DEG, lat: DEG}}, got {raw!r}")
        origin = Origin(float(raw["lon"]), float(raw["lat"]))
    return _field(str(document.get("name", name)), closed(document["boundary"], "boundary"),
                  [closed(r, f"obstacles[{k}]") for k, r in enumerate(obstacles)], origin, where)


def _field(name: str, boundary: list[tuple[float, float]], holes: list[list[tuple[float, float]]],
           origin: Origin | None, where: str) -> Field:
    outer = shapely.normalize(Polygon(boundary))
    if outer.area <= 0.0:
        raise FieldError(f"{where}: the boundary encloses no area")
    obstacles = []
    for k, hole in enumerate(holes):
        obstacle = shapely.normalize(Polygon(hole))
        if not outer.contains(obstacle):
            raise FieldError(f"{where}: obstacle {k} is not inside the field boundary "
                             f"(its centre {obstacle.centroid.x:.1f}, {obstacle.centroid.y:.1f} m)")
        for j, other in enumerate(obstacles):
            if other.intersects(obstacle):
                raise FieldError(f"{where}: obstacle {k} overlaps obstacle {j}; merge them into one ring")
        obstacles.append(obstacle)
    return Field(name, outer, tuple(obstacles), origin, where)
