"""Metrics of a covered field, of the true tractor: per swath, per turn, pass to pass, coverage.

Which swath or turn the tractor is working on comes from the plan's structure (the segments a
planned scenario carries, which also travel in the bag's ``/tractor/parameters``): the timed
path gives the reference's arc length at each odometry stamp, so every sample belongs to the
span (swath, turn, transition) its reference is on.

* **cross-track** of a swath: the distance of each of its samples to the planned path around it
  (the swath and its neighbouring spans, so a late exit of the turn counts where it is);
* **turns**: the largest path error while the reference is in the turn, and its duration; for
  a turn that reverses (a K-turn) also the largest error of its forward and of its reverse
  parts (each against its own part of the path, at the same point: the rear axle), the time
  stopped at its cusps and the fastest the tractor reversed (``reverse_speed_max``, m/s);
* **pass to pass**: the gap between neighbouring swaths' true tracks minus the planned spacing,
  at common stations every ``STATION_SPACING`` along the swaths;
* **coverage**: the implement is a bar of the working width across the rear axle (the odometry
  point), lowered on a swath between its planned start and end; the area it sweeps along the
  true track (a flat-capped buffer of the track: the bar stays square to the track) is united
  with shapely and compared with the workable area (inside the headland, outside obstacles).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from shapely.geometry import LineString

from tractor_common.scenario import Scenario
from tractor_path_planner.timed_path import TimedPath, timed_path
from tractor_sil.analyse.metrics import Trace, distance_to_polyline, signed_cross_track

STATION_SPACING = 0.5  # [m] pass-to-pass stations
SKIP_AREA_MIN = 1e-4  # [m^2] slivers below this are numerical noise, not skips
CUSP_STOPPED_SPEED = 0.05  # [m/s] the tractor slower than this in a turn stands at a cusp
DRIVEN_SLACK_M = 0.5  # [m] a reference that came within this of the plan's end drove the whole plan


def reference_distance(path: TimedPath, t: np.ndarray, origin_s: float) -> np.ndarray:
    """The reference's arc length [m] at times ``t`` [s] of a trajectory that started at ``origin_s``."""
    return np.array([path.distance_at(float(tau) - origin_s)[0] for tau in t])


def _span_polyline(path: TimedPath, first: int, last: int) -> np.ndarray:
    rows = [path.segments[k].sample(0.5 if path.segments[k].k0 == path.segments[k].k1 == 0.0 else 0.05)[:, :2]
            for k in range(max(first, 0), min(last, len(path.segments) - 1) + 1)]
    return np.concatenate(rows)


def _stats(values: np.ndarray) -> dict[str, float | None]:
    values = np.abs(values[np.isfinite(values)])
    if values.size == 0:
        return {"max": None, "rms": None, "p95": None}
    return {"max": float(values.max()), "rms": float(math.sqrt(float(np.mean(values * values)))),
            "p95": float(np.percentile(values, 95))}


def swept_area(track: np.ndarray, width: float):  # noqa: ANN201 - a shapely geometry
    """What a bar of ``width`` square to the track sweeps along ``track`` (N, 2)."""
    if len(track) < 2:
        return shapely.Polygon()
    return LineString(track).buffer(0.5 * width, cap_style="flat", join_style="round")


def coverage(swept: list[Any], workable: Any) -> dict[str, float]:
    """Covered and overlapped share of ``workable``, and its skips, from the areas each swath swept."""
    area = workable.area
    parts = [shapely.intersection(s, workable) for s in swept]
    union = shapely.union_all(parts) if parts else shapely.Polygon()
    skips = shapely.difference(workable, union)
    pieces = [g for g in getattr(skips, "geoms", [skips]) if not g.is_empty and g.area > SKIP_AREA_MIN]
    return {
        "covered_pct": 100.0 * union.area / area,
        "overlap_pct": 100.0 * (sum(p.area for p in parts) - union.area) / area,
        "skipped_m2": float(sum(p.area for p in pieces)),
        "largest_skip_m2": float(max((p.area for p in pieces), default=0.0)),
        "skips": len(pieces),
        "_skips_geometry": shapely.union_all(pieces) if pieces else shapely.Polygon(),
        "_covered_geometry": union,
    }


def planned_swept(segments: Any, width: float, starts: Any = None, reached: float = math.inf) -> list[Any]:
    """What the planned swaths (the bar along each swath's line) and headland passes sweep; with
    the segments' arc-length ``starts``, only up to ``reached`` [m]: a swath the reference is on
    up to where it came, a headland pass once all of it has begun."""
    from tractor_path_planner.headland_passes import headland_runs

    segments = list(segments)
    start_of = {id(s): s0 for s, s0 in zip(segments, starts)} if starts is not None else {}
    begun = {id(s) for s in segments if start_of.get(id(s), -math.inf) < reached}
    swept = []
    curved: dict[int, list[np.ndarray]] = {}  # a curved swath (clothoids): its bar along the whole curve
    for s in segments:
        if s.kind != "swath" or id(s) not in begun:
            continue
        if not s.k0 == s.k1 == 0.0:
            left = min(reached - start_of.get(id(s), -math.inf), s.length)
            rows = s.sample(0.5)[:, :2] if left >= s.length else np.column_stack(s.position(np.linspace(0.0, left, 20)))
            curved.setdefault(s.index, []).append(rows)
            continue
        end = s.end()[:2]
        left = reached - start_of.get(id(s), -math.inf)
        if left < s.length:  # the reference is on it
            end = (s.x + left * math.cos(s.yaw), s.y + left * math.sin(s.yaw))
        swept.append(swept_area(np.array([[s.x, s.y], end]), width))
    swept += [swept_area(np.concatenate(rows), width) for rows in curved.values()]
    swept += [swept_area(np.concatenate([s.sample(0.1)[:, :2] for s in run]), width)
              for run in headland_runs(segments) if all(id(s) in begun for s in run)]
    return swept


def planned_coverage(segments: Any, width: float, workable: Any) -> dict[str, Any]:
    """:func:`coverage` of the planned swaths and headland passes (:func:`planned_swept`)."""
    return coverage(planned_swept(segments, width), workable)


def workable_of(field: dict[str, Any]) -> Any:
    """What a plan means to work: inside the headland and out of the obstacles, and with
    headland passes the ring they work too."""
    workable = shapely.from_wkt(field["workable_wkt"])
    if field.get("headland_ring_wkt"):
        workable = shapely.union(workable, shapely.from_wkt(field["headland_ring_wkt"]))
    return workable


def _on_swath(xy: np.ndarray, segment: Any, pad: float = 0.0) -> np.ndarray:
    """Which of ``xy`` lie between the swath's planned start and end (along its line), ``pad`` [m] beyond."""
    c, s = math.cos(segment.yaw), math.sin(segment.yaw)
    along = (xy[:, 0] - segment.x) * c + (xy[:, 1] - segment.y) * s
    return (along >= -pad) & (along <= segment.length + pad)


def _reference_frame(reference: LineString, xy: np.ndarray) -> np.ndarray:
    """(N, 2) rows of ``xy`` in a curved plan's frame: arc length along its smoothed reference and
    signed distance from it (+: left), so pass to pass reads as for straight swaths."""
    if len(xy) == 0:
        return np.zeros((0, 2))
    polyline = np.asarray(reference.coords)
    along = shapely.line_locate_point(reference, shapely.points(xy))
    return np.column_stack([along, signed_cross_track(xy, polyline)])


def _slab(segment: Any, width: float):  # noqa: ANN202 - a shapely polygon
    """The band between the lines square to the swath at its start and end (where the bar is down)."""
    c, s = math.cos(segment.yaw), math.sin(segment.yaw)
    ex, ey = segment.x + segment.length * c, segment.y + segment.length * s
    nx, ny = -s * 2.0 * width, c * 2.0 * width
    return shapely.Polygon([(segment.x + nx, segment.y + ny), (ex + nx, ey + ny), (ex - nx, ey - ny),
                            (segment.x - nx, segment.y - ny)])


def field_metrics(scenario: Scenario, trace: Trace, start_delay: float = 0.0) -> dict[str, Any]:
    """The figures of a covered field (module docstring); ``start_delay`` is the planner's."""
    field = scenario.field or {}
    width = float(field["implement_width"])
    angle = math.radians(float(field.get("angle_deg", 0.0)))
    workable = workable_of(field)
    reference = LineString(field["reference"]) if field.get("swath_pattern") == "curved" else None
    path = timed_path(scenario)
    origin = float(trace.ref_t[0]) + start_delay if trace.ref_t.size else float(trace.t[0])
    s_ref = reference_distance(path, trace.t, origin)
    xy = np.column_stack([trace.x, trace.y])
    spans = path.spans()
    segment_of_span = []
    k = 0
    for _, _, _, s1 in spans:
        first = k
        while k < len(path.segments) and path.starts[k] < s1 - 1e-9:
            k += 1
        segment_of_span.append((first, k - 1))
    speed = true_speed(trace)
    backward = backward_speed(trace)
    swaths, turns, swept, swath_offsets = [], [], [], []
    worked: list[tuple[str, int, dict[str, Any], Any]] = []  # (kind, index, figures, swept area) for an export
    passes: dict[int, list[np.ndarray]] = {}
    turn_time = 0.0
    dt = np.diff(trace.t, append=trace.t[-1])
    reached = float(np.nanmax(s_ref)) if s_ref.size else 0.0  # how far along the plan the reference came [m]
    whole = reached >= path.length - DRIVEN_SLACK_M
    driven = [(span, ends) for span, ends in zip(spans, segment_of_span) if whole or span[2] < reached]
    for (kind, index, s0, s1), (first, last) in driven:
        mask = (s_ref >= s0) & (s_ref < s1) if s1 < path.length else (s_ref >= s0)
        local = _span_polyline(path, first - 1, last + 1)
        errors = distance_to_polyline(xy[mask], local) if mask.any() else np.zeros(0)
        duration = float(dt[mask].sum())
        if kind == "swath":
            segment = path.segments[first]
            stats = _stats(errors)
            swaths.append({"index": index, "length_m": round(s1 - s0, 3), **stats})
            if reference is not None:  # a curved swath: its band and the reference's frame
                planned = _span_polyline(path, first, last)
                near = (s_ref >= s0 - 5.0) & (s_ref <= s1 + 5.0)
                track = xy[near]
                band = LineString(planned).buffer(2.0 * width, cap_style="flat")
                swept.append(shapely.intersection(swept_area(track, width), band))
                swath_offsets.append((float(_reference_frame(reference, planned[:1])[0, 1]),
                                      _reference_frame(reference, track)))
                continue
            # lowered between the swath's planned ends, while the reference is on it or its neighbours
            # (a sample either side, and the swept area cut at the planned ends: samples are
            # a few cm apart at working speed)
            near = (s_ref >= s0 - 5.0) & (s_ref <= s1 + 5.0) & _on_swath(xy, segment, pad=0.5)
            track = xy[near]
            swept.append(shapely.intersection(swept_area(track, width), _slab(segment, width)))
            worked.append(("swath", index, swaths[-1], swept[-1]))
            c, s = math.cos(angle), math.sin(angle)
            frame = np.column_stack([c * track[:, 0] + s * track[:, 1], -s * track[:, 0] + c * track[:, 1]])
            line_y = -s * segment.x + c * segment.y
            swath_offsets.append((line_y, frame))
        elif kind == "headland":  # lowered all along the pass
            passes.setdefault(index, []).append(errors)
            swept.append(swept_area(xy[mask], width))
            worked.append(("headland", index, {"length_m": round(s1 - s0, 3), **_stats(errors)}, swept[-1]))
        else:
            turn_time += duration
            if kind == "turn":
                parts = _turn_by_direction(path, first, last, s_ref, xy, mask, speed, dt, backward)
                worst = _stats(errors)["max"]
                if parts["cusps"]:  # each part against its own path (the parts of a K-turn cross)
                    worst = max((e for e in (parts["max_path_error_forward"], parts["max_path_error_reverse"])
                                 if e is not None), default=worst)
                turns.append({"index": index, "max_path_error": worst, "duration_s": duration, **parts})
    planned = planned_coverage(path.segments, width, workable)
    if not whole:  # a partial run: measured against what the driven part of the plan would cover
        workable = shapely.intersection(workable, shapely.union_all(planned_swept(path.segments, width, path.starts, reached)))
    covered = coverage(swept, workable)
    areas = field_areas(field, swept)
    skips = covered.pop("_skips_geometry")
    covered_area = covered.pop("_covered_geometry")
    planned.pop("_skips_geometry")
    planned.pop("_covered_geometry")
    total = float(trace.t[-1] - trace.t[0])
    worst = max((s["max"] for s in swaths if s["max"] is not None), default=None)
    headland = {"headland_passes": [{"index": k, **_stats(np.concatenate(e))} for k, e in sorted(passes.items())],
                "headland_first": bool(field.get("headland_first", False))} if passes else {}
    counts = {kind: sum(span[0] == kind for span in spans) for kind in ("swath", "turn")}
    return {
        "driven": {"whole_plan": whole, "plan_fraction": min(reached / path.length, 1.0) if path.length else 1.0,
                   "swaths": len(swaths), "swaths_planned": counts["swath"],
                   "turns": len(turns), "turns_planned": counts["turn"]},
        "areas": areas,
        "swaths": swaths,
        **headland,
        "turns": turns,
        "swath_cross_track_max": worst,
        "swath_cross_track_rms": _rms([s["rms"] for s in swaths]),
        "turn_path_error_max": max((t["max_path_error"] for t in turns if t["max_path_error"] is not None), default=None),
        "turn_reverse_path_error_max": max((t["max_path_error_reverse"] for t in turns
                                            if t["max_path_error_reverse"] is not None), default=None),
        "pass_to_pass": pass_to_pass(swath_offsets, width - float(field.get("overlap", 0.0))),
        "coverage": covered,
        "planned_coverage": planned,
        "total_time_s": total,
        "time_in_turns_s": turn_time,
        "field_efficiency": (total - turn_time) / total if total > 0 else None,
        "_skips_geometry": skips,
        "_covered_geometry": covered_area,
        "_worked": worked,
    }


def field_areas(field: dict[str, Any], swept: list[Any]) -> dict[str, float]:
    """The field's own areas [m^2] and what the run worked of the whole field: inside the
    boundary less obstacles, the workable area, the headland outside it (less what headland
    passes work: their ring is part of what the plan works) and the share of the field worked."""
    from shapely.geometry import Polygon

    field_area = Polygon(field["boundary"], [o for o in field.get("obstacles") or []])
    inside = shapely.from_wkt(field["workable_wkt"])
    ring = shapely.from_wkt(field["headland_ring_wkt"]) if field.get("headland_ring_wkt") else shapely.Polygon()
    worked = shapely.intersection(shapely.union_all(swept), field_area) if swept else shapely.Polygon()
    unworked = max(field_area.area - inside.area - ring.area, 0.0)
    return {"field_m2": float(field_area.area), "workable_m2": float(inside.area),
            "headland_passes_m2": float(ring.area), "headland_unworked_m2": float(unworked),
            "worked_of_field_pct": 100.0 * float(worked.area) / field_area.area if field_area.area else 0.0}


def true_speed(trace: Trace) -> np.ndarray:
    """|v| of the measured point [m/s] at each sample, from its positions (the true tractor's
    under a realism profile, not the odometry's noisy speed)."""
    if trace.t.size < 2:
        return np.zeros(trace.t.size)
    step = np.hypot(np.diff(trace.x), np.diff(trace.y)) / np.maximum(np.diff(trace.t), 1e-9)
    return np.append(step, step[-1])


def backward_speed(trace: Trace) -> np.ndarray:
    """How fast the measured point moves backwards [m/s] at each sample: its velocity from its
    positions against its heading (0 while it moves forwards)."""
    if trace.t.size < 2:
        return np.zeros(trace.t.size)
    along = np.diff(trace.x) * np.cos(trace.yaw[:-1]) + np.diff(trace.y) * np.sin(trace.yaw[:-1])
    step = np.maximum(-along, 0.0) / np.maximum(np.diff(trace.t), 1e-9)
    return np.append(step, step[-1])


def _turn_by_direction(path: TimedPath, first: int, last: int, s_ref: np.ndarray, xy: np.ndarray, mask: np.ndarray,
                       speed: np.ndarray, dt: np.ndarray, backward: np.ndarray) -> dict[str, Any]:
    """A turn's path error split into its forward and reverse parts, and its stops at cusps.

    The turn's segments (with the spans either side) are cut where the direction changes;
    each sample is measured against the part its reference is on, so the error of a reverse
    part is the rear axle's distance to the reverse path, like the forward's (the K-turn's
    parts cross each other, so the whole turn's polyline would understate it). The time
    stopped at cusps is the time in the turn with |v| below CUSP_STOPPED_SPEED (in a turn
    the tractor stops only at its cusps)."""
    lo, hi = max(first - 1, 0), min(last + 1, len(path.segments) - 1)
    parts: list[tuple[int, int, int]] = []  # (first segment, last segment, direction)
    for k in range(lo, hi + 1):
        direction = path.segments[k].direction
        if parts and parts[-1][2] == direction:
            parts[-1] = (parts[-1][0], k, direction)
        else:
            parts.append((k, k, direction))
    segment = np.array([path.segment_at(float(s)) for s in s_ref[mask]], dtype=int)
    points, backwards = xy[mask], backward[mask]
    worst = {1: None, -1: None}
    # the true tractor's fastest backwards while its reference is on a reverse part (not its forward
    # arrival at the cusp while the reference already waits there)
    reverse_speed = None
    for a, b, direction in parts:
        own = (segment >= a) & (segment <= b)
        if own.any():
            error = float(distance_to_polyline(points[own], _span_polyline(path, a, b)).max())
            worst[direction] = error if worst[direction] is None else max(worst[direction], error)
            if direction < 0:
                reverse_speed = max(float(backwards[own].max()), reverse_speed or 0.0)
    cusps = sum(1 for k in range(first + 1, last + 1) if path.segments[k].direction != path.segments[k - 1].direction)
    stopped = float(dt[mask][speed[mask] < CUSP_STOPPED_SPEED].sum()) if cusps else 0.0
    return {"max_path_error_forward": worst[1], "max_path_error_reverse": worst[-1], "cusps": cusps,
            "cusp_stop_s": stopped, "reverse_speed_max": reverse_speed}


def _rms(values: list[float | None]) -> float | None:
    v = np.array([x for x in values if x is not None])
    return float(math.sqrt(float(np.mean(v * v)))) if v.size else None


def pass_to_pass(offsets: list[tuple[float, np.ndarray]], spacing: float) -> dict[str, float | None]:
    """Gap between neighbouring swaths' true tracks minus the planned spacing [m]."""
    errors = []
    for (ya, a), (yb, b) in ((p, q) for p in offsets for q in offsets if 0.5 * spacing < q[0] - p[0] < 1.5 * spacing):
        if len(a) < 2 or len(b) < 2:
            continue
        lo, hi = max(a[:, 0].min(), b[:, 0].min()), min(a[:, 0].max(), b[:, 0].max())
        if hi <= lo:
            continue
        stations = np.arange(lo, hi, STATION_SPACING)
        ia, ib = np.argsort(a[:, 0]), np.argsort(b[:, 0])
        gap = np.interp(stations, b[ib, 0], b[ib, 1]) - np.interp(stations, a[ia, 0], a[ia, 1])
        errors.append(gap - (yb - ya))
    if not errors:
        return {"max": None, "rms": None}
    e = np.concatenate(errors)
    return {"max": float(np.abs(e).max()), "rms": float(math.sqrt(float(np.mean(e * e))))}


def summary_lines(figures: dict[str, Any]) -> list[str]:
    """The field figures for the terminal (``tractor-sil run`` and ``report``)."""
    def f(value: Any, digits: int = 3) -> str:
        return "-" if value is None else f"{value:.{digits}f}"

    cov, p2p = figures["coverage"], figures["pass_to_pass"]
    turns = figures["turns"]
    reversing = [t for t in turns if t.get("cusps")]
    extra = []
    if reversing:
        forward = max((t["max_path_error_forward"] for t in reversing if t["max_path_error_forward"] is not None), default=None)
        extra = [f"field: {len(reversing)} turns reverse: path error max forward {f(forward, 4)} m, reverse "
                 f"{f(figures['turn_reverse_path_error_max'], 4)} m; {sum(t['cusps'] for t in reversing)} cusps, "
                 f"{f(sum(t['cusp_stop_s'] for t in reversing) / len(reversing), 1)} s stopped per turn, turn "
                 f"{f(sum(t['duration_s'] for t in reversing) / len(reversing), 1)} s, reversing at up to "
                 f"{f(max(t.get('reverse_speed_max') or 0.0 for t in reversing), 2)} m/s"]
    driven, areas = figures.get("driven"), figures.get("areas")
    head = []
    if driven and not driven["whole_plan"]:
        head.append(f"field: a partial run: {driven['swaths']} of {driven['swaths_planned']} swaths and "
                        f"{driven['turns']} of {driven['turns_planned']} turns driven ({100.0 * driven['plan_fraction']:.1f} % "
                        "of the plan's length); the figures and the coverage are of the driven part")
    if areas:
        extra.append(f"field: {f(areas['field_m2'], 0)} m^2 inside the boundary, workable {f(areas['workable_m2'], 0)} m^2"
                     + (f", headland passes {f(areas['headland_passes_m2'], 0)} m^2" if areas["headland_passes_m2"] else "")
                     + f"; headland left unworked by the plan {f(areas['headland_unworked_m2'], 0)} m^2; "
                       f"worked {f(areas['worked_of_field_pct'])} % of the whole field")
    what = "the driven part's workable area" if driven and not driven["whole_plan"] else "the workable area"
    return head + [
        f"field: {len(figures['swaths'])} swaths, cross-track max {f(figures['swath_cross_track_max'], 4)} rms "
        f"{f(figures['swath_cross_track_rms'], 4)} m; {len(figures['turns'])} turns, path error max "
        f"{f(figures['turn_path_error_max'], 4)} m; pass-to-pass max {f(p2p['max'], 4)} m",
        f"field: covered {f(cov['covered_pct'])} % of {what}, overlap {f(cov['overlap_pct'])} %, skipped {f(cov['skipped_m2'])} m^2 "
        f"(largest {f(cov['largest_skip_m2'])} m^2); {f(figures['time_in_turns_s'], 1)} s of "
        f"{f(figures['total_time_s'], 1)} s in turns, efficiency {f(figures['field_efficiency'])}",
    ] + extra


def public(figures: dict[str, Any]) -> dict[str, Any]:
    """The figures without the geometry kept for the plot (what metrics.json holds)."""
    return {k: v for k, v in figures.items() if not k.startswith("_")}


def add_field_figures(metrics: dict[str, Any], scenario: Scenario | None, trace: Trace, start_delay: float,
                      out_dir: Any = None, plots: bool = True, export: bool = False) -> None:
    """``metrics["field"]`` (and field.png, swaths.png in ``out_dir``) for a planned field's run;
    nothing for any other scenario. ``run`` and ``report`` both call this; with ``export``, the
    covered area per swath as GeoJSON and a shapefile too (:mod:`.field_export`)."""
    if scenario is None or not scenario.segments or not scenario.field or trace.t.size == 0:
        return
    figures = field_metrics(scenario, trace, start_delay)
    metrics["field"] = public(figures)
    if out_dir is not None and plots:
        from tractor_path_planner.segments import Segment
        from tractor_sil.analyse.field_plots import plot_field, plot_swaths

        title = f"{scenario.name}: {metrics.get('controller', '')} controller"
        cov = figures["coverage"]
        plot_field(scenario.field, [Segment(*row) for row in scenario.segments], np.column_stack([trace.x, trace.y]),
                   figures["_skips_geometry"], Path(out_dir) / "field.png", figures["_covered_geometry"],
                   f"{title}: covered {cov['covered_pct']:.2f} %, skipped {cov['skipped_m2']:.2f} m^2")
        plot_swaths(figures, Path(out_dir) / "swaths.png", title)
    if out_dir is not None:
        write_skips(figures["_skips_geometry"], scenario.field, Path(out_dir) / "skips.geojson")
    if out_dir is not None and export:
        from tractor_sil.analyse.field_export import write_covered

        write_covered(figures["_worked"], scenario.field, Path(out_dir))


def write_skips(skips: Any, field: dict[str, Any], path: Any) -> None:
    """The skipped areas as GeoJSON polygons: longitude/latitude when the field has an origin,
    else the odom frame's metres (with a ``crs_note``)."""
    import json

    origin = field.get("origin")
    convert = None
    if origin:
        from tractor_path_planner.field_file import Origin

        convert = Origin(float(origin["lon"]), float(origin["lat"])).to_lonlat
    features = []
    for part in getattr(skips, "geoms", [skips]):
        if part.is_empty or part.area <= SKIP_AREA_MIN:
            continue
        rings = [list(part.exterior.coords)] + [list(r.coords) for r in part.interiors]
        coordinates = [convert(r) if convert else [[round(x, 4), round(y, 4)] for x, y in r] for r in rings]
        features.append({"type": "Feature", "properties": {"kind": "skip", "area_m2": round(part.area, 6)},
                         "geometry": {"type": "Polygon", "coordinates": coordinates}})
    document: dict[str, Any] = {"type": "FeatureCollection", "features": features}
    if convert is None:
        document["crs_note"] = "metric field: coordinates are x, y [m] in the odom frame"
    path.write_text(json.dumps(document) + "\n", encoding="utf-8")
