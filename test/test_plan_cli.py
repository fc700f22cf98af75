"""``tractor-sil plan`` as a user meets it: where the field is, what the plan leaves unworked, a
headland it advises that plans, an --out it will not overwrite, a summary whose counts add up."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from tractor_sil.cli.main import main

ROOT = Path(__file__).resolve().parents[1]
FIELDS = ROOT / "config" / "fields"


def plan(capsys, field: Path, out: Path, *options: str) -> tuple[int, str, str]:
    code = main(["plan", str(field), "--out", str(out), "--no-plot", *options])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def swapped_copy(tmp_path: Path, name: str | None = "Big field") -> Path:
    document = json.loads((FIELDS / "irregular.geojson").read_text())
    document["geometry"]["coordinates"] = [[[lat, lon] for lon, lat in ring] for ring in document["geometry"]["coordinates"]]
    if name is not None:
        document["properties"]["name"] = name
    path = tmp_path / "swapped.geojson"
    path.write_text(json.dumps(document))
    return path


def test_the_summary_says_where_the_field_is_and_its_area(tmp_path, capsys):
    code, out, err = plan(capsys, FIELDS / "irregular.geojson", tmp_path / "p")
    assert code == 0 and "warning" not in err
    first = out.splitlines()[0]
    assert re.match(r"field irregular at 51\.98\d+ N, 5\.66\d+ E: \d+ m\^2 \(\d+\.\d\d ha\)", first), first


def test_swapped_longitude_and_latitude_in_europe_is_warned_and_the_field_is_named_after_its_properties(tmp_path, capsys):
    code, out, err = plan(capsys, swapped_copy(tmp_path), tmp_path / "p")
    assert code == 0  # a warning, not a refusal: the user may mean it
    assert "lies at sea (5.66" in err and "would lie on land (51.98" in err and "[longitude, latitude]" in err
    assert out.startswith("field Big field at 5.66")


def test_the_summary_accounts_for_every_square_metre_and_the_plans_own_skips(tmp_path, capsys):
    code, out, _ = plan(capsys, FIELDS / "irregular.geojson", tmp_path / "p", "--width", "3", "--headland-passes", "2")
    assert code == 0
    lines = out.splitlines()
    total = float(re.search(r": (\d+) m\^2 \(", lines[0]).group(1))
    workable, ring, unworked = (float(x) for x in re.search(
        r"workable (\d+) m\^2 .*headland passes (\d+) m\^2 .*headland left unworked (\d+) m\^2", lines[1]).groups())
    assert abs(workable + ring + unworked - total) <= 2.0  # each rounded to 1 m^2
    assert unworked > 0.0
    assert any(line.startswith("planned coverage ") and "% of what the plan works" in line for line in lines)


def test_turn_and_transition_counts_add_up_and_the_working_length_counts_the_headland_passes(tmp_path, capsys):
    code, out, _ = plan(capsys, FIELDS / "obstacle.yaml", tmp_path / "p", "--width", "3", "--headland-passes", "1")
    assert code == 0
    turns = re.search(r"^turns (\d+) \(([^)]*)\)", out, re.M)
    assert sum(int(n.split()[0]) for n in turns.group(2).split(", ")) == int(turns.group(1))
    assert "lane change" not in turns.group(2) and "straight" not in turns.group(2)
    transitions = re.search(r"transitions (\d+) \(([^)]*)\)", out)
    assert sum(int(n.split()[0]) for n in transitions.group(2).split(", ")) == int(transitions.group(1))
    working = re.search(r"working length ([\d.]+) m \(swaths ([\d.]+) m at [\d.]+ m/s, headland passes ([\d.]+) m at ([\d.]+) m/s\)", out)
    assert working is not None, out
    assert float(working.group(1)) == pytest.approx(float(working.group(2)) + float(working.group(3)), abs=0.11)
    assert "at the turn speed 1 m/s" in out  # the headland passes run at the turn speed, and say so


def test_a_refused_headland_advises_a_width_that_plans(tmp_path, capsys):
    code, _, err = plan(capsys, FIELDS / "irregular.geojson", tmp_path / "p", "--width", "3", "--allow-reverse", "--headland", "6")
    assert code == 2
    advised = re.search(r"a headland of ([\d.]+) m plans \(--headland ([\d.]+)", err)
    assert advised is not None, err
    code, out, _ = plan(capsys, FIELDS / "irregular.geojson", tmp_path / "q", "--width", "3", "--allow-reverse",
                        "--headland", advised.group(2))
    assert code == 0 and f"headland width {float(advised.group(2)):.2f} m" in out


def test_plan_refuses_to_overwrite_an_earlier_plan(tmp_path, capsys):
    out = tmp_path / "p"
    assert plan(capsys, FIELDS / "rectangle.yaml", out)[0] == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    code, _, err = plan(capsys, FIELDS / "l_shape.yaml", out)
    assert code == 2 and "holds an earlier plan already" in err and "choose another --out" in err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_a_misspelt_option_gets_did_you_mean(tmp_path, capsys):
    with pytest.raises(SystemExit) as stop:
        main(["plan", str(FIELDS / "rectangle.yaml"), "--out", str(tmp_path / "p"), "--widht", "3"])
    assert stop.value.code == 2
    assert "unrecognized arguments: --widht 3 (did you mean --width?)" in capsys.readouterr().err


def test_a_field_file_or_a_plans_geojson_given_as_a_scenario_points_at_what_to_run(tmp_path, capsys):
    assert plan(capsys, FIELDS / "rectangle.yaml", tmp_path / "p")[0] == 0
    assert main(["run", "--scenario", str(tmp_path / "p" / "plan.geojson"), "--no-bag", "--duration", "1"]) == 2
    assert f"run the plan's scenario: --scenario {tmp_path / 'p' / 'scenario.yaml'}" in capsys.readouterr().err
    assert main(["run", "--scenario", str(FIELDS / "irregular.geojson"), "--no-bag", "--duration", "1"]) == 2
    assert "is a field file, not a scenario; plan it first (tractor-sil plan" in capsys.readouterr().err


def test_an_origin_builds_its_transformers_once_and_maps_back_what_it_projects():
    from tractor_path_planner.field_file import Origin

    origin = Origin(5.66, 51.98)
    assert origin.transformer(inverse=True) is Origin(5.66, 51.98).transformer(inverse=True)  # ~50 ms each to build
    assert origin.transformer() is not origin.transformer(inverse=True)
    x, y = origin.transformer().transform(5.661, 51.981)
    assert origin.to_lonlat([(x, y)]) == [[pytest.approx(5.661, abs=1e-9), pytest.approx(51.981, abs=1e-9)]]


def test_the_at_sea_check_reads_the_land_mask_without_importing_its_module(monkeypatch):
    import sys

    import global_land_mask

    from tractor_path_planner.field_file import at_sea_warnings

    # importing global_land_mask.globe inflates its whole 933 MB mask (4 s of CPU): blocked here
    monkeypatch.setitem(sys.modules, "global_land_mask.globe", None)
    monkeypatch.delattr(global_land_mask, "globe", raising=False)
    ring = json.loads((FIELDS / "irregular.geojson").read_text())["geometry"]["coordinates"][0]
    assert at_sea_warnings([tuple(p) for p in ring], "f") == ()
    warning, = at_sea_warnings([(lat, lon) for lon, lat in ring], "f")
    assert "lies at sea (5.66" in warning and "would lie on land (51.98" in warning
    assert at_sea_warnings([(-30.0, 40.0), (-29.99, 40.0), (-29.99, 40.01), (-30.0, 40.0)], "f") == (
        "f: the field lies at sea (40.00333 N, 29.99333 W) by a coarse land mask: check its coordinates "
        "(GeoJSON positions are [longitude, latitude], WGS84 degrees)",)


CONFLICTS = {
    "curved swaths exported": (["--swaths", "curved", "--export", "isoxml"], "rectangle.yaml",
                               r"--export isoxml writes the swaths' AB line; curved swaths are not exported"),
    "curved swaths round obstacles": (["--swaths", "curved"], "obstacle.yaml",
                                      r"--swaths curved: fields with obstacles are not planned"),
    "guidance and an angle": (["--guidance", "first", "--angle", "30"], "irregular.geojson",
                              r"--guidance sets the swaths' direction; leave out --angle"),
    "guidance of a file without": (["--guidance", "first"], "irregular.geojson", r"no straight guidance line"),
    "headland polygon of a file without": (["--headland", "file"], "irregular.geojson",
                                           r"--headland file: the field file has no headland polygon"),
}


@pytest.mark.parametrize("case", sorted(CONFLICTS))
def test_option_conflicts_are_refused_before_any_planning(tmp_path, capsys, monkeypatch, case):
    from tractor_path_planner import field_planner

    def planned(*_args, **_kwargs):
        raise AssertionError("planned before refusing")

    monkeypatch.setattr(field_planner, "plan_with_passes", planned)
    monkeypatch.setattr(field_planner, "plan_curved", planned)
    options, field, expected = CONFLICTS[case]
    code, _, err = plan(capsys, FIELDS / field, tmp_path / "p", *options)
    assert code == 2 and len(err.strip().splitlines()) == 1 and re.search(expected, err), err
    assert not (tmp_path / "p").exists()
