"""``tractor-sil plan FIELD``: a field file to a coverage plan (scenario.yaml, plan.geojson, plan.png)."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from tractor_common.errors import ConfigError

PLAN_OUTPUTS = ("scenario.yaml", "plan.geojson", "plan.png")  # what a plan writes to --out


def add_plan_parser(sub: argparse._SubParsersAction) -> None:
    plan = sub.add_parser("plan", help="plan the coverage of a field: swaths, headland turns, a scenario to run")
    plan.add_argument("field", type=Path,
                      help="a field file: GeoJSON (WGS84 lon/lat), metric YAML (config/fields), ISOXML (TASKDATA.XML, "
                           "its folder or a zip), a shapefile (.shp or a zip), KML/KMZ or a GeoPackage (docs/farm_data.md)")
    plan.add_argument("--partfield", default=None, metavar="NAME|ID",
                      help="the field of a farm file holding several: an ISOXML partfield's designator or ID, a polygon's name")
    plan.add_argument("--guidance", default=None, metavar="NAME|ID|first",
                      help="swaths along the farm file's guidance line (ISOXML AB or A+): its direction, one swath on it")
    plan.add_argument("--export", default=None, choices=("isoxml",),
                      help="also write the plan for a terminal: isoxml, a TASKDATA folder (the partfield, the headland, "
                           "the swaths' AB line with their spacing)")
    plan.add_argument("--out", type=Path, required=True, help="output folder for scenario.yaml, plan.geojson, plan.png")
    plan.add_argument("--config", type=Path, default=None, help="parameter file with the tractor's limits (default: config/tractor.yaml)")
    plan.add_argument("--width", default="3.0", metavar="M", help="working width of the implement (default 3)")
    plan.add_argument("--overlap", default="0.05", metavar="M", help="overlap of neighbouring passes (default 0.05)")
    plan.add_argument("--headland", default="auto", metavar="M|auto|file",
                      help="headland width, or auto: the narrowest the turns fit in, or file: the farm file's headland polygon's")
    plan.add_argument("--angle", default="auto", metavar="DEG|auto",
                      help="swath direction, degrees counter-clockwise from east (the odom x axis), or auto: fewest swaths")
    plan.add_argument("--objective", default="swaths", choices=("swaths", "time"),
                      help="what --angle auto minimises: the number of swaths (turns) or the estimated time")
    plan.add_argument("--order", default="boustrophedon", help="boustrophedon or skip-N (default boustrophedon)")
    plan.add_argument("--working-speed", default="2.0", metavar="M/S", help="speed on swaths (default 2)")
    plan.add_argument("--turn-speed", default="1.0", metavar="M/S", help="speed in turns; sizes the clothoids (default 1)")
    plan.add_argument("--reverse-speed", default=None, metavar="M/S",
                      help="speed on every reverse segment (K-turn legs), > 0 and at most the turn speed "
                           "(default: the turn speed)")
    plan.add_argument("--a-max", default="0.5", metavar="M/S2", help="acceleration limit (default 0.5)")
    plan.add_argument("--clearance", default=None, metavar="M", help="room each side of a turn's path (default: half the width)")
    plan.add_argument("--headland-passes", default="0", metavar="N",
                      help="passes of the implement round the field, after the swaths (before with --headland-first; "
                           "default 0; docs/fields.md)")
    plan.add_argument("--headland-first", action="store_true",
                      help="drive the headland passes before the swaths, the outermost first (needs --headland-passes)")
    plan.add_argument("--turn", default="auto", metavar="auto|u|omega|k_turn",
                      help="headland turns: auto (forward U or omega by the distance; with --allow-reverse a K-turn "
                           "where the forward turn does not fit), u, omega, or k_turn (needs --allow-reverse)")
    plan.add_argument("--allow-reverse", action="store_true",
                      help="let turns reverse: K-turns with cusps in headlands too narrow for a forward turn")
    plan.add_argument("--swaths", default="straight", choices=("straight", "curved"),
                      help="straight parallel swaths, or curved: offset curves of a boundary edge (--reference), "
                           "smoothed to the steering at working speed (docs/fields.md, Curved swaths)")
    plan.add_argument("--reference", default="longest-curved", metavar="EDGE",
                      help="with --swaths curved: the edge the swaths follow, longest-curved (the longest edge of "
                           "three or more vertices) or edge:N (the N-th edge between corners, counter-clockwise)")
    plan.add_argument("--no-plot", action="store_true", help="do not draw plan.png")
    plan.set_defaults(func=cmd_plan)


def _number(text: str, option: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ConfigError(f"{option}: expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise ConfigError(f"{option}: expected a finite number, got {text!r}")
    return value


def plan_options(args: argparse.Namespace):  # noqa: ANN201
    from tractor_path_planner.field_plan import PlanOptions

    return PlanOptions(
        width=_number(args.width, "--width"),
        overlap=_number(args.overlap, "--overlap"),
        headland_width=None if args.headland in ("auto", "file") else _number(args.headland, "--headland"),
        angle=None if args.angle == "auto" else math.radians(_number(args.angle, "--angle")),
        order=args.order,
        working_speed=_number(args.working_speed, "--working-speed"),
        turn_speed=_number(args.turn_speed, "--turn-speed"),
        reverse_speed=None if args.reverse_speed is None else _number(args.reverse_speed, "--reverse-speed"),
        a_max=_number(args.a_max, "--a-max"),
        clearance=None if args.clearance is None else _number(args.clearance, "--clearance"),
        objective=args.objective,
        turn=args.turn,
        allow_reverse=args.allow_reverse,
    )


def cmd_plan(args: argparse.Namespace) -> int:
    from tractor_path_planner.field_planner import plan_field_file
    from tractor_path_planner.plan_files import summary, write_plan
    from tractor_sil.cli.common import integer
    from tractor_sil.config.options import check_out_dir
    from tractor_sil.config.parameters import load_parameters

    check_out_dir(args.out, "plan", PLAN_OUTPUTS + (("TASKDATA",) if args.export else ()))
    plan = plan_field_file(args.field, plan_options(args), load_parameters(args.config)["planner_node"],
                           integer(args.headland_passes, "--headland-passes"), args.headland_first,
                           args.reference if args.swaths == "curved" else None, partfield=args.partfield,
                           guidance=args.guidance, headland_from_file=args.headland == "file",
                           export=args.export)
    for warning in plan.field.warnings:
        print(f"tractor-sil: warning: {warning}", file=sys.stderr)
    written = write_plan(plan, args.out)
    if args.export == "isoxml":
        from tractor_path_planner.plan_files import write_plan_isoxml

        written.append(write_plan_isoxml(plan, args.out))
    if not args.no_plot:
        from tractor_sil.analyse.field_plots import plot_plan

        written.append(plot_plan(plan, args.out / "plan.png"))
    print(summary(plan))
    if args.guidance is not None:
        print(guidance_line(plan, args.guidance))
    for line in farm_hints(plan, args):
        print(line)
    print(planned_skips_line(plan))
    print("wrote " + ", ".join(str(p) for p in written))
    return 0


def planned_skips_line(plan: Any) -> str:
    """What the plan itself leaves unworked inside what it means to work (the workable area and
    the headland passes' ring): its coverage and its skips, the largest with its size and place,
    apart from what a run's tracking may add."""
    import shapely

    from tractor_sil.analyse.field_metrics import planned_coverage

    workable = plan.workable
    if getattr(plan, "pass_ring", None) is not None:
        workable = shapely.union(workable, plan.pass_ring)
    figures = planned_coverage(plan.segments, plan.options.width, workable)
    line = f"planned coverage {figures['covered_pct']:.4f} % of what the plan works"
    if not figures["skips"]:
        return line + "; no planned skips"
    skips = figures["_skips_geometry"]
    largest = max(getattr(skips, "geoms", [skips]), key=lambda g: g.area)
    corners = list(largest.minimum_rotated_rectangle.exterior.coords)
    sides = sorted(math.dist(corners[k], corners[k + 1]) for k in range(2))
    centre = largest.centroid
    return (line + f"; planned skips {figures['skipped_m2']:.1f} m^2 in {figures['skips']}, the largest "
            f"{figures['largest_skip_m2']:.1f} m^2 ({sides[1]:.1f} m x {sides[0]:.1f} m at x {centre.x:.1f}, "
            f"y {centre.y:.1f} m)")


def guidance_line(plan: Any, wanted: str) -> str:
    """Which guidance line the swaths follow, and whether its spacing is the plan's."""
    from tractor_path_planner.field_planner import choose_guidance

    line = choose_guidance(plan.field, wanted)
    text = (f"guidance {line.kind} line {line.ident} {line.name!r}: swaths at {math.degrees(line.angle):.3f} deg, "
            "one on the line")
    if line.spacing is not None:
        text += f"; its spacing {line.spacing:.3f} m"
        if abs(line.spacing - plan.options.spacing) > 0.005:
            text += f" differs from the plan's {plan.options.spacing:.3f} m (--width - --overlap)"
    return text


def farm_hints(plan: Any, args: argparse.Namespace) -> list[str]:
    """What was read from a farm file (its obstacles) and what it offers that the plan did not use:
    its guidance lines, its headland."""
    from tractor_path_planner.farm_shapes import headland_width_of

    hints = list(plan.field.notes)
    lines = plan.field.guidance
    if lines and args.guidance is None:
        names = ", ".join(f"{g.ident} {g.name!r} ({g.kind}, {math.degrees(g.angle):.1f} deg)" for g in lines)
        hints.append(f"the field file has {len(lines)} guidance line{'s' if len(lines) > 1 else ''}: {names}; "
                     "--guidance NAME|first lays the swaths along one")
    if plan.field.headland is not None and args.headland != "file":
        width = headland_width_of(plan.field.boundary, plan.field.headland)
        hints.append(f"the field file's headland polygon is {width:.2f} m wide on average (--headland file plans with it)")
    return hints
