"""The reverse speed of field plans (``--reverse-speed``) and ``--objective time``'s cost of the
turn the plan really drives (a K-turn where it will be one), timed by the timed path's own code."""

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from tractor_path_planner.field_file import load_field
from tractor_path_planner.field_plan import PlanOptions, estimated_turn_pieces, estimated_turn_time, plan_field
from tractor_path_planner.plan_files import scenario_document, summary
from tractor_path_planner.segments import Segment
from tractor_path_planner.timed_path import TimedPath, drive_time
from tractor_path_planner.turns import TurnLimits, k_turn_pieces, turn_pieces
from tractor_sil.cli.main import main

FIELDS = Path(__file__).resolve().parents[1] / "config" / "fields"
LIMITS = TurnLimits.for_tractor(2.0, math.radians(35.0), 1.0, 1.0)  # config/tractor.yaml, 1 m/s turn speed
K_TURNS = PlanOptions(headland_width=6.0, allow_reverse=True)  # the rectangle: no forward turn fits


def _plan(name: str = "rectangle.yaml", **options) -> object:
    return plan_field(load_field(FIELDS / name), replace(K_TURNS, **options), LIMITS)


def _turn_times(plan) -> list[float]:
    """Each headland turn's time in the plan's timed path [s], entry to exit."""
    path = plan.path
    return [path.time_at(s1) - path.time_at(s0) for kind, _, s0, s1 in path.spans() if kind == "turn"]


def _reverse_speeds(path: TimedPath, step: float = 0.01) -> np.ndarray:
    """|v| of the timed reference every ``step`` s while it is on a reverse segment."""
    speeds = []
    for t in np.arange(0.0, path.duration, step):
        if path.direction_at(float(t)) < 0:
            speeds.append(abs(path.reference_at(float(t)).speed))
    return np.array(speeds)


@pytest.mark.parametrize("reverse_speed", [0.5, 0.25])
def test_the_reverse_legs_of_a_k_turn_plan_run_at_the_reverse_speed(reverse_speed):
    plan = _plan(reverse_speed=reverse_speed)
    reverse = [s for s in plan.segments if s.direction < 0]
    assert len(reverse) == 16 and {s.speed for s in reverse} == {reverse_speed}
    assert {s.speed for s in plan.segments if s.direction > 0 and s.kind == "turn"} == {1.0}  # forward legs: turn speed
    speeds = _reverse_speeds(plan.path)
    assert speeds.max() <= reverse_speed + 1e-12
    # each 2.3 m leg is long enough to reach it (0.5 m/s^2: 0.25 m to get to 0.5 m/s and back)
    assert speeds.max() == pytest.approx(reverse_speed, abs=1e-9)
    cruising = [p for p in plan.path.phases if p.a == 0.0 and p.v0 == reverse_speed]
    assert len(cruising) == 16  # one cruise at the reverse speed per K-turn
    assert all(c.t_leave > c.t_arrive for c in plan.path.cusps)  # still at rest for the steering at every cusp
    for cusp in plan.path.cusps:
        assert plan.path.reference_at(cusp.t_arrive).speed == 0.0


def test_the_reverse_speed_changes_only_the_reverse_segments_speed():
    default, slow = _plan(), _plan(reverse_speed=0.5)
    assert len(default.segments) == len(slow.segments)
    for a, b in zip(default.segments, slow.segments):
        assert replace(a, speed=0.0) == replace(b, speed=0.0)  # the same geometry
        assert b.speed == (0.5 if a.direction < 0 else a.speed)
    # braking to each cusp and starting from it at a_max: the slower legs only add time
    assert slow.path.duration > default.path.duration
    assert max(_turn_times(slow)) > max(_turn_times(default))


def test_the_default_reverse_speed_is_the_turn_speed():
    default, explicit = _plan(), _plan(reverse_speed=1.0)
    assert default.segments == explicit.segments and default.path.phases == explicit.path.phases
    slower = _plan(turn_speed=0.8)  # the default follows the turn speed
    assert {s.speed for s in slower.segments if s.direction < 0} == {0.8}


@pytest.mark.parametrize("name", ["rectangle.yaml", "irregular.geojson"])
def test_a_plan_that_never_reverses_does_not_depend_on_the_reverse_speed(name):
    field = load_field(FIELDS / name)
    forward = plan_field(field, PlanOptions(), LIMITS)
    assert not forward.reverses
    for options in (PlanOptions(reverse_speed=0.3), PlanOptions(reverse_speed=0.3, objective="time")):
        other = plan_field(field, options, LIMITS)
        assert other.segments == forward.segments and other.path.phases == forward.path.phases
    # and it writes the same scenario.yaml (no reverse speed in a forward plan's field block)
    document = scenario_document(plan_field(field, PlanOptions(reverse_speed=0.3), LIMITS))
    assert document == scenario_document(forward) and "reverse_speed" not in document["field"]


def test_the_timed_path_is_unchanged_for_forward_segments():
    """speed_phases from rest to rest (v_start = v_end = 0) is the profile it always was: a
    swath and a turn, checked against the trapezoid worked out by hand."""
    swath = Segment("swath", 0, 0.0, 0.0, 0.0, 20.0, 0.0, 0.0, 2.0)
    turn = Segment("turn", 0, 20.0, 0.0, 0.0, 10.0, 0.0, 0.0, 1.0)
    path = TimedPath([swath, turn], 0.5)
    # 0 -> 2 m/s over 4 m (4 s), 2 -> 1 over 3 m (2 s), cruise 13 m (6.5 s); 1 m/s for 9 m, 1 -> 0 over 1 m (2 s)
    assert path.duration == pytest.approx(4.0 + 6.5 + 2.0 + 9.0 + 2.0, abs=1e-12)
    assert drive_time([swath, turn], 0.5, None, 0.0, 0.0) == path.duration


def test_drive_time_of_a_piece_entered_at_speed():
    line = [Segment("turn", 0, 0.0, 0.0, 0.0, 10.0, 0.0, 0.0, 1.0)]
    assert drive_time(line, 0.5, None, 1.0, 1.0) == pytest.approx(10.0, abs=1e-12)  # cruise only
    assert drive_time(line, 0.5, None, 0.5, 1.0) == pytest.approx(1.0 + 9.25, abs=1e-12)  # 0.5 -> 1: 1 s, 0.75 m
    with pytest.raises(ValueError, match="cusp steering"):
        drive_time(k_turn_segments(), 0.5, None, 1.0, 1.0)


def k_turn_segments() -> list[Segment]:
    from tractor_path_planner.segments import chain

    return chain("turn", 0, (0.0, 0.0, 0.0), k_turn_pieces(2.95, LIMITS)[0], 1.0, 0.5)


@pytest.mark.parametrize("value, expected", [
    ("0", "--reverse-speed: expected a number > 0 m/s, got 0.0"),
    ("-0.5", "--reverse-speed: expected a number > 0 m/s, got -0.5"),
    ("nan", "--reverse-speed: expected a finite number, got 'nan'"),
    ("inf", "--reverse-speed: expected a finite number, got 'inf'"),
    ("fast", "--reverse-speed: expected a number, got 'fast'"),
    ("1.5", "--reverse-speed: expected at most the turn speed 1 m/s (the turns' clothoids are sized for it), got 1.5"),
])
def test_a_bad_reverse_speed_is_refused_in_one_line(tmp_path, capsys, value, expected):
    assert main(["plan", str(FIELDS / "rectangle.yaml"), "--headland", "6", "--allow-reverse", "--reverse-speed", value,
                 "--out", str(tmp_path), "--no-plot"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and expected in err, err
    assert not (tmp_path / "scenario.yaml").exists()


def test_the_cli_takes_the_reverse_speed_and_the_plan_says_it(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["plan", "--help"])
    assert "--reverse-speed M/S" in capsys.readouterr().out
    assert main(["plan", str(FIELDS / "rectangle.yaml"), "--headland", "6", "--allow-reverse", "--reverse-speed", "0.5",
                 "--out", str(tmp_path), "--no-plot"]) == 0
    assert "reversing 37.4 m at 0.5 m/s, 32 cusps" in capsys.readouterr().out
    document = yaml.safe_load((tmp_path / "scenario.yaml").read_text())
    assert document["field"]["reverse_speed"] == 0.5
    assert {row[8] for row in document["segments"] if row[9] < 0} == {0.5}


@pytest.mark.parametrize("reverse_speed", [1.0, 0.5, 0.2])
def test_the_time_objective_costs_a_k_turn_as_the_timed_path_drives_it(reverse_speed):
    """On the rectangle's 6 m headland every turn is a K-turn: the objective's cost per turn is
    each planned K-turn's duration in the timed path (cusps' stops and dwells included)."""
    plan = _plan(reverse_speed=reverse_speed, objective="time")
    assert {m.kind for m in plan.manoeuvres} == {"k_turn"}
    cost = estimated_turn_time(plan.options, LIMITS, plan.headland_width)
    assert _turn_times(plan) == pytest.approx([cost] * 16, rel=1e-12)
    forward = turn_pieces(plan.options.spacing, LIMITS)[0]  # what was charged before: the omega at turn speed
    assert abs(cost - sum(p[0] for p in forward) / plan.options.turn_speed) > 2.0  # 20.8, 22.1, 28.5 s vs 25.1 s


def test_the_time_objective_picks_the_turn_the_plan_will_drive():
    spacing = K_TURNS.spacing
    forward, k_turn = turn_pieces(spacing, LIMITS)[0], k_turn_pieces(spacing, LIMITS)[0]
    assert estimated_turn_pieces(K_TURNS, LIMITS, 6.0) == k_turn  # forward does not fit: K-turn
    assert estimated_turn_pieces(K_TURNS, LIMITS, 12.0) == forward  # room for the omega: forward
    assert estimated_turn_pieces(replace(K_TURNS, turn="k_turn"), LIMITS, 12.0) == k_turn
    assert estimated_turn_pieces(PlanOptions(), LIMITS, 6.0) == forward  # no reverse allowed
    # where the forward turn fits, the plan drives it and the cost is its time
    wide = _plan(headland_width=12.0, objective="time")
    assert not wide.reverses
    assert _turn_times(wide) == pytest.approx([estimated_turn_time(wide.options, LIMITS, 12.0)] * wide.n_turns, rel=1e-12)


def test_a_k_turn_plan_run_closed_loop_reverses_at_the_reverse_speed(tmp_path, capsys):
    field = tmp_path / "small.yaml"
    field.write_text("boundary: [[0, 0], [40, 0], [40, 24], [0, 24]]\n", encoding="utf-8")
    assert main(["plan", str(field), "--out", str(tmp_path / "plan"), "--headland", "6", "--angle", "0",
                 "--allow-reverse", "--turn", "k_turn", "--reverse-speed", "0.4", "--no-plot"]) == 0
    capsys.readouterr()
    assert main(["run", "--scenario", str(tmp_path / "plan" / "scenario.yaml"), "--controller", "improved",
                 "--out", str(tmp_path / "run"), "--no-plots", "--no-bag"]) == 0
    assert "reversing at up to 0.4" in capsys.readouterr().out
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["reached_goal"] and metrics["failed_checks"] == [] and metrics["cusps"]["stuck"] == 0
    for turn in metrics["field"]["turns"]:
        # the true tractor, from its positions: the reverse speed, up to ~5 % more while the along-track
        # loop makes up the lag behind the reference after the cusp (0.420 m/s here); at the turn speed
        # (1 m/s, the plan before --reverse-speed) it would be far above
        assert 0.4 * 0.95 <= turn["reverse_speed_max"] <= 0.4 * 1.1
        assert turn["max_path_error"] < 0.05


def test_a_forward_plan_leaves_the_summary_without_a_reverse_speed():
    plan = plan_field(load_field(FIELDS / "rectangle.yaml"), PlanOptions(reverse_speed=0.5), LIMITS)
    assert "reversing" not in summary(plan)


def test_the_auto_angle_of_the_time_objective_charges_that_turn(monkeypatch):
    """What ``--angle auto --objective time`` hands the objective per turn is that estimate (a
    K-turn at the reverse speed here), not the forward turn's length at the turn speed."""
    from tractor_path_planner import field_plan

    charged = []
    real = field_plan.least_time

    def recording(working_speed, turn_time):  # noqa: ANN001, ANN202
        charged.append(turn_time)
        return real(working_speed, turn_time)

    monkeypatch.setattr(field_plan, "least_time", recording)
    plan = _plan(reverse_speed=0.2, objective="time")
    assert charged == [estimated_turn_time(plan.options, LIMITS, 6.0)]
    assert charged[0] == pytest.approx(max(_turn_times(plan)), rel=1e-12)  # 28.5 s, the omega's 25.1 s before
