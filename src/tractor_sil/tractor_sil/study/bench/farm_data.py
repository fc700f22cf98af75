"""The bench's farm-data section: the example fields read from every farm format the planner
takes, and the round trip GeoJSON -> plan -> ISOXML export -> import.

Each example field is placed on the Earth (the metric ones at ``PLACE``, their frame's origin)
and written as GeoJSON, an ESRI shapefile, KML, a GeoPackage (pyogrio) and ISOXML (the plan's
own export: the partfield and its AB line). Per format: the time to read it into a field
(best of ``REPEATS``), the boundary's largest distance from the GeoJSON's (Hausdorff, in the
GeoJSON field's frame [m]), and the direction of the swaths planned along the file's own
guidance line (ISOXML) or by the auto angle (the others) against the GeoJSON plan's [deg].
"""

from __future__ import annotations

import json
import math
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from tractor_sil.study.bench.common import Target

FIELDS = ("rectangle.yaml", "obstacle.yaml", "irregular.geojson")
FORMATS = ("geojson", "shapefile", "kml", "gpkg", "isoxml")
PLACE = (5.66, 51.98)  # [deg] lon, lat of a metric example's origin (near Wageningen)
REPEATS = 3
TARGET_BOUNDARY_M = 0.01
TARGET_DIRECTION_DEG = 0.1


def geojson_of(field_file: Path) -> dict[str, Any]:
    """A field file as a GeoJSON Feature in lon/lat: a metric one placed with its origin at ``PLACE``."""
    from tractor_path_planner.field_file import Origin, load_field

    field_ = load_field(field_file)
    origin = field_.origin or Origin(*PLACE)
    rings = [origin.to_lonlat(field_.boundary.exterior.coords)] + [origin.to_lonlat(o.exterior.coords)
                                                                   for o in field_.obstacles]
    return {"type": "Feature", "properties": {"name": field_.name},
            "geometry": {"type": "Polygon", "coordinates": rings}}


def write_gis(feature: dict[str, Any], fmt: str, path: Path) -> Path:
    """``feature`` (GeoJSON, lon/lat) as a shapefile, KML or GeoPackage at ``path`` with its ``name``."""
    import numpy as np
    import shapely
    from pyogrio.raw import write

    driver = {"shapefile": "ESRI Shapefile", "kml": "KML", "gpkg": "GPKG"}[fmt]
    geometry = np.array([shapely.to_wkb(shapely.geometry.shape(feature["geometry"]))], dtype=object)
    name = np.array([feature["properties"]["name"]], dtype=object)
    write(path, geometry, [name], ["name"], geometry_type="Polygon", crs="EPSG:4326", driver=driver)
    return path


def field_files(field_file: Path, folder: Path, plan: Any = None) -> dict[str, Path]:
    """The field in every format in ``folder``; ISOXML (the export of ``plan``) only with a plan."""
    from tractor_path_planner.plan_files import write_plan_isoxml

    feature = geojson_of(field_file)
    stem = Path(field_file).stem
    files = {"geojson": folder / f"{stem}.geojson"}
    files["geojson"].write_text(json.dumps(feature), encoding="utf-8")
    for fmt, suffix in (("shapefile", ".shp"), ("kml", ".kml"), ("gpkg", ".gpkg")):
        files[fmt] = write_gis(feature, fmt, folder / f"{stem}{suffix}")
    if plan is not None:
        files["isoxml"] = write_plan_isoxml(plan, folder / f"{stem}-isoxml")
    return files


def boundary_error(field_: Any, reference: Any) -> float:
    """[m] The Hausdorff distance of ``field_``'s boundary from ``reference``'s, in the reference's frame."""
    from shapely.geometry import Polygon

    lonlat = field_.origin.to_lonlat(field_.boundary.exterior.coords)
    x, y = reference.origin.transformer().transform(*zip(*lonlat))
    return float(Polygon(list(zip(x, y))).hausdorff_distance(reference.boundary))


def farm_data_section(quick: bool, log: Callable[[str], None]) -> dict[str, Any]:
    from tractor_path_planner.field_formats import read_field
    from tractor_path_planner.field_plan import PlanOptions
    from tractor_path_planner.field_planner import plan_field_file
    from tractor_sil.config.files import config_dir
    from tractor_sil.config.parameters import load_parameters

    planner = load_parameters(None)["planner_node"]
    rows = []
    log("farm data: each example field read from every format, planned again (auto headland):")
    for name in FIELDS[-1:] if quick else FIELDS:
        with tempfile.TemporaryDirectory() as folder:
            geojson = field_files(config_dir() / "fields" / name, Path(folder))["geojson"]
            reference_plan = plan_field_file(geojson, PlanOptions(), planner)
            files = field_files(config_dir() / "fields" / name, Path(folder), reference_plan)
            reference = reference_plan.field
            for fmt in FORMATS:
                read_s = math.inf
                for _ in range(REPEATS):
                    started = time.perf_counter()
                    field_ = read_field(files[fmt])
                    read_s = min(read_s, time.perf_counter() - started)
                guidance = "first" if fmt == "isoxml" else None
                plan = plan_field_file(files[fmt], PlanOptions(), planner, guidance=guidance)
                direction = abs((math.degrees(plan.lines.angle - reference_plan.lines.angle) + 90.0) % 180.0 - 90.0)
                row = {"field": name, "format": fmt, "read_ms": 1e3 * read_s,
                       "boundary_error_m": boundary_error(field_, reference), "direction_error_deg": direction,
                       "swaths": len(plan.swaths), "swaths_geojson": len(reference_plan.swaths)}
                rows.append(row)
                log(f"  {name} {fmt}: read {row['read_ms']:.1f} ms, boundary {row['boundary_error_m']:.2e} m, "
                    f"direction {direction:.2e} deg, {row['swaths']} swaths ({row['swaths_geojson']} from GeoJSON)")
    return {"rows": rows}


def farm_data_targets(entry: dict[str, Any] | None) -> list[Target]:
    if not entry:
        return []
    rows = entry["rows"]
    boundary = max(r["boundary_error_m"] for r in rows)
    direction = max(r["direction_error_deg"] for r in rows)
    same = all(r["swaths"] == r["swaths_geojson"] for r in rows)
    return [
        Target("farm data: boundary error of any format against its GeoJSON [m]", boundary,
               f"<= {TARGET_BOUNDARY_M:g} m", boundary <= TARGET_BOUNDARY_M),
        Target("farm data: swath direction error of any format (ISOXML: its AB line) [deg]", direction,
               f"<= {TARGET_DIRECTION_DEG:g} deg", direction <= TARGET_DIRECTION_DEG and same),
    ]


def farm_data_markdown(entry: dict[str, Any] | None) -> list[str]:
    if not entry:
        return []
    lines = ["", "## Farm data: the example fields from every format (docs/farm_data.md)", "",
             "Read time the best of 3; errors against the same field read from GeoJSON, in its frame; ISOXML is "
             "the plan's own export, planned again along its AB line (`--guidance first`).", "",
             "| field | format | read [ms] | boundary error [m] | swath direction error [deg] | swaths (GeoJSON) |",
             "|---|---|---|---|---|---|"]
    for r in entry["rows"]:
        lines.append(f"| {r['field']} | {r['format']} | {r['read_ms']:.1f} | {r['boundary_error_m']:.2e} | "
                     f"{r['direction_error_deg']:.2e} | {r['swaths']} ({r['swaths_geojson']}) |")
    return lines


if __name__ == "__main__":  # the section alone: python -m tractor_sil.study.bench.farm_data
    print("\n".join(farm_data_markdown(farm_data_section(quick=False, log=print))))
