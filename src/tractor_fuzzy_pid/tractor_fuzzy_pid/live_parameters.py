"""Parameters that may change while the controller runs (``ros2 param set``), without ROS.

A change is checked exactly as the parameter file is (each value by its :class:`ParamSpec`,
then the loops' own dataclass checks) and, if accepted, takes effect at the next control step
with the tracker's state carried over (a bumpless retune: integrals, filters and the pose
observer go on). The gains, ranges and limits of every loop, the paper mode's options and the
input checks' timeouts are live. What cannot change safely is refused with the reason:

* ``controller``: another mode does not take over the running one's state;
* ``control_rate``, ``status_rate``: the node's timers are made at start-up;
* the tractor's geometry (``wheelbase``, ``max_steer_angle``, ``max_steer_rate``): one value
  shared with the dynamics and the planner; changing it on one node splits the graph;
* anything else not listed as live (read at start-up).

Each accepted change is a numbered *revision*: the controller re-publishes its identity on
``/tractor/parameters`` with the new values, the change and the time it took effect, and every
command-log entry names the revision it was computed under, so a replay applies each change at
the same command (docs/interfaces.md).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from tractor_common.errors import ConfigError
from tractor_common.params import ParamValue, unknown_parameter
from tractor_fuzzy_pid.controller_logic import PARAMETERS, ControllerConfig, ControllerLogic

# Every parameter of these loops is live: <prefix>_<field> rows (controller_logic._dataclass_specs).
LIVE_PREFIXES = ("distance_", "heading_", "improved_", "along_", "lateral_", "baseline_")
LIVE_NAMES = frozenset({"use_fuzzy", "signed_distance", "near_radius", "odom_timeout", "reference_timeout",
                        "max_reference_speed"})
_SHARED = "it is the tractor's, shared with dynamics_node and planner_node: set it under /** in the parameter file and restart the graph"
START_UP_ONLY = {
    "controller": "the controller mode is chosen at start-up (another mode cannot take over the running one's state); restart the node",
    "control_rate": "the watchdog timer's rate is set at start-up; restart the node",
    "status_rate": "the status timer's rate is set at start-up; restart the node",
    "engage_on_start": "it is read at start-up; engage or disengage with the /tractor/controller/engage service",
    "wheelbase": _SHARED,
    "max_steer_angle": _SHARED,
    "max_steer_rate": _SHARED,
}
_BY_NAME = {spec.name: spec for spec in PARAMETERS}


def is_live(name: str) -> bool:
    """Whether the controller takes a new value of ``name`` while it runs."""
    return name in _BY_NAME and name not in START_UP_ONLY and (name in LIVE_NAMES or name.startswith(LIVE_PREFIXES))


def refusal(name: str) -> str:
    """Why ``name`` cannot change while the controller runs."""
    return START_UP_ONLY.get(name, "it is read at start-up; restart the node to change it")


def check_change(values: Mapping[str, ParamValue], changes: Mapping[str, Any], where: str) -> dict[str, ParamValue]:
    """The controller's parameter values after ``changes``, each checked like the file's.

    Raises:
        ConfigError: An unknown parameter, one that cannot change while running (with the
        reason), or a value its :class:`ParamSpec` (or its loop) refuses; nothing is changed.
    """
    updated = dict(values)
    for name, value in changes.items():
        if name not in _BY_NAME:
            raise unknown_parameter(name, sorted(_BY_NAME), where)
        checked = _BY_NAME[name].check(value, where)
        if not is_live(name) and checked != values.get(name):
            raise ConfigError(f"{where}: parameter '{name}' cannot change while the controller runs: {refusal(name)}")
        updated[name] = checked
    try:
        ControllerConfig.from_parameters(updated)
    except ValueError as exc:  # a loop's own check (FuzzyPidParams)
        raise ConfigError(f"{where}: {exc}") from exc
    return updated


def change_parameters(
    logic: ControllerLogic, changes: Mapping[str, Any], now_ns: int, where: str
) -> dict[str, Any] | None:
    """Check ``changes`` and apply them to ``logic`` from its next control step on; returns the
    identity document's extras of the new revision (for ``/tractor/parameters``), or None if
    no value differs from the running one (``ros2 param load`` of a dump sets every parameter:
    the unchanged ones, even those that are not live, are accepted as they are).

    Raises:
        ConfigError: As :func:`check_change`; the logic is left as it was.
    """
    if logic.values is None:
        raise ConfigError(f"{where}: this controller was made without its parameter values; it cannot change them")
    current = logic.values
    updated = check_change(current, changes, where)
    changed = {name: updated[name] for name in changes if updated[name] != current.get(name)}
    if not changed:
        return None
    revision = logic.parameters_revision + 1
    logic.reconfigure(ControllerConfig.from_parameters(updated), updated, revision)
    return {"parameters_revision": revision, "changed": changed, "effective_ns": int(now_ns)}
