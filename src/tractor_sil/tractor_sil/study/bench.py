"""``tractor-sil bench``: accuracy of every controller on every scenario, and the speed figures,
measured in one run on one machine, with the targets of the improved mode checked plainly.

Speed figures are ratios against baselines measured in the same run (scikit-fuzzy's
ControlSystem for the fuzzy inference; the unrecorded run for the cost of recording), so they
mean something on a shared, noisy machine. Nothing here is a timed test.
"""

from __future__ import annotations

import datetime
import math
import os
import platform
import resource
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

SCENARIOS = ("straight", "curve", "n_shape")
CONTROLLERS = ("paper", "improved", "pure_pursuit", "stanley")

# Targets of the improved mode (docs/controller.md), all with feasible blends.
TARGET_PATH_AFTER_10S = 0.010  # [m]
TARGET_TIME_AFTER_10S = 0.020  # [m]
TARGET_RTF_RECORDED = 500.0
TARGET_RTF_UNRECORDED = 2000.0
TARGET_FUZZY_SPEEDUP = 1000.0
TARGET_PROCESS_OVER_LOOP = 1.3  # `tractor-sil run` process wall time / its simulation loop's


@dataclass(frozen=True)
class Target:
    name: str
    value: float | None
    limit: str
    met: bool


def machine() -> dict[str, Any]:
    import numpy

    return {
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "date": datetime.datetime.now().isoformat(timespec="seconds"),
    }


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


INTERFACES = ("float64", "ackermann", "twist", "isobus")
TARGET_INTERFACE_RATIO = 1.10  # a driver's interface: figures within 10 % of float64's
ISOBUS_EXTRA_DELAY = 0.0  # [s] told to the improved mode through ISOBUS: none (the bridge leads by half its period, the Smith predictor counts the machine info's age)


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


TARGET_SWEEP_SCALING = 1.7  # throughput of 2 local workers over 1
TARGET_SWEEP_OVERHEAD = 0.05  # sweep wall time beyond the runs' own, over the runs' own (1 worker)
TARGET_RTF_SWEEP_UNRECORDED = 400.0
SETTLED = 4  # finished runs before a sweep's throughput is counted (both workers have started)


def sweep_figures(runs: int, log: Callable[[str], None], repeats: int = 3) -> dict[str, float]:
    """A ``runs``-run sweep (curve and straight, 40 s each) with 1 and with 2 local workers, each
    the best of ``repeats`` (a shared machine's noise only ever slows a sweep down).

    Scaling is the steady throughput, runs per second from the ``SETTLED``-th finished run to
    the last, with 2 workers over 1: what a study of thousands of runs gets. The whole sweep's
    wall times are reported too; with 2 workers theirs includes the workers' start-up (a fresh
    interpreter each, about half a second). Overhead: the fastest 1-worker sweep's wall time
    beyond its runs' own (start, scheduling, writing results and the summary), over the runs' own."""
    from tractor_sil.study.sweep import load_spec, run_sweep

    walls: dict[int, float] = {}
    throughput: dict[int, float] = {}
    own = 0.0
    with tempfile.TemporaryDirectory() as folder:
        spec_path = Path(folder) / "bench.yaml"
        spec_path.write_text(f"name: bench\nscenarios: [straight, curve]\ncontrollers: [paper, improved]\n"
                             f"realism: [rtk]\nrepeats: {max(1, runs // 4)}\nduration: 40.0\n")
        spec = load_spec(spec_path)
        for attempt in range(repeats):
            for workers in (1, 2):
                finished: list[float] = []
                start = time.perf_counter()
                outcome = run_sweep(spec, Path(folder) / f"w{workers}-{attempt}", workers=workers,
                                    progress=lambda row, finished=finished: finished.append(time.perf_counter()))
                wall = time.perf_counter() - start
                settled = finished[SETTLED:]
                throughput[workers] = max(throughput.get(workers, 0.0), (len(settled) - 1) / (settled[-1] - settled[0]))
                if wall < walls.get(workers, math.inf):
                    walls[workers] = wall
                    if workers == 1:
                        own = sum(float(r["run_wall_s"]) for r in outcome.rows)
    figures = {"runs": float(len(outcome.rows)), "wall_1": walls[1], "wall_2": walls[2], "wall_scaling": walls[1] / walls[2],
               "throughput_1": throughput[1], "throughput_2": throughput[2], "scaling": throughput[2] / throughput[1],
               "overhead": (walls[1] - own) / own}
    log(f"  sweep of {len(outcome.rows)} runs: {throughput[1]:.2f} runs/s with 1 worker, {throughput[2]:.2f} with 2 "
        f"({figures['scaling']:.2f}x); whole sweep {walls[1]:.1f} s / {walls[2]:.1f} s ({figures['wall_scaling']:.2f}x, "
        f"start-up included); overhead {figures['overhead']:.1%} of the runs' own {own:.1f} s")
    return figures


TARGET_TUNING_WALL = 600.0  # [s] a 50-trial study of 8 runs of 60 s each, 2 local workers


def tuning_figures(trials: int, log: Callable[[str], None], duration: float = 60.0) -> dict[str, float]:
    """A tuning study of ``trials`` trials of 8 runs of ``duration`` s (pure pursuit's look-ahead under
    the ``field`` profile on the straight and the curve, 4 seeds) with 2 local workers, its
    held-out validation (2 x 8 runs) included. Besides the wall time: the study's wall time over
    its runs' own time shared by the 2 workers (1.0: the workers never wait, and the sampler,
    the journal and the outputs cost nothing), and the CPU time it took: the workers' (the pool's
    processes, ended with the study) and this process's (the sampler, the journal, the outputs).
    On a shared machine the wall time follows the load; the CPU time does not, and
    ``idle_estimate_s`` (the workers' CPU shared by two, plus this process's, which runs while
    they wait) is what the study would take on the machine alone."""
    from tractor_sil.study.tune import load_tune_spec, run_study

    own: list[float] = []
    with tempfile.TemporaryDirectory() as folder:
        spec_path = Path(folder) / "bench_tune.yaml"
        spec_path.write_text(
            f"name: bench_tune\ncontroller: pure_pursuit\ntrials: {trials}\nparameters:\n"
            "  controller_node.baseline_lookahead_min: {low: 0.3, high: 6.0, log: true}\n"
            "  controller_node.baseline_lookahead_gain: {low: 0.0, high: 2.0}\n"
            f"evaluation:\n  scenarios: [straight, curve]\n  realism: [field]\n  repeats: 4\n  duration: {duration}\n")
        spec = load_tune_spec(spec_path)
        children, process = _cpu_s(resource.RUSAGE_CHILDREN), time.process_time()
        start = time.perf_counter()
        outcome = run_study(spec, Path(folder) / "out", workers=2,
                            progress=lambda event, value: own.append(value["run_wall_s"]) if event == "run" else None)
        wall = time.perf_counter() - start
        children, process = _cpu_s(resource.RUSAGE_CHILDREN) - children, time.process_time() - process
    figures = {"trials": float(len(outcome.trials)), "runs": float(len(own)), "wall_s": wall,
               "runs_own_s": sum(own), "wall_over_shared_own": wall / (sum(own) / 2),
               "workers_cpu_s": children, "study_cpu_s": process, "idle_estimate_s": children / 2 + process}
    log(f"  tuning study of {len(outcome.trials)} trials x 8 runs of {duration:g} s (+16 held-out runs), 2 workers: {wall:.0f} s; "
        f"{figures['wall_over_shared_own']:.2f}x the runs' own {sum(own):.0f} s shared by 2 workers; CPU: workers {children:.0f} s "
        f"({children / max(len(own), 1):.2f} s a run), this process {process:.0f} s, so about {figures['idle_estimate_s']:.0f} s "
        f"on the machine alone (load average {os.getloadavg()[0]:.1f} at the end)")
    return figures


def _cpu_s(who: int) -> float:
    usage = resource.getrusage(who)
    return usage.ru_utime + usage.ru_stime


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


# Where the runner's time goes: cProfile's own time per function, summed by the part of the
# system the function belongs to (profiling slows everything about 2x, evenly enough for shares).
COMPONENTS = (
    ("tractor_dynamics/model.py", "plant model (RK4, eqs. 3, 11-14, servo)"),
    ("tractor_fuzzy_pid/fuzzy.py", "fuzzy inference (Table 1)"),
    ("tractor_fuzzy_pid/", "controller (PID, tracking, logic)"),
    ("tractor_path_planner/", "planner (eqs. 15-21)"),
    ("tractor_dynamics/", "dynamics node logic"),
    ("tractor_common/wire.py", "sample wire (values as received)"),
    ("tractor_common/", "message conversion"),
    ("tractor_sil/record/cdr.py", "CDR serialisation"),
    ("rosbags/", "bag writing (rosbags)"),
    ("tractor_sil/analyse/metrics.py", "metrics trace"),
    ("tractor_sil/run/runner.py", "runner loop and bus"),
)


def profile_breakdown(scenario: str, record: bool = True) -> dict[str, float]:
    """Share of the runner's time [0-1] per component, for a recorded (or unrecorded: the
    sample wire) run of ``scenario``."""
    import cProfile
    import pstats

    from tractor_sil.run.session import run_scenario

    profiler = cProfile.Profile()
    with tempfile.TemporaryDirectory() as folder:
        profiler.enable()
        run_scenario(scenario, out_dir=Path(folder) / "run" if record else None, record=record, plots=False)
        profiler.disable()
    stats = pstats.Stats(profiler).stats  # type: ignore[attr-defined]

    def label_of(function: tuple[str, int, str]) -> str | None:
        name = function[0].replace("\\", "/")
        return next((label for key, label in COMPONENTS if key in name), None)

    shares: dict[str, float] = {}
    total = 0.0
    for function, (_, _, own, _, callers) in stats.items():
        total += own
        label = label_of(function)
        if label is not None:
            shares[label] = shares.get(label, 0.0) + own
            continue
        # Builtins, numpy and generated dataclass code: charge their time to whoever called them.
        charged = 0.0
        for caller, (_, _, time_in_call, _) in callers.items():
            caller_label = label_of(caller) or "other (interpreter, numpy, I/O)"
            shares[caller_label] = shares.get(caller_label, 0.0) + time_in_call
            charged += time_in_call
        if own > charged:
            shares["other (interpreter, numpy, I/O)"] = shares.get("other (interpreter, numpy, I/O)", 0.0) + own - charged
    return dict(sorted(((k, v / total) for k, v in shares.items()), key=lambda kv: -kv[1]))


def peak_rss_mb() -> float:
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / 1024.0 if sys.platform != "darwin" else peak / 1024.0 / 1024.0


def check_targets(rows: list[dict[str, Any]], speed: dict[str, Any]) -> list[Target]:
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
    targets.append(Target("runner RTF, n_shape recorded", speed["rtf_recorded"], f">= {TARGET_RTF_RECORDED:g}x", speed["rtf_recorded"] >= TARGET_RTF_RECORDED))
    targets.append(Target("runner RTF, n_shape unrecorded", speed["rtf_unrecorded"], f">= {TARGET_RTF_UNRECORDED:g}x", speed["rtf_unrecorded"] >= TARGET_RTF_UNRECORDED))
    sweep = speed["sweep"]
    targets.append(Target("sweep: 2 workers' throughput over 1 worker's", sweep["scaling"], f">= {TARGET_SWEEP_SCALING:g}x",
                          sweep["scaling"] >= TARGET_SWEEP_SCALING))
    targets.append(Target("sweep: overhead over the runs' own time (1 worker)", sweep["overhead"],
                          f"<= {TARGET_SWEEP_OVERHEAD:.0%}", sweep["overhead"] <= TARGET_SWEEP_OVERHEAD))
    tuning = speed.get("tuning")
    if tuning and tuning["trials"] >= 50:  # the full bench's study (--quick runs 3 trials)
        targets.append(Target("tuning: a 50-trial study of 8 runs of 60 s, 2 workers [s]", tuning["wall_s"],
                              f"<= {TARGET_TUNING_WALL:g} s", tuning["wall_s"] <= TARGET_TUNING_WALL))
        if "idle_estimate_s" in tuning:  # the wall time follows a shared machine's load; its CPU time does not
            targets.append(Target("tuning: the same study on the machine alone, from its CPU time [s]", tuning["idle_estimate_s"],
                                  f"<= {TARGET_TUNING_WALL:g} s", tuning["idle_estimate_s"] <= TARGET_TUNING_WALL))
    targets.append(Target("unrecorded n_shape RTF (a sweep's run)", speed["rtf_unrecorded"], f">= {TARGET_RTF_SWEEP_UNRECORDED:g}x",
                          speed["rtf_unrecorded"] >= TARGET_RTF_SWEEP_UNRECORDED))
    targets.append(Target("`tractor-sil run` process wall / loop wall", speed["process_over_loop"],
                          f"<= {TARGET_PROCESS_OVER_LOOP:g}", speed["process_over_loop"] <= TARGET_PROCESS_OVER_LOOP))
    ratio = speed.get("fuzzy_speedup")
    if ratio is not None:  # not measured without scikit-fuzzy (the note says so)
        targets.append(Target("fuzzy inference speed-up over scikit-fuzzy", ratio, f">= {TARGET_FUZZY_SPEEDUP:g}x", ratio >= TARGET_FUZZY_SPEEDUP))
    return targets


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


def run_bench(quick: bool = False, log: Callable[[str], None] = print) -> dict[str, Any]:
    started = time.perf_counter()
    log("accuracy (dynamic model; every scenario x controller x blend mode):")
    rows = accuracy(SCENARIOS, (True,) if quick else (False, True), log)
    log("realism profiles (feasible blends, ground truth):")
    realism_rows = realism(("curve",) if quick else SCENARIOS, log)
    coverage_seeds = 2 if quick else IDENTIFY_COVERAGE_SEEDS
    log(f"identify (the steering programme under known tractors, seed 1; coverage over seeds 1-{coverage_seeds}):")
    identify = identify_section(log, {"field": IDENTIFY_CASES["field"]} if quick else None, coverage_seeds)
    log("command interfaces (feasible blends; paper ideal, improved rtk):")
    interface_rows = command_interfaces(("curve",) if quick else SCENARIOS, log)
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
    if note:
        log(f"  {note}")
    log(f"  tractor-sil run process {process_s:.2f} s for a {loop_s:.2f} s loop ({overhead:.2f}x)")
    log(f"  plant step {plant_us:.2f} us (generic rk4_step {generic_plant_us:.2f} us, {generic_plant_us / plant_us:.1f}x)")
    log(
        f"  runner ({speed_scenario}): {rtf_unrecorded:.0f}x real time unrecorded, {rtf_recorded:.0f}x recorded; "
        f"fuzzy inference {ours:.1f} us (scikit-fuzzy {theirs or float('nan'):.0f} us, "
        f"{speed['fuzzy_speedup'] or float('nan'):.0f}x); peak RSS {speed['peak_rss_mb']:.0f} MB"
    )
    from tractor_sil.study.field_bench import field_section, field_targets

    fields = field_section(quick, log)
    targets = (check_targets(rows, speed) + realism_targets(realism_rows) + interface_targets(interface_rows)
               + field_targets(fields, Target) + identify_targets(identify))
    paper = [
        {"scenario": r["scenario"], "improved_max": r["path_error"]["max"], "paper_max": p["path_error"]["max"]}
        for r in rows for p in rows
        if r["feasible_blends"] and p["feasible_blends"] and r["scenario"] == p["scenario"]
        and r["controller"] == "improved" and p["controller"] == "paper"
    ]
    result = {
        "machine": machine(),
        "quick": quick,
        "accuracy": rows,
        "realism": realism_rows,
        "identify": identify,
        "command_interfaces": interface_rows,
        "speed": speed,
        "targets": [t.__dict__ for t in targets],
        "versus_paper": paper,
        "fields": fields,
        "bench_wall_time_s": time.perf_counter() - started,
    }
    return result


def _field_lines(result: dict[str, Any]) -> list[str]:
    from tractor_sil.study.field_bench import markdown_lines

    return markdown_lines(result["fields"]) if result.get("fields") else []


def markdown(result: dict[str, Any]) -> str:
    m, speed = result["machine"], result["speed"]

    def f(x: Any, digits: int = 4) -> str:
        return "-" if x is None else f"{x:.{digits}f}"

    lines = [
        "# Benchmarks",
        "",
        "Regenerated by `tractor-sil bench --write-docs` (a full bench; `--quick` never writes this file).",
        "Every figure is from a noise-free simulation: exact state, no latency, no slip, known parameters.",
        f"Machine: Python {m['python']}, numpy {m['numpy']}, {m['platform']}, {m['cpus']} CPUs; run {m['date']}"
        f"{' (quick)' if result['quick'] else ''}; the bench took {result['bench_wall_time_s']:.0f} s.",
        "",
        "## Accuracy (dynamic model, 100 Hz physics, 50 Hz control)",
        "",
        "Path error: distance to the geometric path; time error: distance to the reference of the same instant [m].",
        "",
        "| scenario | blends | controller | path max | path RMS | path max >10 s | path RMS >10 s | time max | time max >10 s | goal | time to goal [s] | max steer rate [rad/s] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in result["accuracy"]:
        p, t = r["path_error"], r["time_error"]
        lines.append(
            f"| {r['scenario']} | {'feasible' if r['feasible_blends'] else 'default'} | {r['controller']} | {f(p['max'])} | "
            f"{f(p['rms'])} | {f(p['max_after_10s'])} | {f(p['rms_after_10s'])} | {f(t['max'])} | {f(t['max_after_10s'])} | "
            f"{'yes' if r['reached_goal'] else 'no'} | {f(r['time_to_goal_s'], 1)} | {f(r['max_steer_rate_used'], 2)} |"
        )
    lines += [
        "",
        "## Realism profiles (`--realism`, feasible blends, seed 1; docs/plant.md)",
        "",
        "Errors of the true tractor (`/tractor/ground_truth/odom`) after the first 10 s, and in brackets",
        "what its localisation (`/tractor/odom`) said. `ideal` is the accuracy table above.",
        "",
        "| profile | scenario | controller | path max | path RMS | (sensed RMS) | goal |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in result.get("realism", []):
        p, sensed = r["path_error"], r["sensed_path_error"]
        lines.append(f"| {r['realism']} | {r['scenario']} | {r['controller']} | {f(p['max_after_10s'])} | {f(p['rms_after_10s'])} | "
                     f"({f(sensed['rms_after_10s'])}) | {'yes' if r['reached_goal'] else 'no'} |")
    lines += [
        "",
        "## Command interfaces (docs/real_tractor.md; feasible blends, seed 1)",
        "",
        "Path error of the true tractor after the first 10 s [m]; the paper's controller in the ideal world, the",
        f"improved one under rtk (through ISOBUS told {ISOBUS_EXTRA_DELAY:g} s more actuation delay).",
        "",
        "| controller | scenario | interface | path max | path RMS | goal |",
        "|---|---|---|---|---|---|",
    ]
    for r in result.get("command_interfaces", []):
        p = r["path_error"]
        lines.append(f"| {r['controller']} | {r['scenario']} | {r['interface']} | {f(p['max_after_10s'])} | "
                     f"{f(p['rms_after_10s'])} | {'yes' if r['reached_goal'] else 'no'} |")
    lines += [
        "",
        "## Speed",
        "",
        "| figure | value |",
        "|---|---|",
        f"| runner real-time factor, {speed['scenario']}, unrecorded | {speed['rtf_unrecorded']:.0f}x |",
        f"| runner real-time factor, {speed['scenario']}, all topics recorded | {speed['rtf_recorded']:.0f}x |",
        f"| cost of recording (unrecorded / recorded RTF) | {speed['recording_cost']:.2f} |",
        f"| fuzzy inference, ours | {speed['fuzzy_us_per_eval']:.1f} us |",
        f"| fuzzy inference, scikit-fuzzy ControlSystem, same rules | {f(speed['skfuzzy_us_per_eval'], 0)} us |",
        f"| speed-up | {f(speed['fuzzy_speedup'], 0)}x |",
        f"| peak RSS of the bench process | {speed['peak_rss_mb']:.0f} MB |",
        f"| `tractor-sil run --scenario {speed['scenario']}`: process wall / loop wall | {speed['process_wall_s']:.2f} s / "
        f"{speed['loop_wall_s']:.2f} s = {speed['process_over_loop']:.2f} |",
        *([f"| plant step (10 ms, RK4 unrolled) / generic `rk4_step`, CPU | {speed['plant_step_us']:.2f} us / "
           f"{speed['generic_plant_step_us']:.2f} us = {speed['generic_plant_step_us'] / speed['plant_step_us']:.1f}x faster |"]
          if "plant_step_us" in speed else []),
        f"| sweep of {speed['sweep']['runs']:.0f} runs, steady throughput: 1 worker / 2 workers | "
        f"{speed['sweep']['throughput_1']:.2f} / {speed['sweep']['throughput_2']:.2f} runs/s = {speed['sweep']['scaling']:.2f}x |",
        f"| the same sweeps' wall time (2 workers: their start-up included); overhead of 1 worker | "
        f"{speed['sweep']['wall_1']:.1f} s / {speed['sweep']['wall_2']:.1f} s = {speed['sweep']['wall_scaling']:.2f}x; "
        f"{speed['sweep']['overhead']:.1%} |",
        "",
        "## Where the runner's time goes",
        "",
        f"cProfile of a {speed['scenario']} run, own time summed by component, recorded (every topic "
        "built as a message, serialised and written) and unrecorded (a sweep's run: the sample wire):",
        "",
        "| component | recorded | unrecorded |",
        "|---|---|---|",
        *[f"| {name} | {share:.0%} | {speed['time_shares_unrecorded'].get(name, 0.0):.0%} |"
          for name, share in speed["time_shares"].items()],
        *_field_lines(result),
        "",
        *identify_markdown(result.get("identify")),
        "## Targets",
        "",
        "| target | measured | limit | met |",
        "|---|---|---|---|",
    ]
    for t in result["targets"]:
        lines.append(f"| {t['name']} | {f(t['value'])} | {t['limit']} | {'yes' if t['met'] else '**no**'} |")
    lines += [
        "",
        "Whole-run maximum path error against the paper's own controller (feasible blends; not a target):",
        "",
        "| scenario | improved | paper |",
        "|---|---|---|",
        *[f"| {v['scenario']} | {f(v['improved_max'])} | {f(v['paper_max'])} |" for v in result["versus_paper"]],
        "",
    ]
    return "\n".join(lines)


# --- identify: recovery of known tractors from their excitation bags (docs/identification.md) ---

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
    from tractor_sil.analyse.identify import identify_bag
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
    from tractor_sil.analyse.identify import RESOLUTION, USEFUL_HALF_WIDTH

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

    from tractor_sil.analyse.identify import CONFIDENCE_Z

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


def identify_section(log: Callable[[str], None], cases: dict[str, dict[str, float]] | None = None,
                     seeds: int = IDENTIFY_COVERAGE_SEEDS) -> dict[str, Any]:
    """The bench's identify section: the recovery table (seed 1), the closed loop on the field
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
