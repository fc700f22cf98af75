"""The field planner's one call: a field file, the plan's options and the tractor -> the plan.

Every user of a field plan (``tractor-sil plan``, the bench, a script) plans through
:func:`plan_field_file`, so they all plan the same field the same way for the same tractor. The
tractor is the planner node's parameters (``wheelbase``, ``max_steer_angle``,
``max_steer_rate``: one value for every node), as the node that drives the plan reads them.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from tractor_path_planner.field_file import load_field
from tractor_path_planner.field_plan import FieldPlan, PlanOptions
from tractor_path_planner.headland_passes import plan_with_passes
from tractor_path_planner.turns import TurnLimits


def tractor_turn_limits(planner: Mapping[str, Any], turn_speed: float) -> TurnLimits:
    """The turn limits of the tractor that the planner node's parameters describe, at ``turn_speed`` [m/s]."""
    return TurnLimits.for_tractor(float(planner["wheelbase"]), float(planner["max_steer_angle"]),
                                  float(planner["max_steer_rate"]), turn_speed)


def plan_field_file(field_file: Path | str, options: PlanOptions, planner: Mapping[str, Any], headland_passes: int = 0,
                    headland_first: bool = False) -> FieldPlan:
    """The coverage plan of ``field_file`` (GeoJSON or metric YAML) with ``options``, for the tractor of
    the planner node's parameters ``planner``, with ``headland_passes`` passes round the field
    (driven first with ``headland_first``). Bad options or a field the turns cannot stay in are
    refused naming the file (:class:`~tractor_path_planner.field_file.FieldError`)."""
    options.check(str(field_file))
    return plan_with_passes(load_field(field_file), options, tractor_turn_limits(planner, options.turn_speed),
                            headland_passes, headland_first)
