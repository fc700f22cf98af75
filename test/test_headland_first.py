"""Headland passes driven before the swaths (``--headland-first``): the outermost pass first,
every pass before the first swath, one forward connection onto it within the turn limits and
inside the field, the same worked area and planned coverage as the passes driven after the
swaths, and the default order's plans unchanged."""

import hashlib
import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString

from tractor_path_planner import headland_passes
from tractor_path_planner.field_file import FieldError, load_field
from tractor_path_planner.field_plan import PlanOptions
from tractor_path_planner.headland_passes import EDGE_TOLERANCE, NoWayOff, pass_ring_width, plan_with_passes
from tractor_path_planner.plan_files import scenario_document, summary
from tractor_path_planner.segments import chain, driven_backwards
from tractor_path_planner.turns import TurnLimits, lane_change_pieces
from tractor_sil.analyse.field_metrics import planned_coverage, workable_of
from tractor_sil.cli.main import main

FIELDS = Path(__file__).resolve().parents[1] / "config" / "fields"
LIMITS = TurnLimits.for_tractor(2.0, math.radians(35.0), 1.0, 1.0)
OPTIONS = PlanOptions()


def _plan(name, passes, first):
    return plan_with_passes(load_field(FIELDS / name), OPTIONS, LIMITS, passes, first)


def _before_swaths(plan):
    k = next(i for i, s in enumerate(plan.segments) if s.kind == "swath")
    return plan.segments[:k], plan.segments[k:]


def _worked(plan):
    block = {"workable_wkt": shapely.to_wkt(plan.workable), **scenario_document(plan)["field"]}
    return workable_of(block)


CASES = [("rectangle.yaml", 1), ("rectangle.yaml", 2), ("l_shape.yaml", 2), ("obstacle.yaml", 2),
         ("irregular.geojson", 2)]


@pytest.mark.parametrize("name, passes", CASES)
def test_the_outermost_pass_comes_first_and_every_pass_before_the_swaths(name, passes):
    plan = _plan(name, passes, True)
    before, after = _before_swaths(plan)
    assert plan.segments[0].kind == "headland" and plan.segments[0].index == 0
    # the first working segment lies on the boundary offset by width / 2 (every point of it)
    boundary = plan.field.boundary.exterior
    first = plan.segments[0]
    assert first.length > 1.0
    distances = shapely.distance(shapely.points(first.sample(0.5)[:, :2]), boundary)
    assert distances == pytest.approx(0.5 * OPTIONS.width, abs=1e-6)
    # the passes in the order driven: outermost first, each pass in one piece, all before the first swath
    order = [s.index for s in before if s.kind == "headland"]
    assert list(dict.fromkeys(order)) == list(range(passes))
    assert order == sorted(order)
    assert not any(s.kind == "headland" for s in after)
    # after the passes: the swaths and turns of the plan with the passes after them, untouched
    last = _plan(name, passes, False)
    assert after == last.segments[:len(after)] and last.segments[len(after)].kind == "transition"
    # the last piece before the swaths is the connection, and it ends on the first swath's start
    assert before[-1].kind == "transition"
    onto = [m for m in plan.manoeuvres if m.kind == "onto the swaths"]
    assert len(onto) == 1 and onto[0].segments[-1] == before[-1] and onto[0].after_swath == -1
    end, start = before[-1].end(), after[0]
    assert math.dist(end[:2], (start.x, start.y)) < 1e-9
    assert math.remainder(end[2] - start.yaw, math.tau) == pytest.approx(0.0, abs=1e-9)
    assert "before the swaths, the outermost first" in summary(plan)


@pytest.mark.parametrize("name, passes", CASES)
def test_either_order_works_the_same_area_with_the_same_planned_coverage(name, passes):
    last, first = _plan(name, passes, False), _plan(name, passes, True)
    assert first.headland_width == last.headland_width
    worked_last, worked_first = _worked(last), _worked(first)
    assert worked_first.symmetric_difference(worked_last).area < 1e-6
    a = planned_coverage(last.segments, OPTIONS.width, worked_last)
    b = planned_coverage(first.segments, OPTIONS.width, worked_first)
    assert b["covered_pct"] == pytest.approx(a["covered_pct"], abs=1e-4)
    assert b["skipped_m2"] == pytest.approx(a["skipped_m2"], rel=1e-3, abs=1e-3)
    assert first.pass_gaps.area == pytest.approx(last.pass_gaps.area, rel=1e-3)
    assert first.length_of("headland") == pytest.approx(last.length_of("headland"), rel=1e-9)
    assert first.swaths == last.swaths


@pytest.mark.parametrize("name, passes", CASES)
def test_the_connections_keep_the_turn_limits_and_stay_inside_the_field(name, passes):
    plan = _plan(name, passes, True)
    before, _ = _before_swaths(plan)
    connections = [s for s in before if s.kind != "headland"]
    assert connections
    for before_, after_ in zip(plan.segments, plan.segments[1:]):  # continuous pose and curvature everywhere
        assert after_.k0 == pytest.approx(before_.k1, abs=1e-9)
        assert math.dist(before_.end()[:2], (after_.x, after_.y)) < 1e-9
    for segment in connections:
        assert max(abs(segment.k0), abs(segment.k1)) <= LIMITS.kappa_max + 1e-12
        assert abs(segment.sharpness) <= LIMITS.sharpness + 1e-9
        assert segment.direction == 1
    room = plan.field.area.buffer(-(min(OPTIONS.clearance_m, 0.5 * OPTIONS.width) - EDGE_TOLERANCE) + 1e-6)
    for segment in connections:
        assert room.covers(LineString(segment.sample(0.1)[:, :2]))


def test_the_passes_check_covers_the_connections(monkeypatch):
    checked = []
    real = headland_passes.check_passes

    def spy(field_, segments, width, clearance):
        checked.extend(segments)
        return real(field_, segments, width, clearance)

    monkeypatch.setattr(headland_passes, "check_passes", spy)
    plan = _plan("rectangle.yaml", 2, True)
    before, _ = _before_swaths(plan)
    assert {id(s) for s in before} <= {id(s) for s in checked}
    # and it refuses a connection that leaves the field, naming it
    onto = next(m for m in plan.manoeuvres if m.kind == "onto the swaths")
    outside = [replace(s, x=s.x - 40.0) for s in onto.segments]
    with pytest.raises(headland_passes.HeadlandPassError, match=rf"transition {onto.index} .* leaves the field"):
        real(plan.field, outside, OPTIONS.width, OPTIONS.clearance_m)


# sha256 of every segment and the timed path's arc lengths (12 significant digits), of the plans
# the default order gave before --headland-first existed
BEFORE = {
    ("rectangle.yaml", 1): "9d10c2992df18194e66a294185f83875e8afed8b168775c4c9aa3bcf0cb14ed1",
    ("rectangle.yaml", 2): "7cc0c418ad918ac71fb90cebfcd0991e39c6b8d92bc840f41d8236ff1d155654",
    ("l_shape.yaml", 1): "148adb98a77809509ff1084fe17585c4707667992f03b716af27e33d39d22d7f",
    ("l_shape.yaml", 2): "72a87851b36905837d03b4f8896bf823fb17f12ff5600dd825ad380a9d69f243",
}


def _digest(plan):
    rows = [f"{s.kind} {s.index} " + " ".join(f"{v:.12g}" for v in (s.x, s.y, s.yaw, s.length, s.k0, s.k1, s.speed))
            for s in plan.segments]
    rows.append(" ".join(f"{t:.12g}" for t in plan.path.starts) + f" {plan.path.duration:.12g}")
    return hashlib.sha256("\n".join(rows).encode()).hexdigest()


@pytest.mark.parametrize("key", sorted(BEFORE))
def test_the_default_order_plans_as_before(key):
    name, passes = key
    plan = plan_with_passes(load_field(FIELDS / name), OPTIONS, LIMITS, passes)
    assert _digest(plan) == BEFORE[key]
    assert "headland_first" not in scenario_document(plan)["field"]
    assert _digest(_plan(name, passes, False)) == BEFORE[key]


def test_an_auto_headland_widens_until_the_innermost_pass_reaches_the_first_swath():
    # three passes (8.85 m) in the 11.50 m the turns need: the first swath starts 4.10 m inside
    # the innermost pass, its corner needs 4.31 m; auto widens to 11.75 m
    last, first = _plan("rectangle.yaml", 3, False), _plan("rectangle.yaml", 3, True)
    assert last.headland_width == pytest.approx(11.5)
    assert first.headland_width == pytest.approx(11.75)
    assert first.headland_width <= pass_ring_width(3, OPTIONS.width, OPTIONS.overlap) + OPTIONS.spacing
    with pytest.raises(NoWayOff, match=r"the swath starts 4\.10 m from the pass, the corner needs 4\.31 m"):
        plan_with_passes(load_field(FIELDS / "rectangle.yaml"), PlanOptions(headland_width=11.5), LIMITS, 3, True)


def test_a_connection_that_cannot_fit_is_refused_in_one_line(tmp_path, capsys):
    # four passes fill the headland: the swaths start right at the innermost pass, and widening
    # the headland by less than a pass's spacing does not leave room for the corner
    # (auto widened to 14.55 m: the corner still misses 0.11 m, and the lane changes 2.78 m of the
    # straight; of the two senses round the field the counter-clockwise one comes nearer)
    with pytest.raises(NoWayOff, match=r"rectangle.yaml: headland passes before the swaths: no corner fits from the "
                                       r"innermost pass \(pass 3, counter-clockwise\) onto the first swath "
                                       r"\(swath 0\): the swath starts 4\.20 m from the pass, the corner needs "
                                       r"4\.31 m; the pass's straight up to the swath's line is 30\.09 m, the corner "
                                       r"and the lane changes need 32\.87 m; use fewer --headland-passes") as refused:
        _plan("rectangle.yaml", 4, True)
    assert refused.value.short == pytest.approx((4.31 - 4.20) + (32.87 - 30.09), abs=0.01)
    args = ["plan", str(FIELDS / "rectangle.yaml"), "--out", str(tmp_path / "out"), "--no-plot"]
    assert main([*args, "--headland-passes", "4", "--headland-first"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no corner fits from the innermost pass (pass 3" in err
    assert main([*args, "--headland-first"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--headland-first: there are no headland passes to drive first" in err
    with pytest.raises(FieldError, match="--headland-first"):
        _plan("rectangle.yaml", 0, True)


def test_the_option_is_in_the_help(capsys):
    with pytest.raises(SystemExit):
        main(["plan", "--help"])
    assert "--headland-first" in capsys.readouterr().out


def test_driven_backwards_traces_the_same_curve_within_the_same_limits():
    pieces = [(2.0, 0.0, 0.0), (1.5, 0.0, 0.2), (3.0, 0.2, 0.2), (1.5, 0.2, 0.0)] + lane_change_pieces(-4.0, LIMITS)
    forward = chain("transition", 0, (1.0, 2.0, 0.3), pieces, 1.0)
    backwards = driven_backwards(forward)
    assert (backwards[0].x, backwards[0].y) == forward[-1].end()[:2]
    assert math.dist(backwards[-1].end()[:2], (1.0, 2.0)) < 1e-9
    assert math.remainder(backwards[-1].end()[2] - (0.3 + math.pi), math.tau) == pytest.approx(0.0, abs=1e-9)
    for a, b in zip(forward, reversed(backwards)):
        assert (b.length, b.k0, b.k1) == (a.length, -a.k1, -a.k0)
        assert np.allclose(b.sample(0.1)[::-1, :2], a.sample(0.1)[:, :2], atol=1e-9)
    assert driven_backwards(backwards)[0].end() == pytest.approx(forward[0].end(), abs=1e-9)
    with pytest.raises(ValueError, match="forward segments only"):
        driven_backwards(chain("turn", 0, (0.0, 0.0, 0.0), [(1.0, 0.0, 0.0, -1)], 1.0))


def test_a_run_with_the_passes_first_says_so_and_counts_their_area(tmp_path, capsys):
    field = tmp_path / "small.yaml"
    field.write_text("boundary: [[0, 0], [45, 0], [45, 36], [0, 36]]\n", encoding="utf-8")
    plans = {}
    for order, extra in (("last", []), ("first", ["--headland-first"])):
        out = tmp_path / f"plan-{order}"
        assert main(["plan", str(field), "--out", str(out), "--angle", "0", "--headland-passes", "1", "--no-plot",
                     *extra]) == 0
        plans[order] = out / "scenario.yaml"
    assert "headland passes 1 before the swaths, the outermost first" in capsys.readouterr().out
    assert main(["run", "--scenario", str(plans["first"]), "--controller", "improved", "--realism", "rtk",
                 "--no-bag", "--quiet", "--out", str(tmp_path / "run")]) == 0
    figures = json.loads((tmp_path / "run" / "metrics.json").read_text())["field"]
    assert figures["headland_first"] is True
    assert [p["index"] for p in figures["headland_passes"]] == [0]
    assert figures["headland_passes"][0]["max"] < 0.1
    assert figures["coverage"]["covered_pct"] > figures["planned_coverage"]["covered_pct"] - 1.0
    import yaml

    last = yaml.safe_load(plans["last"].read_text())["field"]
    first = yaml.safe_load(plans["first"].read_text())["field"]
    assert first.pop("headland_first") is True and first == last
