"""Parameter files layered as ROS layers --params-file (on config/tractor.yaml, later wins),
a one-node `ros2 param dump`, the tractor's geometry swept for every node, a resumed sweep that
refuses a changed SPEC or re-evaluates changed thresholds, and the summary grouped by every
grid axis."""

import json
import math
import shutil
from pathlib import Path

import pytest

from tractor_common.errors import ConfigError
from tractor_sil.cli.main import main
from tractor_sil.config.parameters import load_parameters
from tractor_sil.record.bag import read_bag
from tractor_sil.run.session import prepare_simulation
from tractor_sil.study.sweep.results import read_results
from tractor_sil.study.sweep.spec import load_spec, plan

ROOT = Path(__file__).resolve().parents[1]


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def bag_parameters(bag: Path) -> dict:
    return json.loads(read_bag(bag).custom_data["tractor_sil.parameters"])


# --- --config layers (item: --config replaced config/tractor.yaml) ------------------------------


def test_config_files_layer_on_the_defaults_and_later_wins(tmp_path):
    a = write(tmp_path / "a.yaml", "controller_node:\n  ros__parameters:\n    controller: improved\n"
              "    distance_kp0: 0.9\n/**:\n  ros__parameters:\n    max_speed: 2.5\n")
    b = write(tmp_path / "b.yaml", "controller_node:\n  ros__parameters:\n    distance_kp0: 1.1\n")
    values = load_parameters([a, b])
    assert values["controller_node"]["controller"] == "improved"  # a's, b says nothing of it
    assert values["controller_node"]["distance_kp0"] == 1.1  # b wins
    assert values["planner_node"]["max_speed"] == values["dynamics_node"]["max_speed"] == 2.5  # a's /**
    assert values["dynamics_node"]["physics_dt"] == 0.01  # config/tractor.yaml's


def test_one_gain_does_not_undo_an_edited_default_file(tmp_path, monkeypatch):
    """An edited config/tractor.yaml (controller: improved) stays in force under --config FILE."""
    config = tmp_path / "config"
    shutil.copytree(ROOT / "config", config)
    text = (config / "tractor.yaml").read_text()
    (config / "tractor.yaml").write_text(text.replace('controller: "paper"', 'controller: "improved"'))
    monkeypatch.setenv("TRACTOR_SIL_CONFIG_DIR", str(config))
    gain = write(tmp_path / "gain.yaml", "controller_node:\n  ros__parameters:\n    distance_kp0: 0.9\n")
    values = load_parameters(gain)
    assert values["controller_node"]["controller"] == "improved"
    assert values["controller_node"]["distance_kp0"] == 0.9


def test_run_with_two_config_files_records_the_layered_result_in_the_bag(tmp_path, capsys):
    a = write(tmp_path / "a.yaml", "controller_node:\n  ros__parameters:\n    controller: improved\n    distance_kp0: 0.9\n")
    b = write(tmp_path / "b.yaml", "controller_node:\n  ros__parameters:\n    distance_kp0: 1.1\n")
    out = tmp_path / "run"
    assert main(["run", "--scenario", "straight", "--duration", "3", "--config", str(a), "--config", str(b),
                 "--out", str(out), "--quiet", "--no-plots"]) == 0
    recorded = bag_parameters(out / "bag")["controller_node"]
    assert recorded["controller"] == "improved" and recorded["distance_kp0"] == 1.1
    # The identity topic says the same (what report and replay read).
    assert main(["report", str(out), "--out", str(tmp_path / "r")]) == 0
    assert json.loads((tmp_path / "r" / "metrics.json").read_text())["controller"] == "improved"
    # replay --config layers on the bag's parameters: a file that repeats a value changes nothing
    # (it used to replace them, switching the improved mode back to the paper's).
    same = write(tmp_path / "same.yaml", "controller_node:\n  ros__parameters:\n    distance_kp0: 1.1\n")
    capsys.readouterr()
    assert main(["replay", str(out), "--config", str(same)]) == 0
    assert "replay matches the recorded commands" in capsys.readouterr().out
    other = write(tmp_path / "other.yaml", "controller_node:\n  ros__parameters:\n    controller: paper\n")
    assert main(["replay", str(out), "--config", str(same), "--config", str(other)]) == 1


def test_a_profile_replacing_a_config_value_says_so_per_value_and_still_wins(tmp_path, capsys):
    """--realism is layered over --config (the bench relies on it): each value of a --config file
    the profile replaces is one warning line naming the file, the profile and both values."""
    from tractor_sil.config.realism import profile_replacements

    mine = write(tmp_path / "mine.yaml", "controller_node:\n  ros__parameters:\n    improved_actuation_delay: 0.6\n"
                 "    distance_kp0: 0.9\ndynamics_node:\n  ros__parameters:\n    steer_lag: 0.5\n")
    same = write(tmp_path / "same.yaml", "controller_node:\n  ros__parameters:\n    improved_speed_lead: 0.34\n")
    lines = profile_replacements([mine, same], "field")
    assert len(lines) == 2, lines  # improved_speed_lead 0.34 is the profile's own: nothing replaced
    delay = next(line for line in lines if line.startswith("controller_node.improved_actuation_delay:"))
    assert f"{mine} sets 0.6" in delay and "field.yaml replaces it with 0.3" in delay
    assert any(line.startswith("dynamics_node.steer_lag:") and "sets 0.5" in line and "with 0.2" in line for line in lines)
    # A later file that sets the profile's value back leaves nothing replaced; without a profile, nothing.
    back = write(tmp_path / "back.yaml", "controller_node:\n  ros__parameters:\n    improved_actuation_delay: 0.3\n")
    assert not any("improved_actuation_delay" in line for line in profile_replacements([mine, back], "field"))
    assert profile_replacements([mine], None) == [] and profile_replacements(None, "field") == []
    out = tmp_path / "run"
    assert main(["run", "--scenario", "straight", "--duration", "2", "--realism", "field", "--config", str(mine),
                 "--out", str(out), "--quiet", "--no-plots"]) == 0
    warnings = [line for line in capsys.readouterr().err.splitlines() if "realism profile" in line]
    assert len(warnings) == 2 and all(line.startswith("tractor-sil: warning: ") for line in warnings), warnings
    recorded = bag_parameters(out / "bag")
    assert recorded["controller_node"]["improved_actuation_delay"] == 0.3  # the precedence is unchanged
    assert recorded["controller_node"]["distance_kp0"] == 0.9


def test_params_prints_the_layered_values(tmp_path, capsys):
    a = write(tmp_path / "a.yaml", "planner_node:\n  ros__parameters:\n    settle_time: 5\n")
    b = write(tmp_path / "b.yaml", "planner_node:\n  ros__parameters:\n    feasible_blends: true\n")
    assert main(["params", "--config", str(a), "--config", str(b)]) == 0
    out = capsys.readouterr().out
    assert "settle_time: 5.0" in out and "feasible_blends: true" in out


# --- a one-node ros2 param dump -------------------------------------------------------------------


CONTROLLER_DUMP = """/controller_node:
  ros__parameters:
    controller: improved
    distance_kp0: 0.8
    max_steer_angle: 0.6108652381980153
    max_steer_rate: 1.0
    qos_overrides:
      /parameter_events:
        publisher:
          depth: 1000
    start_type_description_service: true
    use_sim_time: true
    wheelbase: 2.0
"""


def test_a_dump_of_one_node_is_accepted_when_its_tractor_agrees_with_the_others(tmp_path, capsys):
    dump = write(tmp_path / "dump.yaml", CONTROLLER_DUMP)
    assert main(["params", "--config", str(dump)]) == 0
    values = load_parameters(dump)
    assert values["controller_node"]["controller"] == "improved"
    assert {values[n]["wheelbase"] for n in values} == {2.0}


def test_a_dump_of_one_node_with_another_tractor_is_refused_naming_both_values(tmp_path):
    dump = write(tmp_path / "dump.yaml", CONTROLLER_DUMP.replace("wheelbase: 2.0", "wheelbase: 2.5"))
    with pytest.raises(ConfigError) as error:
        load_parameters(dump)
    message = str(error.value)
    assert str(dump) in message and "'wheelbase'" in message and "set it once under /**" in message
    assert "2.5 under controller_node" in message and "2.0 for dynamics_node" in message
    # A later file may set the tractor for every node: then the dump's value agrees.
    tractor = write(tmp_path / "tractor.yaml", "/**:\n  ros__parameters:\n    wheelbase: 2.5\n")
    assert {v["wheelbase"] for v in load_parameters([tractor, dump]).values()} == {2.5}


# --- the tractor's geometry in a sweep ------------------------------------------------------------


def test_a_wildcard_override_sets_every_node_and_a_one_node_tractor_override_is_refused():
    simulation = prepare_simulation("straight", overrides={"/**.wheelbase": 2.4})
    assert {values["wheelbase"] for values in simulation.parameters.values()} == {2.4}
    assert simulation.planner_config.min_turning_radius == pytest.approx(2.4 / math.tan(math.radians(35.0)))
    assert simulation.dynamics_config.plant.tractor.L == 2.4
    with pytest.raises(ConfigError, match=r"'wheelbase' is a tractor parameter shared by every node; vary it as /\*\*\.wheelbase"):
        prepare_simulation("straight", overrides={"dynamics_node.wheelbase": 2.4})


GEOMETRY = """name: geometry
scenarios: [{scenario}]
controllers: [improved]
repeats: 1
duration: 11.0
parameters:
  /**.wheelbase: [1.8, 2.4]
"""


def test_a_sweep_over_the_wheelbase_changes_it_for_every_node_and_groups_by_it(tmp_path, capsys):
    scenario = ROOT / "config" / "scenarios" / "straight.yaml"
    spec = write(tmp_path / "geometry.yaml", GEOMETRY.format(scenario=scenario))
    runs = plan(load_spec(spec))
    assert [r.overrides for r in runs] == [{"/**.wheelbase": 1.8}, {"/**.wheelbase": 2.4}]
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--out", str(out), "--quiet"]) == 0
    rows = read_results(out / "results.csv")
    assert [r["status"] for r in rows] == ["ok", "ok"], [r["message"] for r in rows]
    assert rows[0]["path_max"] != rows[1]["path_max"]  # two tractors
    summary = (out / "summary.md").read_text()
    assert "| controller | realism | scenario | /**.wheelbase | runs |" in summary
    assert "| improved | ideal | straight | 1.8 | 1 |" in summary  # the scenario by its name, not its path
    assert "| improved | ideal | straight | 2.4 | 1 |" in summary
    assert str(scenario) not in summary


def test_a_spec_that_sweeps_the_wheelbase_of_one_node_is_refused(tmp_path, capsys):
    spec = write(tmp_path / "geometry.yaml", GEOMETRY.format(scenario="straight").replace("/**.wheelbase", "dynamics_node.wheelbase"))
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "geometry.yaml" in err[0] and "vary it as /**.wheelbase" in err[0]
    assert not (tmp_path / "out").exists()


def test_a_spec_may_layer_parameter_files_for_every_run(tmp_path):
    gains = write(tmp_path / "gains.yaml", "controller_node:\n  ros__parameters:\n    distance_kp0: 0.9\n")
    spec = write(tmp_path / "s.yaml", GEOMETRY.format(scenario="straight") + f"config: [{gains}]\n")
    (run, _) = plan(load_spec(spec))
    assert run.config == (str(gains),)
    bad = write(tmp_path / "bad.yaml", "controller_node:\n  ros__parameters:\n    distance_kp: 0.9\n")
    with pytest.raises(ConfigError, match=r"s2.yaml: 'config': .*bad.yaml: controller_node: unknown parameter 'distance_kp'"):
        load_spec(write(tmp_path / "s2.yaml", GEOMETRY.format(scenario="straight") + f"config: [{bad}]\n"))


# --- --resume with a changed SPEC -----------------------------------------------------------------


TINY = """name: tiny
scenarios: [straight]
controllers: [improved]
repeats: 2
duration: 11.0
thresholds: {max_path_error: 0.05}
"""


def test_resume_refuses_a_changed_grid_in_one_line_and_keeps_the_table(tmp_path, capsys):
    spec = write(tmp_path / "tiny.yaml", TINY)
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--out", str(out), "--quiet"]) == 0
    before = (out / "results.csv").read_text()
    write(spec, TINY.replace("controllers: [improved]", "controllers: [improved, paper]"))
    capsys.readouterr()
    assert main(["sweep", str(spec), "--out", str(out), "--resume", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "'controllers' differs from the SPEC this sweep was run with" in err[0], err
    assert (out / "results.csv").read_text() == before


def test_resume_with_new_thresholds_re_evaluates_the_rows_already_there(tmp_path, capsys):
    spec = write(tmp_path / "tiny.yaml", TINY)
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--out", str(out), "--quiet"]) == 0
    assert {r["status"] for r in read_results(out / "results.csv")} == {"ok"}
    write(spec, TINY.replace("{max_path_error: 0.05}", "{max_path_error: 0.000001}"))
    assert main(["sweep", str(spec), "--out", str(out), "--resume"]) == 0
    rows = read_results(out / "results.csv")
    assert len(rows) == 2 and {r["status"] for r in rows} == {"failed_check"}
    assert all("above --max-path-error 1e-06 m" in r["message"] for r in rows)
    summary = (out / "summary.md").read_text()
    assert "max_path_error 1e-06 m" in summary and "| 2 | 0% |" in summary
    assert "2 of 2 runs" in capsys.readouterr().out


def test_a_duration_limited_sweep_does_not_call_success_reaching_the_goal(tmp_path):
    out = tmp_path / "out"
    assert main(["sweep", str(write(tmp_path / "tiny.yaml", TINY)), "--out", str(out), "--quiet"]) == 0
    summary = (out / "summary.md").read_text()
    assert "reached its goal" not in summary
    assert "its goal is checked only where the 11 s of a run cover the whole scenario" in summary
