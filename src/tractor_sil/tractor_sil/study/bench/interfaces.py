"""The bench's command-interfaces section: the paper's controller (ideal world) and the improved
one (rtk) driving the plant through each command interface (docs/real_tractor.md), and the
targets that a driver's interface costs no accuracy against float64's."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from tractor_sil.study.bench.common import SCENARIOS, Target, figure

INTERFACES = ("float64", "ackermann", "twist", "isobus")
TARGET_INTERFACE_RATIO = 1.10  # a driver's interface: figures within 10 % of float64's
ISOBUS_EXTRA_DELAY = 0.0  # [s] told to the improved mode through ISOBUS beyond the profile: none (the controller adds the link's own half period itself, driver_commands.INTERFACE_DELAY)


def command_interfaces(scenarios: tuple[str, ...], log: Callable[[str], None]) -> list[dict[str, Any]]:
    """The paper's controller (ideal world) and the improved one (rtk) against the plant driven
    through each command interface (docs/real_tractor.md); feasible blends, seed 1. Through
    ISOBUS the improved mode is told nothing more (``ISOBUS_EXTRA_DELAY``: 0)."""
    from tractor_common.scenario import load_scenario
    from tractor_sil.analyse.metrics import compute_metrics
    from tractor_sil.config.files import scenario_path
    from tractor_sil.run.runner import Simulation
    from tractor_sil.run.session import prepare_parameters

    rows = []
    for controller, profile in (("paper", None), ("improved", "rtk")):
        for scenario in scenarios:
            for interface in INTERFACES:
                parameters = prepare_parameters(None, scenario_path(scenario), controller=controller, feasible_blends=True,
                                                realism=profile, seed=1)
                for node in ("controller_node", "dynamics_node"):
                    parameters[node]["command_interface"] = interface
                if interface == "isobus":
                    parameters["controller_node"]["improved_actuation_delay"] += ISOBUS_EXTRA_DELAY
                loaded = load_scenario(scenario_path(scenario))
                m = compute_metrics(Simulation(parameters, loaded).run().trace_builder.build(), goal=loaded.waypoints[-1])
                rows.append({"controller": controller, "realism": profile or "ideal", "scenario": scenario,
                             "interface": interface, "path_error": m["path_error"], "reached_goal": m["reached_goal"]})
                log(f"  {controller:8s} {scenario:9s} {interface:9s} path >10s max {m['path_error']['max_after_10s']:.4f} "
                    f"rms {m['path_error']['rms_after_10s']:.4f} m, goal {m['reached_goal']}")
    return rows


def interfaces_section(quick: bool, log: Callable[[str], None]) -> list[dict[str, Any]]:
    log("command interfaces (feasible blends; paper ideal, improved rtk):")
    return command_interfaces(("curve",) if quick else SCENARIOS, log)


def interface_targets(rows: list[dict[str, Any]]) -> list[Target]:
    targets = []
    for row in rows:
        if row["interface"] == "float64":
            continue
        base = next(r for r in rows if r["interface"] == "float64" and r["controller"] == row["controller"]
                    and r["scenario"] == row["scenario"])
        for key in ("max_after_10s", "rms_after_10s"):
            ratio = row["path_error"][key] / base["path_error"][key]
            targets.append(Target(f"{row['controller']} {row['scenario']} via {row['interface']}: {key} over float64's", ratio,
                                  f"<= {TARGET_INTERFACE_RATIO:g}", ratio <= TARGET_INTERFACE_RATIO))
    return targets


def interfaces_markdown(rows: list[dict[str, Any]] | None) -> list[str]:
    lines = [
        "",
        "## Command interfaces (docs/real_tractor.md; feasible blends, seed 1)",
        "",
        "Path error of the true tractor after the first 10 s [m]; the paper's controller in the ideal world, the",
        f"improved one under rtk (through ISOBUS told {ISOBUS_EXTRA_DELAY:g} s more actuation delay).",
        "",
        "| controller | scenario | interface | path max | path RMS | goal |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows or []:
        p = r["path_error"]
        lines.append(f"| {r['controller']} | {r['scenario']} | {r['interface']} | {figure(p['max_after_10s'])} | "
                     f"{figure(p['rms_after_10s'])} | {'yes' if r['reached_goal'] else 'no'} |")
    return lines
