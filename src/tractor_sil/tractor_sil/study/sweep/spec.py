"""A sweep's SPEC file and its runs: the results columns, :class:`SweepSpec` read and
validated by :func:`load_spec`, and :func:`plan`, which expands a SPEC into its :class:`RunSpec` runs
(each draw made from the SPEC's seed and the run's index).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import random
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tractor_common.errors import ConfigError, TractorSilError

AXES = ("scenarios", "controllers", "models", "realism")
KEYS = {"name", "description", *AXES, "feasible_blends", "duration", "repeats", "seed", "parameters",
        "initial_pose", "thresholds", "record", "config"}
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
