"""Realism profiles (``config/realism/``): their parameters, which profile a bag's parameters describe,
and what a profile replaces of the ``--config`` files.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from tractor_common.errors import ConfigError
from tractor_common.params import ParamValue
from tractor_fuzzy_pid.controller_logic import PARAMETERS as CONTROLLER_PARAMETERS
from tractor_sil.config.files import config_dir, realism_path
from tractor_sil.config.parameters import NODE_PARAMETERS, ConfigFiles, config_files, load_parameters

# What a realism profile may tell the controller: only what a user identifies on the tractor
# (a steering step gives its delay, a speed step the drive's lag, and whether its ECU runs its
# own angle servo, which wants targets from the commanded angle); the world itself (noise,
# latency, slip, slope, mass, offset) it must not be told.
IDENTIFIED_CONTROLLER_PARAMETERS = ("improved_actuation_delay", "improved_speed_lead", "angle_target_from")
# What a realism profile may set for the whole tractor (a ``/**`` block): the limits measured on
# it that every node must share (an angle servo's rate limit is the steering's: the controller
# that commands faster than the wheels can turn expects angles they never reach), and the
# geometry its log states (an imported log's wheelbase: the simulated tractor is that one).
IDENTIFIED_TRACTOR_PARAMETERS = ("max_steer_rate", "wheelbase")


def load_realism(path: Path) -> dict[str, dict[str, ParamValue]]:
    """A realism profile, validated: a ROS 2 parameter file whose ``dynamics_node`` block holds
    realism parameters (the simulated world), whose optional ``controller_node`` block holds
    what a user identified on that tractor (:data:`IDENTIFIED_CONTROLLER_PARAMETERS`), and whose
    optional ``/**`` block the tractor's measured limits (:data:`IDENTIFIED_TRACTOR_PARAMETERS`),
    returned under every node that declares them. The launchers pass the same file to the
    nodes with --params-file."""
    from tractor_common.params import WILDCARD, tractor_parameter, unknown_parameter
    from tractor_common.yaml_file import read_yaml
    from tractor_dynamics.dynamics_logic import REALISM_PARAMETERS, servo_conflict

    tractor = {name: tractor_parameter(name) for name in IDENTIFIED_TRACTOR_PARAMETERS}
    allowed = {
        "dynamics_node": {spec.name: spec for spec in REALISM_PARAMETERS} | tractor,
        "controller_node": {spec.name: spec for spec in CONTROLLER_PARAMETERS if spec.name in IDENTIFIED_CONTROLLER_PARAMETERS}
        | tractor,
        WILDCARD.lstrip("/"): tractor,
    }
    document = read_yaml(path, "realism profile", ConfigError) or {}
    if not isinstance(document, dict):
        raise ConfigError(f"{path}: expected dynamics_node: ros__parameters: {{...}} (and optionally controller_node)")
    result: dict[str, dict[str, ParamValue]] = {"dynamics_node": {}, "controller_node": {}, WILDCARD.lstrip("/"): {}}
    for name, block in document.items():
        node = str(name).lstrip("/")
        if node not in allowed:
            raise ConfigError(f"{path}: unknown block '{name}' (a realism profile has dynamics_node, controller_node "
                              "and /**)")
        if not isinstance(block, dict) or set(block) != {"ros__parameters"}:
            raise ConfigError(f"{path}: {node}: expected exactly one key 'ros__parameters'")
        values = block["ros__parameters"] or {}
        if not isinstance(values, dict):
            raise ConfigError(f"{path}: {node}.ros__parameters: expected a mapping")
        specs = allowed[node]
        for key, value in values.items():
            if key not in specs:
                raise unknown_parameter(key, sorted(specs), f"{path}: {node} (a realism profile)")
            result[node][key] = specs[key].check(value, f"{path}: {node}")
    blocks = {node: dict(values) for node, values in result.items()}
    conflict = servo_conflict(result["dynamics_node"])
    if conflict is not None:
        raise ConfigError(f"{path}: dynamics_node: {conflict}")
    result.pop(WILDCARD.lstrip("/"))
    for key in tractor:  # the tractor's, in whichever block: under every node that declares it
        given = {node: block[key] for node, block in blocks.items() if key in block}
        if len(set(given.values())) > 1:
            said = ", ".join(f"{value!r} under {WILDCARD if node == WILDCARD.lstrip('/') else node}"
                             for node, value in given.items())
            raise ConfigError(f"{path}: {key}: {said}; expected one value for the tractor (set it under /**)")
        for node, specs in NODE_PARAMETERS.items():
            if given and any(spec.name == key for spec in specs):
                result.setdefault(node, {})[key] = next(iter(given.values()))
    return result


def identify_realism(dynamics: dict[str, Any] | None) -> str | None:
    """The realism profile of ``config/realism/`` whose world a dynamics node's parameters
    describe (every realism parameter but the seed equal), ``"custom"`` if none does, None if
    there are no parameters (a bag without its identity)."""
    from tractor_dynamics.dynamics_logic import REALISM_PARAMETERS

    if not dynamics:
        return None
    world = [spec for spec in REALISM_PARAMETERS if spec.name != "sensor_seed"]

    def same(values: dict[str, Any]) -> bool:
        return all(math.isclose(float(dynamics.get(spec.name, spec.default)), float(values.get(spec.name, spec.default)),
                                rel_tol=1e-12, abs_tol=1e-15) for spec in world)

    for path in sorted((config_dir() / "realism").glob("*.yaml")):
        if same(load_realism(path)["dynamics_node"]):
            return path.stem
    return "custom"


def profile_replacements(config: ConfigFiles, realism: str | None) -> list[str]:
    """What the realism profile replaces of the ``--config`` files' values, one line each (the
    parameter, the file that set it and its value, the profile and its value): the profile is
    layered over the files (:func:`prepare_parameters`), so its numbers win. A file "sets" a
    value when, applied over the files before it with the profile's values in place, it changes
    it."""
    from tractor_common.params import apply_parameter_file

    files = config_files(config)
    if realism is None or not files:
        return []
    profile_file = realism_path(realism)
    profile = load_realism(profile_file)
    final = load_parameters(files)
    below = load_parameters(None)
    set_by: dict[tuple[str, str], Path] = {}
    for path in files:
        probe = {node: {**values, **profile.get(node, {})} for node, values in below.items()}
        probed = apply_parameter_file(probe, path, NODE_PARAMETERS)
        for node, values in profile.items():
            set_by.update({(node, key): path for key, value in values.items() if probed[node][key] != value})
        below = apply_parameter_file(below, path, NODE_PARAMETERS)
    return [f"{node}.{key}: {path} sets {final[node][key]!r}, but the realism profile {profile_file} replaces it "
            f"with {profile[node][key]!r} (a profile wins over --config; to keep yours, put it in a copy of the profile)"
            for (node, key), path in set_by.items() if final[node][key] != profile[node][key]]
