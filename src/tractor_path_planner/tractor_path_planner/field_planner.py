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

from shapely.geometry import LineString

from tractor_path_planner.curved_plan import plan_curved
from tractor_path_planner.curved_swaths import reference_edge
from tractor_path_planner.field_file import FieldError, load_field
from tractor_path_planner.field_plan import FieldPlan, PlanOptions
from tractor_path_planner.headland_passes import plan_with_passes
from tractor_path_planner.turns import TurnLimits


def tractor_turn_limits(planner: Mapping[str, Any], turn_speed: float) -> TurnLimits:
    """The turn limits of the tractor that the planner node's parameters describe, at ``turn_speed`` [m/s]."""
    return TurnLimits.for_tractor(float(planner["wheelbase"]), float(planner["max_steer_angle"]),
                                  float(planner["max_steer_rate"]), turn_speed)


def plan_field_file(field_file: Path | str, options: PlanOptions, planner: Mapping[str, Any], headland_passes: int = 0,
                    headland_first: bool = False, reference: str | LineString | None = None) -> FieldPlan:
    """The coverage plan of ``field_file`` (GeoJSON or metric YAML) with ``options``, for the tractor of
    the planner node's parameters ``planner``, with ``headland_passes`` passes round the field
    (driven first with ``headland_first``). With ``reference`` the swaths are curved, offsets of
    that curve (:mod:`~tractor_path_planner.curved_plan`): a ``LineString`` in the field's odom
    frame, or a boundary edge by name (``longest-curved``, ``edge:N``). Bad options or a field the
    turns cannot stay in are refused naming the file (:class:`~tractor_path_planner.field_file.FieldError`)."""
    options.check(str(field_file))
    field_ = load_field(field_file)
    limits = tractor_turn_limits(planner, options.turn_speed)
    if reference is None:
        return plan_with_passes(field_, options, limits, headland_passes, headland_first)
    if headland_passes:
        raise FieldError(f"{field_file}: --swaths curved: headland passes are not planned with curved swaths yet")
    name = "the reference curve"
    if isinstance(reference, str):
        reference, name = reference_edge(field_, reference)
    return plan_curved(field_, options, limits, reference, name)
