"""A tuning SPEC: the tuned parameters, the evaluation and held-out worlds (sweep SPECs), the
objective and the sampler, read and validated by :func:`load_tune_spec`.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from tractor_common.errors import ConfigError
from tractor_sil.study.sweep.spec import FIGURES, SweepSpec, load_spec

KEYS = {"name", "description", "controller", "parameters", "evaluation", "objective", "validation", "sampler",
        "seed", "trials", "startup_trials", "start_from_defaults"}
SAMPLERS = ("tpe", "cmaes")
# Numeric columns of a results row an objective may use (time_to_goal_s is missing when the goal is).
OBJECTIVE_COLUMNS = tuple(name for name, _ in FIGURES
                          if name not in ("reached_goal", "measured_against", "time_to_goal_s", "sim_time_s"))
STATISTIC = re.compile(r"^(mean|median|max|p([0-9]{1,2}(\.[0-9]+)?))$")
EVALUATION_EXCLUDES = ("controllers", "record")  # the tuning SPEC names the controller; trials are never recorded


@dataclass(frozen=True)
class TunedParameter:
    """One parameter of the search: a float or integer range (log scale, step) or a choice."""

    key: str  # controller_node.NAME
    name: str
    kind: str  # float, int or choice
    low: float | None = None
    high: float | None = None
    log: bool = False
    step: float | None = None
    choices: tuple[Any, ...] = ()

    def suggest(self, trial: Any) -> Any:
        if self.kind == "choice":
            return trial.suggest_categorical(self.name, list(self.choices))
        if self.kind == "int":
            return trial.suggest_int(self.name, int(self.low), int(self.high), step=int(self.step or 1), log=self.log)
        return trial.suggest_float(self.name, self.low, self.high, step=self.step, log=self.log)

    def contains(self, value: Any) -> bool:
        if self.kind == "choice":
            return value in self.choices
        return self.low <= value <= self.high


@dataclass(frozen=True)
class Term:
    column: str
    statistic: str
    weight: float

    @property
    def label(self) -> str:
        return f"{self.statistic}({self.column})"


@dataclass(frozen=True)
class Objective:
    """Minimised: sum of weight x statistic(column over the trial's runs), plus each penalty
    times the share of runs that missed their goal / failed a check."""

    terms: tuple[Term, ...]
    missed_goal: float = 0.0
    failed_check: float = 0.0


@dataclass(frozen=True)
class TuneSpec:
    name: str
    controller: str
    parameters: tuple[TunedParameter, ...]
    evaluation: SweepSpec  # the search worlds, controller set
    validation: SweepSpec  # the same worlds on held-out seeds and draws
    objective: Objective
    sampler: str
    seed: int
    trials: int
    startup_trials: int  # random proposals before the sampler models the objective
    start_from_defaults: bool
    source: str


# --- the SPEC file ----------------------------------------------------------------------------


def load_tune_spec(path: Path) -> TuneSpec:
    """Read and validate a tuning SPEC; every problem is one :class:`ConfigError` naming the file and key."""
    from tractor_common.yaml_file import read_yaml
    from tractor_fuzzy_pid.controller_logic import CONTROLLERS

    where = str(path)
    document = read_yaml(path, "tuning spec", ConfigError)
    if not isinstance(document, dict):
        raise ConfigError(f"{where}: expected a mapping with keys {', '.join(sorted(KEYS))}")
    _refuse_unknown(document, KEYS, where)
    controller = document.get("controller")
    if controller not in CONTROLLERS:
        raise ConfigError(f"{where}: 'controller': expected one of {', '.join(CONTROLLERS)}, got {controller!r}")
    parameters = _parameters(document.get("parameters"), where)
    evaluation_block = document.get("evaluation")
    if not isinstance(evaluation_block, dict):
        raise ConfigError(f"{where}: 'evaluation': expected a mapping of a sweep SPEC's keys (scenarios, realism, "
                          f"repeats, seed, duration, parameters, initial_pose, thresholds)")
    for key in EVALUATION_EXCLUDES:
        if key in evaluation_block:
            raise ConfigError(f"{where}: 'evaluation.{key}': not allowed here (the tuning SPEC's 'controller' names "
                              f"the controller; trials are not recorded)")
    name = str(document.get("name", Path(path).stem))
    evaluation = load_spec(f"{where}: evaluation", {**evaluation_block, "name": name, "controllers": [controller]})
    for parameter in parameters:
        if parameter.key in evaluation.grid or parameter.key in evaluation.draws:
            raise ConfigError(f"{where}: 'parameters.{parameter.key}': also set by 'evaluation.parameters' "
                              f"(a tuned parameter is the search's, not the world's)")
    validation = _validation(document.get("validation") or {}, evaluation, where)
    sampler = document.get("sampler", "tpe")
    if sampler not in SAMPLERS:
        raise ConfigError(f"{where}: 'sampler': expected one of {', '.join(SAMPLERS)}, got {sampler!r}")
    if sampler == "cmaes" and sum(p.kind != "choice" for p in parameters) < 2:
        raise ConfigError(f"{where}: 'sampler': cmaes needs at least two numeric parameters (use tpe for one)")
    seed = _integer(document.get("seed", 0), f"{where}: 'seed'", 0)
    trials = _integer(document.get("trials", 50), f"{where}: 'trials'", 1)
    startup = _integer(document.get("startup_trials", 10), f"{where}: 'startup_trials'", 1)
    start = document.get("start_from_defaults", True)
    if not isinstance(start, bool):
        raise ConfigError(f"{where}: 'start_from_defaults': expected a boolean, got {start!r}")
    objective = _objective(document.get("objective"), where)
    return TuneSpec(name, controller, parameters, evaluation, validation, objective, sampler, seed, trials, startup, start,
                    where)


def _refuse_unknown(document: Mapping[Any, Any], known: set[str], where: str) -> None:
    unknown = sorted(set(map(str, document)) - known)
    if unknown:
        import difflib

        close = difflib.get_close_matches(unknown[0], sorted(known), n=1)
        hint = f"; did you mean '{close[0]}'?" if close else f" (known: {', '.join(sorted(known))})"
        raise ConfigError(f"{where}: unknown key '{unknown[0]}'{hint}")


def _integer(value: Any, label: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ConfigError(f"{label}: expected an integer >= {minimum}, got {value!r}")
    return value


def _number(value: Any, label: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(f"{label}: expected a finite number, got {value!r}")
    return float(value)


def _parameters(block: Any, where: str) -> tuple[TunedParameter, ...]:
    """``controller_node.NAME: {low, high[, log][, step]}`` or ``{choice: [values]}``."""
    from tractor_sil.config.parameters import NODE_PARAMETERS
    from tractor_sil.config.realism import IDENTIFIED_CONTROLLER_PARAMETERS

    if not isinstance(block, dict) or not block:
        raise ConfigError(f"{where}: 'parameters': expected a mapping of controller_node.NAME to "
                          f"{{low: L, high: H}} (optionally log: true, step: S) or {{choice: [values]}}")
    specs = {spec.name: spec for spec in NODE_PARAMETERS["controller_node"]}
    parameters = []
    for key, value in block.items():
        label = f"{where}: 'parameters.{key}'"
        node, _, name = str(key).partition(".")
        if node != "controller_node" or name not in specs:
            raise ConfigError(f"{label}: expected controller_node.NAME, a parameter of `tractor-sil params`")
        if name == "controller":
            raise ConfigError(f"{label}: the controller is the SPEC's 'controller', not a tuned parameter")
        if name in IDENTIFIED_CONTROLLER_PARAMETERS:
            raise ConfigError(f"{label}: identified on the tractor (the realism profile sets it), not tuned")
        spec = specs[name]
        if not isinstance(value, dict):
            raise ConfigError(f"{label}: expected {{low: L, high: H}} (optionally log: true, step: S) or {{choice: [values]}}")
        if "choice" in value:
            _refuse_unknown(value, {"choice"}, label)
            choices = value["choice"]
            if not isinstance(choices, list) or len(choices) < 2:
                raise ConfigError(f"{label}: choice: expected a list of at least two values, got {choices!r}")
            parameters.append(TunedParameter(str(key), name, "choice",
                                             choices=tuple(spec.check(c, label) for c in choices)))
            continue
        _refuse_unknown(value, {"low", "high", "log", "step"}, label)
        if spec.kind not in (int, float):
            raise ConfigError(f"{label}: a {spec.kind.__name__} parameter: expected {{choice: [values]}}")
        if "low" not in value or "high" not in value:
            raise ConfigError(f"{label}: expected both 'low' and 'high'")
        low, high = (spec.check(value[k], f"{where}: 'parameters.{key}.{k}'") for k in ("low", "high"))
        if not low < high:
            raise ConfigError(f"{label}: expected low < high, got [{low:g}, {high:g}]")
        log = value.get("log", False)
        if not isinstance(log, bool):
            raise ConfigError(f"{where}: 'parameters.{key}.log': expected a boolean, got {log!r}")
        if log and low <= 0:
            raise ConfigError(f"{label}: a log scale needs low > 0, got {low:g}")
        step = value.get("step")
        if step is not None:
            step = _number(step, f"{where}: 'parameters.{key}.step'")
            if step <= 0 or log:
                raise ConfigError(f"{where}: 'parameters.{key}.step': expected a number > 0, and no log scale with a step")
        if spec.kind is int and step is not None and step != int(step):
            raise ConfigError(f"{where}: 'parameters.{key}.step': expected an integer step for an integer parameter, got {step:g}")
        parameters.append(TunedParameter(str(key), name, "int" if spec.kind is int else "float",
                                         float(low), float(high), log, step))
    return tuple(parameters)


def _objective(block: Any, where: str) -> Objective:
    """``{terms: [{column, statistic, weight}], penalty: {missed_goal, failed_check}}``."""
    default = {"terms": [{"column": "path_max_after_10s", "statistic": "p95"}]}
    block = default if block is None else block
    if not isinstance(block, dict):
        raise ConfigError(f"{where}: 'objective': expected a mapping with 'terms' (and 'penalty')")
    _refuse_unknown(block, {"terms", "penalty"}, f"{where}: objective")
    terms_block = block.get("terms")
    if not isinstance(terms_block, list) or not terms_block:
        raise ConfigError(f"{where}: 'objective.terms': expected a list of {{column, statistic, weight}}")
    terms = []
    for i, term in enumerate(terms_block):
        label = f"{where}: 'objective.terms[{i}]"
        if not isinstance(term, dict):
            raise ConfigError(f"{label}': expected a mapping {{column, statistic, weight}}")
        _refuse_unknown(term, {"column", "statistic", "weight"}, f"{label}'")
        column = term.get("column")
        if column not in OBJECTIVE_COLUMNS:
            raise ConfigError(f"{label}.column': expected one of {', '.join(OBJECTIVE_COLUMNS)}, got {column!r}")
        statistic = str(term.get("statistic", "mean"))
        match = STATISTIC.match(statistic)
        if not match or (match.group(2) is not None and not 0 < float(match.group(2)) < 100):
            raise ConfigError(f"{label}.statistic': expected mean, median, max or pNN (0 < NN < 100), got {statistic!r}")
        terms.append(Term(column, statistic, _number(term.get("weight", 1.0), f"{label}.weight'")))
    penalty = block.get("penalty") or {}
    if not isinstance(penalty, dict):
        raise ConfigError(f"{where}: 'objective.penalty': expected a mapping of missed_goal and failed_check")
    _refuse_unknown(penalty, {"missed_goal", "failed_check"}, f"{where}: objective.penalty")
    values = {k: _number(penalty.get(k, 0.0), f"{where}: 'objective.penalty.{k}'") for k in ("missed_goal", "failed_check")}
    if min(values.values()) < 0:
        raise ConfigError(f"{where}: 'objective.penalty': expected penalties >= 0, got {values}")
    return Objective(tuple(terms), values["missed_goal"], values["failed_check"])


def _validation(block: Any, evaluation: SweepSpec, where: str) -> SweepSpec:
    """The evaluation's worlds on other seeds: ``{seed, repeats}``; its seeds and draws must
    not be the search's (default: the seeds right after the search's, as many again); each run
    lasts its whole scenario, not the search's ``duration``."""
    if not isinstance(block, dict):
        raise ConfigError(f"{where}: 'validation': expected a mapping with seed and repeats")
    _refuse_unknown(block, {"seed", "repeats"}, f"{where}: validation")
    seed = _integer(block.get("seed", evaluation.seed + evaluation.repeats), f"{where}: 'validation.seed'", 0)
    repeats = _integer(block.get("repeats", evaluation.repeats), f"{where}: 'validation.repeats'", 1)
    if seed < evaluation.seed + evaluation.repeats and evaluation.seed < seed + repeats:
        raise ConfigError(f"{where}: 'validation.seed': seeds {seed}..{seed + repeats - 1} overlap the search's "
                          f"{evaluation.seed}..{evaluation.seed + evaluation.repeats - 1} (held-out seeds must be new)")
    # The whole scenarios, whatever window the search used: the check must see the errors the
    # search's window cut off (a curve's worst error may come after it).
    return replace(evaluation, name=f"{evaluation.name}-heldout", seed=seed, repeats=repeats, duration=None)
