"""Where the parameter file and the scenarios are, and how they are read and validated."""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tractor_common.errors import ConfigError
from tractor_common.params import (
    TRACTOR_PARAMETERS,
    WILDCARD,
    ParamSpec,
    ParamValue,
    apply_parameter_file,
    load_parameter_file,
    tractor_parameter,
)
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
    # Installed: <prefix>/lib/pythonX/site-packages/tractor_sil/ and <prefix>/share/tractor_sil/config
    # (a colcon install's prefix is install/tractor_sil; pip's is sys.prefix).
    candidates += [parent / "share" / "tractor_sil" / "config" for parent in here.parents]
    candidates.append(Path(sys.prefix) / "share" / "tractor_sil" / "config")
    for candidate in candidates:
        if (candidate / "tractor.yaml").is_file() and (candidate / "scenarios").is_dir():
            return candidate.resolve()  # src/tractor_sil/config is a link to the repo's config/
    raise ConfigError(
        f"cannot find the config folder (tractor.yaml and scenarios/); set {CONFIG_ENV}"
    )


def default_parameter_file() -> Path:
    return config_dir() / "tractor.yaml"


ConfigFiles = Path | str | Sequence[Path | str] | None


def config_files(config: ConfigFiles) -> list[Path]:
    """The parameter files a user gave (``--config A --config B``), in order."""
    if config is None:
        return []
    if isinstance(config, (str, Path)):
        return [Path(config)]
    return [Path(c) for c in config]


def load_parameters(config: ConfigFiles = None) -> Parameters:
    """Every node's parameters: ``config/tractor.yaml``, then each file of ``config`` on top
    (later wins, per node and ``/**``, as ROS layers several ``--params-file``s), validated."""
    parameters = load_parameter_file(default_parameter_file(), NODE_PARAMETERS)
    return layer_parameters(parameters, config, str(default_parameter_file()))


def layer_parameters(parameters: Parameters, config: ConfigFiles, where: str = "parameters") -> Parameters:
    """``parameters`` with each file of ``config`` layered on top, then checked across nodes."""
    files = config_files(config)
    for path in files:
        parameters = apply_parameter_file(parameters, path, NODE_PARAMETERS)
    check_consistency(parameters, str(files[-1]) if files else where)
    return parameters


def check_consistency(parameters: Parameters, where: str) -> None:
    """Checks across parameters: the physics step may not be longer than any node's period, the
    centre of mass lies between the axles (L_r < wheelbase), and the controller publishes the
    command interface the dynamics obeys."""
    interfaces = [parameters[node].get("command_interface", "float64") for node in ("controller_node", "dynamics_node")]
    if interfaces[0] != interfaces[1]:
        raise ConfigError(
            f"{where}: command_interface: controller_node publishes {interfaces[0]!r} but dynamics_node obeys "
            f"{interfaces[1]!r}; expected the same for both"
        )
    dt = float(parameters["dynamics_node"]["physics_dt"])
    for node, key in (("dynamics_node", "publish_rate"), ("planner_node", "publish_rate"),
                      ("controller_node", "control_rate"), ("controller_node", "status_rate")):
        period = 1.0 / float(parameters[node][key])
        if dt > period + 1e-12:
            raise ConfigError(
                f"{where}: dynamics_node.physics_dt: {dt:g} s is longer than the period of "
                f"{node}.{key} ({period:g} s); expected physics_dt <= 1/{key}"
            )
    # A controller that starts disengaged with a planner whose reference runs from the start:
    # the reference would be far ahead by the engagement.
    if not parameters["controller_node"].get("engage_on_start", True) and not parameters["planner_node"].get("wait_for_engage", False):
        raise ConfigError(
            f"{where}: controller_node.engage_on_start is false but planner_node.wait_for_engage is false: the "
            "reference would start before the tractor is engaged; set planner_node.wait_for_engage: true"
        )
    dynamics = parameters["dynamics_node"]
    if float(dynamics["L_r"]) >= float(dynamics["wheelbase"]):
        raise ConfigError(
            f"{where}: dynamics_node.L_r: {float(dynamics['L_r']):g} m puts the centre of mass at or behind the "
            f"front axle (wheelbase {float(dynamics['wheelbase']):g} m); expected L_r < wheelbase"
        )


def _named_file(name_or_path: str, folder_name: str, what: str) -> Path:
    """A YAML file of ``config/<folder_name>/`` from its name, or a path to a YAML file."""
    candidate = Path(name_or_path)
    if candidate.suffix in (".yaml", ".yml"):
        if not candidate.is_file():
            raise ConfigError(f"{candidate}: no such {what}")
        return candidate
    folder = config_dir() / folder_name
    path = folder / f"{name_or_path}.yaml"
    if not path.is_file():
        from tractor_common.params import did_you_mean

        names = [p.stem for p in sorted(folder.glob("*.yaml"))]
        hint = did_you_mean(name_or_path, names)
        raise ConfigError(f"unknown {what.removesuffix(' file')} '{name_or_path}'{hint} (in {folder}: {', '.join(names)})")
    return path


def scenario_path(name_or_path: str) -> Path:
    """A scenario file from its name (``n_shape``) or a path to a YAML file."""
    return _named_file(name_or_path, "scenarios", "scenario file")


def excitation_path(name_or_path: str) -> Path:
    """An excitation programme from its name (``steering``) or a path to a YAML file."""
    return _named_file(name_or_path, "excitation", "excitation programme")


def realism_path(name_or_path: str) -> Path:
    """A realism profile from its name (``field``) or a path to a YAML file."""
    return _named_file(name_or_path, "realism", "realism profile")


# What a realism profile may tell the controller: only what a user identifies on the tractor
# (a steering step gives its delay, a speed step the drive's lag); the world itself (noise,
# latency, slip, slope, mass, offset) it must not be told.
IDENTIFIED_CONTROLLER_PARAMETERS = ("improved_actuation_delay", "improved_speed_lead")


def load_realism(path: Path) -> dict[str, dict[str, ParamValue]]:
    """A realism profile, validated: a ROS 2 parameter file whose ``dynamics_node`` block holds
    realism parameters (the simulated world) and whose optional ``controller_node`` block holds
    what a user identified on that tractor (:data:`IDENTIFIED_CONTROLLER_PARAMETERS`). The
    launchers pass the same file to the nodes with --params-file."""
    from tractor_common.params import unknown_parameter
    from tractor_common.yaml_file import read_yaml
    from tractor_dynamics.dynamics_logic import REALISM_PARAMETERS

    allowed = {
        "dynamics_node": {spec.name: spec for spec in REALISM_PARAMETERS},
        "controller_node": {spec.name: spec for spec in CONTROLLER_PARAMETERS if spec.name in IDENTIFIED_CONTROLLER_PARAMETERS},
    }
    document = read_yaml(path, "realism profile", ConfigError) or {}
    if not isinstance(document, dict):
        raise ConfigError(f"{path}: expected dynamics_node: ros__parameters: {{...}} (and optionally controller_node)")
    result: dict[str, dict[str, ParamValue]] = {"dynamics_node": {}, "controller_node": {}}
    for name, block in document.items():
        node = str(name).lstrip("/")
        if node not in allowed:
            raise ConfigError(f"{path}: unknown block '{name}' (a realism profile has dynamics_node and controller_node)")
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


def resolve_scenario(name_or_path: str) -> Scenario:
    return load_scenario(scenario_path(name_or_path))


def list_scenarios() -> list[Scenario]:
    return [load_scenario(p) for p in sorted((config_dir() / "scenarios").glob("*.yaml"))]


def render_parameter_file() -> str:
    """``config/tractor.yaml`` as generated from the declared parameters: every parameter with
    its default, description, unit and range (``tractor-sil params`` prints it)."""
    lines = [
        "# Parameters of the three tractor SIL nodes, in the ROS 2 format (node: ros__parameters:).",
        "# Read by the rclpy nodes (--params-file, scripts/launch_sil.sh) and by tractor-sil run.",
        "# Every value is validated against its declared type and range; an unknown key is an error.",
        "# Units are SI (REP-103); angles in radians. scenario_file is set by the launchers.",
        "# Generated by `tractor-sil params` from the declared parameters; edit values freely.",
        "",
    ]
    def row(spec: ParamSpec) -> str:
        value = spec.default
        if isinstance(value, bool):
            text = "true" if value else "false"
        elif isinstance(value, str):
            text = f'"{value}"'
        else:
            text = repr(value)
        return f"    {spec.name}: {text}  # {spec.description}; {spec.expected()}"

    lines += ["# The tractor: one value for every node that declares it (ROS applies /** to all nodes).",
              f"{WILDCARD}:", "  ros__parameters:"]
    lines += [row(tractor_parameter(name)) for name in TRACTOR_PARAMETERS]
    lines.append("")
    for node, specs in NODE_PARAMETERS.items():
        lines += [f"{node}:", "  ros__parameters:"]
        lines += [row(spec) for spec in specs if spec.name not in TRACTOR_PARAMETERS]
        lines.append("")
    return "\n".join(lines)


def load_excitation(parameters: Parameters, program_file: Path | str) -> Any:
    """The excitation programme ``program_file`` compiled within the tractor's limits of ``parameters``."""
    from tractor_fuzzy_pid.excitation import load_programme

    controller = parameters["controller_node"]
    return load_programme(program_file, max_steer_angle=float(controller["max_steer_angle"]),
                          max_steer_rate=float(controller["max_steer_rate"]))


def check_launch(params_file: Path, scenario_file: Path, real_time_factor: str, duration: str,
                 realism_file: Path | None = None, controller: str | None = None,
                 feasible_blends: bool | None = None, spelling: str = "--{}",
                 program_file: Path | None = None) -> list[str]:
    """What the launchers check before starting any node: the parameter file, the scenario and
    the launcher's own arguments (``controller`` and ``feasible_blends``: None keeps the
    file's), exactly as ``tractor-sil run`` checks them; ``spelling`` names a launcher argument
    in errors (``"argument {}"`` for ``ros2 launch``). Returns the planner's warnings; raises
    :class:`ConfigError` / ``ScenarioError`` naming the file and key."""
    from tractor_path_planner.planner_logic import PlannerConfig, PlannerLogic

    parameters = load_parameters(params_file)
    if realism_file is not None:
        load_realism(Path(realism_file))
    if program_file is not None:
        load_excitation(parameters, program_file)
    arguments = [("dynamics_node", "real_time_factor", spelling.format("rtf"), real_time_factor),
                 ("planner_node", "run_duration", spelling.format("duration"), duration)]
    if controller is not None:
        arguments.append(("controller_node", "controller", spelling.format("controller"), controller))
    for node, key, option, text in arguments:
        spec = next(s for s in NODE_PARAMETERS[node] if s.name == key)
        try:
            value: Any = float(text)
        except ValueError:
            value = text
        spec.check(value, option)
    if feasible_blends is not None:
        parameters["planner_node"] = {**parameters["planner_node"], "feasible_blends": feasible_blends}
    planner = PlannerLogic(load_scenario(scenario_file), PlannerConfig.from_parameters(parameters["planner_node"]))
    return planner.warnings


def recorder_qos_overrides() -> dict[str, dict[str, Any]]:
    """``ros2 bag record --qos-profile-overrides-path`` content: every contract topic, reliable,
    with a queue of ``RECORDER_DEPTH`` (rosbag2 subscribes with 10 by default, which a recorder
    that falls behind on a loaded machine overruns, and the bag then lacks messages)."""
    from tractor_common.topics import RECORDER_DEPTH, TOPICS, qos_of

    overrides = {}
    for topic in TOPICS:
        spec = qos_of(topic)
        overrides[topic.name] = {
            "history": "keep_last",
            "depth": max(RECORDER_DEPTH, spec.depth),
            "reliability": "reliable" if spec.reliable else "best_effort",
            "durability": "transient_local" if spec.transient_local else "volatile",
        }
    return overrides


def main(argv: list[str] | None = None) -> int:
    """``python3 -m tractor_sil.config check PARAMS SCENARIO [--real-time-factor X] [--duration S]
    [--realism FILE] [--controller NAME] [--feasible-blends]``
    or ``topics`` (the contract's topic names, for ``ros2 bag record``) or ``recorder-qos`` (its
    QoS overrides): used by the launchers."""
    import argparse

    from tractor_common.errors import TractorSilError
    from tractor_common.topics import TOPICS

    parser = argparse.ArgumentParser(prog="python3 -m tractor_sil.config")
    sub = parser.add_subparsers(dest="command", required=True)
    check = sub.add_parser("check")
    check.add_argument("params", type=Path)
    check.add_argument("scenario", type=Path)
    check.add_argument("--real-time-factor", default="1.0")
    check.add_argument("--duration", default="0")
    check.add_argument("--realism", type=Path, default=None)
    check.add_argument("--controller", default=None)
    check.add_argument("--feasible-blends", action="store_true", default=None)
    check.add_argument("--program", type=Path, default=None)
    duration = sub.add_parser("duration")  # an excitation programme's run [s], for the launchers
    duration.add_argument("params", type=Path)
    duration.add_argument("program", type=Path)
    sub.add_parser("topics")
    sub.add_parser("recorder-qos")
    args = parser.parse_args(argv)
    if args.command == "topics":
        print(" ".join(topic.name for topic in TOPICS))
        return 0
    if args.command == "recorder-qos":
        import yaml

        print(yaml.safe_dump(recorder_qos_overrides(), sort_keys=False), end="")
        return 0
    try:
        if args.command == "duration":
            from tractor_sil.runner import EXCITATION_STOP_TIME

            print(f"{load_excitation(load_parameters(args.params), args.program).duration + EXCITATION_STOP_TIME:.2f}")
            return 0
        for warning in check_launch(args.params, args.scenario, args.real_time_factor, args.duration, args.realism,
                                    args.controller, args.feasible_blends, program_file=args.program):
            print(f"warning: {warning}", file=sys.stderr)
    except TractorSilError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
