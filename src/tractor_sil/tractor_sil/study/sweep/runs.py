"""One run of a sweep, what a worker does: :func:`execute` simulates a :class:`RunSpec` and
returns its results row (an error becomes a row, never an exception).
"""

from __future__ import annotations

import json
import time
import traceback
from pathlib import Path
from typing import Any

from tractor_sil.study.sweep.spec import COLUMNS, FIGURES, STATUS_ERROR, STATUS_FAILED, STATUS_OK, RunSpec


def execute(run: RunSpec) -> dict[str, Any]:
    """One run, unrecorded unless ``record_dir`` is set: its results row. Never raises: an
    error becomes a row with status ``error`` and its one-line message (a worker's function)."""
    start = time.perf_counter()
    row: dict[str, Any] = {
        "run_id": run.run_id, "index": run.index, "scenario": run.scenario, "controller": run.controller,
        "model": run.model, "realism": run.realism, "seed": run.seed,
        "overrides": json.dumps(run.overrides, sort_keys=True),
    }
    try:
        metrics = _simulate(run)
        for name, path in FIGURES:
            value: Any = metrics
            for part in path:
                value = value.get(part) if isinstance(value, dict) else None
            row[name] = value
        failures = metrics.get("failed_checks", [])
        row["status"] = STATUS_FAILED if failures else STATUS_OK
        row["message"] = "; ".join(failures)
    except Exception as exc:  # noqa: BLE001 - a run that raises must never kill the sweep
        row["status"] = STATUS_ERROR
        row["message"] = f"{type(exc).__name__}: {exc}".splitlines()[0] if str(exc) else traceback.format_exc().splitlines()[-1]
    row["run_wall_s"] = time.perf_counter() - start
    return {column: row.get(column) for column in COLUMNS}


def _simulate(run: RunSpec) -> dict[str, Any]:
    from tractor_common.scenario import Pose2D
    from tractor_sil.analyse.checks import Thresholds as RunThresholds
    from tractor_sil.analyse.checks import cusp_summary, failed_checks
    from tractor_sil.analyse.field_metrics import add_field_figures
    from tractor_sil.analyse.metrics import compute_metrics
    from tractor_sil.run.session import prepare_simulation

    parameters = {k: v for k, v in run.overrides.items() if not k.startswith("initial_pose.")}
    pose = {k.partition(".")[2]: float(v) for k, v in run.overrides.items() if k.startswith("initial_pose.")}
    simulation = prepare_simulation(
        run.scenario, config=list(run.config), model=run.model, controller=run.controller,
        feasible_blends=run.feasible_blends,
        realism=run.realism, seed=run.seed, overrides=parameters,
        start_offset=Pose2D(pose.get("x", 0.0), pose.get("y", 0.0), pose.get("yaw", 0.0)) if pose else None,
    )
    duration = run.duration if run.duration is not None else simulation.default_duration
    bag = Path(run.record_dir) / run.run_id / "bag" if run.record_dir else None
    if bag is not None:
        bag.parent.mkdir(parents=True, exist_ok=True)
    trace = simulation.run(bag, duration, status_trace=False).trace_builder.build()
    metrics = compute_metrics(trace, goal=simulation.scenario.waypoints[-1])
    add_field_figures(metrics, simulation.scenario, trace, simulation.planner_config.start_delay, plots=False)
    metrics["controller_stale_events"] = simulation.controller.stale_events
    metrics["controller_final_mode"] = simulation.controller.mode  # a run ended stopped for a missing input fails
    metrics["controller_final_reason"] = simulation.controller.reason
    if simulation.controller.cusps.seen:  # a run stuck at a cusp fails (reversing)
        metrics["cusps"] = cusp_summary(simulation.controller.cusps)
    thresholds = RunThresholds(run.thresholds.max_path_error, run.thresholds.max_time_error)
    metrics["failed_checks"] = failed_checks(metrics, thresholds, duration >= simulation.whole_run_duration)
    return metrics
