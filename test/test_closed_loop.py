"""The paper's three scenarios, closed loop, paper controller, dynamic model (no ROS, no bag)."""

import pytest

from tractor_common.scenario import load_scenario
from tractor_sil.analyse.metrics import compute_metrics
from tractor_sil.config.files import scenario_path
from tractor_sil.config.parameters import load_parameters
from tractor_sil.run.runner import Simulation
from tractor_sil.run.session import prepare_parameters

PAPER_MAX_PATH_ERROR = 1.02  # [m], after the first 10 s (the paper's abstract)
PAPER_MAX_TIME_ERROR = 2.89  # [m], over the whole run


def closed_loop(name: str, feasible_blends: bool) -> dict:
    path = scenario_path(name)
    parameters = prepare_parameters(None, path, feasible_blends=feasible_blends)
    assert parameters["controller_node"]["controller"] == "paper"
    assert parameters["dynamics_node"]["model"] == "dynamic"
    scenario = load_scenario(path)
    result = Simulation(parameters, scenario).run()
    metrics = compute_metrics(result.trace_builder.build(), goal=scenario.waypoints[-1])
    print(
        f"{name} (feasible_blends={feasible_blends}): path max {metrics['path_error']['max']:.3f} m, "
        f"after 10 s {metrics['path_error']['max_after_10s']:.3f} m; time max {metrics['time_error']['max']:.3f} m; "
        f"final distance to goal {metrics['final_distance_to_goal_m']:.3f} m"
    )
    return metrics


@pytest.mark.parametrize(
    ("name", "feasible_blends"),
    [("straight", False), ("curve", False), ("n_shape", True)],
)
def test_paper_controller_meets_the_paper_figures(name, feasible_blends):
    metrics = closed_loop(name, feasible_blends)
    assert metrics["reached_goal"]
    assert metrics["path_error"]["max_after_10s"] <= PAPER_MAX_PATH_ERROR
    assert metrics["time_error"]["max"] <= PAPER_MAX_TIME_ERROR


def test_n_shape_with_the_default_blends_reaches_the_goal():
    # The default 2 m blends need a 0.6 m turning radius; the tractor's is 2.86 m, so the
    # corners cannot be followed within the paper's 1.02 m (docs/paper_notes.md).
    metrics = closed_loop("n_shape", False)
    assert metrics["reached_goal"]
    assert metrics["path_error"]["max_after_10s"] > PAPER_MAX_PATH_ERROR


def test_defaults_come_from_the_parameter_file():
    assert load_parameters()["dynamics_node"]["physics_dt"] == 0.01


IMPROVED_MAX_PATH_AFTER_10S = 0.010  # [m] the improved mode's target in a perfect world (docs/controller.md)
IMPROVED_MAX_TIME_AFTER_10S = 0.020  # [m]


def run_metrics(name: str, controller: str) -> dict:
    path = scenario_path(name)
    parameters = prepare_parameters(None, path, controller=controller, feasible_blends=True)
    scenario = load_scenario(path)
    return compute_metrics(Simulation(parameters, scenario).run().trace_builder.build(), goal=scenario.waypoints[-1])


@pytest.mark.parametrize("name", ["straight", "curve", "n_shape"])
def test_improved_mode_holds_its_accuracy_targets_and_beats_the_baselines(name):
    improved = run_metrics(name, "improved")
    print(f"{name}: improved path >10 s {improved['path_error']['max_after_10s']:.4f} m, "
          f"time >10 s {improved['time_error']['max_after_10s']:.4f} m")
    assert improved["reached_goal"]
    assert improved["path_error"]["max_after_10s"] <= IMPROVED_MAX_PATH_AFTER_10S
    assert improved["time_error"]["max_after_10s"] <= IMPROVED_MAX_TIME_AFTER_10S
    for baseline in ("pure_pursuit", "stanley"):
        other = run_metrics(name, baseline)
        for stat in ("max", "rms"):
            assert improved["path_error"][stat] < other["path_error"][stat], (baseline, stat)
