"""A field plan written out: ``scenario.yaml`` (a scenario like any other, with its segments and
its field) and ``plan.geojson`` (boundary, headland, swaths and turns in longitude/latitude)."""

from __future__ import annotations

import bisect
import json
import math
from pathlib import Path
from typing import Any

import shapely

from tractor_path_planner.field_plan import FieldPlan


def field_block(plan: FieldPlan) -> dict[str, Any]:
    """What a planned scenario says about its field (read by the field metrics)."""
    origin = plan.field.origin
    return {
        "name": plan.field.name,
        "implement_width": plan.options.width,
        "overlap": plan.options.overlap,
        "headland_width": plan.headland_width,
        "obstacle_headland_width": plan.obstacle_headland,
        "angle_deg": round(math.degrees(plan.lines.angle), 6),
        "order": plan.options.order,
        "working_speed": plan.options.working_speed,
        "turn_speed": plan.options.turn_speed,
        # only a plan that reverses: forward plans keep their scenario.yaml
        **({"reverse_speed": plan.options.reverse_speed_m_s} if plan.reverses else {}),
        "origin": None if origin is None else {"lon": origin.lon, "lat": origin.lat, "proj": origin.proj},
        "boundary": [list(p) for p in plan.field.boundary.exterior.coords],
        "obstacles": [[list(p) for p in o.exterior.coords] for o in plan.field.obstacles],
        "workable_wkt": shapely.to_wkt(plan.workable, rounding_precision=6),
        **passes_block(plan),
        **curved_block(plan),
    }


def curved_block(plan: FieldPlan) -> dict[str, Any]:
    """Curved swaths' part of the field block: the smoothed reference they are offsets of (the
    metrics' pass-to-pass frame); none for straight swaths (the plan is as before)."""
    lines = getattr(plan, "curved", None)
    if lines is None:
        return {}
    points = lines.reference.polyline(0.5)
    return {"swath_pattern": "curved", "reference_name": plan.reference_name,
            "reference": [[round(float(x), 4), round(float(y), 4)] for x, y in points],
            "smoothing_window": round(lines.reference.window, 3)}


def passes_block(plan: FieldPlan) -> dict[str, Any]:
    """The headland passes' part of the field block (none without passes: the plan is as before)."""
    if not getattr(plan, "passes", 0):
        return {}
    # the passes' order only when they come first: a plan driving them after the swaths is as before
    return {"headland_passes": plan.passes, **({"headland_first": True} if plan.passes_first else {}),
            "headland_ring_wkt": shapely.to_wkt(plan.pass_ring, rounding_precision=6)}


def scenario_document(plan: FieldPlan) -> dict[str, Any]:
    first, last = plan.segments[0], plan.segments[-1]
    end = last.end()
    # a forward plan keeps its 9 columns (and its bags); a plan that reverses gives every row its direction
    reverses = plan.reverses  # once: it scans every segment
    rows = [[s.kind, s.index, s.x, s.y, s.yaw, s.length, s.k0, s.k1, s.speed] + ([s.direction] if reverses else [])
            for s in plan.segments]
    document = {
        "name": f"{plan.field.name}-plan",
        "description": f"Coverage plan of {plan.field.source}: {len(plan.swaths)} swaths, {plan.n_turns} turns "
                       f"(tractor-sil plan)",
        "initial_pose": {"x": first.x, "y": first.y, "yaw": first.yaw},
        "v_max": max(s.speed for s in plan.segments),
        "a_max": plan.options.a_max,
        "blend_half_length": 0.0,
        "waypoints": [[first.x, first.y], [end[0], end[1]]],
        "segments": rows,
        "field": field_block(plan),
    }
    if plan.reverses:
        steering = plan.limits.cusp_steering()
        document["cusp_steering"] = {"wheelbase": steering.wheelbase, "steer_rate": steering.steer_rate}
    return document


def geojson_document(plan: FieldPlan) -> dict[str, Any]:
    """Features in longitude/latitude (RFC 7946) when the field has an origin, else in the odom
    frame's metres (then with a ``crs_note`` saying so)."""
    origin = plan.field.origin

    def coords(xy: Any) -> list[list[float]]:
        xy = [(float(x), float(y)) for x, y in xy]
        return origin.to_lonlat(xy) if origin is not None else [[round(x, 4), round(y, 4)] for x, y in xy]

    features = [{"type": "Feature", "properties": {"kind": "boundary"},
                 "geometry": {"type": "Polygon", "coordinates": [coords(plan.field.boundary.exterior.coords)]
                              + [coords(o.exterior.coords) for o in plan.field.obstacles]}}]
    for polygon in getattr(plan.workable, "geoms", [plan.workable]):
        features.append({"type": "Feature", "properties": {"kind": "workable"},
                         "geometry": {"type": "Polygon", "coordinates": [coords(polygon.exterior.coords)]
                                      + [coords(r.coords) for r in polygon.interiors]}})
    ring = getattr(plan, "pass_ring", None)
    for polygon in getattr(ring, "geoms", [ring]) if ring is not None else []:
        features.append({"type": "Feature", "properties": {"kind": "headland_ring", "passes": plan.passes},
                         "geometry": {"type": "Polygon", "coordinates": [coords(polygon.exterior.coords)]
                                      + [coords(r.coords) for r in polygon.interiors]}})
    reverses = plan.reverses
    starts = plan.path.starts
    pairs = list(zip(plan.path.segments, starts))
    for segment_kind, index, s0, s1 in plan.path.spans():
        # the segments starting in [s0, s1): a slice of the sorted starts, not a scan of every segment per span
        chosen = pairs[bisect.bisect_left(starts, s0 - 1e-9, hi=len(pairs)):bisect.bisect_left(starts, s1 - 1e-9, hi=len(pairs))]
        # a plan that reverses: one feature per run of one direction, with its ``direction`` and arc lengths
        runs = _direction_runs(chosen) if reverses else [(chosen, None)]
        for run, direction in runs:
            rows = [seg.sample(0.5 if seg.k0 == seg.k1 == 0.0 else 0.1)[:, :2] for seg, _ in run]
            points = [p for r in rows for p in r]
            r0, r1 = (s0, s1) if direction is None else (run[0][1], run[-1][1] + run[-1][0].length)
            properties: dict[str, Any] = {"kind": segment_kind, "index": index, "s_start": round(r0, 3),
                                          "s_end": round(r1, 3)}
            if direction is not None:
                properties["direction"] = direction
            features.append({"type": "Feature", "properties": properties,
                             "geometry": {"type": "LineString", "coordinates": coords(points)}})
    document: dict[str, Any] = {"type": "FeatureCollection", "features": features}
    if origin is None:
        document["crs_note"] = "metric field file: coordinates are x, y [m] in the odom frame"
    return document


def _direction_runs(segments: list) -> list[tuple[list, int]]:
    """Consecutive (segment, arc length at its start) of one direction, with it."""
    runs: list[tuple[list, int]] = []
    for segment, start in segments:
        if runs and runs[-1][1] == segment.direction:
            runs[-1][0].append((segment, start))
        else:
            runs.append(([(segment, start)], segment.direction))
    return runs


def write_plan(plan: FieldPlan, out_dir: Path) -> list[Path]:
    """scenario.yaml and plan.geojson in ``out_dir``; returns the paths written."""
    import yaml

    out_dir.mkdir(parents=True, exist_ok=True)
    scenario = out_dir / "scenario.yaml"
    header = (f"# Written by tractor-sil plan from {plan.field.source}; run it with\n"
              f"#   tractor-sil run --scenario {scenario}\n")
    # libyaml's emitter where PyYAML has it (the same text, about 5x faster on a field's thousands of rows)
    dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)
    text = yaml.dump(scenario_document(plan), Dumper=dumper, sort_keys=False, width=200, default_flow_style=None)
    scenario.write_text(header + text, encoding="utf-8")
    geojson = out_dir / "plan.geojson"
    geojson.write_text(json.dumps(geojson_document(plan)) + "\n", encoding="utf-8")
    return [scenario, geojson]


TURN_KINDS = ("U", "omega", "k_turn")


def where_line(plan: FieldPlan) -> str:
    """The field's name, where it lies (its origin in latitude/longitude, for a georeferenced
    field) and its area: a field in the wrong place (longitude and latitude swapped) shows here."""
    field_ = plan.field
    place = ""
    if field_.origin is not None:
        lat, lon = field_.origin.lat, field_.origin.lon
        place = f" at {abs(lat):.5f} {'N' if lat >= 0 else 'S'}, {abs(lon):.5f} {'E' if lon >= 0 else 'W'}"
    area = field_.area.area
    return f"field {field_.name}{place}: {area:.0f} m^2 ({area / 1e4:.2f} ha) inside the boundary, less obstacles"


def areas_line(plan: FieldPlan) -> str:
    """The workable area (inside the headland, out of the obstacles' headlands), and what the
    plan leaves unworked outside it (the headland, less what headland passes work)."""
    area = plan.field.area.area
    workable = plan.workable.area
    ring = plan.pass_ring.area if getattr(plan, "pass_ring", None) is not None else 0.0
    unworked = max(area - workable - ring, 0.0)
    line = f"workable {workable:.0f} m^2 ({100.0 * workable / area:.1f} %)"
    if ring > 0.0:
        line += f", headland passes {ring:.0f} m^2 ({100.0 * ring / area:.1f} %)"
    line += f"; headland left unworked {unworked:.0f} m^2 ({100.0 * unworked / area:.1f} % of the field)"
    if ring == 0.0 and unworked > 0.0:
        line += " (--headland-passes N works it)"
    return line


def summary(plan: FieldPlan) -> str:
    turns_by_kind: dict[str, int] = {}
    others: dict[str, int] = {}
    for m in plan.manoeuvres:
        counts = turns_by_kind if m.kind in TURN_KINDS else others
        counts[m.kind] = counts.get(m.kind, 0) + 1
    kinds = ", ".join(f"{n} {k}" for k, n in sorted(turns_by_kind.items()))
    transitions = ", ".join(f"{n} {k}" for k, n in sorted(others.items()))
    passes = plan.length_of("headland")
    working = plan.length_of("swath") + passes
    return "\n".join([
        where_line(plan),
        areas_line(plan),
        (f"swaths {len(plan.swaths)} at {math.degrees(plan.lines.angle):.1f} deg" if getattr(plan, "curved", None) is None
         else f"swaths {len(plan.swaths)} curved, offsets of {plan.reference_name}"
              + (f" smoothed over {plan.curved.reference.window:.1f} m (tightest radius {_tightest(plan):.1f} m)"
                 if math.isfinite(_tightest(plan)) else " (a straight edge: straight swaths)"))
        + f", spacing {plan.options.spacing:.3f} m, order {plan.options.order}",
        f"turns {plan.n_turns} ({kinds}); turning radius {1.0 / plan.limits.kappa:.2f} m at {plan.limits.speed:g} m/s"
        + (f"; transitions {sum(others.values())} ({transitions})" if others else ""),
        *([f"reversing {sum(s.length for s in plan.segments if s.direction < 0):.1f} m at "
           f"{plan.options.reverse_speed_m_s:g} m/s, {len(plan.path.cusps)} cusps "
           f"(stopped {sum(c.t_leave - c.t_arrive for c in plan.path.cusps):.1f} s for the steering)"]
          if plan.reverses else []),
        f"headland width {plan.headland_width:.2f} m" + (" (auto)" if plan.options.headland_width is None else ""),
        *passes_summary(plan),
        f"working length {working:.1f} m" + (f" (swaths {plan.length_of('swath'):.1f} m at {plan.options.working_speed:g} m/s, "
                                              f"headland passes {passes:.1f} m at {plan.options.turn_speed:g} m/s)"
                                              if passes else f" at {plan.options.working_speed:g} m/s")
        + f", turn length {plan.length_of('turn') + plan.length_of('transition'):.1f} m, planned time {plan.path.duration:.1f} s",
    ])


def _tightest(plan: FieldPlan) -> float:
    """The smallest radius of the swaths [m]."""
    kappa = max((max(abs(s.k0), abs(s.k1)) for s in plan.segments if s.kind == "swath"), default=0.0)
    return 1.0 / kappa if kappa > 0.0 else math.inf


def passes_summary(plan: FieldPlan) -> list[str]:
    if not getattr(plan, "passes", 0):
        return []
    ring = plan.options.width - plan.options.overlap
    worked = plan.passes * ring
    order = "before the swaths, the outermost first" if plan.passes_first else "after the swaths"
    lines = [f"headland passes {plan.passes} {order}: {plan.length_of('headland'):.1f} m at the turn speed "
             f"{plan.options.turn_speed:g} m/s, working a "
             f"{worked:.2f} m ring ({plan.pass_ring.area:.0f} m^2); the corners leave {plan.pass_gaps.area:.1f} m^2 "
             f"unworked; {sum(m.kind == 'loop' for m in plan.manoeuvres)} forward loops"]
    if plan.headland_width > worked + 1e-6:
        lines.append(f"the headland is {plan.headland_width:.2f} m: {plan.headland_width - worked:.2f} m "
                     f"of it inside the passes is not worked (--headland-passes "
                     f"{math.ceil(plan.headland_width / ring - 1e-9)} would)")
    return lines


def plan_guidance(plan: FieldPlan) -> Any:
    """The plan's swaths as an AB guidance line: along the longest swath line (its A and B the
    farthest apart, so a terminal's direction from them is the best known), its spacing."""
    from tractor_path_planner.field_file import GuidanceLine
    from tractor_path_planner.swaths import from_swath_frame

    lines = plan.lines
    line = max((k for k, pieces in enumerate(lines.pieces) if pieces),
               key=lambda k: lines.pieces[k][-1][1] - lines.pieces[k][0][0])
    (x0, _), (_, x1) = lines.pieces[line][0], lines.pieces[line][-1]
    a = from_swath_frame(x0, lines.ys[line], lines.angle)
    b = from_swath_frame(x1, lines.ys[line], lines.angle)
    return GuidanceLine(f"{plan.field.name} swaths {math.degrees(lines.angle):.1f} deg", "GPN1", "AB", a, b,
                        plan.options.spacing)


def write_plan_isoxml(plan: FieldPlan, out_dir: Path) -> Path:
    """``TASKDATA/TASKDATA.XML`` in ``out_dir``: the field, its headland ring and the swaths' AB line."""
    from tractor_path_planner.isoxml_file import write_isoxml

    inner = plan.field.boundary.buffer(-plan.headland_width, join_style="mitre")
    headland = plan.field.boundary.difference(inner) if not inner.is_empty else None
    return write_isoxml(out_dir, plan.field, plan_guidance(plan), headland) / "TASKDATA.XML"
