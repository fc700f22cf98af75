"""The planning-speed fixes change no plan: the 15 ha irregular field with its pond (the bench's
planning fixture, whose auto headland takes 14 tries and whose lines pass the pond and the bays)
and the obstacle field plan what the planner planned before them (figures recorded from that
code: the counts, the headland, the planned time and sums over every segment)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tractor_path_planner.field_plan import PlanOptions
from tractor_path_planner.field_planner import plan_field_file
from tractor_sil.config.parameters import load_parameters

FIELDS = Path(__file__).resolve().parents[1] / "config" / "fields"

BEFORE = {  # from the planner before the speed fixes (commit 4facbb3)
    "irregular_15ha.yaml": {"swaths": 147, "turns": 119, "headland": 15.0, "duration": 24763.069755827306,
                            "length": 44781.10053467501, "xy": -17005.320844363938,
                            "kinds": {"straight": 140, "omega": 119, "lane change": 6}},
    "obstacle.yaml": {"swaths": 24, "turns": 19, "headland": 11.5, "duration": 1553.7607444596845,
                      "length": 2426.318133904657, "xy": 24049.097189696382, "kinds": {"omega": 19, "lane change": 4}},
}


@pytest.mark.parametrize("name", sorted(BEFORE))
def test_the_faster_planner_plans_what_it_planned_before(name):
    plan = plan_field_file(FIELDS / name, PlanOptions(), load_parameters(None)["planner_node"])
    before = BEFORE[name]
    kinds: dict[str, int] = {}
    for m in plan.manoeuvres:
        kinds[m.kind] = kinds.get(m.kind, 0) + 1
    assert (len(plan.swaths), plan.n_turns, plan.headland_width, kinds) == (
        before["swaths"], before["turns"], before["headland"], before["kinds"])
    assert plan.path.duration == pytest.approx(before["duration"], abs=1e-9)
    assert sum(s.length for s in plan.segments) == pytest.approx(before["length"], abs=1e-8)
    assert sum(s.x + s.y for s in plan.segments) == pytest.approx(before["xy"], abs=1e-8)
