"""The bench's curved-swaths section: the curved example field planned with ``--swaths curved``
and driven by the improved mode under ``rtk`` (every swath's max cross-track, coverage), and the
planning time of a real-sized irregular field (14.5 ha, 40 vertices, a pond) against the 60 ha
pentagon's (the fields section's), measured in the same run (process CPU time: the machine is shared)."""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from tractor_sil.study.bench.common import Target, figure

CURVED_FIELD = "curved.yaml"
IRREGULAR_FIELD = "irregular_15ha.yaml"
TARGET_SWATH_MAX = 0.03  # [m] every curved swath's max cross-track, improved under rtk
TARGET_COVERED = 99.5  # [%]
TARGET_PLANNING_S = 2.0  # [s] CPU: plan_field_file of the 15 ha irregular field


def _fields_dir() -> Path:
    from tractor_sil.config.files import config_dir

    return config_dir() / "fields"


def _planning_cpu(field_file: Path | None, repeats: int = 3) -> tuple[float, float, Any]:
    """The least process CPU time [s] of planning a field (``plan_field_file``, as the fields
    section times the 60 ha one), and of writing it (scenario.yaml, plan.geojson, the summary),
    over ``repeats``; ``field_file`` None: the 60 ha pentagon of the fields section."""
    from tractor_path_planner.field_plan import PlanOptions, plan_field
    from tractor_path_planner.field_planner import plan_field_file, tractor_turn_limits
    from tractor_path_planner.plan_files import summary, write_plan
    from tractor_sil.config.parameters import load_parameters
    from tractor_sil.study.bench.fields import sixty_hectares

    planner = load_parameters(None)["planner_node"]
    planning = writing = float("inf")
    plan = None
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as folder:
            started = time.process_time()
            if field_file is None:
                plan = plan_field(sixty_hectares(), PlanOptions(), tractor_turn_limits(planner, PlanOptions().turn_speed))
            else:
                plan = plan_field_file(field_file, PlanOptions(), planner)
            planned = time.process_time()
            write_plan(plan, Path(folder))
            summary(plan)
            planning, writing = min(planning, planned - started), min(writing, time.process_time() - planned)
    return planning, writing, plan


def curved_section(quick: bool, log: Callable[[str], None]) -> dict[str, Any]:
    from tractor_path_planner.field_plan import PlanOptions
    from tractor_path_planner.field_planner import plan_field_file
    from tractor_path_planner.plan_files import write_plan
    from tractor_sil.config.parameters import load_parameters
    from tractor_sil.run.session import run_scenario

    log("curved swaths:")
    entry: dict[str, Any] = {"field": CURVED_FIELD}
    plan = plan_field_file(_fields_dir() / CURVED_FIELD, PlanOptions(), load_parameters(None)["planner_node"],
                           reference="longest-curved")
    tightest = min(1.0 / max(abs(s.k0), abs(s.k1)) for s in plan.segments if s.kind == "swath" and (s.k0 or s.k1))
    entry.update({"swaths": len(plan.swaths), "turns": plan.n_turns, "headland_m": plan.headland_width,
                  "window_m": plan.curved.reference.window, "tightest_radius_m": tightest,
                  "planned_time_s": plan.path.duration})
    log(f"  {CURVED_FIELD}: {len(plan.swaths)} curved swaths, {plan.n_turns} turns, headland {plan.headland_width:.2f} m, "
        f"smoothed over {plan.curved.reference.window:.1f} m, tightest radius {tightest:.1f} m")
    if not quick:
        with tempfile.TemporaryDirectory() as folder:
            scenario = str(write_plan(plan, Path(folder))[0])
            m = run_scenario(scenario, controller="improved", realism="rtk", seed=1, record=False, plots=False).metrics
        f = m["field"]
        entry.update({"reached_goal": m["reached_goal"], "swath_max": f["swath_cross_track_max"],
                      "swath_rms": f["swath_cross_track_rms"], "turn_max": f["turn_path_error_max"],
                      "pass_to_pass_max": f["pass_to_pass"]["max"], "covered_pct": f["coverage"]["covered_pct"],
                      "largest_skip_m2": f["coverage"]["largest_skip_m2"]})
        log(f"  improved, rtk, seed 1: swath cross-track max {entry['swath_max']:.4f} m (rms {entry['swath_rms']:.4f}), "
            f"turns {entry['turn_max']:.4f} m, pass-to-pass {entry['pass_to_pass_max']:.4f} m, covered "
            f"{entry['covered_pct']:.3f} %, goal {m['reached_goal']}")
    repeats = 1 if quick else 3
    irregular, irregular_write, irregular_plan = _planning_cpu(_fields_dir() / IRREGULAR_FIELD, repeats)
    sixty, sixty_write, sixty_plan = _planning_cpu(None, repeats)
    entry.update({"planning_repeats": repeats, "irregular_cpu_s": irregular, "irregular_write_cpu_s": irregular_write,
                  "irregular_swaths": len(irregular_plan.swaths), "irregular_headland_m": irregular_plan.headland_width,
                  "sixty_ha_cpu_s": sixty, "sixty_ha_write_cpu_s": sixty_write, "sixty_ha_swaths": len(sixty_plan.swaths),
                  "sixty_ha_headland_m": sixty_plan.headland_width})
    log(f"  planning, CPU (best of {repeats}; writing it apart): {IRREGULAR_FIELD} {irregular:.2f} s + {irregular_write:.2f} s "
        f"({len(irregular_plan.swaths)} swaths, headland {irregular_plan.headland_width:.2f} m), the 60 ha pentagon "
        f"{sixty:.2f} s + {sixty_write:.2f} s ({len(sixty_plan.swaths)} swaths)")
    return entry


def curved_targets(entry: dict[str, Any] | None) -> list[Target]:
    if entry is None:
        return []
    targets = [Target("planning the 15 ha irregular field (CPU) [s]", entry["irregular_cpu_s"],
                      f"<= {TARGET_PLANNING_S:g} s", entry["irregular_cpu_s"] <= TARGET_PLANNING_S)]
    if "swath_max" in entry:
        targets += [
            Target("curved field, rtk, improved: every swath's max cross-track [m]", entry["swath_max"],
                   f"<= {TARGET_SWATH_MAX:g} m", entry["swath_max"] is not None and entry["swath_max"] <= TARGET_SWATH_MAX),
            Target("curved field, rtk, improved: covered [%]", entry["covered_pct"], f">= {TARGET_COVERED:g} %",
                   entry["covered_pct"] >= TARGET_COVERED and bool(entry["reached_goal"])),
        ]
    return targets


def curved_markdown(entry: dict[str, Any] | None) -> list[str]:
    if entry is None:
        return []
    e = entry
    lines = ["", f"## Curved swaths (`{e['field']}`, `--swaths curved`) and planning speed", "",
             f"{e['swaths']} swaths, {e['turns']} turns, headland {e['headland_m']:.2f} m, the reference smoothed over "
             f"{e['window_m']:.1f} m, tightest swath radius {e['tightest_radius_m']:.1f} m, planned {e['planned_time_s']:.0f} s.", ""]
    if "swath_max" in e:
        lines += ["| improved, rtk, seed 1 | swath max [m] | swath rms [m] | turn max [m] | pass-to-pass max [m] | covered [%] | goal |",
                  "|---|---|---|---|---|---|---|",
                  f"| {e['field']} | {figure(e['swath_max'])} | {figure(e['swath_rms'])} | {figure(e['turn_max'])} | "
                  f"{figure(e['pass_to_pass_max'])} | {e['covered_pct']:.3f} | {'yes' if e['reached_goal'] else 'no'} |", ""]
    lines += [f"| planning, process CPU, best of {e.get('planning_repeats', 3)} | swaths | headland [m] | "
              "plan_field_file [s] | writing scenario.yaml, plan.geojson [s] |",
              "|---|---|---|---|---|",
              f"| {IRREGULAR_FIELD} (14.5 ha, 40 vertices, a pond) | {e['irregular_swaths']} | "
              f"{e['irregular_headland_m']:.2f} | {e['irregular_cpu_s']:.2f} | {e['irregular_write_cpu_s']:.2f} |",
              f"| 60 ha pentagon (the fields section's) | {e['sixty_ha_swaths']} | {e['sixty_ha_headland_m']:.2f} | "
              f"{e['sixty_ha_cpu_s']:.2f} | {e['sixty_ha_write_cpu_s']:.2f} |"]
    return lines
