"""GIS field files through pyogrio (shapefile, zipped shapefile, KML, KMZ, GeoPackage): the example
fields plan as from their GeoJSON; obstacles and the headland of a file of several features;
bad files refused in one line; a run's covered area exported as GeoJSON and a shapefile."""

import functools
import json
import math
import re
import zipfile
from pathlib import Path

import numpy as np
import pyogrio
import pytest
import shapely
from shapely.geometry import LineString, Point, Polygon

from tractor_path_planner.field_file import Origin
from tractor_path_planner.field_formats import read_field
from tractor_path_planner.field_plan import PlanOptions
from tractor_path_planner.field_planner import plan_field_file
from tractor_sil.cli.main import main
from tractor_sil.config.parameters import load_parameters
from tractor_sil.study.bench.farm_data import geojson_of, write_gis

FIELDS = Path(__file__).resolve().parents[1] / "config" / "fields"
EXAMPLES = ("rectangle.yaml", "l_shape.yaml", "obstacle.yaml", "irregular.geojson")
PLANNER = load_parameters(None)["planner_node"]
PLACE = Origin(5.66, 51.98)


@functools.cache
def _geojson_plan(name, folder):
    Path(folder).mkdir(parents=True, exist_ok=True)
    path = Path(folder) / f"{Path(name).stem}.geojson"
    path.write_text(json.dumps(geojson_of(FIELDS / name)), encoding="utf-8")
    return plan_field_file(path, PlanOptions(), PLANNER)


def _kmz(kml: Path) -> Path:
    kmz = kml.with_suffix(".kmz")
    with zipfile.ZipFile(kmz, "w") as archive:
        archive.write(kml, "doc.kml")
    return kmz


def _zipped_shapefile(shp: Path) -> Path:
    archive = shp.with_suffix(".zip")
    with zipfile.ZipFile(archive, "w") as z:
        for part in shp.parent.glob(shp.stem + ".*"):
            if part.suffix != ".zip":
                z.write(part, f"field/{part.name}")
    return archive


@pytest.mark.parametrize("fmt", ["shapefile", "zipped shapefile", "kml", "kmz", "gpkg"])
@pytest.mark.parametrize("name", EXAMPLES)
def test_example_fields_plan_as_from_their_geojson(tmp_path_factory, name, fmt):
    folder = tmp_path_factory.mktemp("gis")
    reference = _geojson_plan(name, str(tmp_path_factory.getbasetemp() / "geojson"))
    feature = geojson_of(FIELDS / name)
    base = {"shapefile": "shapefile", "zipped shapefile": "shapefile", "kml": "kml", "kmz": "kml", "gpkg": "gpkg"}[fmt]
    suffix = {"shapefile": ".shp", "kml": ".kml", "gpkg": ".gpkg"}[base]
    path = write_gis(feature, base, folder / f"{Path(name).stem}{suffix}")
    path = {"zipped shapefile": _zipped_shapefile, "kmz": _kmz}.get(fmt, lambda p: p)(path)
    plan = plan_field_file(path, PlanOptions(), PLANNER)
    assert plan.field.name == reference.field.name
    assert len(plan.field.obstacles) == len(reference.field.obstacles)
    assert plan.field.boundary.hausdorff_distance(reference.field.boundary) < 1e-3  # KML keeps 15 digits
    assert plan.lines.angle == pytest.approx(reference.lines.angle, abs=1e-9)
    assert plan.headland_width == reference.headland_width
    assert len(plan.segments) == len(reference.segments)
    assert max(math.dist((a.x, a.y), (b.x, b.y)) for a, b in zip(plan.segments, reference.segments)) < 1e-3
    assert plan.path.duration == pytest.approx(reference.path.duration, abs=1e-3)


def _gpkg(path: Path, features: list[tuple[str, str, object]]) -> Path:
    """A GeoPackage of (name, kind, lon/lat geometry) features."""
    write_args = dict(geometry_type="Unknown", crs="EPSG:4326", driver="GPKG")
    geometries = np.array([shapely.to_wkb(g) for _, _, g in features], dtype=object)
    pyogrio.raw.write(path, geometries, [np.array([f[0] for f in features], dtype=object),
                                         np.array([f[1] for f in features], dtype=object)], ["name", "kind"], **write_args)
    return path


def _ll(geometry):
    return shapely.transform(geometry, lambda xy: np.array(PLACE.to_lonlat(xy.tolist())))


def test_a_file_of_several_features_gives_obstacles_the_headland_and_picks_a_named_field(tmp_path, capsys):
    north = Polygon([(0, 0), (200, 0), (200, 120), (0, 120)])
    south = Polygon([(0, -60), (100, -60), (100, 0), (0, 0)])  # its neighbour, sharing an edge
    path = _gpkg(tmp_path / "farm.gpkg", [
        ("North", "", _ll(north)), ("South", "", _ll(south)),
        ("pond", "water", _ll(Polygon([(90, 50), (102, 50), (102, 60), (90, 60)]))),
        ("pylon", "", _ll(Point(160, 90))), ("fence", "", _ll(LineString([(30, 20), (30, 40)]))),
        ("North headland", "headland", _ll(Polygon(north.exterior.coords, [[(9, 9), (191, 9), (191, 111), (9, 111)]]))),
    ])
    field_ = read_field(path, "North")
    assert field_.name == "North" and field_.boundary.area == pytest.approx(24000.0, rel=1e-4)
    assert sorted(round(o.area) for o in field_.obstacles) == [3, 21, 120]  # pylon disc, fence band, pond
    assert field_.headland is not None
    largest = read_field(path)  # the largest polygon without --partfield; South, apart from it, is said
    assert largest.name == "North" and len(largest.obstacles) == 3
    assert any("2 polygons that do not overlap" in w and "--partfield" in w for w in largest.warnings)
    assert read_field(path, "south").boundary.area == pytest.approx(6000.0, rel=1e-4)
    assert main(["plan", str(path), "--partfield", "North", "--headland", "file", "--allow-reverse",
                 "--out", str(tmp_path / "p"), "--no-plot"]) == 0
    assert "headland width 9.00 m" in capsys.readouterr().out


def _no_shx(folder: Path) -> Path:
    shp = write_gis(geojson_of(FIELDS / "irregular.geojson"), "shapefile", folder / "field.shp")
    shp.with_suffix(".shx").unlink()
    return shp


def _kml_without_polygon(folder: Path) -> Path:
    path = folder / "points.kml"
    path.write_text('<?xml version="1.0" encoding="UTF-8"?>\n<kml xmlns="http://www.opengis.net/kml/2.2"><Document>'
                    '<Placemark><name>gate</name><Point><coordinates>5.66,51.98,0</coordinates></Point></Placemark>'
                    '</Document></kml>\n', encoding="utf-8")
    return path


def _self_crossing_gpkg(folder: Path) -> Path:
    return _gpkg(folder / "bowtie.gpkg", [("bowtie", "", _ll(Polygon([(0, 0), (150, 90), (150, 0), (0, 90)])))])


def _not_gis(folder: Path) -> Path:
    path = folder / "field.gpkg"
    path.write_text("not a GeoPackage", encoding="utf-8")
    return path


BAD = {
    "shapefile without .shx": (_no_shx, [], r"index field\.shx is missing"),
    "KML with no polygon": (_kml_without_polygon, [], r"no polygon in the file"),
    "self-crossing polygon": (_self_crossing_gpkg, [], r"ring 0: the ring crosses itself"),
    "unknown name": (lambda f: _gpkg(f / "farm.gpkg", [("North", "", _ll(Polygon([(0, 0), (9, 0), (9, 9)])))]),
                     ["--partfield", "East"], r"--partfield 'East': no polygon of that name \(the file has 'North'\)"),
    "not a GIS file": (_not_gis, [], r"GDAL cannot read it"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_gis_file_is_one_line_and_exit_2(tmp_path, capsys, case):
    make, options, expected = BAD[case]
    path = make(tmp_path)
    out = tmp_path / "out"
    assert main(["plan", str(path), *options, "--out", str(out), "--no-plot"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert str(path) in err and re.search(expected, err), err
    assert not out.exists()


def test_a_runs_covered_area_exports_per_swath_in_wgs84(tmp_path, capsys):
    field = tmp_path / "small.geojson"
    ring = PLACE.to_lonlat([(0, 0), (40, 0), (40, 30), (0, 30), (0, 0)])
    field.write_text(json.dumps({"type": "Feature", "properties": {"name": "small"},
                                 "geometry": {"type": "Polygon", "coordinates": [ring]}}), encoding="utf-8")
    assert main(["plan", str(field), "--out", str(tmp_path / "plan"), "--headland", "12", "--angle", "0", "--no-plot"]) == 0
    assert main(["run", "--scenario", str(tmp_path / "plan" / "scenario.yaml"), "--controller", "improved",
                 "--out", str(tmp_path / "run")]) == 0
    assert main(["report", str(tmp_path / "run"), "--export", "--out", str(tmp_path / "report")]) == 0
    capsys.readouterr()
    metrics = json.loads((tmp_path / "report" / "metrics.json").read_text())["field"]
    document = json.loads((tmp_path / "report" / "covered.geojson").read_text())
    features = document["features"]
    assert [f["properties"]["index"] for f in features] == [s["index"] for s in metrics["swaths"]] == [0, 1, 2]
    for feature, swath in zip(features, metrics["swaths"]):
        assert feature["properties"]["cross_track_max_m"] == pytest.approx(swath["max"])
        lon, lat = shapely.geometry.shape(feature["geometry"]).centroid.coords[0]
        assert 5.6599 < lon < 5.6607 and 51.9799 < lat < 51.9804  # longitude/latitude of the field
    meta, _, wkb, columns = pyogrio.raw.read(tmp_path / "report" / "covered.shp")
    assert "4326" in meta["crs"] and list(meta["fields"])[:3] == ["kind", "index", "length_m"]
    assert list(columns[1]) == [0, 1, 2]
    areas = [shapely.from_wkb(g) for g in wkb]
    # the shapefile holds the GeoJSON's polygons (in degrees), each of the swath's area in metres
    for area, feature in zip(areas, features):
        assert area.hausdorff_distance(shapely.geometry.shape(feature["geometry"])) < 1e-9  # [deg]
    import yaml

    workable = shapely.from_wkt(yaml.safe_load((tmp_path / "plan" / "scenario.yaml").read_text())["field"]["workable_wkt"])
    covered = metrics["coverage"]["covered_pct"] / 100.0 * workable.area
    assert sum(f["properties"]["area_m2"] for f in features) >= covered - 1e-6  # overlaps counted in each swath


def test_export_of_a_run_without_a_placed_field_writes_nothing(tmp_path, capsys):
    field = tmp_path / "small.yaml"
    field.write_text("boundary: [[0, 0], [40, 0], [40, 30], [0, 30]]\n", encoding="utf-8")
    assert main(["plan", str(field), "--out", str(tmp_path / "plan"), "--headland", "12", "--angle", "0", "--no-plot"]) == 0
    assert main(["run", "--scenario", str(tmp_path / "plan" / "scenario.yaml"), "--duration", "5",
                 "--out", str(tmp_path / "run")]) == 0
    capsys.readouterr()
    assert main(["report", str(tmp_path / "run"), "--export", "--out", str(tmp_path / "report")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "has no origin" in err
    assert not (tmp_path / "report").exists()


@pytest.mark.parametrize("crs", ["EPSG:32631", "EPSG:28992"])  # UTM 31N, the Dutch national grid
def test_a_file_in_a_projected_crs_is_reprojected_to_the_same_field(tmp_path, crs):
    from pyproj import Transformer

    reference = read_field(FIELDS / "irregular.geojson")
    to_grid = Transformer.from_crs("EPSG:4326", crs, always_xy=True)
    lonlat = shapely.geometry.shape(geojson_of(FIELDS / "irregular.geojson")["geometry"])
    grid = shapely.transform(lonlat, lambda xy: np.column_stack(to_grid.transform(xy[:, 0], xy[:, 1])))
    path = tmp_path / "field.gpkg"
    pyogrio.raw.write(path, np.array([shapely.to_wkb(grid)], dtype=object), [np.array(["irregular"], dtype=object)],
                      ["name"], geometry_type="Polygon", crs=crs, driver="GPKG")
    field_ = read_field(path)
    assert field_.origin.lon == pytest.approx(reference.origin.lon, abs=1e-7)
    assert field_.boundary.hausdorff_distance(reference.boundary) < 1e-3


def _shapefile(path: Path, features: list[tuple[str, object]], kind: str, crs: str | None = "EPSG:4326") -> Path:
    """A shapefile of (name, geometry) features of one geometry type ``kind``."""
    geometries = np.array([shapely.to_wkb(g) for _, g in features], dtype=object)
    pyogrio.raw.write(path, geometries, [np.array([f[0] for f in features], dtype=object)], ["name"],
                      geometry_type=kind, crs=crs, driver="ESRI Shapefile")
    return path


@pytest.mark.parametrize("points_first", [True, False])
def test_a_zip_of_two_shapefiles_reads_both_whatever_their_order(tmp_path, points_first):
    field = _shapefile(tmp_path / "b_field.shp", [("North", _ll(Polygon([(0, 0), (200, 0), (200, 120), (0, 120)])))],
                       "Polygon")
    posts = _shapefile(tmp_path / "a_posts.shp", [("pylon", _ll(Point(160, 90))), ("post", _ll(Point(40, 30)))], "Point")
    archive = tmp_path / "farm.zip"
    with zipfile.ZipFile(archive, "w") as z:
        for shp in (posts, field) if points_first else (field, posts):
            for part in sorted(tmp_path.glob(shp.stem + ".*")):
                z.write(part, part.name)
    field_ = read_field(archive)
    assert field_.name == "North" and field_.boundary.area == pytest.approx(24000.0, rel=1e-4)
    assert len(field_.obstacles) == 2


@pytest.mark.filterwarnings("ignore:'crs' was not provided")
def test_a_projected_shapefile_without_its_prj_says_so(tmp_path, capsys):
    shp = _shapefile(tmp_path / "utm.shp", [("North", Polygon([(500000, 5760000), (500200, 5760000),
                                                                 (500200, 5760120), (500000, 5760120)]))],
                     "Polygon", crs=None)
    assert not shp.with_suffix(".prj").exists()
    assert main(["plan", str(shp), "--out", str(tmp_path / "p"), "--no-plot"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(shp) in err, err
    assert "utm.prj missing; the coordinates look projected (metres" in err and "not longitude/latitude" in err, err


def test_swapped_coordinates_in_a_kml_name_the_kml_order(tmp_path):
    feature = geojson_of(FIELDS / "irregular.geojson")
    geometry = feature["geometry"]
    geometry["coordinates"] = [[[lat, lon] for lon, lat in ring] for ring in geometry["coordinates"]]
    field_ = read_field(write_gis(feature, "kml", tmp_path / "swapped.kml"))
    warning, = (w for w in field_.warnings if "at sea" in w)
    assert "KML coordinates are longitude,latitude[,altitude]" in warning and "GeoJSON" not in warning


def test_the_summary_names_the_obstacles_read_and_an_ab_named_line_is_guidance(tmp_path, capsys):
    north = Polygon([(0, 0), (200, 0), (200, 120), (0, 120)])
    path = _gpkg(tmp_path / "farm.gpkg", [
        ("North", "", _ll(north)), ("pond", "", _ll(Polygon([(90, 50), (102, 50), (102, 60), (90, 60)]))),
        ("pylon", "", _ll(Point(160, 90))), ("fence", "", _ll(LineString([(30, 20), (30, 40)]))),
        ("AB 1", "", _ll(LineString([(10, 10), (190, 40)]))),
    ])
    field_ = read_field(path)
    assert len(field_.obstacles) == 3 and [g.name for g in field_.guidance] == ["AB 1"]
    assert field_.notes[0] == "obstacles read from the file: 3: 1 polygon ('pond'), 1 point ('pylon'), 1 line ('fence')"
    assert "one whose name says AB (or guidance) is read as a guidance line" in field_.notes[1]
    assert main(["plan", str(path), "--guidance", "AB 1", "--out", str(tmp_path / "p"), "--no-plot"]) == 0
    out = capsys.readouterr().out
    assert "obstacles read from the file: 3" in out
    assert re.search(r"guidance AB line feature 4 'AB 1': swaths at 9\.46\d deg", out), out


def test_a_lane_change_that_fails_names_the_obstacle(tmp_path, capsys):
    path = _gpkg(tmp_path / "farm.gpkg", [("North", "", _ll(Polygon([(0, 0), (150, 0), (150, 100), (0, 100)]))),
                                          ("fence", "", _ll(LineString([(75, 2), (75, 98)])))])
    assert main(["plan", str(path), "--angle", "0", "--out", str(tmp_path / "p"), "--no-plot"]) == 2
    err = capsys.readouterr().err
    assert "no lane change around the obstacle (line 'fence')" in err and len(err.strip().splitlines()) == 1, err


def test_a_partfield_inside_another_polygon_is_said_to_be_its_obstacle(tmp_path, capsys):
    path = _gpkg(tmp_path / "farm.gpkg", [("North", "", _ll(Polygon([(0, 0), (200, 0), (200, 120), (0, 120)]))),
                                          ("pond", "", _ll(Polygon([(90, 50), (102, 50), (102, 60), (90, 60)])))])
    assert main(["plan", str(path), "--partfield", "pond", "--out", str(tmp_path / "p"), "--no-plot"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "encloses no area" not in err, err
    assert "--partfield 'pond': that polygon lies inside another polygon ('North'), which reads it as an obstacle" in err
