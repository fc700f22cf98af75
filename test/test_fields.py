"""Whole fields: field files, plans, their turns inside the field, the paper's reference
unchanged, a plan run like any scenario, and the coverage metric against analytic cases."""

import hashlib
import json
import math
import struct
from pathlib import Path

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, box

from tractor_common.params import defaults
from tractor_common.scenario import load_scenario
from tractor_path_planner.field_file import load_field
from tractor_path_planner.field_plan import PlanOptions, plan_field
from tractor_path_planner.planner_logic import PARAMETERS, PlannerConfig, PlannerLogic
from tractor_path_planner.turns import TurnLimits
from tractor_sil.analyse.field_metrics import coverage, pass_to_pass, swept_area
from tractor_sil.cli.main import main

FIELDS = Path(__file__).resolve().parents[1] / "config" / "fields"
LIMITS = TurnLimits.for_tractor(2.0, math.radians(35.0), 1.0, 1.0)


def _write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _geojson(ring):
    return json.dumps({"type": "Polygon", "coordinates": [ring]})


BAD_FIELDS = {
    "open.geojson": (_geojson([[5.66, 51.98], [5.662, 51.98], [5.662, 51.981], [5.66, 51.981]]), "ring is open"),
    "crossing.geojson": (_geojson([[5.66, 51.98], [5.662, 51.981], [5.662, 51.98], [5.66, 51.981], [5.66, 51.98]]),
                         "crosses itself"),
    "swapped.geojson": (_geojson([[51.98, 175.66], [51.98, 175.662], [51.981, 175.662], [51.98, 175.66]]),
                        "looks like \\[latitude, longitude\\]"),
    "range.geojson": (_geojson([[185.0, 51.98], [186.0, 51.98], [186.0, 51.99], [185.0, 51.98]]), "out of range"),
    "narrow.yaml": ("boundary: [[0, 0], [100, 0], [100, 2], [0, 2]]\n", "too narrow for the implement: 2.00 m"),
    "outside.yaml": ("boundary: [[0, 0], [100, 0], [100, 60], [0, 60]]\nobstacles: [[[90, 50], [110, 50], [110, 55], [90, 55]]]\n",
                     "obstacle 0 is not inside"),
}


@pytest.mark.parametrize("name", sorted(BAD_FIELDS))
def test_bad_field_is_one_line_and_exit_2(tmp_path, capsys, name):
    text, expected = BAD_FIELDS[name]
    path = _write(tmp_path, name, text)
    assert main(["plan", str(path), "--out", str(tmp_path / "out"), "--no-plot"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(path) in err
    import re

    assert re.search(expected, err), err


def _inside(plan):
    allowed = plan.field.area
    for m in plan.manoeuvres:
        rows = np.concatenate([s.sample(0.05)[:, :2] for s in m.segments])
        assert allowed.covers(LineString(rows).buffer(0.5 * plan.options.width, cap_style="flat")), (m.kind, m.index)


def _planned_coverage(plan):
    return coverage([swept_area(np.array([[s.x, s.y], s.end()[:2]]), plan.options.width) for s in plan.swaths], plan.workable)


@pytest.mark.parametrize("name", ["rectangle.yaml", "l_shape.yaml", "obstacle.yaml", "irregular.geojson"])
def test_example_fields_plan_inside_the_field_and_cover_it(name):
    plan = plan_field(load_field(FIELDS / name), PlanOptions(), LIMITS)
    _inside(plan)
    for swath in plan.swaths:
        line = LineString([(swath.x, swath.y), swath.end()[:2]])
        assert all(line.distance(o) >= plan.options.clearance_m - 1e-9 for o in plan.field.obstacles)
    assert _planned_coverage(plan)["covered_pct"] >= 99.9 if name != "obstacle.yaml" else True
    assert plan.path.duration > 0 and len(plan.swaths) >= 10


def test_obstacle_plan_goes_around_it_and_concave_field_splits_nothing_outside():
    plan = plan_field(load_field(FIELDS / "obstacle.yaml"), PlanOptions(), LIMITS)
    assert sum(m.kind == "lane change" for m in plan.manoeuvres) >= 2
    assert _planned_coverage(plan)["covered_pct"] >= 99.9
    # its headland lies only before and after it along the swaths: the lines beside it are worked
    pond = plan.field.obstacles[0]
    x0, y0, x1, y1 = pond.bounds
    beside = box(x0, y1 + 1.5, x1, y1 + 4.5)  # a strip right above the pond, all workable
    assert plan.workable.covers(beside)
    concave = plan_field(load_field(FIELDS / "l_shape.yaml"), PlanOptions(), LIMITS)
    notch = box(50, 50, 120, 100)
    assert not any(LineString([(s.x, s.y), s.end()[:2]]).intersects(notch.buffer(-1e-6)) for s in concave.segments)


def test_rectangle_with_fixed_headland_too_narrow_is_refused_naming_swath_turn_and_width(tmp_path, capsys):
    assert main(["plan", str(FIELDS / "rectangle.yaml"), "--headland", "4", "--angle", "0", "--out", str(tmp_path), "--no-plot"]) == 2
    err = capsys.readouterr().err
    assert "turn 0" in err and "after swath 0" in err and "needs a headland of at least" in err


def test_skip_order_turns_wide_u():
    plan = plan_field(load_field(FIELDS / "rectangle.yaml"), PlanOptions(order="skip-2"), LIMITS)
    kinds = [m.kind for m in plan.manoeuvres if m.kind in ("U", "omega")]
    assert kinds.count("U") >= len(kinds) - 2


# The planner's reference and planned path for the paper's scenarios, as main's code made them
# before the general timed path existed (sha256 of the packed doubles; see _planner_digest).
PAPER_DIGESTS = {
    ("straight", False): "c543fb94f994c4fee158c12e02cf23d24400d86e6c52aafe4bbabfd382974325",
    ("curve", False): "ce6d41a012528069421b91c13141ad8fb436d49406560ba9ddc011c0e89391ac",
    ("curve", True): "f1839070c5ba470e9f8416df26c7054a00220cf6ca9829e42f95854344bcaafc",
    ("n_shape", False): "47bb108215a46563c728fc29bcccbaa4da647a6a131344df32799d93fb266961",
    ("n_shape", True): "f4687d2e8c3cfb7024abed4fbb262c5a585d5936264a4679a85460f2722032bf",
}


def _planner_digest(name, feasible):
    values = dict(defaults(PARAMETERS), feasible_blends=feasible)
    logic = PlannerLogic(load_scenario(FIELDS.parent / "scenarios" / f"{name}.yaml"), PlannerConfig.from_parameters(values))
    digest = hashlib.sha256()
    for row in logic.planned_path():
        digest.update(struct.pack("<3d", *row))
    period = logic.config.publish_period_ns
    for k in range(int((logic.run_duration * 1e9) // period) + 1):
        s = logic.reference(k * period)
        digest.update(struct.pack("<q5d", s.stamp_ns, s.x, s.y, s.yaw, s.speed, s.curvature))
    return digest.hexdigest()


@pytest.mark.parametrize("key", sorted(PAPER_DIGESTS))
def test_paper_scenarios_publish_bit_identical_references(key):
    """Everything the planner publishes for the paper's scenarios is bit for bit what it was:
    the rest of the loop only sees these, so the bags are too."""
    assert _planner_digest(*key) == PAPER_DIGESTS[key]


def test_planned_scenario_runs_like_any_scenario(tmp_path, capsys):
    field = _write(tmp_path, "small.yaml", "boundary: [[0, 0], [40, 0], [40, 30], [0, 30]]\n")
    assert main(["plan", str(field), "--out", str(tmp_path / "plan"), "--headland", "12", "--angle", "0"]) == 0
    out = capsys.readouterr().out
    assert "swaths 3" in out and "planned time" in out  # 6 m workable: two 3 m passes 2.95 m apart reach 5.95 m
    assert {p.name for p in (tmp_path / "plan").iterdir()} >= {"scenario.yaml", "plan.geojson", "plan.png"}
    rc = main(["run", "--scenario", str(tmp_path / "plan" / "scenario.yaml"), "--controller", "improved",
               "--out", str(tmp_path / "run")])
    assert rc == 0
    assert "field: 3 swaths" in capsys.readouterr().out
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["reached_goal"]
    figures = metrics["field"]
    assert len(figures["swaths"]) == 3 and len(figures["turns"]) == 2
    assert figures["coverage"]["covered_pct"] > 99.0
    assert (tmp_path / "run" / "field.png").is_file() and (tmp_path / "run" / "swaths.png").is_file()
    # the bag carries the plan's structure, and a report of the bag splits by swath again
    assert main(["report", str(tmp_path / "run"), "--out", str(tmp_path / "report")]) == 0
    again = json.loads((tmp_path / "report" / "metrics.json").read_text())["field"]
    assert again["coverage"]["covered_pct"] == pytest.approx(figures["coverage"]["covered_pct"])
    assert [s["max"] for s in again["swaths"]] == pytest.approx([s["max"] for s in figures["swaths"]])


def test_coverage_of_straight_passes_is_exact():
    workable = box(0, 0, 100, 9)
    tracks = [np.array([[0, y], [100, y]], dtype=float) for y in (1.5, 4.5, 7.4)]  # the last 0.1 m low
    figures = coverage([swept_area(t, 3.0) for t in tracks], workable)
    # 0.1 m overlap x 100 m between the 2nd and 3rd pass; a 0.1 m strip skipped at the top
    assert figures["overlap_pct"] == pytest.approx(100 * 10.0 / 900.0)
    assert figures["skipped_m2"] == pytest.approx(10.0) and figures["largest_skip_m2"] == pytest.approx(10.0)
    assert figures["covered_pct"] == pytest.approx(100 * 890.0 / 900.0)
    gaps = pass_to_pass([(1.5, np.array([[0, 1.5], [100, 1.5]])), (4.5, np.array([[0, 4.6], [100, 4.6]]))], 3.0)
    assert gaps["max"] == pytest.approx(0.1) and gaps["rms"] == pytest.approx(0.1)
    assert shapely.area(swept_area(np.array([[0.0, 0.0], [10.0, 0.0]]), 2.0)) == pytest.approx(20.0)


def test_a_sweep_row_of_a_planned_field_has_its_field_figures(tmp_path):
    from tractor_sil.study.sweep.runs import execute
    from tractor_sil.study.sweep.spec import RunSpec

    field = _write(tmp_path, "tiny.yaml", "boundary: [[0, 0], [40, 0], [40, 30], [0, 30]]\n")
    assert main(["plan", str(field), "--out", str(tmp_path / "plan"), "--headland", "12", "--angle", "0", "--no-plot"]) == 0
    row = execute(RunSpec("r0", 0, str(tmp_path / "plan" / "scenario.yaml"), "improved", "dynamic", "ideal", 0))
    assert row["status"] == "ok", row["message"]
    assert row["field_covered_pct"] > 99.0 and row["field_swath_max"] < 0.05
    assert row["field_efficiency"] is not None and 0.0 < row["field_efficiency"] < 1.0


def test_concave_field_auto_angle_avoids_bays_and_crosses_a_bay_inside_the_headland(tmp_path, capsys):
    u_shape = _write(tmp_path, "u.yaml", "boundary: [[0, 0], [150, 0], [150, 100], [100, 100], [100, 50], [50, 50], "
                                         "[50, 100], [0, 100]]\n")
    plan = plan_field(load_field(u_shape), PlanOptions(), LIMITS)
    _inside(plan)
    assert round(math.degrees(plan.lines.angle)) == 90 and _planned_coverage(plan)["covered_pct"] >= 99.9
    across = plan_field(load_field(u_shape), PlanOptions(angle=0.0), LIMITS)  # lines split by the bay
    _inside(across)
    assert sum(m.kind == "lane change" for m in across.manoeuvres) >= 10
    assert _planned_coverage(across)["covered_pct"] >= 99.9
    bay = box(50, 50, 100, 100)
    assert not any(LineString(s.sample(0.1)[:, :2]).intersects(bay.buffer(-1e-6)) for s in across.segments)
    # a bay down to 2 m from the edge leaves no passage: refused in one line
    deep = _write(tmp_path, "deep.yaml", "boundary: [[0, 0], [150, 0], [150, 100], [100, 100], [100, 2], [50, 2], "
                                         "[50, 100], [0, 100]]\n")
    assert main(["plan", str(deep), "--angle", "0", "--out", str(tmp_path / "out"), "--no-plot"]) == 2
    err = capsys.readouterr().err
    assert "no lane change around the bay of the field" in err and len(err.strip().splitlines()) == 1


def test_angle_objectives_fewest_swaths_and_least_time():
    from tractor_path_planner.swaths import best_angle, least_time

    workable = box(0, 0, 77, 37)
    assert round(math.degrees(best_angle(workable, 3.0, 0.05).angle)) == 0  # 13 swaths, not 26
    free_turns = best_angle(workable, 3.0, 0.05, objective=least_time(2.0, 0.0))
    assert round(math.degrees(free_turns.angle)) == 90  # 26 x 37 m < 13 x 77 m of swaths
    assert round(math.degrees(best_angle(workable, 3.0, 0.05, objective=least_time(2.0, 60.0)).angle)) == 0


def test_plan_structure_travels_in_the_planner_identity_and_the_launchers_accept_the_plan(tmp_path):
    from tractor_path_planner.planner_io import identity
    from tractor_sil.cli.launch_check import main as config_main

    field = _write(tmp_path, "tiny.yaml", "boundary: [[0, 0], [40, 0], [40, 30], [0, 30]]\n")
    assert main(["plan", str(field), "--out", str(tmp_path / "plan"), "--headland", "12", "--angle", "0", "--no-plot"]) == 0
    scenario = tmp_path / "plan" / "scenario.yaml"
    assert config_main(["check", str(FIELDS.parent / "tractor.yaml"), str(scenario)]) == 0
    logic = PlannerLogic(load_scenario(scenario), PlannerConfig.from_parameters(defaults(PARAMETERS)))
    structure = json.loads(identity(logic)["plan_structure"])
    kinds = [span[0] for span in structure["spans"]]
    assert kinds == ["swath", "turn", "swath", "turn", "swath"] and structure["implement_width"] == 3.0  # 6 m: 3 passes
    assert structure["spans"][-1][3] == pytest.approx(logic.trajectory.length)
    paper = PlannerLogic(load_scenario(FIELDS.parent / "scenarios" / "curve.yaml"), PlannerConfig.from_parameters(defaults(PARAMETERS)))
    assert "plan_structure" not in identity(paper)


def test_geojson_field_maps_to_ground_metres_and_back():
    from pyproj import Geod

    document = json.loads((FIELDS / "irregular.geojson").read_text())
    ring = document["geometry"]["coordinates"][0]
    field = load_field(FIELDS / "irregular.geojson")
    xy = list(field.boundary.exterior.coords)
    back = field.origin.to_lonlat(xy)
    assert np.allclose(sorted(map(tuple, back[:-1])), sorted(map(tuple, ring[:-1])), atol=1e-9, rtol=0.0)  # each vertex
    geod = Geod(ellps="WGS84")
    forward = field.origin.transformer()
    for (lon0, lat0), (lon1, lat1) in zip(ring, ring[1:]):
        ground = geod.inv(lon0, lat0, lon1, lat1)[2]
        a, b = forward.transform(lon0, lat0), forward.transform(lon1, lat1)
        assert math.dist(a, b) == pytest.approx(ground, rel=1e-6)  # ground metres (UTM's would be ~4e-4 off)


def test_skips_are_written_in_longitude_latitude(tmp_path):
    from tractor_sil.analyse.field_metrics import write_skips

    field = load_field(FIELDS / "irregular.geojson")
    skip = box(0.0, 0.0, 2.0, 1.0)
    origin = {"lon": field.origin.lon, "lat": field.origin.lat}
    write_skips(skip, {"origin": origin}, tmp_path / "skips.geojson")
    feature = json.loads((tmp_path / "skips.geojson").read_text())["features"][0]
    assert feature["properties"]["area_m2"] == pytest.approx(2.0)
    lon, lat = feature["geometry"]["coordinates"][0][0]
    assert abs(lon - field.origin.lon) < 1e-3 and abs(lat - field.origin.lat) < 1e-3


def test_a_clothoids_point_is_its_position_bit_for_bit():
    """The reference's every tick takes a clothoid's point with its constants kept: the same
    floats as the closed form over arrays."""
    import random

    from tractor_path_planner.segments import Segment

    rng = random.Random(7)
    checked = 0
    for _ in range(300):
        segment = Segment("turn", 0, rng.uniform(-100, 100), rng.uniform(-100, 100), rng.uniform(-4, 4),
                          rng.uniform(0.1, 20), rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), 1.0)
        for s in (0.0, rng.uniform(0, segment.length), segment.length):
            x, y = segment.position(s)
            assert segment.point(s) == (float(x), float(y))
            checked += 1
    assert checked == 900
