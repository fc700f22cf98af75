"""The planner node's topics, ROS-free, shared by the rclpy node and the runner."""

from __future__ import annotations

from typing import Any

from tractor_common.messages import MessageTypes
from tractor_common.samples import PathSample
from tractor_common.wire import path_sample_to_msg
from tractor_path_planner.planner_logic import PlannerLogic


def reference_samples(logic: PlannerLogic, now_ns: int) -> tuple[tuple[str, Any], ...]:
    """(topic key, sample) of /tractor/reference and /tractor/reference_twist stamped ``now_ns``."""
    sample = logic.reference(now_ns)
    return (("reference", sample), ("reference_twist", sample))


def planned_path_sample(logic: PlannerLogic, now_ns: int) -> PathSample:
    """/tractor/planned_path stamped ``now_ns`` (``tractor_common.wire.ENCODE`` makes the message)."""
    return PathSample(now_ns, logic.planned_path())


def planned_path_msg(logic: PlannerLogic, now_ns: int, types: MessageTypes) -> Any:
    return path_sample_to_msg(planned_path_sample(logic, now_ns), types)


def identity(logic: PlannerLogic) -> dict[str, str]:
    """What the planner adds to its /tractor/parameters message: the scenario it plans, by
    name and as the text of its file, so that a bag can be re-planned without the file, and
    its start off the line (``scenario_start``: offset, heading_error, speed) if it has one."""
    from pathlib import Path

    try:
        text = Path(logic.scenario.source).read_text(encoding="utf-8")
    except OSError:
        text = ""
    extras = {"scenario_name": logic.scenario.name, "scenario_yaml": text}
    start = logic.scenario.start
    if start is not None:  # the start the run had (a command line's may differ from the file's)
        import json

        extras["scenario_start"] = json.dumps({"offset": start.offset, "heading_error": start.heading_error,
                                               "speed": start.speed})
    if logic.scenario.segments:  # a planned field: its structure, so a report can split by swath
        import json

        from tractor_path_planner.timed_path import plan_structure

        extras["plan_structure"] = json.dumps(plan_structure(logic.trajectory, logic.scenario.field))
    return extras
