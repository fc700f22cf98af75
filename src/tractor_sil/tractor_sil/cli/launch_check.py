"""What the launchers (``scripts/launch_sil.sh``, ``sil.launch.py``) check and ask before they start a
node, with the runner's own code: ``python3 -m tractor_sil.cli.launch_check``.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from tractor_common.errors import ConfigError
from tractor_common.scenario import load_scenario
from tractor_sil.config.parameters import NODE_PARAMETERS, load_parameters
from tractor_sil.config.programmes import load_excitation
from tractor_sil.config.realism import load_realism


def check_launch(params_file: Path, scenario_file: Path, real_time_factor: str, duration: str,
                 realism_file: Path | None = None, controller: str | None = None,
                 feasible_blends: bool | None = None, spelling: str = "--{}",
                 program_file: Path | None = None, command_interface: str | None = None,
                 driver_sensors: bool | None = None) -> list[str]:
    """What the launchers check before starting any node: the parameter file, the scenario and
    the launcher's own arguments (``controller`` and ``feasible_blends``: None keeps the
    file's), exactly as ``tractor-sil run`` checks them; ``spelling`` names a launcher argument
    in errors (``"argument {}"`` for ``ros2 launch``). Returns the planner's warnings; raises
    :class:`ConfigError` / ``ScenarioError`` naming the file and key."""
    from tractor_dynamics.dynamics_logic import servo_conflict
    from tractor_path_planner.planner_logic import PlannerConfig, PlannerLogic

    parameters = load_parameters(params_file)
    if realism_file is not None:  # layered over the file, as the launchers pass it to the nodes
        for node, values in load_realism(Path(realism_file)).items():
            parameters[node] = {**parameters[node], **values}
        conflict = servo_conflict(parameters["dynamics_node"])
        if conflict is not None:
            raise ConfigError(f"{realism_file} over {params_file}: dynamics_node: {conflict}")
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
    for node in ("dynamics_node", "controller_node"):  # the launcher's own choices, as it will set them
        if command_interface is not None:
            parameters[node] = {**parameters[node], "command_interface": command_interface}
    if driver_sensors is not None:
        parameters["dynamics_node"] = {**parameters["dynamics_node"], "driver_sensors": driver_sensors}
    probe_node_imports(parameters)
    if feasible_blends is not None:
        parameters["planner_node"] = {**parameters["planner_node"], "feasible_blends": feasible_blends}
    planner = PlannerLogic(load_scenario(scenario_file), PlannerConfig.from_parameters(parameters["planner_node"]))
    return planner.warnings


def probe_node_imports(parameters: dict[str, dict[str, Any]]) -> None:
    """Import what the nodes import only once running, for what these parameters ask: the
    planner's field chain is exercised by planning the scenario in :func:`check_launch`; the
    dynamics' raw driver sensors need pyproj, an ISOBUS link python-can. Raises
    ModuleNotFoundError naming the module."""
    import importlib

    dynamics = parameters["dynamics_node"]
    wanted = []
    if dynamics.get("driver_sensors"):
        wanted.append("pyproj")
    if "isobus" in (dynamics.get("command_interface"), parameters["controller_node"].get("command_interface")):
        wanted.append("can")
    for module in wanted:
        importlib.import_module(module)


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
    """``python3 -m tractor_sil.cli.launch_check check PARAMS SCENARIO [--real-time-factor X] [--duration S]
    [--realism FILE] [--controller NAME] [--feasible-blends]``
    or ``topics`` (the contract's topic names, for ``ros2 bag record``) or ``recorder-qos`` (its
    QoS overrides): used by the launchers."""
    import argparse

    from tractor_common.errors import TractorSilError
    from tractor_common.topics import TOPICS

    parser = argparse.ArgumentParser(prog="python3 -m tractor_sil.cli.launch_check")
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
    check.add_argument("--command-interface", default=None)
    check.add_argument("--driver-sensors", action="store_true", default=None)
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
            from tractor_sil.config.programmes import EXCITATION_STOP_TIME

            print(f"{load_excitation(load_parameters(args.params), args.program).duration + EXCITATION_STOP_TIME:.2f}")
            return 0
        for warning in check_launch(args.params, args.scenario, args.real_time_factor, args.duration, args.realism,
                                    args.controller, args.feasible_blends, program_file=args.program,
                                    command_interface=args.command_interface, driver_sensors=args.driver_sensors):
            print(f"warning: {warning}", file=sys.stderr)
    except TractorSilError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except ModuleNotFoundError as exc:  # the nodes' Python (a ROS install's) lacks what this run needs
        print(f"error: {missing_module_line(exc)}", file=sys.stderr)
        return 2
    return 0


def missing_module_line(exc: ModuleNotFoundError) -> str:
    """One line for a module the nodes will import but this Python lacks: which, and how to install it."""
    from tractor_common.dependencies import install_hint

    module = (exc.name or str(exc)).split(".")[0]
    return (f"the nodes of this run import the Python module '{module}', which {sys.executable} lacks: "
            f"{install_hint(module)}")


if __name__ == "__main__":
    raise SystemExit(main())
