"""The bench's identify section (docs/identification.md): known tractors recovered from their
excitation bags by ``tractor-sil identify`` (the values, their 95 % intervals, the CPU time), the
closed loop on the identified numbers, and how often the intervals held the true value over
seeds; the targets and the page's tables."""

from __future__ import annotations

import math
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from tractor_sil.study.bench.common import SCENARIOS, Target

# Tractors to recover: the field profile, and the field profile's world (noise, slope, mass) with
# other actuators across the ranges a tractor has.
IDENTIFY_CASES: dict[str, dict[str, float]] = {
    "field": {},
    "quick": {"steer_dead_time": 0.03, "steer_lag": 0.05, "steer_backlash": 0.0, "steer_offset": -math.radians(1.0),
              "drive_lag": 0.1},
    "slow": {"steer_dead_time": 0.25, "steer_lag": 0.4, "steer_backlash": math.radians(1.5),
             "steer_offset": math.radians(1.0), "drive_lag": 0.6},
    "worn": {"steer_dead_time": 0.17, "steer_lag": 0.3, "steer_backlash": math.radians(1.0),
             "steer_offset": -math.radians(0.5), "drive_lag": 0.45},
}
# Tolerance of each recovered value: absolute [SI] or, for the lags, relative.
IDENTIFY_TOLERANCE = {"steer_dead_time": (0.020, False), "steer_lag": (0.15, True),
                      "steer_backlash": (math.radians(0.2), False), "steer_offset": (math.radians(0.1), False),
                      "drive_lag": (0.15, True)}
TARGET_IDENTIFY_WALL_S = 10.0  # identify of a 60 s bag
IDENTIFY_COVERAGE_SEEDS = 16  # the bench's coverage study: seeds 1 to this
# Pooled share of the 95 % intervals over those seeds that hold the true value: a calibrated
# interval gives 0.95 (about +-0.015 over 16 seeds); 0.9 is what intervals ~20 % too narrow give.
TARGET_IDENTIFY_COVERAGE = 0.90
MIN_COVERAGE_INTERVALS = 100  # fewer (the quick bench's) make the share too noisy for a target
TARGET_IDENTIFIED_LOOP = 0.10  # path RMS with the identified numbers over that with the true ones, minus 1


def identify_profile(case: dict[str, float], folder: Path, name: str) -> tuple[Path, dict[str, float]]:
    """A realism profile file: the field profile with ``case``'s actuators, and the controller's
    true numbers; returns it and its true actuator values."""
    import yaml

    from tractor_sil.config.files import realism_path
    from tractor_sil.config.realism import load_realism

    field = load_realism(realism_path("field"))
    world = {**field["dynamics_node"], **case}
    numbers = {"improved_actuation_delay": world["steer_dead_time"] + world["steer_lag"],
               "improved_speed_lead": world["drive_lag"] + 0.04}
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump({"dynamics_node": {"ros__parameters": world},
                                    "controller_node": {"ros__parameters": numbers}}), encoding="utf-8")
    return path, {k: float(world[k]) for k in IDENTIFY_TOLERANCE}


def identify_recovery(cases: dict[str, dict[str, float]], folder: Path, log: Callable[[str], None],
                      seed: int = 1) -> list[dict[str, Any]]:
    """For each case: drive the steering programme under it, record, identify; the true and the
    identified values, the intervals and whether each is within its tolerance."""
    from tractor_sil.analyse.identify.pipeline import identify_bag
    from tractor_sil.run.session import run_scenario

    rows = []
    for name, case in cases.items():
        profile, truth = identify_profile(case, folder, name)
        run_scenario("straight", controller="excitation", program="steering", realism=str(profile), seed=seed,
                     out_dir=folder / name, plots=False)
        result = identify_bag(folder / name / "bag", folder / name / "identified", plots=False)
        row: dict[str, Any] = {"case": name, "wall_time_s": result.wall_time_s, "cpu_time_s": result.cpu_time_s,
                               "duration_s": result.duration_s,
                               "profile": str(profile), "identified": str(folder / name / "identified" / "identified.yaml"),
                               "parameters": {}}
        for key, (tolerance, relative) in IDENTIFY_TOLERANCE.items():
            e, true = result.estimates[key], truth[key]
            limit = tolerance * true if relative else tolerance
            ok = e.identified and abs(e.value - true) <= limit and e.low <= true <= e.high
            row["parameters"][key] = {"true": true, "value": e.value, "interval_95": [e.low, e.high],
                                      "within": ok, "tolerance": limit, "reason": e.reason}
        row["nrmse_held_out"] = {fit.name: fit.nrmse_held_out for fit in result.fits}
        rows.append(row)
        log(f"  {name:6s} " + "  ".join(
            f"{k} {p['true']:.4g}->{'-' if p['value'] is None else format(p['value'], '.4g')}{'' if p['within'] else '!'}"
            for k, p in row["parameters"].items()) + f"  ({result.wall_time_s:.1f} s)")
    return rows


def identify_seed_rows(cases: dict[str, dict[str, float]], seeds: Sequence[int],
                      log: Callable[[str], None] = print) -> list[dict[str, Any]]:
    """:func:`identify_recovery`'s rows for each of ``seeds``, each row with its ``seed``."""
    rows = []
    for seed in seeds:
        with tempfile.TemporaryDirectory(prefix="tractor-sil-identify-seeds-") as tmp:
            rows += [{**row, "seed": seed} for row in identify_recovery(cases, Path(tmp), lambda line: None, seed=seed)]
        log(f"  seed {seed} done")
    return rows


def identify_seed_study(cases: dict[str, dict[str, float]], seeds: Sequence[int],
                        log: Callable[[str], None] = print) -> dict[str, dict[str, dict[str, float]]]:
    """The recovery over several seeds (docs/identification.md, section 4): for each case and
    parameter the error in units of its interval's sigma, its mean (with the mean's standard
    error) and spread, and how often the interval held the true value. A bias shows as a mean
    beyond about 2 standard errors, intervals of the wrong width as a spread away from 1."""
    return seed_study_summary(identify_seed_rows(cases, seeds, log))


def at_resolution(key: str, low: float, high: float) -> bool:
    """True for an interval at the optimiser's resolution (identify's floor): the fit of a
    noise-free signal, whose interval says nothing about coverage."""
    from tractor_sil.analyse.identify.estimates import RESOLUTION, USEFUL_HALF_WIDTH

    return 0.5 * (high - low) <= RESOLUTION * USEFUL_HALF_WIDTH[key] * (1.0 + 1e-6)


def interval_coverage(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """How often the 95 % intervals of :func:`identify_seed_rows`' rows held the true value:
    pooled over every interval wider than the optimiser's resolution (nominal 0.95), and the
    seeds on which every interval of every case held it (for k such intervals a seed holds all
    with about 0.95^k, correlated through the noise the cases share)."""
    held = noisy = 0
    whole: dict[int, bool] = {}
    for row in rows:
        for key, p in row["parameters"].items():
            low, high = p["interval_95"]
            inside = p["value"] is not None and low <= p["true"] <= high
            whole[row["seed"]] = whole.get(row["seed"], True) and inside
            if p["value"] is not None and not at_resolution(key, low, high):
                noisy += 1
                held += inside
    seeds = len(whole)
    return {"seeds": seeds, "intervals": noisy, "inside": held, "share": held / noisy if noisy else math.nan,
            "noisy_per_seed": noisy / seeds if seeds else 0.0, "seeds_all_inside": sum(whole.values())}


def seed_study_summary(rows: list[dict[str, Any]]) -> dict[str, dict[str, dict[str, float]]]:
    """:func:`identify_recovery`'s rows of several seeds, summarised per case and parameter."""
    import numpy as np

    from tractor_sil.analyse.identify.estimates import CONFIDENCE_Z

    errors: dict[str, dict[str, list[tuple[float, bool]]]] = {}
    for row in rows:
        for key, p in row["parameters"].items():
            low, high = p["interval_95"]
            if p["value"] is None or high <= low:
                continue
            sigma = (high - low) / (2.0 * CONFIDENCE_Z)
            errors.setdefault(row["case"], {}).setdefault(key, []).append(
                ((p["value"] - p["true"]) / sigma, low <= p["true"] <= high))
    summary: dict[str, dict[str, dict[str, float]]] = {}
    for case, by_key in errors.items():
        for key, values in by_key.items():
            z = np.array([v for v, _ in values])
            spread = float(np.std(z, ddof=1)) if z.size > 1 else math.nan
            summary.setdefault(case, {})[key] = {
                "n": float(z.size), "mean_z": float(z.mean()), "mean_z_se": spread / math.sqrt(z.size),
                "sd_z": spread, "inside": float(sum(inside for _, inside in values))}
    return summary


def identified_closed_loop(identified: Path, truth: Path, log: Callable[[str], None]) -> list[dict[str, Any]]:
    """The improved mode on the paper's scenarios under the true world (``truth``'s dynamics_node)
    with the identified controller numbers, against the true numbers."""
    import yaml

    from tractor_sil.config.realism import load_realism
    from tractor_sil.run.session import run_scenario

    world = load_realism(truth)
    numbers = load_realism(identified)["controller_node"]
    mixed = truth.with_name(truth.stem + "_with_identified_numbers.yaml")
    mixed.write_text(yaml.safe_dump({"dynamics_node": {"ros__parameters": world["dynamics_node"]},
                                     "controller_node": {"ros__parameters": numbers}}), encoding="utf-8")
    rows = []
    for scenario in SCENARIOS:
        rms = {}
        for label, profile in (("true", truth), ("identified", mixed)):
            m = run_scenario(scenario, controller="improved", feasible_blends=True, record=False, plots=False,
                             realism=str(profile), seed=1).metrics
            rms[label] = m["path_error"]["rms_after_10s"]
        ratio = rms["identified"] / rms["true"]
        rows.append({"scenario": scenario, "rms_true_numbers": rms["true"], "rms_identified_numbers": rms["identified"],
                     "ratio": ratio, "numbers": numbers})
        log(f"  closed loop {scenario:9s} rms>10s true numbers {rms['true']:.4f} m, identified {rms['identified']:.4f} m "
            f"({ratio:.3f}x)")
    return rows


def identify_figures(log: Callable[[str], None], cases: dict[str, dict[str, float]] | None = None,
                     seeds: int = IDENTIFY_COVERAGE_SEEDS) -> dict[str, Any]:
    """The identify section's figures: the recovery table (seed 1), the closed loop on the field
    profile's identified numbers, identify's wall time, and the intervals' coverage over seeds
    1 to ``seeds``."""
    cases = cases or IDENTIFY_CASES
    with tempfile.TemporaryDirectory(prefix="tractor-sil-identify-") as tmp:
        folder = Path(tmp)
        recovery = identify_recovery(cases, folder, log)
        field = next((r for r in recovery if r["case"] == "field"), recovery[0])
        loop = identified_closed_loop(Path(field["identified"]), Path(field["profile"]), log)
    rows = [{**row, "seed": 1} for row in recovery] + identify_seed_rows(cases, range(2, seeds + 1), lambda line: None)
    coverage = {**interval_coverage(rows), "summary": seed_study_summary(rows)}
    log(f"  seeds 1-{seeds}: {coverage['inside']} of {coverage['intervals']} intervals held the true value "
        f"({coverage['share']:.1%}); every interval held on {coverage['seeds_all_inside']} of {seeds} seeds")
    return {"recovery": recovery, "closed_loop": loop, "coverage": coverage}


def identify_section(quick: bool, log: Callable[[str], None]) -> dict[str, Any]:
    """The section as the bench runs it: every case over seeds 1-16, or (quick) the field
    profile over seeds 1-2."""
    coverage_seeds = 2 if quick else IDENTIFY_COVERAGE_SEEDS
    log(f"identify (the steering programme under known tractors, seed 1; coverage over seeds 1-{coverage_seeds}):")
    return identify_figures(log, {"field": IDENTIFY_CASES["field"]} if quick else None, coverage_seeds)


def identify_targets(section: dict[str, Any]) -> list[Target]:
    targets = []
    for row in section["recovery"]:
        for key, p in row["parameters"].items():
            targets.append(Target(f"identify {row['case']}: {key} within {p['tolerance']:.3g} and inside its 95 % interval",
                                  p["value"], f"true {p['true']:.4g}", bool(p["within"])))
        # CPU time: the machine is shared, and the wall time waits for the others' processes too.
        targets.append(Target(f"identify {row['case']}: CPU time for a {row['duration_s']:.0f} s bag "
                              f"(wall {row['wall_time_s']:.1f} s)", row["cpu_time_s"], f"<= {TARGET_IDENTIFY_WALL_S:g} s",
                              row["cpu_time_s"] <= TARGET_IDENTIFY_WALL_S))
    coverage = section.get("coverage")
    if coverage and coverage["intervals"] >= MIN_COVERAGE_INTERVALS:
        targets.append(Target(f"identify over seeds 1-{coverage['seeds']}: share of the {coverage['intervals']} 95 % "
                              "intervals (wider than the optimiser's resolution) holding the true value",
                              coverage["share"], f">= {TARGET_IDENTIFY_COVERAGE:g}", coverage["share"] >= TARGET_IDENTIFY_COVERAGE))
    for row in section["closed_loop"]:
        targets.append(Target(f"identify: {row['scenario']} improved with identified numbers, RMS over true numbers'",
                              row["ratio"], f"<= {1 + TARGET_IDENTIFIED_LOOP:g}", row["ratio"] <= 1 + TARGET_IDENTIFIED_LOOP))
    return targets


def identify_markdown(section: dict[str, Any] | None) -> list[str]:
    """The recovery table and the closed loop on identified numbers (docs/identification.md)."""
    if not section:
        return []

    def shown(key: str, value: float | None) -> str:
        if value is None:
            return "-"
        return f"{math.degrees(value):.3f} deg" if key in ("steer_backlash", "steer_offset") else f"{value:.4f} s"

    lines = ["## Identification (`tractor-sil identify` on the steering programme; docs/identification.md)", "",
             "| case | parameter | true | identified | 95 % interval | within |", "|---|---|---|---|---|---|"]
    for row in section["recovery"]:
        for key, p in row["parameters"].items():
            low, high = p["interval_95"]
            lines.append(f"| {row['case']} | {key} | {shown(key, p['true'])} | {shown(key, p['value'])} | "
                         f"{shown(key, low)} .. {shown(key, high)} | {'yes' if p['within'] else '**no**'} |")
    lines += ["", "| case | identify wall [s] | CPU [s] | bag [s] |", "|---|---|---|---|"]
    lines += [f"| {r['case']} | {r['wall_time_s']:.2f} | {r['cpu_time_s']:.2f} | {r['duration_s']:.1f} |"
              for r in section["recovery"]]
    lines += ["", "Improved mode under the field profile, path RMS after 10 s with the identified numbers "
              "and with the true ones:", "", "| scenario | true numbers [m] | identified [m] | ratio |", "|---|---|---|---|"]
    lines += [f"| {r['scenario']} | {r['rms_true_numbers']:.4f} | {r['rms_identified_numbers']:.4f} | {r['ratio']:.3f} |"
              for r in section["closed_loop"]]
    coverage = section.get("coverage")
    if coverage:
        n = coverage["seeds"]
        lines += ["", f"The same programme over seeds 1-{n}: the error in sigmas of its interval (mean, spread) and how "
                  "often the interval held the true value. A calibrated 95 % interval holds it 19 times in 20; a seed "
                  f"holds all {coverage['noisy_per_seed']:.0f} noisy intervals (the drive lag's is the optimiser's resolution, "
                  f"the wheel speed being noise-free) about {0.95 ** coverage['noisy_per_seed']:.0%} of the time.", "",
                  "| case | parameter | mean error / sigma | spread | inside |", "|---|---|---|---|---|"]
        for case, by_key in coverage["summary"].items():
            lines += [f"| {case} | {key} | {s['mean_z']:+.2f} | {s['sd_z']:.2f} | {s['inside']:.0f}/{s['n']:.0f} |"
                      for key, s in by_key.items()]
        lines += ["", f"Pooled: {coverage['inside']} of {coverage['intervals']} intervals held the true value "
                  f"({coverage['share']:.1%}); every interval held on {coverage['seeds_all_inside']} of {n} seeds."]
    return lines + [""]


def identify_page(section: dict[str, Any] | None) -> list[str]:
    """:func:`identify_markdown`'s lines on the bench's page: led by a blank line like every
    section's, without the blank line they end with (the targets' part leads with its own)."""
    lines = identify_markdown(section)
    return ["", *lines[:-1]] if lines else []
