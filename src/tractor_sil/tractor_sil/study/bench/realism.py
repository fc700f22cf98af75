"""The bench's realism section: every controller on every scenario (the quick bench: the curve)
under the ``rtk`` and ``field`` profiles, feasible blends, seed 1; the errors of the true tractor
and what its localisation said, and the improved mode's targets under each profile."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from tractor_sil.study.bench.common import CONTROLLERS, SCENARIOS, Target, figure

REALISM_PROFILES = ("rtk", "field")
# The improved mode's targets under the realism profiles (ground truth, after the first 10 s).
REALISM_TARGETS = {"rtk": (0.05, 0.02), "field": (0.15, 0.05)}


def realism(scenarios: tuple[str, ...], log: Callable[[str], None]) -> list[dict[str, Any]]:
    """Every controller on every scenario under each realism profile (feasible blends, seed 1):
    the true tractor's errors (ground truth) and what its localisation said."""
    from tractor_sil.run.session import run_scenario

    rows = []
    for profile in REALISM_PROFILES:
        for scenario in scenarios:
            for controller in CONTROLLERS:
                m = run_scenario(scenario, controller=controller, feasible_blends=True, record=False, plots=False,
                                 realism=profile, seed=1).metrics
                rows.append({"realism": profile, "scenario": scenario, "controller": controller,
                             "path_error": m["path_error"], "sensed_path_error": m["sensed"]["path_error"],
                             "reached_goal": m["reached_goal"], "stale_events": m["controller_stale_events"]})
                log(f"  {profile:5s} {scenario:9s} {controller:12s} path >10s max {m['path_error']['max_after_10s']:.4f} "
                    f"rms {m['path_error']['rms_after_10s']:.4f} m (sensed rms {m['sensed']['path_error']['rms_after_10s']:.4f}),"
                    f" goal {m['reached_goal']}")
    return rows


def realism_section(quick: bool, log: Callable[[str], None]) -> list[dict[str, Any]]:
    log("realism profiles (feasible blends, ground truth):")
    return realism(("curve",) if quick else SCENARIOS, log)


def realism_targets(rows: list[dict[str, Any]]) -> list[Target]:
    targets = []
    for row in rows:
        if row["controller"] != "improved":
            continue
        top, rms = REALISM_TARGETS[row["realism"]]
        e = row["path_error"]
        where = f"{row['realism']} {row['scenario']}: improved"
        targets.append(Target(f"{where} max path error after 10 s", e["max_after_10s"], f"<= {top} m", e["max_after_10s"] <= top))
        targets.append(Target(f"{where} RMS path error after 10 s", e["rms_after_10s"], f"<= {rms} m", e["rms_after_10s"] <= rms))
        targets.append(Target(f"{where} reaches the goal, never stops", float(row["stale_events"]), "goal, 0 stops",
                              row["reached_goal"] and row["stale_events"] == 0))
        if row["realism"] == "rtk":
            for baseline in ("pure_pursuit", "stanley"):
                other = next(r for r in rows if r["realism"] == "rtk" and r["scenario"] == row["scenario"] and r["controller"] == baseline)
                theirs = other["path_error"]["rms_after_10s"]
                targets.append(Target(f"{where} RMS below {baseline} ({theirs:.4f} m)", e["rms_after_10s"], f"< {theirs:.4f} m",
                                      e["rms_after_10s"] < theirs))
    return targets


def realism_markdown(rows: list[dict[str, Any]] | None) -> list[str]:
    lines = [
        "",
        "## Realism profiles (`--realism`, feasible blends, seed 1; docs/plant.md)",
        "",
        "Errors of the true tractor (`/tractor/ground_truth/odom`) after the first 10 s, and in brackets",
        "what its localisation (`/tractor/odom`) said. `ideal` is the accuracy table above.",
        "",
        "| profile | scenario | controller | path max | path RMS | (sensed RMS) | goal |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows or []:
        p, sensed = r["path_error"], r["sensed_path_error"]
        lines.append(f"| {r['realism']} | {r['scenario']} | {r['controller']} | {figure(p['max_after_10s'])} | "
                     f"{figure(p['rms_after_10s'])} | ({figure(sensed['rms_after_10s'])}) | "
                     f"{'yes' if r['reached_goal'] else 'no'} |")
    return lines
