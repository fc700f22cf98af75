"""A bag's identity: the parameters every node recorded (``/tractor/parameters``, else the runner's
metadata), the scenario the planner planned, and where the bag is.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tractor_common.errors import BagError, ScenarioError
from tractor_common.scenario import Scenario, StartOffset, scenario_from_text
from tractor_sil.config.parameters import ConfigFiles, Parameters, config_files, layer_parameters, load_parameters

PARAMETERS_KEY = "tractor_sil.parameters"


SCENARIO_KEY = "tractor_sil.scenario"


def _stored_parameters(custom: dict[str, str], where: Path) -> Parameters | None:
    text = custom.get(PARAMETERS_KEY)
    if not text:
        return None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise BagError(f"{where}: metadata custom_data '{PARAMETERS_KEY}' is not JSON: {exc}") from exc


@dataclass
class BagIdentity:
    """What a bag says it is: each node's parameters (``/tractor/parameters``, else the runner's
    metadata) and the scenario the planner planned."""

    parameters: dict[str, dict[str, Any]]
    scenario_name: str
    scenario: Scenario | None  # re-read from the copy the planner published

    def value(self, node: str, key: str, default: str = "unknown") -> Any:
        return self.parameters.get(node, {}).get(key, default)


def bag_identity(documents: dict[str, dict[str, Any]], custom: dict[str, str], where: Path) -> BagIdentity:
    parameters = {node: doc["parameters"] for node, doc in documents.items()}
    for node, values in (_stored_parameters(custom, where) or {}).items():
        parameters.setdefault(node, values)
    planner = documents.get("planner_node", {})
    scenario = None
    if planner.get("scenario_yaml"):
        try:
            scenario = scenario_from_text(planner["scenario_yaml"], f"{where}: /tractor/parameters scenario_yaml")
            if planner.get("scenario_start"):  # the run's start off the line (a command line's override)
                scenario = scenario.with_start(StartOffset(**json.loads(planner["scenario_start"])))
        except (ScenarioError, json.JSONDecodeError, TypeError):
            scenario = None
    name = planner.get("scenario_name") or custom.get(SCENARIO_KEY) or "unknown"
    return BagIdentity(parameters, str(name), scenario)


def bag_parameters(identity: BagIdentity, config: ConfigFiles, node: str, bag: Path, notes: list[str]) -> Parameters:
    """The parameters a bag was recorded with (``config/tractor.yaml`` where it says nothing),
    with the ``--config`` files layered on top; ``notes`` says where ``node``'s came from."""
    parameters = load_parameters(None)
    for name, values in identity.parameters.items():
        if name in parameters:
            declared = parameters[name]
            parameters[name] = declared | {k: v for k, v in values.items() if k in declared}
    if node not in identity.parameters:
        notes.append(f"{bag}: no {node} parameters in the bag; used config/tractor.yaml")
    files = config_files(config)
    if files:
        parameters = layer_parameters(parameters, files)
        notes.append(f"{node} parameters: the bag's, with {' + '.join(map(str, files))} (--config) on top")
    return parameters


def resolve_bag(path: Path) -> Path:
    """The bag directory for what a user points at: the bag, a run folder holding ``bag/``, or
    the bag's ``.mcap`` file."""
    path = Path(path)
    if path.is_file() and path.suffix == ".mcap":
        return path.parent
    if path.is_dir() and not (path / "metadata.yaml").exists() and not any(path.glob("*.mcap")):
        if (path / "bag").is_dir():
            return path / "bag"
    if path.is_file():
        raise BagError(f"{path}: expected a rosbag2 bag directory, a run folder or a .mcap file")
    return path
