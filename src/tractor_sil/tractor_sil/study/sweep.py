"""Sweeps: grid and Monte-Carlo studies of many runs, on local worker processes or a Dask cluster.

A SPEC file (docs/sweeps.md) names the axes -- scenarios, controllers, models, realism
profiles, parameter overrides as lists (a grid) or distributions (Monte-Carlo), initial-pose
perturbations -- and a number of seeded repeats. :func:`plan` expands it into runs, each
identified by its coordinates and seed, with every random draw made from the spec's seed and the
run's index: the same SPEC gives the same runs, row for row, whatever the worker count or engine.

The engines are existing ones: :class:`concurrent.futures.ProcessPoolExecutor` on this machine
(no server), or Dask distributed (``--scheduler tcp://HOST:PORT``: its futures,
``as_completed`` and ``retries`` for lost workers). A run that raises becomes a row with its
error; rows are appended to ``results.csv`` as runs finish, so a killed sweep keeps what it
finished and ``--resume`` runs only the rest.
"""

from __future__ import annotations

import csv
import hashlib
import itertools
import json
import math
import random
import time
import traceback
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from tractor_common.errors import ConfigError, TractorSilError

AXES = ("scenarios", "controllers", "models", "realism")
KEYS = {"name", "description", *AXES, "feasible_blends", "duration", "repeats", "seed", "parameters",
        "initial_pose", "thresholds", "record", "config"}
# What a resumed sweep may change in its SPEC: the thresholds re-evaluate the rows already there
# (every other key changes the runs themselves); the name and the file's path change nothing.
RESUMABLE_CHANGES = ("name", "source", "thresholds")
DISTRIBUTIONS = ("uniform", "normal", "choice")
RECORD_MODES = ("none", "failures", "all")
STATUS_OK, STATUS_FAILED, STATUS_ERROR = "ok", "failed_check", "error"
GOAL_FAILURE = "did not reach the goal"  # how session.failed_checks starts a missed goal

# The columns of results.csv, in order; metrics.json figures are flattened after them.
ID_COLUMNS = ("run_id", "index", "scenario", "controller", "model", "realism", "seed", "overrides")
FIGURES = (
    ("path_max", ("path_error", "max")), ("path_rms", ("path_error", "rms")),
    ("path_max_after_10s", ("path_error", "max_after_10s")), ("path_rms_after_10s", ("path_error", "rms_after_10s")),
    ("time_max", ("time_error", "max")), ("time_rms", ("time_error", "rms")),
    ("time_max_after_10s", ("time_error", "max_after_10s")), ("time_rms_after_10s", ("time_error", "rms_after_10s")),
    ("reached_goal", ("reached_goal",)), ("final_distance_to_goal_m", ("final_distance_to_goal_m",)),
    ("time_to_goal_s", ("time_to_goal_s",)), ("max_steer_rate_used", ("max_steer_rate_used",)),
    ("sim_time_s", ("sim_time_s",)), ("measured_against", ("measured_against",)),
    ("controller_stale_events", ("controller_stale_events",)),
    # a planned field's figures (tractor_sil.field_metrics; empty for other scenarios)
    ("field_swath_max", ("field", "swath_cross_track_max")), ("field_swath_rms", ("field", "swath_cross_track_rms")),
    ("field_turn_max", ("field", "turn_path_error_max")), ("field_pass_to_pass_max", ("field", "pass_to_pass", "max")),
    ("field_covered_pct", ("field", "coverage", "covered_pct")), ("field_overlap_pct", ("field", "coverage", "overlap_pct")),
    ("field_skipped_m2", ("field", "coverage", "skipped_m2")), ("field_largest_skip_m2", ("field", "coverage", "largest_skip_m2")),
    ("field_efficiency", ("field", "field_efficiency")),
)
COLUMNS = ID_COLUMNS + tuple(name for name, _ in FIGURES) + ("run_wall_s", "status", "message")


@dataclass(frozen=True)
class Thresholds:
    max_path_error: float | None = None  # [m] after the first 10 s
    max_time_error: float | None = None  # [m]


@dataclass(frozen=True)
class SweepSpec:
    name: str
    scenarios: tuple[str, ...]
    controllers: tuple[str, ...]
    models: tuple[str, ...]
    realism: tuple[str, ...]
    feasible_blends: bool
    duration: float | None
    repeats: int
    seed: int
    grid: dict[str, tuple[Any, ...]]  # "node.key" -> values
    draws: dict[str, tuple[str, tuple[Any, ...]]]  # "node.key" or "initial_pose.x" -> (distribution, arguments)
    thresholds: Thresholds
    record: str
    source: str = ""
    config: tuple[str, ...] = ()  # parameter files layered on config/tractor.yaml for every run


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: its coordinates, seed and overrides (all JSON-able, for any worker)."""

    run_id: str
    index: int
    scenario: str
    controller: str
    model: str
    realism: str
    seed: int
    overrides: dict[str, Any] = field(default_factory=dict)
    feasible_blends: bool = True
    duration: float | None = None
    thresholds: Thresholds = Thresholds()
    record_dir: str | None = None
    config: tuple[str, ...] = ()


# --- the SPEC file ----------------------------------------------------------------------------


def load_spec(path: Path | str, document: Any = None) -> SweepSpec:
    """Read and validate a SPEC; every problem is one :class:`ConfigError` naming the file and key.
    With ``document``, validate that SPEC already read (a tuning SPEC's ``evaluation`` block),
    ``path`` saying where it is in the messages."""
    from tractor_common.yaml_file import read_yaml
    from tractor_dynamics.model import MODELS
    from tractor_fuzzy_pid.controller_logic import CONTROLLERS
    from tractor_sil.config.files import realism_path, scenario_path
    from tractor_sil.config.parameters import load_parameters

    where = str(path)
    if document is None:
        document = read_yaml(path, "sweep spec", ConfigError)
    if not isinstance(document, dict):
        raise ConfigError(f"{where}: expected a mapping with keys {', '.join(sorted(KEYS))}")
    unknown = sorted(set(map(str, document)) - KEYS)
    if unknown:
        import difflib

        close = difflib.get_close_matches(unknown[0], sorted(KEYS), n=1)
        hint = f"; did you mean '{close[0]}'?" if close else f" (known: {', '.join(sorted(KEYS))})"
        raise ConfigError(f"{where}: unknown key '{unknown[0]}'{hint}")

    def names(key: str, default: Sequence[str], check: Callable[[str], Any]) -> tuple[str, ...]:
        value = document.get(key, list(default))
        if isinstance(value, str):
            value = [value]
        if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
            raise ConfigError(f"{where}: '{key}': expected a non-empty list of names, got {value!r}")
        for item in value:
            check(item)
        return tuple(value)

    def choice_of(options: Sequence[str], key: str) -> Callable[[str], None]:
        def check(item: str) -> None:
            if item not in options:
                raise ConfigError(f"{where}: '{key}': unknown {key.rstrip('s')} '{item}' (expected one of: {', '.join(options)})")

        return check

    def exists(lookup: Callable[[str], Path], key: str) -> Callable[[str], None]:
        def check(item: str) -> None:
            try:
                lookup(item)
            except ConfigError as exc:
                raise ConfigError(f"{where}: '{key}': {exc}") from exc

        return check

    scenarios = names("scenarios", ("n_shape",), exists(scenario_path, "scenarios"))
    controllers = names("controllers", ("paper",), choice_of(CONTROLLERS, "controllers"))
    models = names("models", ("dynamic",), choice_of(MODELS, "models"))
    realism = names("realism", ("ideal",), exists(realism_path, "realism"))
    repeats = document.get("repeats", 1)
    if isinstance(repeats, bool) or not isinstance(repeats, int) or not 1 <= repeats <= 100_000:
        raise ConfigError(f"{where}: 'repeats': expected an integer in [1, 100000], got {repeats!r}")
    seed = document.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"{where}: 'seed': expected an integer >= 0, got {seed!r}")
    duration = document.get("duration")
    if duration is not None and (isinstance(duration, bool) or not isinstance(duration, (int, float))
                                 or not math.isfinite(duration) or duration <= 0):
        raise ConfigError(f"{where}: 'duration': expected a finite number > 0 [s], got {duration!r}")
    feasible = document.get("feasible_blends", True)
    if not isinstance(feasible, bool):
        raise ConfigError(f"{where}: 'feasible_blends': expected a boolean, got {feasible!r}")
    record = document.get("record", "none")
    if record not in RECORD_MODES:
        raise ConfigError(f"{where}: 'record': expected one of {', '.join(RECORD_MODES)}, got {record!r}")

    grid: dict[str, tuple[Any, ...]] = {}
    draws: dict[str, tuple[str, tuple[Any, ...]]] = {}
    parameters = document.get("parameters") or {}
    if not isinstance(parameters, dict):
        raise ConfigError(f"{where}: 'parameters': expected a mapping of node.parameter to a list or a distribution")
    for key, value in parameters.items():
        row = _parameter_spec(str(key), where)
        label = f"{where}: 'parameters.{key}'"
        if isinstance(value, list):
            if not value:
                raise ConfigError(f"{label}: an empty grid (expected at least one value)")
            grid[key] = tuple(row.check(v, label) for v in value)
        else:
            draws[key] = _distribution(value, label, lambda v, s=row, lab=label: s.check(v, lab))
    pose = document.get("initial_pose") or {}
    if not isinstance(pose, dict) or set(pose) - {"x", "y", "yaw"}:
        raise ConfigError(f"{where}: 'initial_pose': expected a mapping of x [m], y [m], yaw [rad] to distributions")
    for key, value in pose.items():
        draws[f"initial_pose.{key}"] = _distribution(value, f"{where}: 'initial_pose.{key}'", _finite)
    thresholds = document.get("thresholds") or {}
    if not isinstance(thresholds, dict) or set(thresholds) - {"max_path_error", "max_time_error"}:
        raise ConfigError(f"{where}: 'thresholds': expected max_path_error and/or max_time_error [m]")
    for key, value in thresholds.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
            raise ConfigError(f"{where}: 'thresholds.{key}': expected a finite number > 0 [m], got {value!r}")
    config = document.get("config") or []
    if isinstance(config, str):
        config = [config]
    if not isinstance(config, list) or not all(isinstance(c, str) for c in config):
        raise ConfigError(f"{where}: 'config': expected a list of parameter files, got {config!r}")
    try:
        load_parameters(config)
    except ConfigError as exc:
        raise ConfigError(f"{where}: 'config': {exc}") from exc
    name = document.get("name", Path(path).stem)
    return SweepSpec(str(name), scenarios, controllers, models, realism, feasible, duration, repeats, seed, grid, draws,
                     Thresholds(thresholds.get("max_path_error"), thresholds.get("max_time_error")), record, where,
                     tuple(config))


def _parameter_spec(key: str, where: str) -> Any:
    """The declaration of a SPEC's parameter key (``NODE.PARAMETER`` or ``/**.PARAMETER``)."""
    from tractor_sil.config.parameters import NODE_PARAMETERS, override_targets

    try:
        node, name = override_targets(key)[0]
    except ConfigError as exc:
        raise ConfigError(f"{where}: 'parameters': {exc}") from exc
    row = next((s for s in NODE_PARAMETERS[node] if s.name == name), None)
    if row is None:
        raise ConfigError(f"{where}: 'parameters': unknown parameter '{key}' (expected NODE.PARAMETER, "
                          f"NODE one of {', '.join(NODE_PARAMETERS)}; `tractor-sil params` lists them)")
    return row


def _finite(value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"expected a finite number, got {value!r}")
    return float(value)


def _distribution(value: Any, label: str, check: Callable[[Any], Any]) -> tuple[str, tuple[Any, ...]]:
    """``{uniform: [low, high]}``, ``{normal: [mean, sigma]}`` or ``{choice: [a, b, ...]}``."""
    if not isinstance(value, dict) or len(value) != 1 or next(iter(value)) not in DISTRIBUTIONS:
        raise ConfigError(f"{label}: expected a list (a grid) or one of {{uniform: [low, high]}}, "
                          f"{{normal: [mean, sigma]}}, {{choice: [values]}}, got {value!r}")
    kind, arguments = next(iter(value.items()))
    if not isinstance(arguments, list) or not arguments:
        raise ConfigError(f"{label}: {kind}: expected a list of arguments, got {arguments!r}")
    if kind in ("uniform", "normal"):
        if len(arguments) != 2 or not all(isinstance(a, (int, float)) and not isinstance(a, bool) and math.isfinite(a)
                                          for a in arguments):
            raise ConfigError(f"{label}: {kind}: expected two finite numbers, got {arguments!r}")
        low, high = map(float, arguments)
        if kind == "uniform" and not low < high:
            raise ConfigError(f"{label}: uniform: expected low < high, got [{low:g}, {high:g}]")
        if kind == "normal" and high <= 0:
            raise ConfigError(f"{label}: normal: expected a sigma > 0, got {high:g}")
        if kind == "uniform":  # both ends must be valid values of the parameter
            for bound in (low, high):
                _checked(check, bound, label)
    else:
        for item in arguments:
            _checked(check, item, label)
    return kind, tuple(arguments)


def _checked(check: Callable[[Any], Any], value: Any, label: str) -> Any:
    try:
        return check(value)
    except (TractorSilError, ValueError) as exc:
        message = str(exc).split(": ")[-1] if isinstance(exc, TractorSilError) else str(exc)
        raise ConfigError(f"{label}: {message}") from exc


# --- the runs ---------------------------------------------------------------------------------


def plan(spec: SweepSpec) -> list[RunSpec]:
    """Every run of the spec, in a fixed order, with its draws made from (spec seed, index)."""

    grid_keys = sorted(spec.grid)
    combos = itertools.product(spec.scenarios, spec.controllers, spec.models, spec.realism,
                               itertools.product(*(spec.grid[k] for k in grid_keys)), range(spec.repeats))
    runs = []
    for index, (scenario, controller, model, realism, grid_values, repeat) in enumerate(combos):
        rng = random.Random(f"{spec.seed}:{index}")
        overrides: dict[str, Any] = dict(zip(grid_keys, grid_values))
        for key in sorted(spec.draws):
            kind, arguments = spec.draws[key]
            if kind == "uniform":
                value: Any = rng.uniform(*arguments)
            elif kind == "normal":
                value = rng.gauss(*arguments)
            else:
                value = rng.choice(arguments)
            if not key.startswith("initial_pose."):  # a normal draw past a parameter's range is clipped to it
                value = _clip(_parameter_spec(key, spec.source), value)
            overrides[key] = value
        seed = spec.seed + repeat
        coordinates = json.dumps([scenario, controller, model, realism, seed, overrides], sort_keys=True)
        run_id = hashlib.sha1(coordinates.encode()).hexdigest()[:12]
        runs.append(RunSpec(run_id, index, scenario, controller, model, realism, seed, overrides,
                            spec.feasible_blends, spec.duration, spec.thresholds, config=spec.config))
    return runs


def _clip(spec: Any, value: Any) -> Any:
    if spec.kind is float and isinstance(value, float):
        low = spec.min_value if spec.min_value is not None else -math.inf
        high = spec.max_value if spec.max_value is not None else math.inf
        return min(max(value, low), high)
    return value


def execute(run: RunSpec) -> dict[str, Any]:
    """One run, unrecorded unless ``record_dir`` is set: its results row. Never raises: an
    error becomes a row with status ``error`` and its one-line message (a worker's function)."""
    start = time.perf_counter()
    row: dict[str, Any] = {
        "run_id": run.run_id, "index": run.index, "scenario": run.scenario, "controller": run.controller,
        "model": run.model, "realism": run.realism, "seed": run.seed,
        "overrides": json.dumps(run.overrides, sort_keys=True),
    }
    try:
        metrics = _simulate(run)
        for name, path in FIGURES:
            value: Any = metrics
            for part in path:
                value = value.get(part) if isinstance(value, dict) else None
            row[name] = value
        failures = metrics.get("failed_checks", [])
        row["status"] = STATUS_FAILED if failures else STATUS_OK
        row["message"] = "; ".join(failures)
    except Exception as exc:  # noqa: BLE001 - a run that raises must never kill the sweep
        row["status"] = STATUS_ERROR
        row["message"] = f"{type(exc).__name__}: {exc}".splitlines()[0] if str(exc) else traceback.format_exc().splitlines()[-1]
    row["run_wall_s"] = time.perf_counter() - start
    return {column: row.get(column) for column in COLUMNS}


def _simulate(run: RunSpec) -> dict[str, Any]:
    from tractor_common.scenario import Pose2D
    from tractor_sil.analyse.checks import Thresholds as RunThresholds
    from tractor_sil.analyse.checks import cusp_summary, failed_checks
    from tractor_sil.analyse.field_metrics import add_field_figures
    from tractor_sil.analyse.metrics import compute_metrics
    from tractor_sil.run.session import prepare_simulation

    parameters = {k: v for k, v in run.overrides.items() if not k.startswith("initial_pose.")}
    pose = {k.partition(".")[2]: float(v) for k, v in run.overrides.items() if k.startswith("initial_pose.")}
    simulation = prepare_simulation(
        run.scenario, config=list(run.config), model=run.model, controller=run.controller,
        feasible_blends=run.feasible_blends,
        realism=run.realism, seed=run.seed, overrides=parameters,
        start_offset=Pose2D(pose.get("x", 0.0), pose.get("y", 0.0), pose.get("yaw", 0.0)) if pose else None,
    )
    duration = run.duration if run.duration is not None else simulation.default_duration
    bag = Path(run.record_dir) / run.run_id / "bag" if run.record_dir else None
    if bag is not None:
        bag.parent.mkdir(parents=True, exist_ok=True)
    trace = simulation.run(bag, duration, status_trace=False).trace_builder.build()
    metrics = compute_metrics(trace, goal=simulation.scenario.waypoints[-1])
    add_field_figures(metrics, simulation.scenario, trace, simulation.planner_config.start_delay, plots=False)
    metrics["controller_stale_events"] = simulation.controller.stale_events
    metrics["controller_final_mode"] = simulation.controller.mode  # a run ended stopped for a missing input fails
    metrics["controller_final_reason"] = simulation.controller.reason
    if simulation.controller.cusps.seen:  # a run stuck at a cusp fails (reversing)
        metrics["cusps"] = cusp_summary(simulation.controller.cusps)
    thresholds = RunThresholds(run.thresholds.max_path_error, run.thresholds.max_time_error)
    metrics["failed_checks"] = failed_checks(metrics, thresholds, duration >= simulation.whole_run_duration)
    return metrics


# --- engines ----------------------------------------------------------------------------------


def local_engine(workers: int) -> Callable[[Sequence[RunSpec]], Iterator[dict[str, Any]]]:
    """Worker processes on this machine (no server): rows as runs finish."""

    def run_all(runs: Sequence[RunSpec]) -> Iterator[dict[str, Any]]:
        if workers <= 1:
            for run in runs:
                yield execute(run)
            return
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        # spawn: workers start clean (no inherited threads or signal handlers), at ~0.5 s each.
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=_start_worker) as pool:
            yield from _pool_results(pool, runs)

    return run_all


def _pool_results(pool: Any, runs: Sequence[RunSpec]) -> Iterator[dict[str, Any]]:
    """Rows as the pool's workers finish them; what is not started yet is cancelled if the
    caller stops early (Ctrl-C)."""
    from concurrent.futures import as_completed

    futures = [pool.submit(execute, run) for run in runs]
    try:
        for future in as_completed(futures):
            yield future.result()
    finally:
        for future in futures:
            future.cancel()


def pooled_engine(workers: int) -> Callable[[Sequence[RunSpec]], Iterator[dict[str, Any]]]:
    """Like :func:`local_engine`, but its worker processes are started once and serve every
    call until ``close()``: for a caller that runs many small batches (a tuning study's trials),
    which would otherwise pay the workers' start for each."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    if workers <= 1:
        return local_engine(1)
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_start_worker)

    def run_all(runs: Sequence[RunSpec]) -> Iterator[dict[str, Any]]:
        yield from _pool_results(pool, runs)

    run_all.close = lambda: pool.shutdown(wait=True, cancel_futures=True)  # type: ignore[attr-defined]
    return run_all


def _start_worker() -> None:
    """Workers ignore Ctrl-C (the sweep process decides, and its finished rows are kept), and
    end with the sweep process however it ends: killed, it leaves no workers behind (they
    would otherwise wait for work forever)."""
    import multiprocessing
    import signal
    import threading

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent = multiprocessing.parent_process()
    if parent is not None:
        threading.Thread(target=_exit_when_gone, args=(parent.sentinel,), name="exit with the sweep", daemon=True).start()


def _exit_when_gone(parent_sentinel: int) -> None:
    import multiprocessing.connection
    import os

    multiprocessing.connection.wait([parent_sentinel])  # ready once the sweep process has ended
    os._exit(1)


def dask_engine(address: str, timeout: float = 10.0) -> Callable[[Sequence[RunSpec]], Iterator[dict[str, Any]]]:
    """A Dask distributed cluster (``dask scheduler`` and ``dask worker`` processes, dask-jobqueue
    on SLURM/PBS, dask-kubernetes): its futures, ``as_completed`` and retries for lost workers."""
    try:
        from distributed import Client, as_completed
    except ImportError as exc:
        raise ConfigError(f"--scheduler {address}: Dask distributed is not installed (pip install distributed)") from exc
    try:
        client = Client(address, timeout=timeout)
    except (OSError, TimeoutError) as exc:
        raise ConfigError(f"--scheduler {address}: cannot reach the Dask scheduler within {timeout:g} s: {exc}") from exc

    def run_all(runs: Sequence[RunSpec]) -> Iterator[dict[str, Any]]:
        if not runs:
            return
        futures = client.map(execute, list(runs), retries=2, pure=False)
        try:
            for future in as_completed(futures):
                yield future.result()
        finally:
            client.cancel(futures)

    run_all.close = client.close  # type: ignore[attr-defined]
    return run_all


# --- results ----------------------------------------------------------------------------------


def read_results(path: Path) -> list[dict[str, str]]:
    """The rows of a results.csv (complete lines only: a killed sweep's last line may be cut)."""
    if not path.exists():
        return []
    with open(path, newline="", encoding="utf-8") as stream:
        text = stream.read()
    lines = text.splitlines(keepends=True)
    if lines and not lines[-1].endswith("\n"):
        lines = lines[:-1]
    return list(csv.DictReader(lines))


def _parse(row: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in row.items():
        if value in ("", None):
            out[key] = None
        elif key in ("index", "seed", "controller_stale_events"):
            out[key] = int(value)
        elif key == "reached_goal":
            out[key] = value in (True, "True")
        elif key in ID_COLUMNS or key in ("status", "message", "measured_against"):
            out[key] = value
        else:
            try:
                out[key] = float(value)
            except (TypeError, ValueError):
                out[key] = value
    return out


@dataclass
class SweepOutcome:
    rows: list[dict[str, Any]]
    ran: int
    skipped: int
    wall_s: float
    out_dir: Path
    interrupted: bool = False


def run_sweep(spec: SweepSpec, out_dir: Path, *, workers: int = 1, scheduler: str | None = None, resume: bool = False,
              progress: Callable[[dict[str, Any]], None] | None = None) -> SweepOutcome:
    """Run every run of ``spec`` not yet in ``out_dir/results.csv`` (with ``resume``); write the
    rows as they finish, then ``results.parquet``, ``summary.md``, ``summary.png``."""
    out_dir = Path(out_dir)
    results = out_dir / "results.csv"
    from tractor_sil.config.options import check_out_dir

    check_out_dir(out_dir, "sweep", ())
    if results.exists() and not resume:
        raise ConfigError(f"{results}: exists already; use --resume to run the rest, or another --out")
    saved = out_dir / "spec.json"
    changed = _check_resumable(spec, saved) if resume and saved.exists() else []
    runs = plan(spec)
    engine = dask_engine(scheduler) if scheduler else local_engine(workers)  # nothing written if unreachable
    out_dir.mkdir(parents=True, exist_ok=True)
    saved.write_text(json.dumps(_spec_json(spec), indent=2) + "\n", encoding="utf-8")
    if "thresholds" in changed:
        _reevaluate(results, spec.thresholds)
    done = {row["run_id"] for row in read_results(results)}
    todo = [run for run in runs if run.run_id not in done]
    if spec.record == "all":
        todo = [_with_record(run, out_dir) for run in todo]
    start = time.perf_counter()
    interrupted = False
    _rewrite_complete(results)
    new_file = not results.exists() or results.stat().st_size == 0
    with open(results, "a", newline="", encoding="utf-8") as stream:
        writer = csv.DictWriter(stream, fieldnames=COLUMNS)
        if new_file:
            writer.writeheader()
            stream.flush()
        try:
            for row in engine(todo):
                writer.writerow(row)
                stream.flush()  # a killed sweep keeps every finished run
                if progress is not None:
                    progress(row)
        except KeyboardInterrupt:
            interrupted = True
    wall = time.perf_counter() - start
    rows = sorted((_parse(r) for r in read_results(results)), key=lambda r: r["index"])
    try:
        if spec.record == "failures" and not interrupted:
            failing_ids = {r["run_id"] for r in rows if r["status"] != STATUS_OK}
            failing = [_with_record(run, out_dir) for run in runs if run.run_id in failing_ids
                       and not (out_dir / "bags" / run.run_id / "bag" / "metadata.yaml").exists()]
            for _ in engine(failing):  # the same engine; deterministic, so each bag is that run
                pass
    except KeyboardInterrupt:
        interrupted = True
    finally:
        getattr(engine, "close", lambda: None)()
    if not interrupted:
        write_summary(spec, rows, out_dir)
    return SweepOutcome(rows, len(rows) - len(done), len(done), wall, out_dir, interrupted)


def _with_record(run: RunSpec, out_dir: Path) -> RunSpec:
    return replace(run, record_dir=str(out_dir / "bags"))


def _rewrite_complete(results: Path) -> None:
    """Drop a partly written last line (a hard kill mid-write) before appending."""
    if not results.exists():
        return
    data = results.read_bytes()
    if data and not data.endswith(b"\n"):
        results.write_bytes(data[: data.rfind(b"\n") + 1])


def _spec_json(spec: SweepSpec) -> dict[str, Any]:
    from dataclasses import asdict

    return json.loads(json.dumps(asdict(spec)))  # as it reads back: lists, string keys


def _check_resumable(spec: SweepSpec, saved: Path) -> list[str]:
    """The keys in which ``spec`` differs from the SPEC the sweep in ``saved``'s folder was run
    with; raises :class:`ConfigError` on one that changes the runs (their rows would mix)."""
    try:
        before = json.loads(saved.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ConfigError(f"{saved}: cannot read the SPEC this sweep was run with: {exc}") from exc
    now = _spec_json(spec)
    changed = sorted(key for key in set(before) | set(now) if before.get(key) != now.get(key)
                     and not (key not in before and not now.get(key)))  # a key added since, left empty
    for key in changed:
        if key not in RESUMABLE_CHANGES:
            raise ConfigError(
                f"{spec.source}: '{key}' differs from the SPEC this sweep was run with ({saved}: {before.get(key)!r}, "
                f"now {now.get(key)!r}); --resume would mix runs of two SPECs: use another --out"
            )
    return changed


def _reevaluate(results: Path, thresholds: Thresholds) -> None:
    """Each row's status under new thresholds (its figures are the same runs'): the goal check
    stays, the threshold checks are made again."""
    from tractor_sil.analyse.checks import Thresholds as RunThresholds
    from tractor_sil.analyse.checks import failed_checks

    rows = read_results(results)
    limits = RunThresholds(thresholds.max_path_error, thresholds.max_time_error)
    for row in rows:
        if row["status"] == STATUS_ERROR:
            continue
        goal = [part for part in row["message"].split("; ") if part.startswith(GOAL_FAILURE)]
        figures = {key: {"max_after_10s": _parse(row)[f"{prefix}_max_after_10s"]}
                   for key, prefix in (("path_error", "path"), ("time_error", "time"))}
        failures = goal + failed_checks({**figures, "reached_goal": True}, limits, full_run=False)
        row["status"] = STATUS_FAILED if failures else STATUS_OK
        row["message"] = "; ".join(failures)
    partial = results.with_suffix(".csv.partial")
    with open(partial, "w", newline="", encoding="utf-8") as stream:
        writer = csv.DictWriter(stream, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    partial.replace(results)


# --- summary ----------------------------------------------------------------------------------


def group_axes(spec: SweepSpec) -> list[str]:
    """The columns a summary groups by: controller, realism and scenario, the model when the
    SPEC varies it, and every grid parameter."""
    return ["controller", "realism", "scenario", *(["model"] if len(spec.models) > 1 else []), *sorted(spec.grid)]


def _scenario_label(scenario: str) -> str:
    """A scenario by its name, whether the SPEC named it or gave its path."""
    from tractor_sil.config.files import resolve_scenario

    try:
        return resolve_scenario(scenario).name
    except TractorSilError:
        return Path(scenario).stem


def _group_key(spec: SweepSpec, row: Mapping[str, Any], labels: dict[str, str]) -> tuple[Any, ...]:
    overrides = row.get("overrides") or {}
    if isinstance(overrides, str):
        overrides = json.loads(overrides)
    if row["scenario"] not in labels:
        labels[row["scenario"]] = _scenario_label(row["scenario"])
    values = {"controller": row["controller"], "realism": row["realism"], "scenario": labels[row["scenario"]],
              "model": row.get("model")}
    return tuple(values[axis] if axis in values else overrides.get(axis) for axis in group_axes(spec))


def summarise(spec: SweepSpec, rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per group of :func:`group_axes` (controller x realism x scenario x every grid axis):
    runs, errors, success rate against the thresholds, mean / p95 / max of the path and time
    errors after the first 10 s."""
    import numpy as np

    axes = group_axes(spec)
    labels: dict[str, str] = {}
    groups: dict[tuple[Any, ...], list[Mapping[str, Any]]] = {}
    for row in rows:
        groups.setdefault(_group_key(spec, row, labels), []).append(row)
    table = []
    for key, members in sorted(groups.items(), key=lambda item: tuple(map(str, item[0]))):
        ok = [r for r in members if r["status"] != STATUS_ERROR and r.get("path_max_after_10s") is not None]
        entry: dict[str, Any] = dict(zip(axes, key))
        entry.update(runs=len(members), errors=len(members) - len(ok),
                     success=sum(r["status"] == STATUS_OK for r in members) / len(members))
        for column in ("path_max_after_10s", "path_rms_after_10s", "time_max_after_10s"):
            values = np.array([r[column] for r in ok], dtype=float)
            entry[column] = {"mean": float(values.mean()), "p95": float(np.percentile(values, 95)),
                             "max": float(values.max())} if values.size else None
        table.append(entry)
    return table


def write_summary(spec: SweepSpec, rows: Sequence[Mapping[str, Any]], out_dir: Path) -> None:
    table = summarise(spec, rows)
    axes = group_axes(spec)
    thresholds = ", ".join(f"{k} {v:g} m" for k, v in spec.thresholds.__dict__.items() if v is not None) or "none"

    def f(stats: Any, key: str) -> str:
        return "-" if stats is None else f"{stats[key]:.4f}"

    if spec.duration is None:
        success = f"the run reached its goal and stayed within the thresholds after the first 10 s ({thresholds})"
    else:
        success = (f"the run stayed within the thresholds after the first 10 s ({thresholds}); its goal is checked "
                   f"only where the {spec.duration:g} s of a run cover the whole scenario")
    lines = [f"# Sweep {spec.name}", "",
             f"{len(rows)} runs ({sum(r['status'] == STATUS_ERROR for r in rows)} errors). Success: {success}. "
             "Errors in metres, after the first 10 s.",
             "", "| " + " | ".join(axes) + " | runs | success | path max: mean | p95 | max | path RMS: mean | p95 | time max: p95 |",
             "|" + "---|" * (len(axes) + 8)]
    for e in table:
        p, rms, t = e["path_max_after_10s"], e["path_rms_after_10s"], e["time_max_after_10s"]
        cells = " | ".join(_cell(e[axis]) for axis in axes)
        lines.append(f"| {cells} | {e['runs']} | {e['success']:.0%} | "
                     f"{f(p, 'mean')} | {f(p, 'p95')} | {f(p, 'max')} | {f(rms, 'mean')} | {f(rms, 'p95')} | {f(t, 'p95')} |")
    (out_dir / "summary.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    _write_parquet(rows, out_dir / "results.parquet")
    _plot_summary(spec, rows, out_dir / "summary.png")


def _cell(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def _write_parquet(rows: Sequence[Mapping[str, Any]], path: Path) -> None:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return  # results.csv has every row; Parquet is for the tools that prefer it
    pq.write_table(pa.Table.from_pylist([dict(r) for r in rows]), path)


def _plot_summary(spec: SweepSpec, rows: Sequence[Mapping[str, Any]], path: Path) -> None:
    from tractor_sil.analyse.plots import DPI, _pyplot

    title = spec.name
    labels_of: dict[str, str] = {}
    groups: dict[str, list[float]] = {}
    for row in rows:
        if row.get("path_max_after_10s") is not None:
            label = "\n".join(_cell(v) for v in _group_key(spec, row, labels_of))
            groups.setdefault(label, []).append(row["path_max_after_10s"])
    if not groups:
        return
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(min(16.0, max(6.0, 0.62 * len(groups))), 5.0))
    labels = sorted(groups)
    ax.boxplot([groups[k] for k in labels])
    ax.set_xticks(range(1, len(labels) + 1), [k.replace("_", "\n", 1) for k in labels], fontsize="x-small")
    ax.set_yscale("log")
    ax.set_ylabel("max path error after 10 s [m]")
    ax.set_title(f"Sweep {title}: {len(rows)} runs")
    ax.grid(True, alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
