"""GIS field files through GDAL (``pyogrio``): a shapefile (``.shp``, or a zip holding one),
KML or KMZ, a GeoPackage.

``pyogrio`` ships GDAL inside its manylinux wheels (Shapefile, KML and LIBKML for KMZ,
GeoPackage drivers), reads every layer's geometries as WKB and its attributes as arrays
without geopandas, and says the layer's CRS, so one reader serves every format; fiona would do
the same with a per-feature Python loop. Every layer is read (a KML's folders are layers) and
reprojected to WGS84 longitude/latitude with pyproj; then:

* the **boundary** is the largest polygon (a MultiPolygon's parts count apart), or, with
  ``--partfield NAME``, the polygon whose ``name`` attribute (``Name``, ``NAME``, ``designator``)
  is NAME; its interior rings are obstacles;
* every other polygon, line or point inside or across it is an **obstacle** (lines and points
  buffered, :mod:`.farm_shapes`), except a polygon named or typed ``headland`` (attribute
  ``kind``/``type``), which is the **headland** polygon, and a line whose name says AB (``AB``,
  ``A-B``, ``guidance``, ``Leitlinie``), which is an AB **guidance** line from its first to its
  last point (``--guidance NAME|first``).

A file none of whose layers holds a polygon is refused in one line, as is a shapefile missing
its index (``.shx``: GDAL would otherwise rebuild it silently only where told to).
"""

from __future__ import annotations

import functools
import re
from pathlib import Path
from typing import Any

import shapely
from shapely.geometry import Polygon

from tractor_path_planner.farm_shapes import (
    LINE_OBSTACLE_HALF_WIDTH,
    POINT_OBSTACLE_RADIUS,
    FarmShapes,
    Obstacle,
    RawGuidance,
    need_module,
)
from tractor_path_planner.field_file import FieldError

NAME_KEYS = ("name", "Name", "NAME", "designator", "Designator")
NEIGHBOUR_OVERLAP = 1e-3  # a polygon overlapping the boundary by less than this share of itself lies beside it
# a line whose name says it is a guidance line ("AB", "A-B", "AB 1", "guidance", German "Leitlinie"),
# read as an AB line between its ends rather than a line obstacle
GUIDANCE_NAME = re.compile(r"(?<![a-z])a[-+ ]?b(?![a-z])|guidance|leitlinie")
GUIDANCE_REACH = 1e-3  # [deg, ~100 m] a guidance line farther from the boundary belongs to another field
KIND_KEYS = ("kind", "type", "Kind", "Type", "description", "Description")


def read_gis(path: Path, partfield: str | None = None) -> FarmShapes:
    """The field of the GIS file ``path`` (module docstring)."""
    where = str(path)
    pyogrio = need_module("pyogrio", where, "shapefiles, KML/KMZ and GeoPackages")
    if not path.is_file():
        raise FieldError(f"{where}: no such field file")
    sources: list[str | Path] = [path]
    if path.suffix.lower() == ".zip":  # GDAL's /vsizip/ path of every shapefile inside, wherever they lie
        import zipfile

        with zipfile.ZipFile(path) as archive:
            names = archive.namelist()
        shps = sorted((n for n in names if n.lower().endswith(".shp")), key=lambda n: (n.count("/"), n))
        for shp in shps:
            _check_index(shp, {n.lower() for n in names}, where)
        sources = [f"/vsizip/{path.resolve()}/{shp}" for shp in shps]
    elif path.suffix.lower() == ".shp":
        _check_index(path.name, {p.name.lower() for p in path.parent.iterdir()}, where)
    features = [f for source in sources for f in _features(pyogrio, source, where)]
    # every part of every feature once: (feature number, name, kind, part)
    parts = [(k, name, kind, part) for k, (name, kind, geometry) in enumerate(features)
             for part in getattr(geometry, "geoms", [geometry]) if not part.is_empty]
    polygons = [p for p in parts if p[3].geom_type == "Polygon"]
    if not polygons:
        raise FieldError(f"{where}: no polygon in the file (the field's boundary is a polygon)")
    headlands = [p for p in polygons if "headland" in p[2].casefold() or "headland" in p[1].casefold()]
    candidates = [p for p in polygons if p not in headlands] or polygons
    if partfield is not None:
        named = [p for p in candidates if p[1].strip().casefold() == partfield.strip().casefold()]
        if not named:
            names = sorted({p[1] for p in candidates if p[1]})
            raise FieldError(f"{where}: --partfield {partfield!r}: no polygon of that name "
                             f"(the file has {', '.join(repr(n) for n in names) or 'no named polygons'})")
        candidates = named
    chosen = max(candidates, key=lambda p: _metric_area(p[3]))
    name, boundary = chosen[1], chosen[3]
    enclosing = [p for p in polygons if p is not chosen and p not in headlands and p[3].contains(boundary)]
    if enclosing:  # a pond picked by its name: the field round it would leave nothing to plan
        around = repr(enclosing[0][1]) if enclosing[0][1] else "NAME"
        raise FieldError(f"{where}: --partfield {partfield!r}: that polygon lies inside another polygon "
                         f"({around}), which reads it as an obstacle; pick the enclosing field (--partfield {around})")
    obstacles, others = [], 0
    guidance: list[RawGuidance] = []
    for part in parts:
        k, feature_name, _, geometry = part
        if part is chosen or part in headlands:
            continue
        if geometry.geom_type == "LineString" and GUIDANCE_NAME.search(feature_name.casefold()):
            if geometry.distance(boundary) > GUIDANCE_REACH:  # another field's line
                continue
            a, b = geometry.coords[0], geometry.coords[-1]  # an AB line by its ends
            guidance.append(RawGuidance(feature_name, f"feature {k}", "AB", (a[0], a[1]), (b[0], b[1])))
            continue
        # a polygon that only touches the boundary (a neighbouring field sharing an edge: straight in
        # its own frame, the edges' lon/lat overlap by a sliver of their curvature) lies beside it
        inside = (geometry.intersection(boundary).area > NEIGHBOUR_OVERLAP * geometry.area
                  if geometry.geom_type == "Polygon" else geometry.intersects(boundary))
        if not inside:
            others += geometry.geom_type == "Polygon"
            continue
        radius = LINE_OBSTACLE_HALF_WIDTH if "LineString" in geometry.geom_type else POINT_OBSTACLE_RADIUS
        obstacles.append(Obstacle(f"feature {k} {feature_name!r}" if feature_name else f"feature {k}", geometry, radius,
                                  feature_name))
    rings = (tuple(boundary.exterior.coords), *(tuple(r.coords) for r in boundary.interiors))
    label = f"polygon {name!r}" if name else "the boundary polygon"
    headland = headlands[0][3] if headlands else None
    warnings: tuple[str, ...] = ()
    if others and partfield is None:
        warnings = (f"{where}: {others + 1} polygons that do not overlap: the largest, {label}, is planned "
                    "(--partfield NAME picks another by its name)",)
    order = "kml" if path.suffix.lower() in (".kml", ".kmz") else "gis"
    return FarmShapes(name or path.stem, label, rings, tuple(obstacles), headland, tuple(guidance), warnings,
                      order=order)


def _check_index(shp: str, names: set[str], where: str) -> None:
    """Refuse a shapefile ``shp`` whose index (.shx) is not among ``names`` (lower case)."""
    index = shp[:-4] + ".shx"
    if index.lower() not in names:
        raise FieldError(f"{where}: the shapefile's index {index.rsplit('/', 1)[-1]} is missing (a shapefile is "
                         ".shp, .shx and .dbf, with .prj for its CRS); copy it beside the .shp or zip them together")


def _features(pyogrio: Any, path: str | Path, where: str) -> list[tuple[str, str, Any]]:
    """(name, kind, lon/lat geometry) of every feature of every layer."""
    from pyogrio.errors import DataLayerError, DataSourceError
    from pyproj import CRS, Transformer

    try:
        layers = [str(layer[0]) for layer in pyogrio.list_layers(path)]
        features: list[tuple[str, str, Any]] = []
        for layer in layers:
            meta, _, wkb, columns = pyogrio.raw.read(path, layer=layer, force_2d=True)
            if wkb is None:
                continue
            geometries = shapely.from_wkb(wkb)
            crs = meta.get("crs")
            if not crs and str(path).lower().endswith(".shp"):
                _check_geographic(geometries, str(path).rsplit("/", 1)[-1], where)
            if crs and not CRS.from_user_input(crs).equals(CRS.from_epsg(4326), ignore_axis_order=True):
                to_wgs84 = Transformer.from_crs(CRS.from_user_input(crs), "EPSG:4326", always_xy=True)
                geometries = [shapely.transform(g, functools.partial(_transform, to_wgs84)) if g is not None else None
                              for g in geometries]
            fields = list(meta.get("fields", []))
            for k, geometry in enumerate(geometries):
                if geometry is None or geometry.is_empty:
                    continue
                attributes = {f: columns[j][k] for j, f in enumerate(fields)}
                name = next((str(attributes[key]) for key in NAME_KEYS if attributes.get(key) not in (None, "")), "")
                kind = next((str(attributes[key]) for key in KIND_KEYS if attributes.get(key) not in (None, "")), "")
                features.append((name, kind, geometry))
        return features
    except (DataSourceError, DataLayerError) as exc:
        raise FieldError(f"{where}: GDAL cannot read it: {' '.join(str(exc).split())}") from None


def _check_geographic(geometries: Any, shp: str, where: str) -> None:
    """Refuse a shapefile without a CRS (.prj) whose coordinates cannot be degrees: projected
    (UTM, a national grid) metres read as longitude/latitude would put the field off the Earth."""
    import math

    bounds = shapely.total_bounds([g for g in geometries if g is not None])
    if not any(math.isnan(b) for b in bounds) and (
            max(abs(bounds[0]), abs(bounds[2])) > 180.0 or max(abs(bounds[1]), abs(bounds[3])) > 90.0):
        raise FieldError(f"{where}: {shp[:-4]}.prj missing; the coordinates look projected (metres, x "
                         f"{bounds[0]:.0f}..{bounds[2]:.0f}, y {bounds[1]:.0f}..{bounds[3]:.0f}), not "
                         "longitude/latitude: put the shapefile's .prj beside it (or in the zip)")


def _transform(transformer: Any, xy: Any) -> Any:
    import numpy as np

    x, y = transformer.transform(xy[:, 0], xy[:, 1])
    return np.column_stack([x, y])


def _metric_area(polygon: Polygon) -> float:
    """[m^2, roughly] to rank polygons in lon/lat: degrees squared scaled by cos(latitude)."""
    import math

    return polygon.area * math.cos(math.radians(polygon.centroid.y))
