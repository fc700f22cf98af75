"""The jobs behind ``tractor-sil``: run a scenario, report on a bag, replay a bag.

Each returns data (and writes files); the CLI only parses arguments and prints.
"""

from __future__ import annotations

import json
import signal
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tractor_common.errors import BagError, ConfigError
from tractor_common.scenario import load_scenario
from tractor_common.topics import REQUIRED_FOR_REPORT, TOPIC_BY_KEY, TOPIC_BY_NAME
from tractor_fuzzy_pid import controller_io
from tractor_fuzzy_pid.controller_logic import ControllerConfig, ControllerLogic
from tractor_path_planner.planner_logic import PlannerConfig, PlannerLogic
from tractor_sil.bag import read_bag
from tractor_sil.config import NODE_PARAMETERS, Parameters, load_parameters, scenario_path
from tractor_sil.faults import FaultPlan
from tractor_sil.metrics import TraceBuilder, compute_metrics
from tractor_sil.plots import write_plots
from tractor_sil.runner import Simulation

PARAMETERS_KEY = "tractor_sil.parameters"
SCENARIO_KEY = "tractor_sil.scenario"


@dataclass(frozen=True)
class RunOutcome:
    metrics: dict[str, Any]
    warnings: list[str]
    out_dir: Path


def set_parameter(parameters: Parameters, node: str, key: str, value: Any, where: str) -> None:
    """Override one parameter, validated like the file's values."""
    spec = next((s for s in NODE_PARAMETERS[node] if s.name == key), None)
    if spec is None:
        raise ConfigError(f"{where}: unknown parameter '{key}' of {node}")
    parameters[node][key] = spec.check(value, where)


def prepare_parameters(
    config: Path | None,
    scenario_file: Path,
    *,
    model: str | None = None,
    controller: str | None = None,
    feasible_blends: bool = False,
) -> Parameters:
    """The run's parameters: the file's, the scenario, and the command-line overrides."""
    parameters = load_parameters(config)
    for node in ("dynamics_node", "planner_node"):
        parameters[node]["scenario_file"] = str(scenario_file)
    if model is not None:
        set_parameter(parameters, "dynamics_node", "model", model, "--model")
    if controller is not None:
        set_parameter(parameters, "controller_node", "controller", controller, "--controller")
    if feasible_blends:
        parameters["planner_node"]["feasible_blends"] = True
    return parameters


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


def run_scenario(
    scenario: str,
    *,
    config: Path | None = None,
    out_dir: Path | None = None,
    model: str | None = None,
    controller: str | None = None,
    feasible_blends: bool = False,
    duration: float | None = None,
    record: bool = True,
    plots: bool = True,
    progress: Callable[[float], None] | None = None,
    faults: FaultPlan | None = None,
) -> RunOutcome:
    """Simulate one scenario; write ``bag/``, ``metrics.json`` and the plots to ``out_dir``."""
    scenario_file = scenario_path(scenario)
    parameters = prepare_parameters(
        config, scenario_file, model=model, controller=controller, feasible_blends=feasible_blends
    )
    loaded = load_scenario(scenario_file)
    simulation = Simulation(parameters, loaded, faults)
    if out_dir is not None:
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        if record and (out_dir / "bag").exists():
            raise ConfigError(f"{out_dir / 'bag'}: exists already; choose another --out")
    bag_path = out_dir / "bag" if (record and out_dir is not None) else None
    with stop_on_signals() as stop:
        result = simulation.run(bag_path, duration, progress, stop)
    trace = result.trace_builder.build()
    metrics: dict[str, Any] = {
        "scenario": loaded.name,
        "controller": simulation.controller_config.controller,
        "model": simulation.dynamics_config.plant.model,
        "feasible_blends": simulation.planner_config.feasible_blends,
    }
    if trace.t.size:  # a run stopped before its first odometry has nothing to measure
        metrics.update(compute_metrics(trace, goal=loaded.waypoints[-1]))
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
        controller_rejected_inputs=simulation.controller.rejected.total,
        dynamics_watchdog_trips=simulation.dynamics.watchdog_trips,
        dynamics_rejected_commands=simulation.dynamics.rejected,
    )
    if out_dir is not None:
        (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
        if plots and trace.t.size:
            write_plots(trace, out_dir, f"{loaded.name}: {metrics['controller']} controller, {metrics['model']} model")
    return RunOutcome(metrics, result.warnings, out_dir or Path("."))


def _stored_parameters(custom: dict[str, str], where: Path) -> Parameters | None:
    text = custom.get(PARAMETERS_KEY)
    if not text:
        return None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise BagError(f"{where}: metadata custom_data '{PARAMETERS_KEY}' is not JSON: {exc}") from exc


def report_bag(
    bag: Path, out_dir: Path, *, scenario: str | None = None, config: Path | None = None
) -> tuple[dict[str, Any], list[str]]:
    """Metrics and plots from a bag; returns the metrics and notes on what was missing."""
    opened = read_bag(bag)
    notes: list[str] = list(opened.notes)
    for topic, msgtype in opened.topic_types.items():
        spec = TOPIC_BY_NAME.get(topic)
        if spec is not None and spec.msgtype != msgtype:
            raise BagError(f"{bag}: topic {topic} has type {msgtype}, expected {spec.msgtype}")
    for key in REQUIRED_FOR_REPORT:
        if TOPIC_BY_KEY[key].name not in opened.topic_types:
            raise BagError(f"{bag}: topic {TOPIC_BY_KEY[key].name} is missing; the report needs it")
    for spec in TOPIC_BY_NAME.values():
        if spec.name not in opened.topic_types:
            notes.append(f"{bag}: topic {spec.name} is not in the bag")
    builder = TraceBuilder()
    try:
        for message in opened.messages:
            builder.add(message.topic, message.log_time_ns, message.message)
    except BagError as exc:
        notes.append(f"{exc}; reporting on the {sum(builder.counts.values())} messages read before it")
    trace = builder.build()
    if trace.t.size == 0:
        raise BagError(f"{bag}: no /tractor/odom messages could be read")
    stored = _stored_parameters(opened.custom_data, bag) or {}
    goal = None
    scenario_name = opened.custom_data.get(SCENARIO_KEY, "unknown")
    if scenario is not None:
        loaded = load_scenario(scenario_path(scenario))
        planner_values = load_parameters(config)["planner_node"]
        planner = PlannerLogic(loaded, PlannerConfig.from_parameters(planner_values))
        trace.path = planner.planned_path()[:, :2]
        goal = loaded.waypoints[-1]
        scenario_name = loaded.name
    elif TOPIC_BY_KEY["planned_path"].name not in builder.counts:
        notes.append(f"{bag}: no /tractor/planned_path; path error is measured against the reference positions")
    metrics: dict[str, Any] = {
        "scenario": scenario_name,
        "controller": stored.get("controller_node", {}).get("controller", "unknown"),
        "model": stored.get("dynamics_node", {}).get("model", "unknown"),
        "bag": str(bag),
    }
    metrics.update(compute_metrics(trace, goal=goal))
    metrics["report_notes"] = notes
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
    write_plots(trace, out_dir, f"{scenario_name}: report of {Path(bag).name}")
    return metrics, notes


@dataclass(frozen=True)
class ReplayResult:
    ticks: int
    max_drive_diff: float
    max_steer_diff: float


def replay_bag(bag: Path, *, config: Path | None = None) -> ReplayResult:
    """Feed a bag's inputs to a fresh controller and compare its commands with the recorded ones.

    The controller ticks at each recorded ``/tractor/cmd/drive`` with the inputs recorded before
    it, as the runner (and a ROS graph with negligible latency) orders them.
    """
    opened = read_bag(bag)
    stored = _stored_parameters(opened.custom_data, bag)
    if config is not None or stored is None:
        values = load_parameters(config)["controller_node"]
    else:
        values = stored["controller_node"]
    logic = ControllerLogic(ControllerConfig.from_parameters(values))
    drive_topic, steer_topic = TOPIC_BY_KEY["cmd_drive"].name, TOPIC_BY_KEY["cmd_steer"].name
    handlers = {TOPIC_BY_KEY[key].name: handler for key, handler in controller_io.SUBSCRIPTIONS.items()}
    ticks, max_drive, max_steer = 0, 0.0, 0.0
    pending_steer: float | None = None
    for message in opened.messages:
        handler = handlers.get(message.topic)
        if handler is not None:
            handler(logic, message.message, message.log_time_ns)
        elif message.topic == drive_topic:
            command = logic.tick(message.log_time_ns)
            ticks += 1
            max_drive = max(max_drive, abs(command.drive - float(message.message.data)))
            pending_steer = command.steer
        elif message.topic == steer_topic and pending_steer is not None:
            max_steer = max(max_steer, abs(pending_steer - float(message.message.data)))
            pending_steer = None
    if ticks == 0:
        raise BagError(f"{bag}: no {drive_topic} messages to compare with")
    return ReplayResult(ticks, max_drive, max_steer)
