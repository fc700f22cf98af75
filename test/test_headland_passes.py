"""Headland passes round the field: inside the boundary and out of obstacles, one spacing
apart, within the steering limits, covering the ring they work, and the plan without them
unchanged."""

import json
import math
from pathlib import Path

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, Point

from tractor_path_planner.field_file import Field, load_field
from tractor_path_planner.field_plan import PlanOptions, plan_field
from tractor_path_planner.headland_passes import (
    EDGE_TOLERANCE,
    HeadlandPassError,
    pass_ring_width,
    plan_with_passes,
    ring_of,
)
from tractor_path_planner.plan_files import scenario_document
from tractor_path_planner.turns import TurnLimits
from tractor_sil.analyse.field_metrics import planned_coverage, workable_of
from tractor_sil.cli.main import main

FIELDS = Path(__file__).resolve().parents[1] / "config" / "fields"
LIMITS = TurnLimits.for_tractor(2.0, math.radians(35.0), 1.0, 1.0)
OPTIONS = PlanOptions()


def _plan(name, passes, **options):
    return plan_with_passes(load_field(FIELDS / name), PlanOptions(**options), LIMITS, passes)


def _headland(plan):
    return [s for s in plan.segments if s.kind == "headland"]


@pytest.mark.parametrize("passes", [1, 2])
@pytest.mark.parametrize("name", ["rectangle.yaml", "l_shape.yaml", "obstacle.yaml"])
def test_passes_stay_inside_one_spacing_apart_within_the_limits(name, passes):
    plan = _plan(name, passes)
    width, spacing = OPTIONS.width, OPTIONS.spacing
    assert plan.headland_width >= pass_ring_width(passes, width, OPTIONS.overlap) - 1e-9
    headland = _headland(plan)
    assert {s.index for s in headland} == set(range(passes))
    boundary = plan.field.boundary.exterior
    for segment in headland:  # the implement's bar inside the field, clear of the obstacles
        points = shapely.points(segment.sample(0.1)[:, :2])
        assert shapely.distance(points, boundary).min() >= 0.5 * width - EDGE_TOLERANCE - 1e-9
        assert plan.field.boundary.contains(points).all()
        band = LineString(segment.sample(0.1)[:, :2]).buffer(0.5 * width - 1e-6, cap_style="flat")
        assert not any(band.intersects(o) for o in plan.field.obstacles)
    for segment in headland:  # the straights run width / 2 + j spacings inside the boundary
        if segment.k0 == segment.k1 == 0.0 and segment.length > 20.0:
            middle = Point(*segment.point(0.5 * segment.length))
            assert boundary.distance(middle) == pytest.approx(0.5 * width + segment.index * spacing, abs=1e-6)
    for before, after in zip(plan.segments, plan.segments[1:]):  # continuous curvature everywhere
        assert after.k0 == pytest.approx(before.k1, abs=1e-9)
    for segment in plan.segments:
        assert max(abs(segment.k0), abs(segment.k1)) <= LIMITS.kappa_max + 1e-12
        assert abs(segment.sharpness) <= LIMITS.sharpness + 1e-9
    assert plan.segments[-1].kind in ("headland", "turn")  # driven after the swaths
    assert plan.segments[: len(plan.segments) - len(headland)][0] == plan_field(plan.field, OPTIONS, LIMITS).segments[0]


def test_the_reflex_corner_of_the_l_is_driven_with_a_forward_loop():
    plan = _plan("l_shape.yaml", 1)
    loops = [m for m in plan.manoeuvres if m.kind == "loop"]
    assert len(loops) == 1
    rows = np.concatenate([s.sample(0.05)[:, :2] for s in loops[0].segments])
    # round the L's inner corner (50, 50), over the field's inside, turning a full 270 deg
    assert Point(50.0, 50.0).distance(LineString(rows)) < 15.0
    assert sum(s.k0 * s.length + 0.5 * s.sharpness * s.length ** 2 for s in loops[0].segments) == pytest.approx(
        1.5 * math.pi * np.sign(loops[0].segments[0].k1), abs=1e-9)
    assert plan.field.area.buffer(-0.5 * OPTIONS.width + 2 * EDGE_TOLERANCE).covers(LineString(rows))


def _corner_discs(field, radius):
    return shapely.union_all([Point(p).buffer(radius) for p in field.boundary.exterior.coords])


@pytest.mark.parametrize("name", ["rectangle.yaml", "l_shape.yaml"])
def test_planned_coverage_of_the_whole_field_but_the_corners(name):
    """With as many passes as the headland is wide, the plan works the whole field but the
    field's convex corners beyond the outermost pass's curves."""
    field = load_field(FIELDS / name)
    needed = plan_field(field, OPTIONS, LIMITS).headland_width
    passes = math.ceil(needed / OPTIONS.spacing)
    plan = plan_with_passes(field, OPTIONS, LIMITS, passes)
    block = {"workable_wkt": shapely.to_wkt(plan.workable), **scenario_document(plan)["field"]}
    workable = workable_of(block)
    # the ring reaches the swaths' area: the plan works the whole field inside its boundary
    assert workable.area == pytest.approx(field.area.area, rel=1e-6)
    planned = planned_coverage(plan.segments, OPTIONS.width, workable)
    # outermost corner: concentric, radius R + (N - 1) spacings, the bar's outer edge w / 2 further
    reach = 1.0 / LIMITS.kappa + (passes - 1) * OPTIONS.spacing + 0.5 * OPTIONS.width
    corners = _corner_discs(field, 1.5 * reach)
    away = planned_coverage(plan.segments, OPTIONS.width, workable.difference(corners))
    assert away["covered_pct"] >= 99.9
    # what is left lies in the field's corners, about what a quarter circle leaves of its square
    convex = 4 if name == "rectangle.yaml" else 5
    assert planned["skipped_m2"] <= 1.3 * convex * reach * reach * (1.0 - math.pi / 4.0)
    assert planned["covered_pct"] < 100.0
    assert plan.pass_gaps.area == pytest.approx(planned["skipped_m2"], rel=0.05)


def test_without_passes_the_plan_is_the_plan_it_was():
    field = load_field(FIELDS / "rectangle.yaml")
    assert scenario_document(plan_with_passes(field, OPTIONS, LIMITS, 0)) == scenario_document(plan_field(field, OPTIONS, LIMITS))
    assert "headland_passes" not in scenario_document(plan_field(field, OPTIONS, LIMITS))["field"]


def test_a_corner_too_sharp_is_refused_naming_the_pass_and_the_corner():
    sharp = shapely.Polygon([(0, 0), (80, 0), (80, 12), (0, 0)])  # an 8.5 deg corner at (0, 0)
    field = Field("sharp", sharp, (), None, "sharp.yaml")
    with pytest.raises(HeadlandPassError, match=r"sharp.yaml: headland pass 0: corners \d+ and \d+ .* too sharp"):
        ring_of(field, 0, 1.5, LIMITS, 1, OPTIONS.spacing, OPTIONS.width)
    assert len(ring_of(field, 0, 1.5, TurnLimits(2.0, 10.0, 1.0), 1, OPTIONS.spacing, OPTIONS.width).corners) == 3


@pytest.mark.parametrize("args, expected", [
    (["--headland-passes", "-1"], "--headland-passes: expected an integer >= 0, got '-1'"),
    (["--headland-passes", "two"], "--headland-passes: expected an integer >= 0, got 'two'"),
    (["--headland-passes", "4", "--headland", "10"], "4 headland passes of a 3 m implement (0.05 m overlap) need a "
                                                     "headland of at least 11.80 m"),
])
def test_bad_headland_passes_exit_2_in_one_line(tmp_path, capsys, args, expected):
    assert main(["plan", str(FIELDS / "rectangle.yaml"), "--out", str(tmp_path / "out"), "--no-plot", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and expected in err


def test_a_run_with_headland_passes_counts_their_area(tmp_path, capsys):
    field = tmp_path / "small.yaml"
    field.write_text("boundary: [[0, 0], [45, 0], [45, 36], [0, 36]]\n", encoding="utf-8")
    assert main(["plan", str(field), "--out", str(tmp_path / "plan"), "--angle", "0", "--headland-passes", "1"]) == 0
    out = capsys.readouterr().out
    assert "headland passes 1 after the swaths" in out
    geojson = json.loads((tmp_path / "plan" / "plan.geojson").read_text())
    kinds = {f["properties"]["kind"] for f in geojson["features"]}
    assert {"headland", "headland_ring", "swath", "turn"} <= kinds
    assert main(["run", "--scenario", str(tmp_path / "plan" / "scenario.yaml"), "--controller", "improved",
                 "--realism", "rtk", "--no-bag", "--quiet", "--out", str(tmp_path / "run")]) == 0
    figures = json.loads((tmp_path / "run" / "metrics.json").read_text())["field"]
    assert [p["index"] for p in figures["headland_passes"]] == [0]
    assert figures["headland_passes"][0]["max"] < 0.1
    ring = 45 * 36 - (45 - 2 * 2.95) * (36 - 2 * 2.95)
    planned = figures["planned_coverage"]
    # the ring is part of what is to be worked (the swaths alone would leave all of it): all
    # that is left are the four corners beyond the pass's curves
    reach = 1.0 / LIMITS.kappa + 0.5 * OPTIONS.width
    assert 1 <= planned["skips"] <= 4 and 0.0 < planned["skipped_m2"] <= 1.3 * 4 * reach * reach * (1.0 - math.pi / 4.0) < 0.1 * ring
    assert figures["coverage"]["covered_pct"] > planned["covered_pct"] - 1.0
    assert (tmp_path / "run" / "field.png").is_file()
