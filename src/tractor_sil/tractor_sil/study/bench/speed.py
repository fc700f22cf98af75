"""The bench's speed section: the runner's real-time factor recorded and unrecorded, the fuzzy
inference against scikit-fuzzy's, the ``tractor-sil run`` process over its loop, a plant step's
CPU time, the peak memory, the studies of many runs (:mod:`.sweeps`) and where the runner's time
goes (:mod:`.time_shares`); its targets and its table.

Speed figures are ratios against baselines measured in the same run (scikit-fuzzy's
ControlSystem for the fuzzy inference; the unrecorded run for the cost of recording), so they
mean something on a shared, noisy machine. Nothing here is a timed test.
"""

from __future__ import annotations

import math
import resource
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from tractor_sil.study.bench.common import Target, figure
from tractor_sil.study.bench.sweeps import sweep_figures, sweep_markdown, sweep_targets, tuning_figures
from tractor_sil.study.bench.time_shares import profile_breakdown, time_shares_markdown

TARGET_RTF_RECORDED = 500.0
TARGET_RTF_UNRECORDED = 2000.0
TARGET_FUZZY_SPEEDUP = 1000.0
TARGET_PROCESS_OVER_LOOP = 1.3  # `tractor-sil run` process wall time / its simulation loop's


def _runner_rtf(scenario: str, record: bool, repeats: int = 1) -> float:
    """The run's simulated over its loop's wall time, the best of ``repeats`` runs (a shared
    machine's noise only ever slows a run down)."""
    from tractor_sil.run.session import run_scenario

    best = 0.0
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as folder:
            outcome = run_scenario(scenario, out_dir=Path(folder) / "run" if record else None, record=record, plots=False)
        best = max(best, float(outcome.metrics["realtime_factor"]))
    return best


def plant_step_cost(steps: int = 20000, repeats: int = 3) -> tuple[float, float]:
    """CPU time [us] of one 10 ms plant step as the dynamics runs it (:func:`plant_stepper`, RK4
    unrolled on the folded right-hand side) and of the generic :func:`rk4_step` on
    :func:`dynamic_rhs` that it reproduces bit for bit, over the same commands (best of ``repeats``)."""
    from tractor_dynamics.model import PlantParams, TractorState, dynamic_rhs, enforce_limits, plant_stepper, rk4_step

    params, dt = PlantParams(), 0.01
    commands = [(1.5 + 0.5 * math.sin(0.01 * k), 0.3 * math.sin(0.023 * k)) for k in range(steps)]
    fast = plant_stepper(params, dt)

    def generic(state: Any, command: Any) -> Any:
        return enforce_limits(rk4_step(dynamic_rhs, 0.0, state, command, dt, params), command, params)

    def cost(stepper: Callable[[Any, Any], Any]) -> float:
        best = math.inf
        for _ in range(repeats):
            state, started = TractorState(theta=1.0).as_tuple(), time.process_time()
            for command in commands:
                state = stepper(state, command)
            best = min(best, time.process_time() - started)
        return best / steps * 1e6

    return cost(fast), cost(generic)


def process_over_loop(scenario: str) -> tuple[float, float, float]:
    """``tractor-sil run --scenario S`` as a user runs it (a new process: imports, recording,
    metrics, plots): its wall time, its loop's wall time (``metrics.json``), and their ratio."""
    import json
    import subprocess

    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "run"
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "tractor_sil.cli", "run", "--scenario", scenario, "--out", str(out), "--quiet"],
                       check=True, capture_output=True)
        process = time.perf_counter() - start
        loop = float(json.loads((out / "metrics.json").read_text())["wall_time_s"])
    return process, loop, process / loop


def fuzzy_cost(evaluations: int) -> tuple[float, float | None, str]:
    """Microseconds per inference: ours, scikit-fuzzy's ControlSystem (None if not installed)."""
    import numpy as np

    from tractor_fuzzy_pid.fuzzy import infer

    rng = np.random.default_rng(0)
    inputs = [tuple(map(float, p)) for p in rng.uniform(-3.0, 3.0, size=(evaluations, 2))]
    start = time.perf_counter()
    for e, de in inputs:
        infer(e, de)
    ours = (time.perf_counter() - start) / evaluations * 1e6
    import importlib.util

    if importlib.util.find_spec("skfuzzy") is None:
        return ours, None, (
            "scikit-fuzzy comparison skipped: scikit-fuzzy is not installed "
            "(pip install -r requirements-test.txt, as scripts/test.sh does)"
        )
    from tractor_fuzzy_pid.skfuzzy_reference import skfuzzy_infer, skfuzzy_tuner

    simulation = skfuzzy_tuner()
    sample = inputs[: max(20, evaluations // 500)]
    start = time.perf_counter()
    for e, de in sample:
        skfuzzy_infer(simulation, e, de)
    theirs = (time.perf_counter() - start) / len(sample) * 1e6
    return ours, theirs, ""


def peak_rss_mb() -> float:
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / 1024.0 if sys.platform != "darwin" else peak / 1024.0 / 1024.0


def speed_section(quick: bool, log: Callable[[str], None]) -> dict[str, Any]:
    """Every speed figure on the curve (the quick bench, with fewer evaluations, steps, runs and
    trials) or on n_shape."""
    log("speed:")
    speed_scenario = "curve" if quick else "n_shape"
    rtf_unrecorded = _runner_rtf(speed_scenario, record=False, repeats=5)
    rtf_recorded = _runner_rtf(speed_scenario, record=True)
    ours, theirs, note = fuzzy_cost(5000 if quick else 50000)
    process_s, loop_s, overhead = process_over_loop(speed_scenario)
    plant_us, generic_plant_us = plant_step_cost(5000 if quick else 20000)
    sweep = sweep_figures(8 if quick else 40, log)
    tuning = tuning_figures(3 if quick else 50, log)
    breakdown = profile_breakdown(speed_scenario)
    breakdown_unrecorded = profile_breakdown(speed_scenario, record=False)
    speed = {
        "scenario": speed_scenario,
        "rtf_recorded": rtf_recorded,
        "rtf_unrecorded": rtf_unrecorded,
        "recording_cost": rtf_unrecorded / rtf_recorded,
        "fuzzy_us_per_eval": ours,
        "skfuzzy_us_per_eval": theirs,
        "fuzzy_speedup": (theirs / ours) if theirs else None,
        "peak_rss_mb": peak_rss_mb(),
        "process_wall_s": process_s,
        "loop_wall_s": loop_s,
        "process_over_loop": overhead,
        "plant_step_us": plant_us,
        "generic_plant_step_us": generic_plant_us,
        "sweep": sweep,
        "tuning": tuning,
        "time_shares": breakdown,
        "time_shares_unrecorded": breakdown_unrecorded,
        "note": note,
    }
    _log_speed(speed, log)
    return speed


def _log_speed(speed: dict[str, Any], log: Callable[[str], None]) -> None:
    if speed["note"]:
        log(f"  {speed['note']}")
    log(f"  tractor-sil run process {speed['process_wall_s']:.2f} s for a {speed['loop_wall_s']:.2f} s loop "
        f"({speed['process_over_loop']:.2f}x)")
    plant_us, generic_plant_us = speed["plant_step_us"], speed["generic_plant_step_us"]
    log(f"  plant step {plant_us:.2f} us (generic rk4_step {generic_plant_us:.2f} us, {generic_plant_us / plant_us:.1f}x)")
    log(
        f"  runner ({speed['scenario']}): {speed['rtf_unrecorded']:.0f}x real time unrecorded, {speed['rtf_recorded']:.0f}x recorded; "
        f"fuzzy inference {speed['fuzzy_us_per_eval']:.1f} us (scikit-fuzzy {speed['skfuzzy_us_per_eval'] or float('nan'):.0f} us, "
        f"{speed['fuzzy_speedup'] or float('nan'):.0f}x); peak RSS {speed['peak_rss_mb']:.0f} MB"
    )


def speed_targets(speed: dict[str, Any]) -> list[Target]:
    targets = [
        Target("runner RTF, n_shape recorded", speed["rtf_recorded"], f">= {TARGET_RTF_RECORDED:g}x", speed["rtf_recorded"] >= TARGET_RTF_RECORDED),
        Target("runner RTF, n_shape unrecorded", speed["rtf_unrecorded"], f">= {TARGET_RTF_UNRECORDED:g}x", speed["rtf_unrecorded"] >= TARGET_RTF_UNRECORDED),
        *sweep_targets(speed),
        Target("`tractor-sil run` process wall / loop wall", speed["process_over_loop"],
               f"<= {TARGET_PROCESS_OVER_LOOP:g}", speed["process_over_loop"] <= TARGET_PROCESS_OVER_LOOP),
    ]
    ratio = speed.get("fuzzy_speedup")
    if ratio is not None:  # not measured without scikit-fuzzy (the note says so)
        targets.append(Target("fuzzy inference speed-up over scikit-fuzzy", ratio, f">= {TARGET_FUZZY_SPEEDUP:g}x", ratio >= TARGET_FUZZY_SPEEDUP))
    return targets


def speed_markdown(speed: dict[str, Any]) -> list[str]:
    return [
        "",
        "## Speed",
        "",
        "| figure | value |",
        "|---|---|",
        f"| runner real-time factor, {speed['scenario']}, unrecorded | {speed['rtf_unrecorded']:.0f}x |",
        f"| runner real-time factor, {speed['scenario']}, all topics recorded | {speed['rtf_recorded']:.0f}x |",
        f"| cost of recording (unrecorded / recorded RTF) | {speed['recording_cost']:.2f} |",
        f"| fuzzy inference, ours | {speed['fuzzy_us_per_eval']:.1f} us |",
        f"| fuzzy inference, scikit-fuzzy ControlSystem, same rules | {figure(speed['skfuzzy_us_per_eval'], 0)} us |",
        f"| speed-up | {figure(speed['fuzzy_speedup'], 0)}x |",
        f"| peak RSS of the bench process | {speed['peak_rss_mb']:.0f} MB |",
        f"| `tractor-sil run --scenario {speed['scenario']}`: process wall / loop wall | {speed['process_wall_s']:.2f} s / "
        f"{speed['loop_wall_s']:.2f} s = {speed['process_over_loop']:.2f} |",
        *([f"| plant step (10 ms, RK4 unrolled) / generic `rk4_step`, CPU | {speed['plant_step_us']:.2f} us / "
           f"{speed['generic_plant_step_us']:.2f} us = {speed['generic_plant_step_us'] / speed['plant_step_us']:.1f}x faster |"]
          if "plant_step_us" in speed else []),
        *sweep_markdown(speed["sweep"]),
        *time_shares_markdown(speed),
    ]
