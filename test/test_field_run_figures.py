"""A planned field's run as a farmer reads it: a partial run speaks of what was driven, and the
coverage says of what (the workable area, the headland left unworked, the whole field)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tractor_sil.cli.main import main

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def rectangle_plan(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("plan") / "rect"
    assert main(["plan", str(ROOT / "config/fields/rectangle.yaml"), "--out", str(out), "--no-plot"]) == 0
    return out / "scenario.yaml"


def run(plan: Path, out: Path, *options: str) -> dict:
    assert main(["run", "--scenario", str(plan), "--controller", "improved", "--no-bag", "--no-plots",
                 "--out", str(out), *options]) in (0, 1)
    return json.loads((out / "metrics.json").read_text())["field"]


def test_a_partial_run_counts_what_was_driven_and_covers_the_driven_part(rectangle_plan, tmp_path, capsys):
    whole = run(rectangle_plan, tmp_path / "whole")
    capsys.readouterr()
    part = run(rectangle_plan, tmp_path / "part", "--duration", "200")
    out = capsys.readouterr().out
    assert whole["driven"]["whole_plan"] and whole["driven"]["swaths"] == whole["driven"]["swaths_planned"]
    driven = part["driven"]
    assert not driven["whole_plan"] and 0.0 < driven["plan_fraction"] < 0.6
    assert 0 < driven["swaths"] < driven["swaths_planned"] and driven["turns"] < driven["turns_planned"]
    assert len(part["swaths"]) == driven["swaths"] and len(part["turns"]) == driven["turns"]
    # the driven part is covered as well as the whole run covers the whole plan: no undriven "skip"
    assert part["coverage"]["covered_pct"] > 99.0
    assert part["coverage"]["largest_skip_m2"] < 1.0
    assert "a partial run:" in out and f"{driven['swaths']} of {driven['swaths_planned']} swaths" in out


def test_the_areas_say_what_the_coverage_is_of(rectangle_plan, tmp_path, capsys):
    figures = run(rectangle_plan, tmp_path / "whole")
    out = capsys.readouterr().out
    areas = figures["areas"]
    assert areas["workable_m2"] + areas["headland_passes_m2"] + areas["headland_unworked_m2"] == pytest.approx(
        areas["field_m2"], rel=1e-9)
    assert areas["headland_unworked_m2"] > 0.0
    # the run works the workable area, so of the whole field it works about that share
    assert areas["worked_of_field_pct"] < 100.0 * (areas["workable_m2"] + 0.5 * areas["headland_unworked_m2"]) / areas["field_m2"]
    assert "% of the workable area" in out and "headland left unworked by the plan" in out
