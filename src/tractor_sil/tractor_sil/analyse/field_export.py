"""A field run's covered area for a farm management system: per swath (and headland pass) the
area the implement worked, in WGS84 longitude/latitude, as GeoJSON (RFC 7946) and as an ESRI
shapefile (``pyogrio``, GDAL's writer: .shp, .shx, .dbf, .prj, .cpg).

Each feature is what one swath (or pass) swept (:func:`~tractor_sil.analyse.field_metrics.field_metrics`:
the true rear axle's track widened by the implement, cut at the swath's planned ends), with its
kind, index, length [m] and the cross-track error's max, RMS and 95th percentile [m] there, and
its area [m^2] in the field's tangent frame. Shapefile attribute names are at most 10
characters (``xt_max_m``...), the same values as the GeoJSON's.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import shapely
from shapely.geometry import MultiPolygon, Polygon

from tractor_common.errors import ConfigError

COVERED = ("covered.geojson", "covered.shp")
# GeoJSON property -> shapefile attribute (dBASE names: 10 characters)
ATTRIBUTES = {"kind": "kind", "index": "index", "length_m": "length_m", "area_m2": "area_m2",
              "cross_track_max_m": "xt_max_m", "cross_track_rms_m": "xt_rms_m", "cross_track_p95_m": "xt_p95_m"}


def check_exportable(scenario: Any, source: Any) -> None:
    """Refuse an export of a run that is no field run, or whose field has no place on the Earth."""
    field = getattr(scenario, "field", None) if scenario is not None else None
    if not field:
        raise ConfigError(f"{source}: --export writes a field run's covered area; this run's scenario has no field "
                          "(tractor-sil plan)")
    if not field.get("origin"):
        raise ConfigError(f"{source}: --export writes WGS84 longitude/latitude; the field {field.get('name')!r} has no "
                          "origin (a metric field file without 'origin')")
    try:
        import pyogrio  # noqa: F401 - the shapefile's writer
    except ImportError:
        from tractor_common.dependencies import install_hint

        raise ConfigError(f"{source}: --export writes a shapefile with the Python module 'pyogrio', which this Python "
                          f"lacks: {install_hint('pyogrio')}") from None


def _multipolygon(geometry: Any) -> MultiPolygon:
    parts = [g for g in getattr(geometry, "geoms", [geometry]) if isinstance(g, Polygon) and not g.is_empty]
    return MultiPolygon(parts)


def covered_features(worked: list[tuple[str, int, dict[str, Any], Any]], field: dict[str, Any]) -> list[dict[str, Any]]:
    """GeoJSON features (lon/lat) of what each swath and headland pass worked."""
    from tractor_path_planner.field_file import Origin

    origin = field["origin"]
    to_lonlat = Origin(float(origin["lon"]), float(origin["lat"])).to_lonlat
    features = []
    for kind, index, figures, area in worked:
        shape = _multipolygon(area)
        if shape.is_empty:
            continue
        polygons = [[to_lonlat(p.exterior.coords)] + [to_lonlat(r.coords) for r in p.interiors] for p in shape.geoms]
        properties = {"kind": kind, "index": int(index), "length_m": figures.get("length_m"),
                      "area_m2": round(float(shape.area), 4), "cross_track_max_m": figures.get("max"),
                      "cross_track_rms_m": figures.get("rms"), "cross_track_p95_m": figures.get("p95")}
        features.append({"type": "Feature", "properties": properties,
                         "geometry": {"type": "MultiPolygon", "coordinates": polygons}})
    return features


def write_covered(worked: list[tuple[str, int, dict[str, Any], Any]], field: dict[str, Any], out_dir: Path) -> list[Path]:
    """covered.geojson and covered.shp (with its .shx, .dbf, .prj, .cpg) in ``out_dir``."""
    import numpy as np

    features = covered_features(worked, field)
    geojson = out_dir / COVERED[0]
    geojson.write_text(json.dumps({"type": "FeatureCollection", "name": f"{field.get('name', 'field')} covered",
                                   "features": features}) + "\n", encoding="utf-8")
    shp = out_dir / COVERED[1]
    geometries = [shapely.geometry.shape(f["geometry"]) for f in features]
    columns = []
    for key in ATTRIBUTES:
        values = [f["properties"][key] for f in features]
        if key == "kind":
            columns.append(np.array(values, dtype=object))
        elif key == "index":
            columns.append(np.array(values, dtype=np.int64))
        else:
            columns.append(np.array([np.nan if v is None else float(v) for v in values], dtype=np.float64))
    from pyogrio.raw import write

    write(shp, np.array(shapely.to_wkb(geometries), dtype=object) if geometries else np.array([], dtype=object),
          columns, list(ATTRIBUTES.values()), geometry_type="MultiPolygon", crs="EPSG:4326", driver="ESRI Shapefile",
          encoding="UTF-8")
    return [geojson, shp]
