"""Curved swaths through the command and the closed loop: ``plan --swaths curved`` on a small
field with an arc for an edge, its scenario driven, and the field metrics of curved swaths
(cross-track against the curve, the swept band, pass to pass in the reference's frame)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml

from tractor_sil.cli.main import main

ROOT = Path(__file__).resolve().parents[1]


def arc_field(tmp_path: Path) -> Path:
    """70 m x 45 m with its north edge an arc of radius 90 m (9 vertices)."""
    radius, half = 90.0, 35.0
    cy = -math.sqrt(radius * radius - half * half)
    a0 = math.atan2(-cy, half)
    arc = [[round(half + radius * math.cos(a0 + (math.pi - 2 * a0) * k / 8), 4),
            round(cy + radius * math.sin(a0 + (math.pi - 2 * a0) * k / 8), 4)] for k in range(1, 8)]
    boundary = [[0.0, -40.0], [70.0, -40.0], [70.0, 0.0], *arc, [0.0, 0.0]]
    path = tmp_path / "arc.yaml"
    path.write_text(yaml.safe_dump({"name": "arc", "boundary": boundary}))
    return path


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    folder = tmp_path_factory.mktemp("curved")
    out = folder / "plan"
    assert main(["plan", str(arc_field(folder)), "--out", str(out), "--no-plot", "--swaths", "curved"]) == 0
    return out


def test_plan_writes_curved_swaths_and_their_reference(planned, capsys):
    document = yaml.safe_load((planned / "scenario.yaml").read_text())
    field = document["field"]
    assert field["swath_pattern"] == "curved" and len(field["reference"]) > 100
    swaths = [row for row in document["segments"] if row[0] == "swath"]
    assert any(row[6] != 0.0 for row in swaths)  # curved: clothoids, not lines
    assert len({row[1] for row in swaths}) < len(swaths)  # many segments per swath


def test_a_curved_plan_is_driven_within_centimetres_and_covered(planned):
    from tractor_sil.run.session import run_scenario

    metrics = run_scenario(str(planned / "scenario.yaml"), controller="improved", seed=1, record=False,
                           plots=False).metrics
    field = metrics["field"]
    assert metrics["reached_goal"]
    assert field["swath_cross_track_max"] < 0.01  # the ideal world: the curve is the reference
    assert field["coverage"]["covered_pct"] >= 99.9
    assert field["planned_coverage"]["covered_pct"] >= 99.9
    # pass to pass in the reference's frame: neighbouring curved tracks one spacing apart
    assert field["pass_to_pass"]["max"] is not None and field["pass_to_pass"]["max"] < 0.02
    assert len(field["swaths"]) == field["driven"]["swaths_planned"]


def test_bad_reference_and_curved_refusals_are_one_line(tmp_path, capsys):
    field = arc_field(tmp_path)
    code = main(["plan", str(field), "--out", str(tmp_path / "a"), "--no-plot", "--swaths", "curved", "--reference", "edge:9"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "--reference edge:9: expected edge:N with N in 0.." in err and len(err.splitlines()) == 1
    code = main(["plan", str(field), "--out", str(tmp_path / "b"), "--no-plot", "--swaths", "curved",
                 "--headland-passes", "1"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "headland passes are not planned with curved swaths" in err
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_a_curved_plan_failing_along_an_edge_names_the_other_edges(tmp_path, capsys, monkeypatch):
    from tractor_path_planner import field_planner
    from tractor_path_planner.field_file import FieldError

    def fails(field_, *_args):
        raise FieldError(f"{field_.source}: turn 2 after curved swath 2: no forward turn reaches the next swath")

    monkeypatch.setattr(field_planner, "plan_curved", fails)  # as a turn between curves may fail
    field = arc_field(tmp_path)
    code = main(["plan", str(field), "--out", str(tmp_path / "a"), "--no-plot", "--swaths", "curved",
                 "--reference", "edge:1"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1, err
    assert "no forward turn reaches the next swath (along edge 1 (" in err, err
    assert "try another --reference: edge:" in err and "edge:1 " not in err and "edge:0 (" in err, err
