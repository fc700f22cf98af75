"""The bench's fields section (measured): the plans of the example fields and their headland
passes, tracking on the rectangle under the realism profiles, the K-turns of a narrow headland
planned and driven, the planning time of a 60 ha field and the real-time factor of a ~30 min
field run. Its targets and its page: :mod:`.field_report`."""

from __future__ import annotations

import math
import tempfile
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

EXAMPLE_FIELDS = ("rectangle.yaml", "l_shape.yaml", "obstacle.yaml", "irregular.geojson")
TRACKERS = ("improved", "pure_pursuit", "stanley")
LONG_RUN_S = 1800.0  # [s] simulated: a ~30 min field run
K_TURN_HEADLAND = 6.0  # [m] the rectangle's narrow headland: too narrow for a forward turn of this tractor
K_TURN_TRACKERS = ("improved", "pure_pursuit")  # the trackers that reverse (paper and Stanley refuse)
K_TURN_REVERSE_SPEEDS = (0.5, 0.25)  # [m/s] the K-turn plan again with these reverse speeds (default: the turn speed)


def _fields_dir() -> Path:
    from tractor_sil.config.files import config_dir

    return config_dir() / "fields"


def _tractor() -> dict[str, Any]:
    """The default tractor: the planner node's parameters of ``config/tractor.yaml``."""
    from tractor_sil.config.parameters import load_parameters

    return load_parameters(None)["planner_node"]


def _plan(field_file: Path, options: Any, headland_passes: int = 0, headland_first: bool = False) -> Any:
    """The plan of ``field_file`` for the default tractor."""
    from tractor_path_planner.field_planner import plan_field_file

    return plan_field_file(field_file, options, _tractor(), headland_passes, headland_first)


def example_plans(log: Callable[[str], None]) -> list[dict[str, Any]]:
    from tractor_path_planner.field_plan import PlanOptions, outside
    from tractor_sil.analyse.field_metrics import planned_coverage

    rows = []
    for name in EXAMPLE_FIELDS:
        options = PlanOptions()
        plan = _plan(_fields_dir() / name, options)
        out = outside(plan.field, plan.manoeuvres, options.clearance_m)
        planned = planned_coverage(plan.segments, options.width, plan.workable)
        rows.append({"field": name, "swaths": len(plan.swaths), "turns": plan.n_turns,
                     "manoeuvres": len(plan.manoeuvres), "outside": len(out),
                     "headland_m": plan.headland_width, "angle_deg": math.degrees(plan.lines.angle),
                     "planned_covered_pct": planned["covered_pct"], "planned_overlap_pct": planned["overlap_pct"],
                     "planned_time_s": plan.path.duration})
        log(f"  {name:18s} {len(plan.swaths):3d} swaths, {plan.n_turns:3d} turns, {len(out)} outside, headland "
            f"{plan.headland_width:.2f} m, planned coverage {planned['covered_pct']:.3f} %, {plan.path.duration:.0f} s")
    return rows


def tracking(quick: bool, log: Callable[[str], None]) -> list[dict[str, Any]]:
    """Every tracker on the rectangle (3 m implement, 0.05 m overlap) under rtk and field."""
    from tractor_path_planner.field_plan import PlanOptions
    from tractor_path_planner.plan_files import write_plan
    from tractor_sil.run.session import run_scenario

    rows = []
    with tempfile.TemporaryDirectory() as folder:
        plan = _plan(_fields_dir() / "rectangle.yaml", PlanOptions(width=3.0, overlap=0.05))
        scenario = str(write_plan(plan, Path(folder))[0])
        for realism in (("rtk",) if quick else ("rtk", "field")):
            for controller in (("improved",) if quick else TRACKERS):
                m = run_scenario(scenario, controller=controller, realism=realism, seed=1, record=False, plots=False).metrics
                f = m["field"]
                rows.append({"realism": realism, "controller": controller, "reached_goal": m["reached_goal"],
                             "swath_max": f["swath_cross_track_max"], "swath_rms": f["swath_cross_track_rms"],
                             "turn_max": f["turn_path_error_max"], "pass_to_pass_max": f["pass_to_pass"]["max"],
                             "covered_pct": f["coverage"]["covered_pct"], "overlap_pct": f["coverage"]["overlap_pct"],
                             "skipped_m2": f["coverage"]["skipped_m2"], "largest_skip_m2": f["coverage"]["largest_skip_m2"],
                             "field_efficiency": f["field_efficiency"], "total_time_s": f["total_time_s"]})
                log(f"  rectangle {realism:5s} {controller:12s} swath max {f['swath_cross_track_max']:.4f} m, turn max "
                    f"{f['turn_path_error_max']:.4f} m, covered {f['coverage']['covered_pct']:.3f} %, largest skip "
                    f"{f['coverage']['largest_skip_m2']:.3f} m^2, goal {m['reached_goal']}")
    return rows


def turn_times(plan: Any) -> dict[str, Any]:
    """Per headland turn of ``plan`` (planned): mean time [s] from entry to exit, stops at cusps
    included, its length and its reversing [m]."""
    path = plan.path
    spans = [(s0, s1) for kind, _, s0, s1 in path.spans() if kind == "turn"]
    times = [path.time_at(s1) - path.time_at(s0) for s0, s1 in spans]
    n = max(len(spans), 1)
    return {"turns": len(spans), "headland_m": plan.headland_width, "turn_time_s": sum(times) / n,
            "turn_length_m": plan.length_of("turn") / n,
            "reverse_m": sum(s.length for s in plan.segments if s.direction < 0) / n,
            "cusps_per_turn": len(path.cusps) / n,
            "cusp_stop_s": sum(c.t_leave - c.t_arrive for c in path.cusps) / n, "planned_time_s": path.duration}


def k_turns(log: Callable[[str], None]) -> dict[str, Any]:
    """The rectangle with a 6 m headland: the forward turn does not fit (its refusal), K-turns
    do; their turn time against the forward (omega) turns of the auto headland at the same angle."""
    from tractor_path_planner.field_plan import PlanOptions, PlanRefused, outside

    field = _fields_dir() / "rectangle.yaml"
    try:
        _plan(field, PlanOptions(headland_width=K_TURN_HEADLAND))
        forward_refused = ""
    except PlanRefused as refused:
        forward_refused = str(refused)
    options = PlanOptions(headland_width=K_TURN_HEADLAND, allow_reverse=True)
    narrow = _plan(field, options)
    wide = _plan(field, PlanOptions(angle=narrow.lines.angle))  # auto headland, forward turns, same swaths' angle
    k, w = turn_times(narrow), turn_times(wide)
    k["turn_time_s_by_reverse_speed"] = {
        f"{v:g}": turn_times(_plan(field, replace(options, reverse_speed=v)))["turn_time_s"] for v in K_TURN_REVERSE_SPEEDS}
    kinds = sorted({m.kind for m in narrow.manoeuvres if m.kind not in ("straight", "lane change")})
    k.update(kinds=kinds, outside=len(outside(narrow.field, narrow.manoeuvres, options.clearance_m)),
             forward_refused=forward_refused)
    log(f"  rectangle, {K_TURN_HEADLAND:g} m headland, reverse allowed: {k['turns']} turns ({', '.join(kinds)}), "
        f"{k['outside']} outside; forward turn {'refused' if forward_refused else 'FITS'}")
    log(f"  K-turn {k['turn_time_s']:.1f} s, {k['turn_length_m']:.1f} m ({k['reverse_m']:.1f} m reverse, "
        f"{k['cusp_stop_s']:.1f} s stopped at cusps) vs omega {w['turn_time_s']:.1f} s, {w['turn_length_m']:.1f} m "
        f"(headland {w['headland_m']:.2f} m); whole plan {k['planned_time_s']:.0f} s vs {w['planned_time_s']:.0f} s")
    log("  K-turn at reverse speed " + ", ".join(f"{v} m/s {t:.1f} s" for v, t in k["turn_time_s_by_reverse_speed"].items()))
    return {"k_turn": k, "forward": w}


def k_turn_tracking(quick: bool, log: Callable[[str], None]) -> list[dict[str, Any]]:
    """The K-turn plan of the rectangle (6 m headland, 3 m implement, 0.05 m overlap) driven by
    the trackers that reverse, under rtk and field: per turn the forward and reverse parts'
    max path error, the cusps, the swaths as on the forward plan."""
    from tractor_path_planner.field_plan import PlanOptions
    from tractor_path_planner.plan_files import write_plan
    from tractor_sil.run.session import run_scenario

    rows = []
    with tempfile.TemporaryDirectory() as folder:
        plan = _plan(_fields_dir() / "rectangle.yaml", PlanOptions(width=3.0, overlap=0.05, headland_width=K_TURN_HEADLAND,
                                                                         allow_reverse=True))
        scenario = str(write_plan(plan, Path(folder))[0])
        for realism in (("rtk",) if quick else ("rtk", "field")):
            for controller in (("improved",) if quick else K_TURN_TRACKERS):
                m = run_scenario(scenario, controller=controller, realism=realism, seed=1, record=False, plots=False).metrics
                f, cusps = m["field"], m.get("cusps") or {}
                turns = f["turns"]

                def worst(key: str, turns: list[dict[str, Any]] = turns) -> float | None:
                    return max((t[key] for t in turns if t[key] is not None), default=None)

                row = {"realism": realism, "controller": controller, "reached_goal": m["reached_goal"],
                       "swath_max": f["swath_cross_track_max"], "turn_max": f["turn_path_error_max"],
                       "turn_forward_max": worst("max_path_error_forward"), "turn_reverse_max": worst("max_path_error_reverse"),
                       "cusps": cusps.get("passed", 0), "stuck": cusps.get("stuck", 0),
                       "cusp_stop_s": sum(t["cusp_stop_s"] for t in turns) / max(len(turns), 1),
                       "turn_time_s": sum(t["duration_s"] for t in turns) / max(len(turns), 1),
                       "covered_pct": f["coverage"]["covered_pct"], "failed_checks": m["failed_checks"]}
                rows.append(row)
                log(f"  K-turns {realism:5s} {controller:12s} turn max forward {row['turn_forward_max']:.4f} m, reverse "
                    f"{row['turn_reverse_max']:.4f} m; swath max {row['swath_max']:.4f} m; {row['cusps']} cusps, "
                    f"{row['stuck']} stuck, {row['cusp_stop_s']:.1f} s stopped per turn, turn {row['turn_time_s']:.1f} s; "
                    f"goal {m['reached_goal']}")
    return rows


def sixty_hectares() -> Any:
    """An irregular pentagon of 60 ha in the odom frame (a metric field)."""
    from shapely import affinity
    from shapely.geometry import Polygon

    from tractor_path_planner.field_file import Field

    shape = Polygon([(0, 0), (900, -60), (1000, 520), (420, 760), (-80, 560)])
    shape = affinity.scale(shape, math.sqrt(600000.0 / shape.area), math.sqrt(600000.0 / shape.area), origin=(0, 0))
    return Field("sixty_ha", shape, (), None, "<60 ha pentagon>")


def planning_time(log: Callable[[str], None]) -> dict[str, Any]:
    from tractor_path_planner.field_plan import PlanOptions, plan_field
    from tractor_path_planner.field_planner import tractor_turn_limits

    field = sixty_hectares()
    options = PlanOptions()
    started = time.perf_counter()
    plan = plan_field(field, options, tractor_turn_limits(_tractor(), options.turn_speed))
    wall = time.perf_counter() - started
    log(f"  60 ha, auto angle and headland: {wall:.2f} s for {len(plan.swaths)} swaths at "
        f"{math.degrees(plan.lines.angle):.0f} deg, headland {plan.headland_width:.2f} m")
    return {"area_ha": field.boundary.area / 1e4, "wall_s": wall, "swaths": len(plan.swaths)}


def long_run_rtf(log: Callable[[str], None], repeats: int = 3) -> dict[str, Any]:
    """The ~30 min field run's loop real-time factor, the best of ``repeats`` runs of the same plan
    (as the runner's other speed figures: a shared machine's noise only ever slows a run down)."""
    from tractor_path_planner.field_plan import PlanOptions
    from tractor_path_planner.plan_files import write_plan
    from tractor_sil.run.session import prepare_simulation

    with tempfile.TemporaryDirectory() as folder:
        plan = _plan(_fields_dir() / "irregular.geojson", PlanOptions())
        scenario = str(write_plan(plan, Path(folder))[0])
        best = None
        for _ in range(repeats):
            started = time.perf_counter()
            simulation = prepare_simulation(scenario, controller="improved")
            setup = time.perf_counter() - started  # loading and checking: not the run's
            result = simulation.run(None, min(LONG_RUN_S, simulation.default_duration))
            if best is None or result.loop_realtime_factor > best[0].loop_realtime_factor:
                best = (result, setup)
    result, setup = best
    # the loop's real-time factor: set-up, opening the bag and the identity are not the run's speed
    log(f"  irregular field, {result.sim_time_s:.0f} s simulated unrecorded, best of {repeats}: "
        f"{result.loop_realtime_factor:.0f}x real time ({result.loop_wall_time_s:.2f} s for the loop; "
        f"{result.wall_time_s - result.loop_wall_time_s:.2f} s before it in the run and {setup:.2f} s of set-up not counted)")
    return {"sim_time_s": result.sim_time_s, "rtf": result.loop_realtime_factor, "setup_s": setup,
            "run_rtf": result.realtime_factor, "repeats": repeats}


def headland_pass_plans(log: Callable[[str], None]) -> list[dict[str, Any]]:
    """The rectangle and the L with 1 and 2 headland passes, after and before the swaths: what
    the corners leave, and the planned coverage of the whole workable area (swaths' area and
    the passes' ring)."""
    from tractor_path_planner.field_plan import PlanOptions
    from tractor_sil.analyse.field_metrics import planned_coverage

    rows = []
    for name in ("rectangle.yaml", "l_shape.yaml"):
        for passes, first in ((1, False), (2, False), (2, True)):
            options = PlanOptions()
            plan = _plan(_fields_dir() / name, options, headland_passes=passes, headland_first=first)
            workable = plan.workable.union(plan.pass_ring)
            planned = planned_coverage(plan.segments, options.width, workable)
            loops = sum(m.kind == "loop" for m in plan.manoeuvres)
            order = "first" if first else "after"
            rows.append({"field": name, "passes": passes, "order": order, "headland_m": plan.headland_width,
                         "loops": loops, "corner_gaps_m2": plan.pass_gaps.area,
                         "planned_covered_pct": planned["covered_pct"]})
            log(f"  {name:18s} {passes} headland passes ({order}): headland {plan.headland_width:.2f} m, {loops} forward "
                f"loops, corners leave {plan.pass_gaps.area:.1f} m^2, planned coverage {planned['covered_pct']:.3f} %")
    return rows


def field_section(quick: bool, log: Callable[[str], None]) -> dict[str, Any]:
    log("fields:")
    section = {"plans": example_plans(log), "headland_passes": headland_pass_plans(log), "tracking": tracking(quick, log),
               "planning": planning_time(log)}
    section["k_turns"] = k_turns(log)
    section["k_turn_tracking"] = k_turn_tracking(quick, log)
    section["long_run"] = None if quick else long_run_rtf(log)
    return section
