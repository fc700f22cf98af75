"""Studies of many runs, timed for the bench's speed section: a sweep's scaling from 1 to 2 local
workers and its overhead, and the wall and CPU time of a tuning study; their targets and their
rows of the speed table."""

from __future__ import annotations

import math
import os
import resource
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from tractor_sil.study.bench.common import Target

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
    from tractor_sil.study.sweep.results import run_sweep
    from tractor_sil.study.sweep.spec import load_spec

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
    from tractor_sil.study.tune.spec import load_tune_spec
    from tractor_sil.study.tune.study import run_study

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


def sweep_targets(speed: dict[str, Any]) -> list[Target]:
    """The sweep's scaling and overhead, the full bench's tuning study (``--quick`` runs 3 trials)
    and the unrecorded real-time factor of a sweep's run, from the speed section's figures."""
    targets = []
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
    return targets


def sweep_markdown(sweep: dict[str, float]) -> list[str]:
    """The sweep's rows of the speed table."""
    return [
        f"| sweep of {sweep['runs']:.0f} runs, steady throughput: 1 worker / 2 workers | "
        f"{sweep['throughput_1']:.2f} / {sweep['throughput_2']:.2f} runs/s = {sweep['scaling']:.2f}x |",
        f"| the same sweeps' wall time (2 workers: their start-up included); overhead of 1 worker | "
        f"{sweep['wall_1']:.1f} s / {sweep['wall_2']:.1f} s = {sweep['wall_scaling']:.2f}x; "
        f"{sweep['overhead']:.1%} |",
    ]
