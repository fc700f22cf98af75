"""The planner node's topics, ROS-free, shared by the rclpy node and the runner."""

from __future__ import annotations

from typing import Any

from tractor_common.messages import MessageTypes, path_to_msg, reference_to_msg, reference_twist_to_msg
from tractor_path_planner.planner_logic import PlannerLogic


def reference_msgs(logic: PlannerLogic, now_ns: int, types: MessageTypes) -> tuple[Any, Any]:
    """/tractor/reference and /tractor/reference_twist stamped ``now_ns``."""
    sample = logic.reference(now_ns)
    return reference_to_msg(sample, types), reference_twist_to_msg(sample, types)


def planned_path_msg(logic: PlannerLogic, now_ns: int, types: MessageTypes) -> Any:
    return path_to_msg(now_ns, [tuple(row) for row in logic.planned_path()], types)
