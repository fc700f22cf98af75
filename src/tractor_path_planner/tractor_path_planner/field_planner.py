"""The field planner's one call: a field file, the plan's options and the tractor -> the plan.

Every user of a field plan (``tractor-sil plan``, the bench, a script) plans through
:func:`plan_field_file`, so they all plan the same field the same way for the same tractor. The
tractor is the planner node's parameters (``wheelbase``, ``max_steer_angle``,
``max_steer_rate``: one value for every node), as the node that drives the plan reads them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

from shapely.geometry import LineString

from tractor_path_planner.curved_plan import plan_curved
from tractor_path_planner.curved_swaths import boundary_edges, reference_edge
from tractor_path_planner.farm_shapes import guidance_angle_offset, headland_width_of
from tractor_path_planner.field_file import Field, FieldError, GuidanceLine
from tractor_path_planner.field_formats import read_field
from tractor_path_planner.field_plan import FieldPlan, PlanOptions
from tractor_path_planner.headland_passes import plan_with_passes
from tractor_path_planner.turns import TurnLimits


def tractor_turn_limits(planner: Mapping[str, Any], turn_speed: float) -> TurnLimits:
    """The turn limits of the tractor that the planner node's parameters describe, at ``turn_speed`` [m/s]."""
    return TurnLimits.for_tractor(float(planner["wheelbase"]), float(planner["max_steer_angle"]),
                                  float(planner["max_steer_rate"]), turn_speed)


def plan_field_file(field_file: Path | str, options: PlanOptions, planner: Mapping[str, Any], headland_passes: int = 0,
                    headland_first: bool = False, reference: str | LineString | None = None,
                    partfield: str | None = None, guidance: str | None = None,
                    headland_from_file: bool = False, export: str | None = None) -> FieldPlan:
    """The coverage plan of ``field_file`` (GeoJSON, metric YAML or a farm file) with ``options``,
    for the tractor of the planner node's parameters ``planner``, with ``headland_passes`` passes
    round the field (driven first with ``headland_first``). With ``reference`` the swaths are
    curved, offsets of that curve (:mod:`~tractor_path_planner.curved_plan`): a ``LineString`` in
    the field's odom frame, or a boundary edge by name (``longest-curved``, ``edge:N``). Of a farm
    file: its ``partfield``, the swaths along its ``guidance`` line (:func:`guided_options`), its
    headland polygon's width with ``headland_from_file``. With ``export`` (``isoxml``) the
    field must lie on the Earth and the swaths be straight. Every conflict of the options with
    each other or with the file is refused before any planning work. Bad options or a field the turns cannot
    stay in are refused naming the file (:class:`~tractor_path_planner.field_file.FieldError`)."""
    options.check(str(field_file))
    curved = reference is not None
    if curved and guidance is not None:
        raise FieldError(f"{field_file}: --guidance lays straight swaths along a line; leave out --swaths curved")
    if curved and export is not None:
        raise FieldError(f"{field_file}: --export {export} writes the swaths' AB line; curved swaths are not "
                         "exported yet")
    if curved and headland_passes:
        raise FieldError(f"{field_file}: --swaths curved: headland passes are not planned with curved swaths yet")
    if guidance is not None and options.angle is not None:
        raise FieldError(f"{field_file}: --guidance sets the swaths' direction; leave out --angle")
    field_ = read_field(field_file, partfield)
    # every conflict between the options and the file is refused here, before any planning work
    if export is not None and field_.origin is None:
        raise FieldError(f"{field_file}: --export {export} needs a field placed on the Earth (GeoJSON, a farm file, "
                         "or a metric YAML with 'origin')")
    if curved and field_.obstacles:
        raise FieldError(f"{field_.source}: --swaths curved: fields with obstacles are not planned with curved swaths "
                         f"yet (no lane change round them); use --swaths straight")
    if guidance is not None:
        options = guided_options(field_, options, guidance)
    if headland_from_file:
        options = replace(options, headland_width=file_headland_width(field_))
    limits = tractor_turn_limits(planner, options.turn_speed)
    if reference is None:
        return plan_with_passes(field_, options, limits, headland_passes, headland_first)
    if not isinstance(reference, str):
        return plan_curved(field_, options, limits, reference, "the reference curve")
    edge, name = reference_edge(field_, reference)
    try:
        return plan_curved(field_, options, limits, edge, name)
    except FieldError as exc:
        if "--reference" in str(exc):
            raise
        raise FieldError(f"{exc} (along {name}); {other_references(field_, edge)}") from None


def other_references(field_: Field, edge: LineString) -> str:
    """The hint of a curved plan that failed along ``edge``: the field's other edges by name,
    the curved ones (three or more vertices) first; trying each would plan them all."""
    edges = [(k, e) for k, e in enumerate(boundary_edges(field_)) if not e.equals(edge)]
    edges.sort(key=lambda ke: (len(ke[1].coords) < 3, -ke[1].length))
    if not edges:
        return "the field has no other edge: use --swaths straight"
    named = ", ".join(f"edge:{k} ({len(e.coords)} vertices, {e.length:.0f} m)" for k, e in edges[:6])
    return f"try another --reference: {named}" + (f" (of {len(edges)})" if len(edges) > 6 else "") + \
        ", or --swaths straight"


def choose_guidance(field_: Field, wanted: str) -> GuidanceLine:
    """The field's guidance line named (or with the ID) ``wanted``, or its first with ``first``."""
    if not field_.guidance:
        raise FieldError(f"{field_.source}: --guidance {wanted}: the field file has no straight guidance line "
                         "(ISOXML AB or A+ pattern, or a shapefile, KML or GeoPackage line named AB)")
    if wanted == "first":
        return field_.guidance[0]
    key = wanted.strip().casefold()
    for line in field_.guidance:
        if key in (line.name.strip().casefold(), line.ident.casefold()):
            return line
    names = ", ".join(f"{g.ident} {g.name!r}" for g in field_.guidance)
    raise FieldError(f"{field_.source}: --guidance {wanted!r}: no such guidance line (the file has {names}; or first)")


def guided_options(field_: Field, options: PlanOptions, wanted: str) -> PlanOptions:
    """``options`` with the swaths along the guidance line ``wanted`` (:func:`choose_guidance`):
    its direction as the angle, and one swath's centre on the line itself (the others a spacing
    apart), as a guidance terminal propagates an AB line. Refused with an explicit ``--angle``."""
    if options.angle is not None:
        raise FieldError(f"{field_.source}: --guidance sets the swaths' direction; leave out --angle")
    angle, offset = guidance_angle_offset(choose_guidance(field_, wanted))
    return replace(options, angle=angle, guidance_offset=offset)


def file_headland_width(field_: Field) -> float:
    """[m, up to the next cm] The mean width of the field file's headland polygon."""
    if field_.headland is None:
        raise FieldError(f"{field_.source}: --headland file: the field file has no headland polygon "
                         "(ISOXML polygon type 10, or a polygon named or typed 'headland')")
    width = headland_width_of(field_.boundary, field_.headland)
    if not width > 0.0:
        raise FieldError(f"{field_.source}: --headland file: the headland polygon leaves no ring inside the boundary")
    return math.ceil(width * 100.0 - 1e-6) / 100.0
