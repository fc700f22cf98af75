"""K-turns (reverse) in field plans: the narrow headland of the example rectangle, its cusps,
continuity and limits, the refusals, and forward plans left as they were."""

import json
import math
from pathlib import Path

import numpy as np
import pytest
import shapely
import yaml

from tractor_common.scenario import load_scenario
from tractor_path_planner.field_file import load_field
from tractor_path_planner.field_plan import PlanOptions, PlanRefused, outside, plan_field
from tractor_path_planner.plan_files import scenario_document
from tractor_path_planner.segments import chain
from tractor_path_planner.timed_path import timed_path
from tractor_path_planner.turns import TurnLimits, end_pose, k_turn_pieces, reeds_shepp_word
from tractor_sil.cli.main import main

FIELDS = Path(__file__).resolve().parents[1] / "config" / "fields"
MAX_STEER, MAX_RATE, WHEELBASE = math.radians(35.0), 1.0, 2.0  # config/tractor.yaml
LIMITS = TurnLimits.for_tractor(WHEELBASE, MAX_STEER, MAX_RATE, 1.0)
SPACING = 2.95  # 3 m implement, 0.05 m overlap


def _one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0, err
    return err


@pytest.mark.parametrize("d", [SPACING, 1.0, 5.0, 2.0 * SPACING])
def test_k_turn_reaches_the_next_line_with_continuous_curvature_between_cusps(d):
    pieces, kind = k_turn_pieces(d, LIMITS)
    assert kind == "k_turn"
    x, y, yaw = end_pose(pieces)
    assert (x, y, abs(math.remainder(yaw - math.pi, math.tau))) == pytest.approx((0.0, d, 0.0), abs=1e-9)
    segments = chain("turn", 0, (0.0, 0.0, 0.0), pieces, 1.0)
    assert {s.direction for s in segments} == {1, -1}
    assert segments[0].direction == 1 and segments[0].k0 == 0.0  # off the swath forward, steering straight
    assert segments[-1].direction == 1 and segments[-1].k1 == 0.0  # onto the next swath likewise
    for before, after in zip(segments, segments[1:]):
        if before.direction == after.direction:  # a curvature jump only at a cusp
            assert after.k0 == pytest.approx(before.k1, abs=1e-12)
    for s in segments:
        assert max(abs(s.k0), abs(s.k1)) <= LIMITS.kappa_max + 1e-12
        assert abs(s.sharpness) <= LIMITS.sharpness + 1e-12  # dkappa/ds: the steering rate at turn speed


def test_neighbouring_lines_turn_with_the_three_point_pattern_of_reeds_shepp():
    word = reeds_shepp_word(SPACING, LIMITS)
    assert [(steer, direction) for steer, direction, _ in word] == [(1, 1), (-1, -1), (1, 1)]  # L+ R- L+


def test_rectangle_with_a_6_m_headland_is_refused_forward(tmp_path, capsys):
    """The forward turn of this tractor does not fit a 6 m headland (the point of K-turns)."""
    assert main(["plan", str(FIELDS / "rectangle.yaml"), "--headland", "6", "--out", str(tmp_path), "--no-plot"]) == 2
    err = _one_line_error(capsys)
    assert "turn 0 (omega) after swath 0" in err and "needs a headland of at least" in err and "have 6.00 m" in err


@pytest.mark.parametrize("turn", ["k_turn", "auto"])
def test_rectangle_with_a_6_m_headland_plans_k_turns_inside_the_field(tmp_path, capsys, turn):
    out = tmp_path / "plan"
    assert main(["plan", str(FIELDS / "rectangle.yaml"), "--headland", "6", "--turn", turn, "--allow-reverse",
                 "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "(16 k_turn)" in printed and "32 cusps" in printed
    assert (out / "plan.png").stat().st_size > 0
    document = yaml.safe_load((out / "scenario.yaml").read_text())
    assert {len(row) for row in document["segments"]} == {10}
    assert document["cusp_steering"] == {"wheelbase": WHEELBASE, "steer_rate": 0.5 * MAX_RATE}
    scenario = load_scenario(out / "scenario.yaml")
    path = timed_path(scenario)  # joins checked: position and heading continuous everywhere
    assert len(path.cusps) == 32
    for cusp in path.cusps:
        assert path.reference_at(cusp.t_arrive).speed == 0.0
        steer = abs(math.atan(WHEELBASE * cusp.kappa_after) - math.atan(WHEELBASE * cusp.kappa_before))
        assert steer <= MAX_RATE * (cusp.t_leave - cusp.t_arrive) + 1e-12  # the steering's stop is long enough
    for before, after in zip(path.segments, path.segments[1:]):
        if before.direction == after.direction:
            assert after.k0 == pytest.approx(before.k1, abs=1e-12)
    kappa_max = math.tan(MAX_STEER) / WHEELBASE
    for s in path.segments:
        assert max(abs(s.k0), abs(s.k1)) < kappa_max
        # dkappa/ds at the segment's speed within max_steer_rate / (L v cos^2 delta) at its least
        assert abs(s.sharpness) * WHEELBASE * s.speed <= MAX_RATE + 1e-12
    # every turn, widened by the clearance (half the implement), inside the boundary
    room = shapely.box(0.0, 0.0, 100.0, 60.0).buffer(-1.5 + 1e-9)
    for s in path.segments:
        if s.kind == "turn":
            assert room.covers(shapely.LineString(s.sample(0.05)[:, :2]))
    assert min(s.sample(0.05)[:, 0].min() for s in path.segments) < 6.0 - 1.5  # the turns do use the headland
    reverse = [f for f in json.loads((out / "plan.geojson").read_text())["features"]
               if f["properties"].get("direction") == -1]
    assert len(reverse) == 16 and all(f["properties"]["kind"] == "turn" for f in reverse)


def test_too_narrow_a_headland_even_for_a_k_turn_is_refused_in_one_line(tmp_path, capsys):
    assert main(["plan", str(FIELDS / "rectangle.yaml"), "--headland", "4", "--allow-reverse", "--turn", "k_turn",
                 "--angle", "0", "--out", str(tmp_path), "--no-plot"]) == 2
    err = _one_line_error(capsys)
    assert "turn 0 (k_turn) after swath 0 leaves the field" in err and "needs a headland of at least 5.6" in err


def test_auto_headland_with_reverse_is_the_narrowest_the_k_turn_fits():
    field = load_field(FIELDS / "rectangle.yaml")
    plan = plan_field(field, PlanOptions(allow_reverse=True), LIMITS)
    assert {m.kind for m in plan.manoeuvres} == {"k_turn"}
    assert not outside(field, plan.manoeuvres, 1.5)
    with pytest.raises(PlanRefused, match="k_turn"):
        plan_field(field, PlanOptions(allow_reverse=True, headland_width=plan.headland_width - 0.25,
                                      angle=plan.lines.angle), LIMITS)
    forward = plan_field(field, PlanOptions(), LIMITS)
    assert plan.headland_width < forward.headland_width - 5.0  # 5.75 m against 11.50 m


@pytest.mark.parametrize("args, message", [
    (["--turn", "zig"], "--turn: expected one of auto, u, omega, k_turn, got 'zig'"),
    (["--turn", "k_turn"], "--turn k_turn: a K-turn reverses; add --allow-reverse"),
    (["--turn", "u", "--headland", "12"], "turn 0 after swath 0: a u turn cannot reach the next line 2.95 m away"),
])
def test_bad_turn_options_exit_2_in_one_line(tmp_path, capsys, args, message):
    assert main(["plan", str(FIELDS / "rectangle.yaml"), *args, "--angle", "0", "--out", str(tmp_path), "--no-plot"]) == 2
    assert message in _one_line_error(capsys)


def test_forward_plans_are_unchanged_by_allowing_reverse_where_forward_turns_fit():
    field = load_field(FIELDS / "rectangle.yaml")
    forward = plan_field(field, PlanOptions(headland_width=12.0), LIMITS)
    allowed = plan_field(field, PlanOptions(headland_width=12.0, allow_reverse=True), LIMITS)
    omega = plan_field(field, PlanOptions(headland_width=12.0, turn="omega"), LIMITS)
    document = scenario_document(forward)
    assert scenario_document(allowed) == document == scenario_document(omega)
    assert "cusp_steering" not in document and {len(row) for row in document["segments"]} == {9}
    assert forward.path.cusps == () and not forward.reverses
    assert np.all([forward.path.reference_at(t).speed >= 0.0 for t in np.linspace(0.0, forward.path.duration, 200)])


def test_bench_turn_times_k_turn_against_the_omega_of_a_wide_headland():
    from tractor_sil.study.bench.field_report import field_targets, markdown_lines
    from tractor_sil.study.bench.fields import k_turns

    figures = k_turns(lambda line: None)
    k, w = figures["k_turn"], figures["forward"]
    assert k["outside"] == 0 and k["kinds"] == ["k_turn"] and "needs a headland of at least" in k["forward_refused"]
    assert k["cusps_per_turn"] == 2.0 and k["reverse_m"] > 0.0 and w["reverse_m"] == 0.0
    assert w["turn_time_s"] == pytest.approx(w["turn_length_m"] / 1.0, rel=1e-9)  # omega: all at the 1 m/s turn speed
    # a K-turn stops twice from rest to rest: its time is more than its length at turn speed plus the dwells
    assert k["turn_time_s"] > k["turn_length_m"] / 1.0 + k["cusp_stop_s"]
    assert k["turn_length_m"] < w["turn_length_m"] and k["headland_m"] < w["headland_m"]
    slower = k["turn_time_s_by_reverse_speed"]  # slower reverse legs: longer K-turns
    assert list(slower) == ["0.5", "0.25"] and k["turn_time_s"] < slower["0.5"] < slower["0.25"]
    plan_row = {"field": "rectangle.yaml", "swaths": 13, "turns": 12, "outside": 0, "headland_m": 11.5, "angle_deg": 0.0,
                "planned_covered_pct": 100.0, "planned_time_s": 818.0}
    section = {"k_turns": figures, "plans": [plan_row], "tracking": [],
               "planning": {"wall_s": 1.0, "area_ha": 60.0, "swaths": 1}}
    targets = [t for t in field_targets(section, lambda *a: a) if "K-turns" in t[0]]
    assert len(targets) == 1 and targets[0][3] is True
    assert any("K-turns of" in line and "reverse leg at 0.5 m/s" in line for line in markdown_lines(section))
