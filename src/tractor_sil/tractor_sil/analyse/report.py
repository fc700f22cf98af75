"""``tractor-sil report``: metrics and plots from any bag that follows the topic contract."""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from tractor_common.errors import BagError
from tractor_common.scenario import load_scenario
from tractor_common.topics import REQUIRED_FOR_REPORT, TOPIC_BY_KEY, TOPIC_BY_NAME
from tractor_path_planner.planner_logic import PlannerConfig, PlannerLogic
from tractor_sil.analyse.acquisition import add_acquisition
from tractor_sil.analyse.checks import GOAL_CHECK_SLACK_S, Thresholds, failed_checks, sensed_metrics
from tractor_sil.analyse.metrics import TraceBuilder, compute_metrics
from tractor_sil.analyse.plots import write_plots
from tractor_sil.config.files import scenario_path
from tractor_sil.config.options import check_number, check_out_dir
from tractor_sil.config.parameters import ConfigFiles, config_files
from tractor_sil.config.realism import identify_realism
from tractor_sil.record.bag import BagMessage, identity_remaps, read_bag, remapped, typestore
from tractor_sil.record.identity import bag_identity, bag_parameters, resolve_bag


def _offset_from(points: np.ndarray, path: np.ndarray) -> float:
    """Largest distance of ``points`` from ``path`` [m] (how far a bag's reference strays)."""
    from tractor_sil.analyse.metrics import distance_to_polyline

    if points.size == 0 or path.size == 0:
        return 0.0
    step = max(1, len(points) // 500)
    return float(np.nanmax(distance_to_polyline(points[::step], path)))


def _deserialised(store: Any, bag: Path, message: BagMessage) -> Any:
    try:
        return store.deserialize_cdr(message.message, message.msgtype)
    except Exception as exc:  # noqa: BLE001 - a damaged payload ends the readable part
        raise BagError(f"{bag}: message on {message.topic} cannot be decoded: {exc}") from exc


def report_bag(
    bag: Path, out_dir: Path, *, scenario: str | None = None, config: ConfigFiles = None,
    remap: Mapping[str, str] | None = None, thresholds: Thresholds = Thresholds(),
    stage: Callable[[str], None] | None = None, export: bool = False,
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
    remaps = identity_remaps(bag, remap or {})  # as the controller read it (a launch-time remapping)
    builder = TraceBuilder()
    # only what the trace is made of is decoded (half a field run's messages are only counted)
    needed = builder.topics_read
    wanted = {source for source, target in remaps.items() if target in needed} | {
        topic for topic in needed if topic not in remaps and topic not in remaps.values()}
    opened = remapped(read_bag(bag, wanted, raw=True), remaps)
    builder.log_offset_ns = opened.log_offset_ns  # a runner bag's epoch
    notes: list[str] = list(opened.notes)
    for topic, msgtype in opened.topic_types.items():
        spec = TOPIC_BY_NAME.get(topic)
        if spec is not None and spec.msgtype != msgtype:
            raise BagError(f"{bag}: topic {topic} has type {msgtype}, expected {spec.msgtype}")
    for key in REQUIRED_FOR_REPORT:
        if TOPIC_BY_KEY[key].name not in opened.topic_types:
            from tractor_sil.record.log_table import imported_log_hint

            raise BagError(f"{bag}: topic {TOPIC_BY_KEY[key].name} is missing; the report needs it"
                           + imported_log_hint(bag))
    for spec in TOPIC_BY_NAME.values():
        if spec.name not in opened.topic_types:
            notes.append(f"{bag}: topic {spec.name} is not in the bag")
    try:
        store = typestore()
        for message in opened.messages:
            # the trace's topics straight from their CDR payloads; anything else through rosbags
            if not builder.add_cdr(message.topic, message.log_time_ns, message.msgtype, message.message):
                builder.add(message.topic, message.log_time_ns, _deserialised(store, bag, message))
    except BagError as exc:
        notes.append(f"{exc}; reporting on the {sum(builder.counts.values())} messages read before it")
    for topic, count in opened.counts.items():  # the topics only counted: from the bag's index
        if topic not in needed and count:
            builder.counts[topic] = count
    stage = stage or (lambda name: None)
    stage("measuring")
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
    add_acquisition(metrics, trace)
    metrics["sensed"] = sensed_metrics(builder, trace)
    # what the controller read as its odometry (a launch-time remapping, or the user's --remap)
    metrics["sensed_topic"] = next((s for s, t in remaps.items() if t == TOPIC_BY_KEY["odom"].name), TOPIC_BY_KEY["odom"].name)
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
    field_scenario = loaded if (scenario is not None or config is not None) else identity.scenario
    if export:  # refused before anything is written
        from tractor_sil.analyse.field_export import check_exportable

        check_exportable(field_scenario, bag)
    out_dir.mkdir(parents=True, exist_ok=True)
    from tractor_sil.analyse.field_metrics import add_field_figures  # shapely 2, which a ROS Python may lack

    if field_scenario is not None and field_scenario.field:
        stage("field figures (swaths, turns, coverage)")
    add_field_figures(metrics, field_scenario, trace,
                      float(identity.parameters.get("planner_node", {}).get("start_delay", 0.0)), out_dir, export=export)
    (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
    stage("plots")
    write_plots(trace, out_dir, f"{scenario_name}: report of {Path(bag).name}")
    return metrics, notes
