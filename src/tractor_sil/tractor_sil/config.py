"""Where the parameter file and the scenarios are, and how they are read and validated."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from tractor_common.errors import ConfigError
from tractor_common.params import ParamValue, load_parameter_file
from tractor_common.scenario import Scenario, load_scenario
from tractor_dynamics.dynamics_logic import PARAMETERS as DYNAMICS_PARAMETERS
from tractor_fuzzy_pid.controller_logic import PARAMETERS as CONTROLLER_PARAMETERS
from tractor_path_planner.planner_logic import PARAMETERS as PLANNER_PARAMETERS

NODE_PARAMETERS = {
    "dynamics_node": DYNAMICS_PARAMETERS,
    "planner_node": PLANNER_PARAMETERS,
    "controller_node": CONTROLLER_PARAMETERS,
}
CONFIG_ENV = "TRACTOR_SIL_CONFIG_DIR"

Parameters = dict[str, dict[str, ParamValue]]


def config_dir() -> Path:
    """The ``config/`` folder: $TRACTOR_SIL_CONFIG_DIR, the source tree's, or the installed one."""
    if os.environ.get(CONFIG_ENV):
        return Path(os.environ[CONFIG_ENV])
    here = Path(__file__).resolve()
    candidates = [parent / "config" for parent in here.parents]
    candidates.append(Path(sys.prefix) / "share" / "tractor_sil" / "config")
    for candidate in candidates:
        if (candidate / "tractor.yaml").is_file() and (candidate / "scenarios").is_dir():
            return candidate.resolve()  # src/tractor_sil/config is a link to the repo's config/
    raise ConfigError(
        f"cannot find the config folder (tractor.yaml and scenarios/); set {CONFIG_ENV}"
    )


def default_parameter_file() -> Path:
    return config_dir() / "tractor.yaml"


def load_parameters(path: Path | None = None) -> Parameters:
    """Every node's parameters from ``path`` (default ``config/tractor.yaml``), validated."""
    path = path or default_parameter_file()
    parameters = load_parameter_file(path, NODE_PARAMETERS)
    check_consistency(parameters, str(path))
    return parameters


def check_consistency(parameters: Parameters, where: str) -> None:
    """Checks across nodes: the physics step may not be longer than any node's period."""
    dt = float(parameters["dynamics_node"]["physics_dt"])
    for node, key in (("dynamics_node", "publish_rate"), ("planner_node", "publish_rate"),
                      ("controller_node", "control_rate"), ("controller_node", "status_rate")):
        period = 1.0 / float(parameters[node][key])
        if dt > period + 1e-12:
            raise ConfigError(
                f"{where}: dynamics_node.physics_dt: {dt:g} s is longer than the period of "
                f"{node}.{key} ({period:g} s); expected physics_dt <= 1/{key}"
            )


def scenario_path(name_or_path: str) -> Path:
    """A scenario file from its name (``n_shape``) or a path to a YAML file."""
    candidate = Path(name_or_path)
    if candidate.suffix in (".yaml", ".yml"):
        if not candidate.is_file():
            raise ConfigError(f"{candidate}: no such scenario file")
        return candidate
    folder = config_dir() / "scenarios"
    path = folder / f"{name_or_path}.yaml"
    if not path.is_file():
        known = ", ".join(p.stem for p in sorted(folder.glob("*.yaml")))
        raise ConfigError(f"unknown scenario '{name_or_path}' (in {folder}: {known})")
    return path


def resolve_scenario(name_or_path: str) -> Scenario:
    return load_scenario(scenario_path(name_or_path))


def list_scenarios() -> list[Scenario]:
    return [load_scenario(p) for p in sorted((config_dir() / "scenarios").glob("*.yaml"))]
