"""The pass/fail checks of a run or a bag (the goal, the user's thresholds, a controller that ended
stopped) and the localisation's own figures beside the truth's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from tractor_common.topics import TOPIC_BY_KEY
from tractor_fuzzy_pid.controller_logic import STALE_MODES
from tractor_sil.analyse.metrics import GOAL_TOLERANCE, Trace, TraceBuilder, compute_metrics

# A bag "lasts the whole run" when it ends within this of the planner's run duration [s] (the
# first odometry comes one period after the start, the recorder may stop a few messages early).
GOAL_CHECK_SLACK_S = 0.5


@dataclass(frozen=True)
class Thresholds:
    """Pass/fail limits a user sets for a run (after the first 10 s) [m]; None: not checked."""

    max_path_error: float | None = None
    max_time_error: float | None = None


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
