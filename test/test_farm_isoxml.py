"""ISOXML task data in and out: partfields written by the isoxml library and by hand (version 3
without closing points, unknown elements), several partfields, obstacles of every kind, the
headland polygon, AB and A+ guidance; swaths along a guidance line; the round trip GeoJSON ->
plan -> ISOXML export -> import; bad task data refused in one line."""

import json
import math
import re
import zipfile
from decimal import Decimal
from pathlib import Path

import isoxml.models.base.v4 as iso
import pytest
import shapely
from isoxml.util.isoxml_io import isoxml_from_path, isoxml_to_dir
from shapely.geometry import LineString, Point, Polygon

from tractor_path_planner.farm_shapes import POINT_OBSTACLE_RADIUS, headland_width_of
from tractor_path_planner.field_file import Origin
from tractor_path_planner.field_formats import read_field
from tractor_path_planner.field_plan import PlanOptions
from tractor_path_planner.field_planner import plan_field_file
from tractor_sil.cli.main import main
from tractor_sil.config.parameters import load_parameters

FIELDS = Path(__file__).resolve().parents[1] / "config" / "fields"
PLACE = Origin(5.66, 51.98)  # where the test fields lie (near Wageningen)
PLANNER = load_parameters(None)["planner_node"]


def _lonlat(xy):
    return PLACE.to_lonlat(list(xy))


def _pnt(lonlat, kind=iso.PointType.Other):
    return iso.Point(type=kind, east=round(Decimal(lonlat[0]), 9), north=round(Decimal(lonlat[1]), 9))


def _lsg(xy, kind):
    return iso.LineString(type=kind, points=[_pnt(p) for p in _lonlat(xy)])


def _pln(exterior, kind, holes=(), ident=None):
    rings = [_lsg(exterior, iso.LineStringType.PolygonExterior)]
    rings += [_lsg(h, iso.LineStringType.PolygonInterior) for h in holes]
    return iso.Polygon(type=kind, id=ident, line_strings=rings)


def _box(x0, y0, x1, y1):
    return [(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)]


def _ab(ident, name, a, b, spacing_mm=2950):
    a_ll, b_ll = _lonlat([a, b])
    track = iso.LineString(type=iso.LineStringType.GuidancePattern, width=spacing_mm,
                           points=[_pnt(a_ll, iso.PointType.GuidanceReferenceA), _pnt(b_ll, iso.PointType.GuidanceReferenceB)])
    return iso.GuidancePattern(id=ident, designator=name, type=iso.GuidancePatternType.AB, line_strings=[track])


def _a_plus(ident, name, a, heading_deg):
    track = iso.LineString(type=iso.LineStringType.GuidancePattern,
                           points=[_pnt(_lonlat([a])[0], iso.PointType.GuidanceReferenceA)])
    return iso.GuidancePattern(id=ident, designator=name, type=iso.GuidancePatternType.APlus,
                               heading=Decimal(str(heading_deg)), line_strings=[track])


AB_ANGLE = 30.0  # [deg] the North field's AB line, counter-clockwise from east


def library_taskdata(folder: Path) -> Path:
    """Three partfields written with the isoxml library: North (200 m x 120 m, a pond as an
    interior ring, a building, a tiny surveyed post, a pylon point, a fence line, a 10 m headland,
    an AB and an A+ line), South (a plain rectangle), Meadow (no geometry)."""
    c, s = math.cos(math.radians(AB_ANGLE)), math.sin(math.radians(AB_ANGLE))
    north = iso.Partfield(
        id="PFD1", designator="North", area=24000,
        polygons=[_pln(_box(0, 0, 200, 120), iso.PolygonType.PartfieldBoundary, [_box(90, 50, 102, 60)], "PLN1"),
                  _pln(_box(150, 20, 156, 26), iso.PolygonType.Building, ident="PLN2"),
                  _pln([(40, 90), (40.05, 90), (40.05, 90.04), (40, 90)], iso.PolygonType.Obstacle, ident="PLN3"),
                  _pln(_box(0, 0, 200, 120), iso.PolygonType.Headland, [_box(10, 10, 190, 110)], "PLN4")],
        line_strings=[iso.LineString(type=iso.LineStringType.Fence, width=800,
                                     points=[_pnt(p) for p in _lonlat([(30, 20), (30, 40)])])],
        points=[_pnt(_lonlat([(160, 90)])[0], iso.PointType.Obstacle)],
        guidance_groups=[iso.GuidanceGroup(id="GGP1", designator="lines", guidance_patterns=[
            _ab("GPN1", "AB 30", (20, 20), (20 + 100 * c, 20 + 100 * s)),
            _a_plus("GPN2", "A+ north", (50, 30), 0.0)])])
    south = iso.Partfield(id="PFD2", designator="South", area=6000,
                          polygons=[_pln(_box(0, -200, 100, -140), iso.PolygonType.PartfieldBoundary)])
    meadow = iso.Partfield(id="PFD3", designator="Meadow", area=0)
    folder.mkdir(parents=True, exist_ok=True)
    isoxml_to_dir(folder, iso.Iso11783TaskData(partfields=[north, south, meadow], management_software_manufacturer="test"))
    return folder / "TASKDATA.XML"


def _v3_points(xy):
    return "".join(f'<PNT A="2" C="{lat:.9f}" D="{lon:.9f}"/>' for lon, lat in _lonlat(xy))


def hand_v3(folder: Path, boundary=None) -> Path:
    """Version 3 by hand: rings without their closing point, an unknown element and attributes."""
    boundary = boundary or [(0, 0), (150, 0), (150, 90), (0, 90)]
    text = ('<?xml version="1.0" encoding="UTF-8"?>\n'
            '<ISO11783_TaskData VersionMajor="3" VersionMinor="3" ManagementSoftwareManufacturer="hand" '
            'DataTransferOrigin="1" ZZZ="unknown">\n'
            '<CTR A="CTR1" B="a customer"/>\n'
            '<PFD A="PFD7" C="Old field" D="13500" E="CTR1">\n'
            f'<PLN A="1" C="13500"><LSG A="1">{_v3_points(boundary)}</LSG>'
            f'<LSG A="2">{_v3_points([(60, 40), (72, 40), (72, 50), (60, 50)])}</LSG></PLN>\n'
            '<XYZ Q="an element no version defines"><PNT A="2" C="0" D="0"/></XYZ>\n'
            '</PFD>\n</ISO11783_TaskData>\n')
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "TASKDATA.XML").write_text(text, encoding="utf-8")
    return folder / "TASKDATA.XML"


def test_library_written_partfield_gives_boundary_obstacles_headland_and_guidance(tmp_path):
    path = library_taskdata(tmp_path / "TASKDATA")
    field_ = read_field(path, "North")
    assert field_.name == "North" and field_.origin is not None
    assert field_.boundary.area == pytest.approx(24000.0, rel=1e-5)
    # pond (ring), building, tiny post (a point of 1 m), pylon point, fence (0.4 m each side)
    assert len(field_.obstacles) == 5
    by_place = {(round(o.centroid.x - field_.boundary.bounds[0]), round(o.centroid.y - field_.boundary.bounds[1])): o
                for o in field_.obstacles}
    assert by_place[(96, 55)].area == pytest.approx(120.0, rel=1e-4)
    assert by_place[(153, 23)].area == pytest.approx(36.0, rel=1e-4)
    disc = math.pi * POINT_OBSTACLE_RADIUS ** 2
    assert by_place[(160, 90)].area == pytest.approx(disc, rel=0.05)
    assert by_place[(40, 90)].area >= 0.95 * disc  # the 5 cm sliver is kept out like a post
    fence = by_place[(30, 30)]
    assert fence.area == pytest.approx(20.0 * 0.8 + math.pi * 0.4 ** 2, rel=0.05)
    assert headland_width_of(field_.boundary, field_.headland) == pytest.approx(10.0, abs=1e-3)
    ab, a_plus = field_.guidance
    assert (ab.kind, ab.ident, ab.name, ab.spacing) == ("AB", "GPN1", "AB 30", pytest.approx(2.95))
    # drawn in the frame at PLACE; read in the frame at the field's centre, 100 m east: the two
    # frames' norths differ by the meridians' convergence, 0.00146 deg x sin(52 deg) = 0.0012 deg
    assert math.degrees(ab.angle) == pytest.approx(AB_ANGLE, abs=0.002)
    # true north at A, 50 m west of the frame's central meridian: 0.0006 deg off the frame's y axis
    assert a_plus.kind == "A+" and math.degrees(a_plus.angle) == pytest.approx(90.0, abs=0.001)


def test_partfield_by_id_in_a_folder_a_zip_and_the_file_alike(tmp_path):
    path = library_taskdata(tmp_path / "TASKDATA")
    archive = tmp_path / "task.zip"
    with zipfile.ZipFile(archive, "w") as z:
        z.write(path, "export/TASKDATA/TASKDATA.XML")
    fields = [read_field(p, "PFD2") for p in (path, path.parent, tmp_path, archive)]
    assert {f.name for f in fields} == {"South"}
    assert all(f.boundary.equals_exact(fields[0].boundary, 1e-9) for f in fields)


def test_version_3_by_hand_closes_its_rings_and_skips_what_it_does_not_know(tmp_path):
    field_ = read_field(hand_v3(tmp_path / "v3"))
    assert field_.name == "Old field"
    assert field_.boundary.area == pytest.approx(13500.0, rel=1e-5)
    assert len(field_.obstacles) == 1 and field_.obstacles[0].area == pytest.approx(120.0, rel=1e-4)
    assert field_.guidance == ()


def _external(folder: Path, with_file: bool = True) -> Path:
    """Version 4 with its partfield in an external file (XFR -> PFD00001.XML)."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "TASKDATA.XML").write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n<ISO11783_TaskData VersionMajor="4" VersionMinor="3" '
        'DataTransferOrigin="1">\n<XFR A="PFD00001" B="1"/>\n</ISO11783_TaskData>\n', encoding="utf-8")
    if with_file:
        ring = _v3_points([(0, 0), (120, 0), (120, 80), (0, 80), (0, 0)])
        (folder / "PFD00001.XML").write_text(
            '<?xml version="1.0" encoding="UTF-8"?>\n<XFC><PFD A="PFD1" C="Outside" D="9600">'
            f'<PLN A="1"><LSG A="1">{ring}</LSG></PLN></PFD></XFC>\n', encoding="utf-8")
    return folder / "TASKDATA.XML"


def test_a_latin_1_file_reads_its_designator(tmp_path):
    path = hand_v3(tmp_path / "v3")
    text = path.read_text(encoding="utf-8").replace('encoding="UTF-8"', 'encoding="ISO-8859-1"')
    path.write_bytes(text.replace('C="Old field"', 'C="Große Wiese"').encode("latin-1"))
    assert read_field(path).name == "Große Wiese"


def test_a_partfield_in_an_external_file_is_read(tmp_path):
    field_ = read_field(_external(tmp_path / "TASKDATA"))
    assert field_.name == "Outside" and field_.boundary.area == pytest.approx(9600.0, rel=1e-5)


def test_swaths_follow_the_ab_line_inside_the_boundary_round_the_obstacles(tmp_path):
    path = library_taskdata(tmp_path / "TASKDATA")
    plan = plan_field_file(path, PlanOptions(), PLANNER, partfield="North", guidance="GPN1")
    line = plan.field.guidance[0]
    assert abs(math.degrees(plan.lines.angle - line.angle)) < 1e-9
    assert abs(math.degrees(plan.lines.angle) - AB_ANGLE) < 0.1
    # one swath line is the AB line itself (the others a spacing beside it)
    c, s = math.cos(plan.lines.angle), math.sin(plan.lines.angle)
    across = -s * line.a[0] + c * line.a[1]
    assert min(abs(y - across) for y in plan.lines.ys) < 1e-6
    assert all(abs(((y - across) / plan.options.spacing) - round((y - across) / plan.options.spacing)) < 1e-9
               for y in plan.lines.ys)
    points = shapely.points([p for seg in plan.segments for p in seg.sample(0.5)[:, :2]])
    assert shapely.covers(plan.field.boundary.buffer(1e-6), points).all()
    path_line = LineString([(float(p.x), float(p.y)) for p in points])
    for obstacle in plan.field.obstacles:
        assert path_line.distance(obstacle) >= plan.options.clearance_m - 1e-6


def test_a_plus_line_plans_north_and_the_cli_says_which_line(tmp_path, capsys):
    path = library_taskdata(tmp_path / "TASKDATA")
    assert main(["plan", str(path), "--partfield", "North", "--guidance", "A+ north", "--out", str(tmp_path / "p"),
                 "--no-plot"]) == 0
    out = capsys.readouterr().out
    assert "guidance A+ line GPN2 'A+ north': swaths at 89.999 deg, one on the line" in out  # true north at A
    assert re.search(r"^swaths \d+ at 90.0 deg", out, re.MULTILINE)


def test_headland_from_the_file(tmp_path, capsys):
    path = library_taskdata(tmp_path / "TASKDATA")
    assert main(["plan", str(path), "--partfield", "North", "--out", str(tmp_path / "auto"), "--no-plot"]) == 0
    out = capsys.readouterr().out
    assert "the field file has 2 guidance lines: GPN1 'AB 30' (AB, 30.0 deg), GPN2 'A+ north' (A+, 90.0 deg)" in out
    assert "headland polygon is 10.00 m wide on average (--headland file plans with it)" in out
    assert main(["plan", str(path), "--partfield", "North", "--headland", "file", "--allow-reverse",
                 "--out", str(tmp_path / "p"), "--no-plot"]) == 0
    assert "headland width 10.00 m" in capsys.readouterr().out


def test_round_trip_geojson_plan_isoxml_import(tmp_path, capsys):
    geojson = FIELDS / "irregular.geojson"
    assert main(["plan", str(geojson), "--export", "isoxml", "--out", str(tmp_path / "a"), "--no-plot"]) == 0
    capsys.readouterr()
    exported = tmp_path / "a" / "TASKDATA"
    task_data, _ = isoxml_from_path(exported)  # the library reads what was written
    assert [p.designator for p in task_data.partfields] == ["irregular"]
    original = plan_field_file(geojson, PlanOptions(), PLANNER)
    again = plan_field_file(exported, PlanOptions(), PLANNER, guidance="first")
    lonlat = again.field.origin.to_lonlat(again.field.boundary.exterior.coords)
    x, y = original.field.origin.transformer().transform(*zip(*lonlat))
    assert Polygon(list(zip(x, y))).hausdorff_distance(original.field.boundary) < 0.01
    line = again.field.guidance[0]
    assert line.spacing == pytest.approx(original.options.spacing)
    assert abs(math.degrees(again.lines.angle - original.lines.angle)) < 1e-3
    assert len(again.swaths) == len(original.swaths)
    # the same swath lines on the ground (each swath's start within 1 cm)
    for a, b in zip(original.swaths, again.swaths):
        lon_lat = again.field.origin.to_lonlat([(b.x, b.y)])
        bx, by = original.field.origin.transformer().transform(*lon_lat[0])
        assert math.dist((a.x, a.y), (bx, by)) < 0.01


def test_export_of_a_metric_field_without_origin_writes_nothing(tmp_path, capsys):
    out = tmp_path / "p"
    assert main(["plan", str(FIELDS / "rectangle.yaml"), "--export", "isoxml", "--out", str(out), "--no-plot"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "origin" in err
    assert not out.exists() or not any(out.iterdir())


BOMB = ('<?xml version="1.0"?>\n<!DOCTYPE lolz [<!ENTITY lol "lol">'
        + "".join(f'<!ENTITY lol{k} "{("&lol" + (str(k - 1) if k > 1 else "") + ";") * 10}">' for k in range(1, 10))
        + ']>\n<ISO11783_TaskData VersionMajor="4" VersionMinor="3"><PFD A="PFD1" C="&lol9;" D="1"/></ISO11783_TaskData>\n')


def _bowtie(folder):
    return hand_v3(folder, [(0, 0), (150, 90), (150, 0), (0, 90)])


def _meadow(folder):
    return library_taskdata(folder)


BAD = {
    "malformed": (lambda f: (f.mkdir(), (f / "TASKDATA.XML").write_text('<ISO11783_TaskData VersionMajor="4"><PFD A="1">'),
                             f / "TASKDATA.XML")[-1], [], r"not well-formed XML"),
    "entity bomb": (lambda f: (f.mkdir(), (f / "TASKDATA.XML").write_text(BOMB), f / "TASKDATA.XML")[-1], [],
                    r"document type declaration \(DTD\).*refused"),
    "self-crossing": (_bowtie, [], r"partfield PFD7 'Old field': ring 0.*crosses itself"),
    "no geometry": (_meadow, ["--partfield", "Meadow"], r"partfield PFD3 'Meadow' has no boundary polygon"),
    "several": (_meadow, [], r"3 partfields \(partfield PFD1 'North', .*\): choose one with --partfield"),
    "unknown partfield": (_meadow, ["--partfield", "East"], r"--partfield 'East': no such partfield"),
    "no guidance": (lambda f: hand_v3(f), ["--guidance", "first"], r"no straight guidance line"),
    "external file missing": (lambda f: _external(f, with_file=False), [],
                              r"refers to the external file PFD00001\.XML \(XFR\), which is missing"),
    "guidance and angle": (_meadow, ["--partfield", "North", "--guidance", "first", "--angle", "10"],
                           r"--guidance sets the swaths' direction; leave out --angle"),
    "guidance and curved swaths": (_meadow, ["--partfield", "North", "--guidance", "first", "--swaths", "curved"],
                                   r"--guidance lays straight swaths along a line; leave out --swaths curved"),
    "not task data": (lambda f: (f.mkdir(), (f / "TASKDATA.XML").write_text("<kml/>"), f / "TASKDATA.XML")[-1], [],
                      r"root element is <kml>"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_task_data_is_one_line_and_exit_2(tmp_path, capsys, case):
    make, options, expected = BAD[case]
    path = make(tmp_path / "TASKDATA")
    out = tmp_path / "out"
    assert main(["plan", str(path), *options, "--out", str(out), "--no-plot"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert str(path) in err

    assert re.search(expected, err), err
    assert not out.exists()


def test_a_missing_reader_library_is_one_line_naming_it(tmp_path, capsys, monkeypatch):
    import sys

    path = library_taskdata(tmp_path / "TASKDATA")
    monkeypatch.setitem(sys.modules, "isoxml.util.isoxml_io", None)
    assert main(["plan", str(path), "--out", str(tmp_path / "out"), "--no-plot"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "'isoxml.util.isoxml_io'" in err and "pip install" in err


def test_obstacle_across_the_boundary_is_cut_out_and_said(tmp_path, capsys):
    path = library_taskdata(tmp_path / "TASKDATA")
    text = path.read_text()
    # the pylon moved onto the boundary's edge: it notches the field
    pylon = _lonlat([(160, 90)])[0]
    edge = _lonlat([(200, 90)])[0]
    text = text.replace(f'D="{pylon[0]:.9f}"', f'D="{edge[0]:.9f}"').replace(f'C="{pylon[1]:.9f}"', f'C="{edge[1]:.9f}"')
    path.write_text(text)
    field_ = read_field(path, "North")
    assert len(field_.obstacles) == 4
    assert field_.boundary.area < 24000.0 - 1.0
    assert any("cut out of the field" in w for w in field_.warnings)
    assert json.dumps([w for w in field_.warnings])  # plain strings
    assert not any(Point(o.centroid).distance(field_.boundary.exterior) < 0.1 for o in field_.obstacles)


def test_swapped_coordinates_in_task_data_name_isoxmls_order(tmp_path):
    path = hand_v3(tmp_path / "TASKDATA")
    text = path.read_text(encoding="utf-8")
    path.write_text(re.sub(r'C="([-\d.]+)" D="([-\d.]+)"', r'C="\2" D="\1"', text), encoding="utf-8")
    warning, = (w for w in read_field(path).warnings if "at sea" in w)
    assert "ISOXML points give C = latitude (north), D = longitude (east)" in warning and "GeoJSON" not in warning


def test_a_version_3_point_type_5_is_one_project_warning_and_an_obstacle(tmp_path, capsys):
    path = hand_v3(tmp_path / "TASKDATA")
    pylon = _v3_points([(110, 30)]).replace('A="2"', 'A="5" B="pylon"')
    path.write_text(path.read_text(encoding="utf-8").replace("</PFD>", f"{pylon}</PFD>"), encoding="utf-8")
    assert main(["plan", str(path), "--out", str(tmp_path / "p"), "--no-plot"]) == 0
    err = capsys.readouterr().err
    assert "site-packages" not in err and "ConverterWarning" not in err, err
    assert err.count("warning: ") == 1 and "Point.type = 5 is not a value of ISOXML version 3" in err, err
    assert len(read_field(path).obstacles) == 2  # the square and the pylon's disc


def test_the_export_keeps_the_customer_and_farm_and_takes_the_ab_line_from_the_longest_swath(tmp_path, capsys):
    # a trapezium: the first swath line is short, the AB line lies along the longest
    path = hand_v3(tmp_path / "TASKDATA", [(60, 0), (140, 0), (200, 90), (0, 90)])
    text = path.read_text(encoding="utf-8").replace('<CTR A="CTR1" B="a customer"/>',
                                                    '<CTR A="CTR1" B="a customer"/><FRM A="FRM1" B="Hof" I="CTR1"/>')
    path.write_text(text.replace('E="CTR1">', 'E="CTR1" F="FRM1">'), encoding="utf-8")
    assert main(["plan", str(path), "--angle", "0", "--export", "isoxml", "--out", str(tmp_path / "a"),
                 "--no-plot"]) == 0
    capsys.readouterr()
    task_data, _ = isoxml_from_path(tmp_path / "a" / "TASKDATA")
    assert [(c.id, c.last_name) for c in task_data.customers] == [("CTR1", "a customer")]
    assert [(f.id, f.designator, f.customer_id_ref) for f in task_data.farms] == [("FRM1", "Hof", "CTR1")]
    partfield, = task_data.partfields
    assert (partfield.customer_id_ref, partfield.farm_id_ref) == ("CTR1", "FRM1")
    again = read_field(tmp_path / "a" / "TASKDATA")
    plan = plan_field_file(path, PlanOptions(angle=0.0), PLANNER)
    longest = max(pieces[-1][1] - pieces[0][0] for pieces in plan.lines.pieces if pieces)
    assert longest > 1.5 * next(p[-1][1] - p[0][0] for p in plan.lines.pieces if p)  # the first is short
    ab = again.guidance[0]
    assert math.dist(ab.a, ab.b) == pytest.approx(longest, abs=0.05)
