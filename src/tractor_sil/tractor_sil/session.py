"""The jobs behind ``tractor-sil``: run a scenario, report on a bag, replay a bag.

Each returns data (and writes files); the CLI only parses arguments and prints.
"""

from __future__ import annotations

import json
import math
import signal
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from tractor_common.angles import NS_PER_S
from tractor_common.errors import BagError, ConfigError, ScenarioError
from tractor_common.messages import (
    MessageError,
    command_record_from_msg,
    joint_state_from_msg,
    odometry_from_msg,
    parameters_from_msg,
    path_points_from_msg,
    reference_from_msgs,
    reference_twist_from_msg,
)
from tractor_common.samples import CommandRecord, JointSample, OdometrySample, ReferenceSample
from tractor_common.scenario import Pose2D, Scenario, load_scenario, scenario_from_text
from tractor_common.topics import REQUIRED_FOR_REPORT, TOPIC_BY_KEY, TOPIC_BY_NAME
from tractor_fuzzy_pid.controller_logic import STALE_MODES, ControllerConfig, ControllerLogic
from tractor_fuzzy_pid.excitation import ExcitationTracker, programme_from_text
from tractor_path_planner.planner_logic import PlannerConfig, PlannerLogic
from tractor_sil.actions import OperatorAction, in_order
from tractor_sil.bag import read_bag, remapped
from tractor_sil.config import (
    NODE_PARAMETERS,
    ConfigFiles,
    Parameters,
    config_files,
    excitation_path,
    identify_realism,
    layer_parameters,
    load_parameters,
    load_realism,
    realism_path,
    scenario_path,
)
from tractor_sil.faults import FaultPlan
from tractor_sil.metrics import GOAL_TOLERANCE, Trace, TraceBuilder, compute_metrics
from tractor_sil.plots import write_plots
from tractor_sil.runner import NEVER_ENGAGED, Simulation

PARAMETERS_KEY = "tractor_sil.parameters"
# A bag "lasts the whole run" when it ends within this of the planner's run duration [s] (the
# first odometry comes one period after the start, the recorder may stop a few messages early).
GOAL_CHECK_SLACK_S = 0.5
SCENARIO_KEY = "tractor_sil.scenario"


@dataclass(frozen=True)
class RunOutcome:
    metrics: dict[str, Any]
    warnings: list[str]
    out_dir: Path

    @property
    def failed_checks(self) -> list[str]:
        return list(self.metrics.get("failed_checks", []))


@dataclass(frozen=True)
class Thresholds:
    """Pass/fail limits a user sets for a run (after the first 10 s) [m]; None: not checked."""

    max_path_error: float | None = None
    max_time_error: float | None = None


def check_number(value: float | None, option: str, *, minimum: float = 0.0, inclusive: bool = False) -> None:
    """A numeric option must be finite and above ``minimum`` (or equal, with ``inclusive``)."""
    if value is None:
        return
    ok = math.isfinite(value) and (value >= minimum if inclusive else value > minimum)
    if not ok:
        bound = f">= {minimum:g}" if inclusive else f"> {minimum:g}"
        raise ConfigError(f"{option}: expected a finite number {bound}, got {value!r}")


def check_out_dir(out_dir: Path, what: str, outputs: tuple[str, ...]) -> None:
    """``--out`` must be a folder that does not hold ``outputs`` of an earlier run (they would
    be overwritten, or mixed with this one's)."""
    if out_dir.exists() and not out_dir.is_dir():
        raise ConfigError(f"--out {out_dir}: is a file; expected a folder for the {what}")
    there = [name for name in outputs if (out_dir / name).exists()]
    if there:
        raise ConfigError(f"--out {out_dir}: holds an earlier {what} already ({', '.join(there)}); choose another --out")


def cusp_summary(watch: Any) -> dict[str, Any]:
    """``metrics["cusps"]`` from the controller's cusp watch (tractor_fuzzy_pid/cusps.py)."""
    return {"passed": watch.passed, "stuck": watch.stuck, "wait_s": watch.wait_time,
            "waiting_at_end": watch.waiting_since is not None}


def failed_checks(metrics: dict[str, Any], thresholds: Thresholds, full_run: bool) -> list[str]:
    """One sentence per check the run failed: the goal (when the run lasted the whole
    scenario) and the user's thresholds."""
    failures = []
    if "path_error" not in metrics:
        return failures
    if full_run and not metrics["reached_goal"] and not metrics.get("interrupted"):
        failures.append(
            f"did not reach the goal: ended {metrics['final_distance_to_goal_m']:.3f} m from it "
            f"(tolerance {GOAL_TOLERANCE:g} m)"
        )
    final_mode = metrics.get("controller_final_mode")
    if final_mode in STALE_MODES:  # a missing input stopped the tractor and it never came back
        topic = TOPIC_BY_KEY[STALE_MODES[final_mode]].name
        failures.append(f"the controller ended stopped, {topic} missing or stale: {metrics['controller_final_reason']}")
    cusps = metrics.get("cusps") or {}
    if cusps.get("stuck"):  # reversing: a cusp whose steering angle was not reached (cusps.py)
        failures.append(f"stuck at {cusps['stuck']} cusp(s): the steering did not reach the next segment's angle"
                        + (f" ({metrics['controller_final_reason']})" if final_mode == "stuck_at_cusp" else ""))
    if final_mode == "cannot_reverse":
        failures.append(f"the controller ended stopped: {metrics['controller_final_reason']}")
    for key, limit in (("path_error", thresholds.max_path_error), ("time_error", thresholds.max_time_error)):
        value = metrics[key]["max_after_10s"]
        if limit is not None and value is not None and value > limit:
            failures.append(f"max {key.replace('_', ' ')} after 10 s is {value:.4f} m, above --max-{key.replace('_', '-')} {limit:g} m")
    return failures


def set_parameter(parameters: Parameters, node: str, key: str, value: Any, where: str) -> None:
    """Override one parameter, validated like the file's values."""
    spec = next((s for s in NODE_PARAMETERS[node] if s.name == key), None)
    if spec is None:
        raise ConfigError(f"{where}: unknown parameter '{key}' of {node}")
    parameters[node][key] = spec.check(value, where)


def override_targets(key: str) -> list[tuple[str, str]]:
    """The (node, parameter) pairs an override ``NODE.PARAMETER`` or ``/**.PARAMETER`` sets: a
    ``/**`` key sets every node that declares it, as ROS applies ``/**``. A tractor parameter
    (the geometry and limits every node shares) is refused for one node: it would simulate one
    tractor and plan and steer for another."""
    from tractor_common.params import TRACTOR_PARAMETERS, WILDCARD

    node, _, name = key.partition(".")
    if node == WILDCARD:
        targets = [(n, name) for n, specs in NODE_PARAMETERS.items() if any(s.name == name for s in specs)]
        if not targets:
            raise ConfigError(f"parameter {key}: no node declares '{name}' (`tractor-sil params` lists them)")
        return targets
    if node not in NODE_PARAMETERS or not name:
        raise ConfigError(f"parameter {key}: expected NODE.PARAMETER or {WILDCARD}.PARAMETER, "
                          f"NODE one of {', '.join(NODE_PARAMETERS)}")
    if name in TRACTOR_PARAMETERS:
        raise ConfigError(f"parameter {key}: '{name}' is a tractor parameter shared by every node; "
                          f"vary it as {WILDCARD}.{name}")
    return [(node, name)]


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
) -> Parameters:
    """The run's parameters: the file's, the realism profile's, the scenario, and the
    command-line overrides (``seed`` seeds the localisation's noise; ``program`` is the
    excitation controller's programme, a name in config/excitation or a YAML path)."""
    parameters = load_parameters(config)
    if realism is not None:
        for node, values in load_realism(realism_path(realism)).items():
            parameters[node].update(values)
    if seed is not None:
        set_parameter(parameters, "dynamics_node", "sensor_seed", seed, "--seed")
    for node in ("dynamics_node", "planner_node"):
        parameters[node]["scenario_file"] = str(scenario_file)
    if model is not None:
        set_parameter(parameters, "dynamics_node", "model", model, "--model")
    if controller is not None:
        set_parameter(parameters, "controller_node", "controller", controller, "--controller")
    if feasible_blends:
        parameters["planner_node"]["feasible_blends"] = True
    if program is not None:
        if controller is None:
            set_parameter(parameters, "controller_node", "controller", "excitation", "--program")
        elif controller != "excitation":
            raise ConfigError(f"--program: plays with --controller excitation only, not with --controller {controller}")
        set_parameter(parameters, "controller_node", "excitation_program", str(excitation_path(program)), "--program")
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
) -> Simulation:
    """The closed loop of one run, set up and validated: the parameters of :func:`prepare_parameters`,
    then ``overrides`` (``"node.parameter": value``), the scenario with its start moved by
    ``start_offset`` (x, y [m], yaw [rad]). ``actions`` (engage, disengage, parameter changes)
    are scheduled in the run; with an engage or disengage among them the controller starts as the
    first one implies and the planner's clock runs while it is engaged."""
    scenario_file = scenario_path(scenario)
    parameters = prepare_parameters(
        config, scenario_file, model=model, controller=controller, feasible_blends=feasible_blends,
        realism=realism, seed=seed, program=program,
    )
    switches = [action for action in in_order(actions) if action.kind != "set"]
    if switches:
        parameters["controller_node"]["engage_on_start"] = switches[0].kind == "disengage"
        parameters["planner_node"]["wait_for_engage"] = True
    for key, value in (overrides or {}).items():
        for node, name in override_targets(key):
            set_parameter(parameters, node, name, value, f"parameter {key}")
    loaded = load_scenario(scenario_file)
    if start_offset is not None:  # a perturbed start: the tractor is not placed exactly at the path's start
        start = loaded.initial_pose
        loaded = replace(loaded, initial_pose=Pose2D(
            start.x + start_offset.x, start.y + start_offset.y, start.yaw + start_offset.yaw))
    return Simulation(parameters, loaded, faults, actions)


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
    faults: FaultPlan | None = None,
    thresholds: Thresholds = Thresholds(),
    announce: Callable[[Simulation, float], None] | None = None,
    realism: str | None = None,
    seed: int | None = None,
    actions: Sequence[OperatorAction] = (),
    program: str | None = None,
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
                                    actions=actions, program=program)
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
    from tractor_sil.field_metrics import add_field_figures  # shapely 2, which a ROS Python may lack

    add_field_figures(metrics, loaded, trace, simulation.planner_config.start_delay, out_dir, plots)
    if out_dir is not None:
        (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
        if plots and trace.t.size:
            write_plots(trace, out_dir, f"{loaded.name}: {metrics['controller']} controller, {metrics['model']} model")
    return RunOutcome(metrics, result.warnings, out_dir or Path("."))


def sensed_metrics(builder: TraceBuilder, truth: Trace) -> dict[str, Any] | None:
    """Path and time error of what the localisation said (``/tractor/odom``), beside the true
    ones, when the bag has ground truth; None otherwise (the metrics are then the sensed ones)."""
    if truth.measured_against != "ground_truth":
        return None
    sensed = builder.build("odom")
    if sensed.t.size == 0:
        return None
    if sensed.t.shape == truth.t.shape and np.array_equal(sensed.x, truth.x) and np.array_equal(sensed.y, truth.y):
        figures = compute_metrics(truth)  # a perfect localisation: the same figures (errors cached)
    else:
        sensed.path = truth.path
        figures = compute_metrics(sensed)
    return {key: figures[key] for key in ("path_error", "time_error")}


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
        except ScenarioError:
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


def _offset_from(points: np.ndarray, path: np.ndarray) -> float:
    """Largest distance of ``points`` from ``path`` [m] (how far a bag's reference strays)."""
    from tractor_sil.metrics import distance_to_polyline

    if points.size == 0 or path.size == 0:
        return 0.0
    step = max(1, len(points) // 500)
    return float(np.nanmax(distance_to_polyline(points[::step], path)))


def report_bag(
    bag: Path, out_dir: Path, *, scenario: str | None = None, config: ConfigFiles = None,
    remap: Mapping[str, str] | None = None, thresholds: Thresholds = Thresholds(),
) -> tuple[dict[str, Any], list[str]]:
    """Metrics and plots from a bag; returns the metrics and notes on what was missing or
    overridden. The path, goal and identity come from the bag itself unless ``scenario`` or
    ``config`` override them (which the notes and ``metrics["overrides"]`` then say); ``remap``
    renames the bag's topics (FROM -> TO) first. ``metrics["failed_checks"]`` are ``run``'s:
    the goal, when the bag lasts the whole scenario, and the ``thresholds``."""
    check_number(thresholds.max_path_error, "--max-path-error")
    check_number(thresholds.max_time_error, "--max-time-error")
    bag = resolve_bag(bag)
    check_out_dir(Path(out_dir), "report", ())
    opened = remapped(read_bag(bag), remap or {})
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
    identity = bag_identity(builder.identity, opened.custom_data, bag)
    overrides: dict[str, str] = {}
    if remap:
        overrides["remap"] = " ".join(f"{s}:={t}" for s, t in remap.items())
    scenario_name = identity.scenario_name
    goal = identity.scenario.waypoints[-1] if identity.scenario is not None else None
    planned_duration = None
    if identity.scenario is not None and "planner_node" in identity.parameters:
        planner_values = bag_parameters(identity, None, "planner_node", bag, [])["planner_node"]
        planned_duration = PlannerLogic(identity.scenario, PlannerConfig.from_parameters(planner_values)).whole_run_duration
    if scenario is not None or config is not None:
        loaded = load_scenario(scenario_path(scenario)) if scenario is not None else identity.scenario
        if loaded is None:
            raise BagError(f"{bag}: the bag does not carry its scenario; give --scenario with --config")
        planner_values = bag_parameters(identity, config, "planner_node", bag, notes)["planner_node"]
        if config is not None:
            overrides["config"] = " + ".join(map(str, config_files(config)))
        planner = PlannerLogic(loaded, PlannerConfig.from_parameters(planner_values))
        planned_duration = planner.whole_run_duration
        trace.path = planner.planned_path()[:, :2]
        goal = loaded.waypoints[-1]
        if scenario is not None:
            overrides["scenario"] = str(scenario)
            notes.append(
                f"path error measured against scenario '{loaded.name}' (--scenario), "
                f"not the bag's {'planned path' if identity.scenario_name == 'unknown' else repr(identity.scenario_name)}"
            )
        offset = _offset_from(np.column_stack([trace.ref_x, trace.ref_y]), trace.path)
        if offset > 0.5:
            notes.append(
                f"the bag's reference lies up to {offset:.2f} m from scenario '{loaded.name}''s path: "
                "is that the scenario this bag was recorded with?"
            )
        scenario_name = loaded.name
    elif TOPIC_BY_KEY["planned_path"].name not in builder.counts:
        notes.append(f"{bag}: no /tractor/planned_path; path error is measured against the reference positions")
    metrics: dict[str, Any] = {
        "scenario": scenario_name,
        "controller": identity.value("controller_node", "controller"),
        "model": identity.value("dynamics_node", "model"),
        "feasible_blends": identity.value("planner_node", "feasible_blends", None),
        "realism": identify_realism(identity.parameters.get("dynamics_node")),
        "bag": str(bag),
        "overrides": overrides,
    }
    metrics.update(compute_metrics(trace, goal=goal))
    metrics["sensed"] = sensed_metrics(builder, trace)
    metrics["odometry_to_command_latency_ms"] = builder.command_latency_ms()
    metrics["command_answers"] = builder.command_answers()
    metrics["report_notes"] = notes
    final_status = builder.final_status()
    if final_status is not None:  # how the controller ended, as `run` reads it from the logic
        metrics["controller_final_mode"] = final_status.values.get("mode")
        metrics["controller_final_reason"] = final_status.message
    # The goal is checked as `run` checks it: when the bag lasts the scenario's whole run (a
    # launch with --duration shorter than that, like `run --duration`, is not checked for it).
    full_run = planned_duration is not None and metrics["sim_time_s"] >= planned_duration - GOAL_CHECK_SLACK_S
    metrics["failed_checks"] = failed_checks(metrics, thresholds, full_run)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    field_scenario = loaded if (scenario is not None or config is not None) else identity.scenario
    from tractor_sil.field_metrics import add_field_figures  # shapely 2, which a ROS Python may lack

    add_field_figures(metrics, field_scenario, trace,
                      float(identity.parameters.get("planner_node", {}).get("start_delay", 0.0)), out_dir)
    (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
    write_plots(trace, out_dir, f"{scenario_name}: report of {Path(bag).name}")
    return metrics, notes


@dataclass(frozen=True)
class ReplayResult:
    """What ``replay`` compared: commands recomputed, the largest differences, and every
    command that could not be recomputed, by reason."""

    compared: int
    watchdog: int
    max_drive_diff: float
    max_steer_diff: float
    unpaired: dict[str, int]
    notes: list[str]
    cut_off: int = 0  # commands whose odometry came after the bag's last one (the recording stopped)


def replay_bag(bag: Path, *, config: ConfigFiles = None, remap: Mapping[str, str] | None = None) -> ReplayResult:
    """Recompute every command of a bag from the inputs it was computed from, and compare.

    Each ``/tractor/controller/command_log`` entry names the odometry it answers and the
    joints, reference and reference twist (by stamp) the controller had, so the replay does not
    depend on the order or times at which a recorder received the messages: a ``ros2 bag
    record`` bag of the live graph replays as exactly as the runner's own.
    """
    bag = resolve_bag(bag)
    opened = remapped(read_bag(bag), remap or {})
    topic = {key: spec.name for key, spec in TOPIC_BY_KEY.items()}
    if topic["command_log"] not in opened.topic_types:
        raise BagError(
            f"{bag}: topic {topic['command_log']} is missing; replay pairs each command with its inputs through it"
        )
    odometry: dict[int, OdometrySample] = {}
    joints: dict[int, JointSample] = {}
    joint_messages: list[Any] = []
    poses: dict[int, ReferenceSample] = {}
    twists: dict[int, tuple[float, float]] = {}
    records: list[CommandRecord] = []
    path: list[tuple[float, float]] | None = None
    documents: dict[str, dict[str, Any]] = {}
    revisions: dict[int, dict[str, Any]] = {}
    drive_count = 0
    malformed = 0
    for message in opened.messages:
        name, msg = message.topic, message.message
        try:
            if name == topic["odom"]:
                sample = odometry_from_msg(msg)
                odometry.setdefault(sample.stamp_ns, sample)
            elif name == topic["joint_states"]:
                joint_messages.append(msg)  # decoded below, by the controller's joint names
            elif name == topic["reference"]:
                r = reference_from_msgs(msg)
                poses[r.stamp_ns] = r
            elif name == topic["reference_twist"]:
                speed, yaw_rate, stamp = reference_twist_from_msg(msg)
                twists[stamp] = (speed, yaw_rate)
            elif name == topic["command_log"]:
                records.append(command_record_from_msg(msg))
            elif name == topic["cmd_drive"]:
                drive_count += 1
            elif name == topic["planned_path"] and path is None:
                path = path_points_from_msg(msg)
            elif name == topic["parameters"]:
                document = parameters_from_msg(msg)
                documents.setdefault(document["node"], document)
                if document["node"] == "controller_node" and "parameters_revision" in document:
                    revisions[int(document["parameters_revision"])] = document  # a live change
        except (MessageError, TypeError, ValueError):
            malformed += 1
    identity = bag_identity(documents, opened.custom_data, bag)
    notes: list[str] = list(opened.notes)
    values = bag_parameters(identity, config, "controller_node", bag, notes)["controller_node"]
    controller_config = ControllerConfig.from_parameters(values)
    for msg in joint_messages:
        try:
            j = joint_state_from_msg(msg, controller_config.steering_joint, controller_config.wheel_joint)
            joints[j.stamp_ns] = j
        except (MessageError, TypeError, ValueError):
            malformed += 1
    programme_text = documents.get("controller_node", {}).get("excitation_program_yaml")
    tracker = None
    if controller_config.controller == "excitation" and programme_text and config is None:
        # The programme the bag was recorded with, not today's file of that name.
        tracker = ExcitationTracker(programme_from_text(
            programme_text, f"{bag}: /tractor/parameters excitation_program_yaml",
            max_steer_angle=controller_config.max_steer_angle, max_steer_rate=controller_config.max_steer_rate))
    logic = ControllerLogic(controller_config, tracker, values=values)
    revision_values = _revision_values(values, revisions, replace_base=config is not None)
    if path is not None:
        logic.on_planned_path(path)
    unpaired: dict[str, int] = {}
    compared = watchdog = 0
    max_drive = max_steer = 0.0
    last_odometry = max(odometry, default=-1)
    cut_off = 0
    gaps = _numbering_gaps(records)
    if gaps:
        lost = sum(count for _, count in gaps)
        where = ", ".join(f"{count} before #{sequence}" for sequence, count in gaps[:3])
        notes.append(f"{bag}: the command log misses {lost} of the controller's commands ({where}): "
                     "the controller's state after them is not the replay's")
    elif records and records[0].sequence < 0:
        notes.extend(_unanswered_before(bag, records, odometry))
    gap_starts = {sequence for sequence, _ in gaps}
    state_unknown = False
    for record in records:
        if record.source == "odometry" and record.odom_stamp_ns > last_odometry:
            cut_off += 1  # answered odometry the recorder did not get before it stopped
            continue
        state_unknown = state_unknown or record.sequence in gap_starts
        missing = _set_controller_state(logic, record, revision_values) or _set_recorded_inputs(
            logic, record, joints, poses, twists)
        if state_unknown:
            missing = missing or MISSED_COMMANDS
        if record.source == "odometry":
            sample = odometry.get(record.odom_stamp_ns)
            if sample is None:
                missing = missing or "its odometry message is not in the bag"
            if missing:
                unpaired[missing] = unpaired.get(missing, 0) + 1
                if sample is not None:
                    logic.answer_odometry(sample, record.receive_ns)  # keep the controller's state in step
                continue
            answer = logic.answer_odometry(sample, record.receive_ns)
            command = answer.command if answer is not None else None
            compared += 1
        else:
            command = logic.tick(record.receive_ns)
            if missing:
                unpaired[missing] = unpaired.get(missing, 0) + 1
                continue
            watchdog += 1
        if command is None:
            unpaired["the controller now rejects its odometry"] = unpaired.get("the controller now rejects its odometry", 0) + 1
            continue
        max_drive = max(max_drive, abs(command.drive - record.command.drive))
        max_steer = max(max_steer, abs(command.steer - record.command.steer))
    if not records:
        raise BagError(f"{bag}: no {topic['command_log']} messages to compare with")
    if drive_count != len(records):
        notes.append(f"{bag}: {drive_count} {topic['cmd_drive']} messages but {len(records)} command-log entries")
    if malformed:
        notes.append(f"{bag}: {malformed} messages could not be read and were left out")
    switches = sum(1 for before, after in zip(records, records[1:]) if before.engaged != after.engaged)
    if revisions or switches:
        notes.append(f"{bag}: the controller followed the bag's {len(revisions)} live parameter change(s) and "
                     f"{switches} engage/disengage(s), each from the command that names it")
    return ReplayResult(compared, watchdog, max_drive, max_steer, unpaired, notes, cut_off)


def _revision_values(
    values: dict[str, Any], revisions: dict[int, dict[str, Any]], replace_base: bool
) -> dict[int, dict[str, Any]]:
    """The controller's parameter values under each live change (revision) the bag records:
    the values it published, or with ``replace_base`` (``replay --config``) the changes made
    on top of the given values."""
    result = {0: values}
    for number in sorted(revisions):
        document = revisions[number]
        if replace_base:
            result[number] = result.get(number - 1, values) | dict(document.get("changed", {}))
        else:
            result[number] = load_parameters(None)["controller_node"] | document["parameters"]
    return result


def _set_controller_state(logic: ControllerLogic, record: CommandRecord, revision_values: dict[int, dict[str, Any]]) -> str:
    """Put the controller in the state the record was computed in (engaged or not, the live
    parameter revision), as the engage service and the parameter callback did; returns what is
    missing from the bag ('' if nothing)."""
    if record.parameters_revision != logic.parameters_revision:
        values = revision_values.get(record.parameters_revision)
        if values is None:
            return f"its parameter revision {record.parameters_revision} is not in the bag (/tractor/parameters)"
        logic.reconfigure(ControllerConfig.from_parameters(values), values, record.parameters_revision)
    if record.engaged != logic.engaged:
        logic.engage(record.engaged)
    return ""


MISSED_COMMANDS = "it follows commands of the controller that are not in the bag (its state is unknown)"


def _numbering_gaps(records: list[CommandRecord]) -> list[tuple[int, int]]:
    """(sequence number, commands missing before it) wherever the numbered command log skips:
    commands the controller computed (and whose state it kept) but the recorder never got."""
    gaps, expected = [], 0
    for record in records:
        if record.sequence < 0:
            continue
        if record.sequence > expected:
            gaps.append((record.sequence, record.sequence - expected))
        expected = max(expected, record.sequence + 1)
    return gaps


def _unanswered_before(bag: Path, records: list[CommandRecord], odometry: dict[int, OdometrySample]) -> list[str]:
    """For a command log without numbers: the odometry older than the first answered one. A
    controller answers every odometry message, so unless it started late, the bag misses its
    first commands and the state they left."""
    first = next((r.odom_stamp_ns for r in records if r.source == "odometry"), None)
    older = sum(1 for stamp in odometry if first is not None and stamp < first)
    if not older:
        return []
    return [f"{bag}: {older} odometry messages precede the one the first recorded command answers "
            f"(stamp {first / NS_PER_S:.3f} s): if the controller answered them, the recorder missed those "
            "commands and the state they left (this command log is not numbered, so the replay cannot tell)"]


def _set_recorded_inputs(
    logic: ControllerLogic,
    record: CommandRecord,
    joints: dict[int, JointSample],
    poses: dict[int, ReferenceSample],
    twists: dict[int, tuple[float, float]],
) -> str:
    """Give the controller the joints and reference the record says it had; returns what is
    missing from the bag ('' if nothing)."""
    if record.joints_stamp_ns >= 0:
        if record.joints_stamp_ns not in joints:
            return "its joint_states message is not in the bag"
        logic.joints = joints[record.joints_stamp_ns]
    if record.reference_stamp_ns >= 0:
        pose = poses.get(record.reference_stamp_ns)
        if pose is None:
            return "its reference message is not in the bag"
        speed, curvature = 0.0, 0.0
        if record.twist_stamp_ns >= 0:
            if record.twist_stamp_ns not in twists:
                return "its reference_twist message is not in the bag"
            speed, yaw_rate = twists[record.twist_stamp_ns]
            curvature = yaw_rate / speed if abs(speed) > 1e-9 else 0.0
        logic.reference = pose._replace(speed=speed, curvature=curvature)
        logic.twist_stamp_ns = record.twist_stamp_ns
    return ""
