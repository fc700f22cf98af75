"""The bench's accuracy section: every controller on every scenario in the noise-free world, in
each blend mode (the quick bench: feasible blends only), the improved mode's targets, and the
whole-run maximum against the paper's own controller (not a target)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from tractor_sil.study.bench.common import CONTROLLERS, SCENARIOS, Target, figure

# Targets of the improved mode (docs/controller.md), all with feasible blends.
TARGET_PATH_AFTER_10S = 0.010  # [m]
TARGET_TIME_AFTER_10S = 0.020  # [m]


def accuracy(scenarios: tuple[str, ...], blend_modes: tuple[bool, ...], log: Callable[[str], None]) -> list[dict[str, Any]]:
    from tractor_sil.run.session import run_scenario

    rows = []
    for scenario in scenarios:
        for feasible in blend_modes:
            for controller in CONTROLLERS:
                m = run_scenario(scenario, controller=controller, feasible_blends=feasible, record=False, plots=False).metrics
                rows.append(
                    {
                        "scenario": scenario,
                        "controller": controller,
                        "feasible_blends": feasible,
                        "path_error": m["path_error"],
                        "time_error": m["time_error"],
                        "reached_goal": m["reached_goal"],
                        "time_to_goal_s": m["time_to_goal_s"],
                        "max_steer_rate_used": m["max_steer_rate_used"],
                    }
                )
                log(
                    f"  {scenario:9s} {'feasible' if feasible else 'default ':8s} {controller:12s} "
                    f"path max {m['path_error']['max']:.4f} >10s {m['path_error']['max_after_10s']:.4f} m, "
                    f"time >10s {m['time_error']['max_after_10s']:.4f} m"
                )
    return rows


def accuracy_section(quick: bool, log: Callable[[str], None]) -> list[dict[str, Any]]:
    log("accuracy (dynamic model; every scenario x controller x blend mode):")
    return accuracy(SCENARIOS, (True,) if quick else (False, True), log)


def accuracy_targets(rows: list[dict[str, Any]]) -> list[Target]:
    """Per scenario, feasible blends: the improved mode's errors after 10 s, and its whole-run
    errors below pure pursuit's and Stanley's."""
    targets: list[Target] = []
    feasible = [r for r in rows if r["feasible_blends"]]
    for scenario in sorted({r["scenario"] for r in feasible}):
        by = {r["controller"]: r for r in feasible if r["scenario"] == scenario}
        improved = by["improved"]
        path = improved["path_error"]["max_after_10s"]
        timing = improved["time_error"]["max_after_10s"]
        targets.append(Target(f"{scenario}: improved max path error after 10 s", path, f"<= {TARGET_PATH_AFTER_10S} m", path <= TARGET_PATH_AFTER_10S))
        targets.append(Target(f"{scenario}: improved max time error after 10 s", timing, f"<= {TARGET_TIME_AFTER_10S} m", timing <= TARGET_TIME_AFTER_10S))
        for baseline in ("pure_pursuit", "stanley"):
            for stat in ("max", "rms"):
                ours, theirs = improved["path_error"][stat], by[baseline]["path_error"][stat]
                targets.append(Target(f"{scenario}: improved whole-run {stat} path error below {baseline} ({theirs:.4f} m)", ours, f"< {theirs:.4f} m", ours < theirs))
    return targets


def versus_paper(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per scenario, feasible blends: the improved mode's whole-run maximum path error and the paper's."""
    return [
        {"scenario": r["scenario"], "improved_max": r["path_error"]["max"], "paper_max": p["path_error"]["max"]}
        for r in rows for p in rows
        if r["feasible_blends"] and p["feasible_blends"] and r["scenario"] == p["scenario"]
        and r["controller"] == "improved" and p["controller"] == "paper"
    ]


def accuracy_markdown(rows: list[dict[str, Any]]) -> list[str]:
    lines = [
        "",
        "## Accuracy (dynamic model, 100 Hz physics, 50 Hz control)",
        "",
        "Path error: distance to the geometric path; time error: distance to the reference of the same instant [m].",
        "",
        "| scenario | blends | controller | path max | path RMS | path max >10 s | path RMS >10 s | time max | time max >10 s | goal | time to goal [s] | max steer rate [rad/s] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        p, t = r["path_error"], r["time_error"]
        lines.append(
            f"| {r['scenario']} | {'feasible' if r['feasible_blends'] else 'default'} | {r['controller']} | {figure(p['max'])} | "
            f"{figure(p['rms'])} | {figure(p['max_after_10s'])} | {figure(p['rms_after_10s'])} | {figure(t['max'])} | "
            f"{figure(t['max_after_10s'])} | {'yes' if r['reached_goal'] else 'no'} | {figure(r['time_to_goal_s'], 1)} | "
            f"{figure(r['max_steer_rate_used'], 2)} |"
        )
    return lines


def versus_paper_markdown(rows: list[dict[str, Any]]) -> list[str]:
    """The comparison with the paper's controller, below the targets (the page's last lines)."""
    return [
        "",
        "Whole-run maximum path error against the paper's own controller (feasible blends; not a target):",
        "",
        "| scenario | improved | paper |",
        "|---|---|---|",
        *[f"| {v['scenario']} | {figure(v['improved_max'])} | {figure(v['paper_max'])} |" for v in rows],
        "",
    ]
