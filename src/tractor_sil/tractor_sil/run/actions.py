"""What an operator does during a run, scheduled for the ROS-free runner: engage and disengage
the controller (the ``/tractor/controller/engage`` service of the ROS graph) and change its
parameters (``ros2 param set``). The runner hands each action to the controller logic exactly
as the rclpy node's service and parameter callbacks do, at the start of the physics step at
or after its time, so the same code path is tested without ROS.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from tractor_common.angles import seconds_to_ns
from tractor_common.errors import ConfigError
from tractor_common.params import ParamValue

KINDS = ("engage", "disengage", "set")
LIVE_NODE = "controller_node"  # the only node whose parameters change while it runs


@dataclass(frozen=True)
class OperatorAction:
    """One action at ``time_s`` simulated seconds: ``engage``, ``disengage``, or ``set`` the
    controller's ``changes`` ({parameter: value})."""

    time_s: float
    kind: str
    changes: dict[str, Any] = field(default_factory=dict)
    origin: str = ""  # the option that asked for it, for error messages

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ConfigError(f"{self.origin or 'action'}: expected one of {', '.join(KINDS)}, got {self.kind!r}")
        if not (math.isfinite(self.time_s) and self.time_s >= 0.0):
            raise ConfigError(f"{self.origin or 'action'}: expected a time in seconds >= 0, got {self.time_s!r}")

    @property
    def time_ns(self) -> int:
        return seconds_to_ns(self.time_s)


def _seconds(text: str, flag: str, item: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value >= 0.0):
        raise ConfigError(f"{flag} {item}: expected a time in seconds >= 0, got {text!r}")
    return value


def parse_set_param(item: str, flag: str = "--set-param-at") -> OperatorAction:
    """``"30:controller_node.distance_kp0=0.8"`` -> set distance_kp0 to 0.8 at 30 s. The value is
    read as YAML, as ``ros2 param set`` reads it (``true``, ``0.8``, ``2``)."""
    import yaml

    when, sep, assignment = item.partition(":")
    name, equals, text = assignment.partition("=")
    node, dot, parameter = name.strip().partition(".")
    if not (sep and equals and dot and parameter):
        raise ConfigError(f"{flag} {item}: expected TIME:NODE.PARAMETER=VALUE, e.g. {flag} 30:controller_node.distance_kp0=0.8")
    if node != LIVE_NODE:
        raise ConfigError(f"{flag} {item}: only {LIVE_NODE}'s parameters change while the graph runs "
                          f"({node}'s are read at start-up)")
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{flag} {item}: the value is not YAML: {exc}") from exc
    return OperatorAction(_seconds(when, flag, item), "set", {parameter: value}, f"{flag} {item}")


def parse_times(kind: str, items: Iterable[str] | None, flag: str) -> list[OperatorAction]:
    """``--engage-at 5 --engage-at 40`` -> engage actions at 5 s and 40 s."""
    return [OperatorAction(_seconds(item, flag, item), kind, origin=f"{flag} {item}") for item in items or []]


def in_order(actions: Iterable[OperatorAction]) -> list[OperatorAction]:
    """By time; actions at the same time in the order given."""
    return sorted(actions, key=lambda action: action.time_ns)


def check_actions(actions: Sequence[OperatorAction], controller_values: Mapping[str, ParamValue]) -> None:
    """Every parameter change, in order, is one the controller accepts (before the run starts)."""
    from tractor_fuzzy_pid.live_parameters import check_change

    values = dict(controller_values)
    for action in in_order(actions):
        if action.kind == "set":
            values = check_change(values, action.changes, action.origin or f"{LIVE_NODE} at {action.time_s:g} s")


def engaged_run_end(actions: Sequence[OperatorAction], engaged_at_start: bool, run_duration: float) -> float | None:
    """When a planner whose clock runs only while the controller is engaged ends its run
    [s of simulated time]; None if that never happens (never engaged long enough)."""
    engaged, since, used = engaged_at_start, 0.0, 0.0
    for action in in_order(actions):
        if action.kind == "engage" and not engaged:
            engaged, since = True, action.time_s
        elif action.kind == "disengage" and engaged:
            if used + (action.time_s - since) >= run_duration:
                break
            engaged, used = False, used + action.time_s - since
    if not engaged:
        return None
    return since + (run_duration - used)
