"""One simulated run: its parameters prepared, the closed loop run, the bag, metrics and plots written."""

from __future__ import annotations

import json
import math
import signal
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from tractor_common.errors import ConfigError
from tractor_common.scenario import Pose2D, Scenario, StartOffset, check_start, load_scenario
from tractor_common.topics import TOPIC_BY_KEY
from tractor_fuzzy_pid.controller_logic import STALE_MODES
from tractor_sil.analyse.acquisition import add_acquisition
from tractor_sil.analyse.checks import Thresholds, cusp_summary, failed_checks, sensed_metrics
from tractor_sil.analyse.metrics import compute_metrics
from tractor_sil.analyse.plots import write_plots
from tractor_sil.config.files import excitation_path, realism_path, scenario_path
from tractor_sil.config.options import check_number, check_out_dir
from tractor_sil.config.parameters import (
    ConfigFiles,
    Parameters,
    config_files,
    load_parameters,
    override_targets,
    set_parameter,
)
from tractor_sil.config.realism import load_realism
from tractor_sil.run.actions import OperatorAction, in_order
from tractor_sil.run.faults import FaultPlan
from tractor_sil.run.runner import NEVER_ENGAGED, Simulation


@dataclass(frozen=True)
class RunOutcome:
    metrics: dict[str, Any]
    warnings: list[str]
    out_dir: Path

    @property
    def failed_checks(self) -> list[str]:
        return list(self.metrics.get("failed_checks", []))


def prepare_parameters(
    config: ConfigFiles,
    scenario_file: Path,
    *,
    model: str | None = None,
    controller: str | None = None,
    feasible_blends: bool = False,
    realism: str | None = None,
    seed: int | None = None,
    program: str | None = None,
    command_interface: str | None = None,
) -> Parameters:
    """The run's parameters: the file's, the realism profile's, the scenario, and the
    command-line overrides (``seed`` seeds the localisation's noise; ``program`` is the
    excitation controller's programme, a name in config/excitation or a YAML path;
    ``command_interface`` both nodes' ``command_interface``)."""
    parameters = load_parameters(config)
    profile = load_realism(realism_path(realism)) if realism is not None else {}
    for node, values in profile.items():
        parameters[node].update(values)
    if command_interface is None and servo_selects_ackermann(profile, config):
        command_interface = "ackermann"
    if seed is not None:
        set_parameter(parameters, "dynamics_node", "sensor_seed", seed, "--seed")
    for node in ("dynamics_node", "planner_node"):
        parameters[node]["scenario_file"] = str(scenario_file)
    if model is not None:
        set_parameter(parameters, "dynamics_node", "model", model, "--model")
    if controller is not None:
        set_parameter(parameters, "controller_node", "controller", controller, "--controller")
    if command_interface is not None:
        for node in ("controller_node", "dynamics_node"):
            set_parameter(parameters, node, "command_interface", command_interface, "--command-interface")
    if feasible_blends:
        parameters["planner_node"]["feasible_blends"] = True
    if program is not None:
        if controller is None:
            set_parameter(parameters, "controller_node", "controller", "excitation", "--program")
        elif controller != "excitation":
            raise ConfigError(f"--program: plays with --controller excitation only, not with --controller {controller}")
        set_parameter(parameters, "controller_node", "excitation_program", str(excitation_path(program)), "--program")
    return parameters


def servo_selects_ackermann(profile: Mapping[str, Mapping[str, Any]], config: ConfigFiles) -> bool:
    """Whether a run without ``--command-interface`` takes the ackermann interface: its realism
    profile has an angle servo (``steer_servo_time_constant`` > 0, which only angle targets
    drive) and neither the profile nor a ``--config`` file names the command interface."""
    import yaml

    if float(profile.get("dynamics_node", {}).get("steer_servo_time_constant", 0.0) or 0.0) <= 0.0:
        return False
    if any("command_interface" in values for values in profile.values()):
        return False
    for path in config_files(config):
        document = yaml.safe_load(Path(path).read_text()) or {}
        if any(isinstance(block, dict) and "command_interface" in (block.get("ros__parameters") or {})
               for block in document.values()):
            return False
    return True


class StopRequest:
    """Set by SIGINT or SIGTERM while a run is in progress; the runner polls it between steps."""

    def __init__(self) -> None:
        self.signal: int | None = None

    def __call__(self) -> bool:
        return self.signal is not None


@contextmanager
def stop_on_signals() -> Iterator[StopRequest]:
    """Turn Ctrl-C and SIGTERM into a stop request, so a stopped run still closes its bag and
    writes its metrics (the previous handlers come back afterwards)."""
    request = StopRequest()

    def handler(signum: int, frame: Any) -> None:
        request.signal = signum

    try:
        previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    except ValueError:  # not the main thread: leave signals alone
        yield request
        return
    try:
        yield request
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def prepare_simulation(
    scenario: str,
    *,
    config: ConfigFiles = None,
    model: str | None = None,
    controller: str | None = None,
    feasible_blends: bool = False,
    realism: str | None = None,
    seed: int | None = None,
    overrides: Mapping[str, Any] | None = None,
    start_offset: Pose2D | None = None,
    faults: FaultPlan | None = None,
    actions: Sequence[OperatorAction] = (),
    program: str | None = None,
    command_interface: str | None = None,
    start: Mapping[str, float] | None = None,
) -> Simulation:
    """The closed loop of one run, set up and validated: the parameters of :func:`prepare_parameters`,
    then ``overrides`` (``"node.parameter": value``), the scenario with its start moved by
    ``start_offset`` (x, y [m], yaw [rad]); ``start`` (``offset``, ``heading_error``, ``speed``:
    :class:`StartOffset`'s fields, the command line's ``--start-*``) replaces those of the
    scenario's ``start`` and places the tractor relative to the path's first pose (its
    ``initial_pose`` set aside). ``actions`` (engage, disengage, parameter changes)
    are scheduled in the run; with an engage or disengage among them the controller starts as the
    first one implies and the planner's clock runs while it is engaged."""
    scenario_file = scenario_path(scenario)
    parameters = prepare_parameters(
        config, scenario_file, model=model, controller=controller, feasible_blends=feasible_blends,
        realism=realism, seed=seed, program=program, command_interface=command_interface,
    )
    switches = [action for action in in_order(actions) if action.kind != "set"]
    if switches:
        parameters["controller_node"]["engage_on_start"] = switches[0].kind == "disengage"
        parameters["planner_node"]["wait_for_engage"] = True
    for key, value in (overrides or {}).items():
        for node, name in override_targets(key):
            set_parameter(parameters, node, name, value, f"parameter {key}")
    loaded = load_scenario(scenario_file)
    if start:  # a start off the line from the command line (docs/interfaces.md, "Line acquisition")
        loaded = with_start_options(loaded, start)
    if start_offset is not None:  # a perturbed start: the tractor is not placed exactly at the path's start
        start = loaded.initial_pose
        loaded = replace(loaded, initial_pose=Pose2D(
            start.x + start_offset.x, start.y + start_offset.y, start.yaw + start_offset.yaw))
    return Simulation(parameters, loaded, faults, actions)


START_OPTIONS = {"offset": "--start-offset", "heading_error": "--start-heading-error", "speed": "--start-speed"}


def with_start_options(scenario: Scenario, start: Mapping[str, float]) -> Scenario:
    """``scenario`` started off its line: ``start``'s fields over the scenario's own ``start``
    (zeros without one), each checked as its command-line option."""
    unknown = sorted(set(start) - set(START_OPTIONS))
    if unknown:
        raise ConfigError(f"start: unknown field {unknown[0]!r} (expected {', '.join(START_OPTIONS)})")
    combined = replace(scenario.start or StartOffset(), **start)
    check_start(combined, scenario.v_max, lambda name: f"{START_OPTIONS[name]} (scenario {scenario.name})")
    return scenario.with_start(combined)


def run_scenario(
    scenario: str,
    *,
    config: ConfigFiles = None,
    out_dir: Path | None = None,
    model: str | None = None,
    controller: str | None = None,
    feasible_blends: bool = False,
    duration: float | None = None,
    record: bool = True,
    plots: bool = True,
    progress: Callable[[float], None] | None = None,
    stage: Callable[[str], None] | None = None,
    faults: FaultPlan | None = None,
    thresholds: Thresholds = Thresholds(),
    announce: Callable[[Simulation, float], None] | None = None,
    realism: str | None = None,
    seed: int | None = None,
    actions: Sequence[OperatorAction] = (),
    program: str | None = None,
    command_interface: str | None = None,
    start: Mapping[str, float] | None = None,
) -> RunOutcome:
    """Simulate one scenario; write ``bag/``, ``metrics.json`` and the plots to ``out_dir``.

    Everything is checked before anything is written. ``announce(simulation, duration)`` is
    called once the run is set up and before it starts (the CLI prints the planner's warnings
    there); ``progress(fraction)`` during the run.
    """
    check_number(duration, "--duration")
    check_number(thresholds.max_path_error, "--max-path-error")
    check_number(thresholds.max_time_error, "--max-time-error")
    simulation = prepare_simulation(scenario, config=config, model=model, controller=controller,
                                    feasible_blends=feasible_blends, realism=realism, seed=seed, faults=faults,
                                    actions=actions, program=program, command_interface=command_interface,
                                    start=start)
    loaded = simulation.scenario
    if duration is None and not math.isfinite(simulation.default_duration):
        raise ConfigError(NEVER_ENGAGED)
    if out_dir is not None:
        out_dir = Path(out_dir)
        check_out_dir(out_dir, "run", ("bag", "metrics.json"))
        out_dir.mkdir(parents=True, exist_ok=True)
    bag_path = out_dir / "bag" if (record and out_dir is not None) else None
    run_duration = simulation.default_duration if duration is None else duration
    if announce is not None:
        announce(simulation, run_duration)
    with stop_on_signals() as stop:
        # The status trace feeds the plots, and says how an excitation programme ended.
        status_trace = (plots and out_dir is not None) or simulation.controller_config.controller == "excitation"
        result = simulation.run(bag_path, run_duration, progress, stop, status_trace=status_trace)
    stage = stage or (lambda name: None)
    stage("measuring the run")
    trace = result.trace_builder.build()
    metrics: dict[str, Any] = {
        "scenario": loaded.name,
        "controller": simulation.controller_config.controller,
        "model": simulation.dynamics_config.plant.model,
        "feasible_blends": simulation.planner_config.feasible_blends,
        "realism": Path(realism).stem if realism is not None else "ideal",
    }
    if trace.t.size:  # a run stopped before its first odometry has nothing to measure
        metrics.update(compute_metrics(trace, goal=loaded.waypoints[-1]))
        add_acquisition(metrics, trace)
        metrics["sensed"] = sensed_metrics(result.trace_builder, trace)
        metrics["odometry_to_command_latency_ms"] = result.trace_builder.command_latency_ms()
    metrics.update(
        sim_time_s=result.sim_time_s,
        wall_time_s=result.wall_time_s,
        realtime_factor=result.realtime_factor,
        interrupted=result.interrupted,
        recorded=bag_path is not None,
        planner_warnings=result.warnings,
        faults=simulation.faults.__dict__ if simulation.faults.active else None,
        dropped_messages=result.dropped,
        controller_stale_events=simulation.controller.stale_events,
        controller_stale_by_topic={TOPIC_BY_KEY[key].name: simulation.controller.stale_counts[mode]
                                   for mode, key in STALE_MODES.items()},
        controller_final_mode=simulation.controller.mode,
        controller_final_reason=simulation.controller.reason,
        controller_rejected_inputs=simulation.controller.rejected.total,
        dynamics_watchdog_trips=simulation.dynamics.watchdog_trips,
        dynamics_rejected_commands=simulation.dynamics.rejected,
    )
    if simulation.controller.cusps.seen:  # reversing: the logic's own count (the status trace may be off)
        metrics["cusps"] = cusp_summary(simulation.controller.cusps)
    # An excitation programme drives no path to a goal: only the user's thresholds are checked.
    full_run = run_duration >= simulation.whole_run_duration and simulation.controller_config.controller != "excitation"
    metrics["failed_checks"] = failed_checks(metrics, thresholds, full_run)
    from tractor_sil.analyse.field_metrics import add_field_figures  # shapely 2, which a ROS Python may lack

    if loaded.field:
        stage("field figures (swaths, turns, coverage)")
    add_field_figures(metrics, loaded, trace, simulation.planner_config.start_delay, out_dir, plots)
    if out_dir is not None:
        (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
        if plots and trace.t.size:
            stage("plots")
            write_plots(trace, out_dir, f"{loaded.name}: {metrics['controller']} controller, {metrics['model']} model")
    return RunOutcome(metrics, result.warnings, out_dir or Path("."))
