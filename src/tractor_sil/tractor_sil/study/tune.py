"""Tuning: a study beside sweeps, on the same engine -- Optuna proposes gains, the sweep evaluates
them on the SPEC's worlds, a journal keeps the study.

A tuning SPEC (docs/tuning.md) names the controller, the ``controller_node`` parameters to tune
with their ranges, the evaluation worlds (a sweep SPEC's keys: scenarios, realism profiles,
Monte-Carlo draws, seeded repeats) and an objective over the runs of a trial (a weighted sum of
mean / median / max / pNN of metrics columns, plus penalties for missed goals and failed checks).

The trials run one after another; each trial's runs go to the sweep engine at once (local
workers or a Dask cluster), so the workers share a trial's runs. The sampler of trial ``n`` is
seeded from (SPEC seed, ``n``) and sees the finished trials in the journal, so a study is the
same on one worker, two or a cluster, and a study resumed after a kill goes on exactly as it
would have: the trial that was running is evaluated again with the parameters it was given.
A trial with a run error is pruned with the error as its reason. Then the best gains and the
defaults are evaluated on held-out seeds (and draws) the search never saw.
"""

from __future__ import annotations

import csv
import json
import math
import random
import re
import time
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from tractor_common.errors import ConfigError
from tractor_sil.study.sweep import (
    FIGURES,
    GOAL_FAILURE,
    STATUS_ERROR,
    STATUS_FAILED,
    RunSpec,
    SweepSpec,
    dask_engine,
    load_spec,
    plan,
    pooled_engine,
    summarise,
)

KEYS = {"name", "description", "controller", "parameters", "evaluation", "objective", "validation", "sampler",
        "seed", "trials", "startup_trials", "start_from_defaults"}
SAMPLERS = ("tpe", "cmaes")
# Numeric columns of a results row an objective may use (time_to_goal_s is missing when the goal is).
OBJECTIVE_COLUMNS = tuple(name for name, _ in FIGURES
                          if name not in ("reached_goal", "measured_against", "time_to_goal_s", "sim_time_s"))
STATISTIC = re.compile(r"^(mean|median|max|p([0-9]{1,2}(\.[0-9]+)?))$")
JOURNAL = "study.journal"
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


class TrialFailed(Exception):
    """A trial that cannot be scored (a run error): pruned with this reason."""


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
    not be the search's (default: the seeds right after the search's, as many again)."""
    if not isinstance(block, dict):
        raise ConfigError(f"{where}: 'validation': expected a mapping with seed and repeats")
    _refuse_unknown(block, {"seed", "repeats"}, f"{where}: validation")
    seed = _integer(block.get("seed", evaluation.seed + evaluation.repeats), f"{where}: 'validation.seed'", 0)
    repeats = _integer(block.get("repeats", evaluation.repeats), f"{where}: 'validation.repeats'", 1)
    if seed < evaluation.seed + evaluation.repeats and evaluation.seed < seed + repeats:
        raise ConfigError(f"{where}: 'validation.seed': seeds {seed}..{seed + repeats - 1} overlap the search's "
                          f"{evaluation.seed}..{evaluation.seed + evaluation.repeats - 1} (held-out seeds must be new)")
    return replace(evaluation, name=f"{evaluation.name}-heldout", seed=seed, repeats=repeats)


# --- trials -----------------------------------------------------------------------------------


def runs_with(evaluation: SweepSpec, gains: Mapping[str, Any], spec: TuneSpec) -> list[RunSpec]:
    """The evaluation's runs with ``gains`` (by short name) as one-value grid axes."""
    keys = {p.name: p.key for p in spec.parameters}
    grid = {**evaluation.grid, **{keys[name]: (value,) for name, value in gains.items()}}
    return plan(replace(evaluation, grid=grid))


def score(objective: Objective, rows: Sequence[Mapping[str, Any]]) -> tuple[float, dict[str, Any]]:
    """The objective of a trial's rows and its parts; :class:`TrialFailed` on a run error."""
    import numpy as np

    errors = [r for r in rows if r["status"] == STATUS_ERROR]
    if errors:
        raise TrialFailed(f"{len(errors)} of {len(rows)} runs failed; {errors[0]['scenario']} seed {errors[0]['seed']}: "
                          f"{errors[0]['message']}")
    parts: dict[str, Any] = {"runs": len(rows)}
    value = 0.0
    for term in objective.terms:
        values = np.array([r[term.column] for r in rows if r.get(term.column) is not None], dtype=float)
        if values.size == 0 or not np.all(np.isfinite(values)):
            raise TrialFailed(f"{term.column}: no finite value in the trial's runs")
        if term.statistic == "mean":
            stat = float(values.mean())
        elif term.statistic == "median":
            stat = float(np.median(values))
        elif term.statistic == "max":
            stat = float(values.max())
        else:
            stat = float(np.percentile(values, float(term.statistic[1:])))
        parts[term.label] = stat
        value += term.weight * stat
    missed = sum(str(r.get("message") or "").startswith(GOAL_FAILURE) for r in rows) / len(rows)
    failed = sum(r["status"] == STATUS_FAILED for r in rows) / len(rows)
    parts["missed_goal_share"], parts["failed_check_share"] = missed, failed
    value += objective.missed_goal * missed + objective.failed_check * failed
    return value, parts


def sampler_for(spec: TuneSpec, number: int) -> Any:
    """Trial ``number``'s sampler, seeded from (SPEC seed, number): the same proposals after a
    resume as in one go (the samplers' state is the journal's trials, plus this seed)."""
    import optuna

    seed = random.Random(f"{spec.seed}:{number}").randrange(2**31)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        if spec.sampler == "cmaes":
            return optuna.samplers.CmaEsSampler(seed=seed, n_startup_trials=spec.startup_trials)
        return optuna.samplers.TPESampler(seed=seed, multivariate=True, n_startup_trials=spec.startup_trials)


def journal_storage(path: Path) -> Any:
    """The study's Optuna journal file (JournalStorage over JournalFileBackend, Optuna >= 4)."""
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    _drop_partial_line(path)
    return JournalStorage(JournalFileBackend(str(path)))


def _drop_partial_line(path: Path) -> None:
    """A study killed while writing leaves half a line: drop it, so the next line is whole."""
    if path.exists():
        data = path.read_bytes()
        if data and not data.endswith(b"\n"):
            path.write_bytes(data[: data.rfind(b"\n") + 1])


def spec_fingerprint(spec: TuneSpec) -> str:
    """What makes a study (all but the number of trials): a resumed study must have the same."""
    from dataclasses import asdict

    document = asdict(replace(spec, trials=0, source=""))
    for key in ("evaluation", "validation"):
        document[key]["source"] = ""
    return json.dumps(document, sort_keys=True, default=str)


@dataclass
class TuneOutcome:
    out_dir: Path
    trials: list[Any]  # optuna FrozenTrial, by number
    best: Any | None
    ran: int
    wall_s: float
    heldout: dict[str, Any] | None = None
    interrupted: bool = False


Engine = Callable[[Sequence[RunSpec]], Iterator[dict[str, Any]]]


def run_study(spec: TuneSpec, out_dir: Path, *, trials: int | None = None, workers: int = 1, scheduler: str | None = None,
              resume: bool = False, progress: Callable[[str, Any], None] | None = None) -> TuneOutcome:
    """Run (or go on with) the study in ``out_dir`` until it has ``trials`` trials, then evaluate the
    best gains and the defaults on the held-out seeds and write the outputs.

    ``progress(event, value)`` is called with ("run", row) for each run and ("trial", frozen trial)
    for each finished trial; it may raise KeyboardInterrupt to stop (what finished is kept)."""
    import optuna

    total = spec.trials if trials is None else trials
    out_dir = Path(out_dir)
    journal = out_dir / JOURNAL
    if journal.exists() and not resume:
        raise ConfigError(f"{journal}: exists already; use --resume to go on with the study, or another --out")
    if resume and not journal.exists():
        raise ConfigError(f"{journal}: no study to resume (run without --resume first)")
    engine: Engine = dask_engine(scheduler) if scheduler else pooled_engine(workers)  # an unreachable scheduler: nothing written
    start = time.perf_counter()
    ran = 0
    interrupted = False
    heldout = None
    study = None
    try:
        from optuna.trial import TrialState

        optuna.logging.set_verbosity(optuna.logging.WARNING)
        out_dir.mkdir(parents=True, exist_ok=True)
        study = optuna.create_study(study_name=spec.name, storage=journal_storage(journal), direction="minimize",
                                    sampler=sampler_for(spec, 0), load_if_exists=resume)
        fingerprint = spec_fingerprint(spec)
        if resume and study.user_attrs.get("spec") != fingerprint:
            raise ConfigError(f"{journal}: the study was made from another SPEC than {spec.source}; use another --out")
        if not resume:
            study.set_user_attr("spec", fingerprint)
            defaults = default_gains(spec)
            if spec.start_from_defaults and all(p.contains(defaults[p.name]) for p in spec.parameters):
                study.enqueue_trial(defaults, user_attrs={"origin": "defaults"})
        # A study killed mid-trial left that trial running: evaluate it with the parameters it was given.
        for frozen in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
            _evaluate(study, spec, engine, optuna.trial.Trial(study, frozen._trial_id), progress)
            ran += 1
        while sum(t.state != TrialState.WAITING for t in study.get_trials(deepcopy=False)) < total:
            if not study.get_trials(deepcopy=False, states=(TrialState.WAITING,)):
                _propose(study, spec)
            _evaluate(study, spec, engine, study.ask(), progress)
            ran += 1
        heldout = held_out(spec, study, engine, progress)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        getattr(engine, "close", lambda: None)()
    wall = time.perf_counter() - start
    if study is None:  # stopped before the study was opened
        return TuneOutcome(out_dir, [], None, 0, wall, None, interrupted)
    finished = study.get_trials(deepcopy=False)
    best = _best(study)
    write_trials_csv(spec, finished, out_dir / "trials.csv")
    if not interrupted:
        write_outputs(spec, study, best, heldout, out_dir)
    return TuneOutcome(out_dir, finished, best, ran, wall, heldout, interrupted)


def _propose(study: Any, spec: TuneSpec) -> None:
    """The next trial's gains, proposed in a scratch study holding the finished trials and queued
    in the journal in one write (with the sampler's state, e.g. CMA-ES's): a kill can never leave
    a trial with part of its gains, which a resumed study would complete with other draws."""
    import optuna
    from optuna.trial import TrialState

    finished = study.get_trials(deepcopy=True, states=(TrialState.COMPLETE, TrialState.PRUNED, TrialState.FAIL))
    number = len(study.get_trials(deepcopy=False))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # add_trials of pruned trials, experimental options
        scratch = optuna.create_study(direction="minimize", sampler=sampler_for(spec, number))
        scratch.add_trials(finished)
        proposal = scratch.ask()
        gains = {p.name: p.suggest(proposal) for p in spec.parameters}
        state = {k: v for k, v in scratch.trials[-1].system_attrs.items() if k != "fixed_params"}
    study.add_trial(optuna.trial.create_trial(state=TrialState.WAITING, system_attrs={**state, "fixed_params": gains},
                                              user_attrs={"origin": "sampler"}))


def _evaluate(study: Any, spec: TuneSpec, engine: Engine, trial: Any, progress: Callable[[str, Any], None] | None) -> None:
    """Suggest the trial's gains (a resumed trial gets back those it had), run its worlds, tell."""
    from optuna.trial import TrialState

    study.sampler = sampler_for(spec, trial.number)
    gains = {p.name: p.suggest(trial) for p in spec.parameters}
    if "origin" not in trial.user_attrs:
        trial.set_user_attr("origin", "sampler")
    rows = _rows(spec, spec.evaluation, gains, engine, progress)
    try:
        value, parts = score(spec.objective, rows)
    except TrialFailed as exc:
        trial.set_user_attr("reason", str(exc))
        study.tell(trial.number, state=TrialState.PRUNED)
    else:
        for key, part in parts.items():
            trial.set_user_attr(key, part)
        study.tell(trial.number, value)
    if progress is not None:
        progress("trial", study.get_trials(deepcopy=False)[trial.number])


def _rows(spec: TuneSpec, worlds: SweepSpec, gains: Mapping[str, Any], engine: Engine,
          progress: Callable[[str, Any], None] | None) -> list[dict[str, Any]]:
    """The rows of ``worlds`` run with ``gains``, in run order (the engine hands them back as they finish)."""
    rows = []
    for row in engine(runs_with(worlds, gains, spec)):
        rows.append(row)
        if progress is not None:
            progress("run", row)
    return sorted(rows, key=lambda r: r["index"])


def _best(study: Any) -> Any | None:
    from optuna.trial import TrialState

    complete = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    return min(complete, key=lambda t: (t.value, t.number)) if complete else None


def default_gains(spec: TuneSpec) -> dict[str, Any]:
    """The tuned parameters' values in config/tractor.yaml with the evaluation's ``config`` files
    layered on it (what the controller runs without tuning)."""
    from tractor_sil.config.parameters import load_parameters

    values = load_parameters([Path(f) for f in spec.evaluation.config] or None)["controller_node"]
    return {p.name: values[p.name] for p in spec.parameters}


# --- held-out validation ----------------------------------------------------------------------


def held_out(spec: TuneSpec, study: Any, engine: Engine, progress: Callable[[str, Any], None] | None) -> dict[str, Any] | None:
    """The best gains and the defaults on the validation seeds: objective, rows, summary."""
    best = _best(study)
    if best is None:
        return None
    result: dict[str, Any] = {}
    for label, gains in (("tuned", dict(best.params)), ("defaults", default_gains(spec))):
        rows = _rows(spec, spec.validation, gains, engine, progress)
        try:
            value, parts = score(spec.objective, rows)
        except TrialFailed as exc:
            value, parts = math.nan, {"reason": str(exc)}
        result[label] = {"gains": gains, "objective": value, "parts": parts, "rows": rows,
                         "p95_path_max_after_10s": _percentile(rows, "path_max_after_10s", 95),
                         "summary": summarise(spec.validation, rows)}
    return result


def _percentile(rows: Sequence[Mapping[str, Any]], column: str, q: float) -> float:
    import numpy as np

    values = [r[column] for r in rows if r.get(column) is not None]
    return float(np.percentile(values, q)) if values else math.nan


# --- outputs ----------------------------------------------------------------------------------


def write_trials_csv(spec: TuneSpec, trials: Sequence[Any], path: Path) -> None:
    """Every trial: number, state, objective, parameters, its parts, origin and reason."""
    parts = ["runs", *(t.label for t in spec.objective.terms), "missed_goal_share", "failed_check_share"]
    columns = ["number", "state", "objective", *(p.name for p in spec.parameters), *parts, "origin", "reason",
               "wall_s"]
    with open(path, "w", newline="", encoding="utf-8") as stream:
        writer = csv.DictWriter(stream, fieldnames=columns)
        writer.writeheader()
        for trial in trials:
            wall = ((trial.datetime_complete - trial.datetime_start).total_seconds()
                    if trial.datetime_complete and trial.datetime_start else None)
            writer.writerow({"number": trial.number, "state": trial.state.name, "objective": trial.value,
                             **{p.name: trial.params.get(p.name) for p in spec.parameters},
                             **{k: trial.user_attrs.get(k) for k in parts},
                             "origin": trial.user_attrs.get("origin"), "reason": trial.user_attrs.get("reason", ""),
                             "wall_s": wall})


def tuned_parameter_file(spec: TuneSpec, gains: Mapping[str, Any], header: Sequence[str] = ()) -> str:
    """A ROS 2 parameter file of the controller with the tuned gains (``run --config``,
    ``TRACTOR_SIL_PARAMS`` of scripts/launch_sil.sh, ``--params-file`` of the nodes)."""
    import yaml

    values = {"controller": spec.controller, **{name: gains[name] for name in (p.name for p in spec.parameters)}}
    body = yaml.safe_dump({"controller_node": {"ros__parameters": values}}, sort_keys=False)
    return "".join(f"# {line}\n" for line in header) + body


def write_outputs(spec: TuneSpec, study: Any, best: Any | None, heldout: dict[str, Any] | None, out_dir: Path) -> None:
    from tractor_sil.study.sweep import COLUMNS

    if best is not None:
        header = [f"Tuned by `tractor-sil tune {spec.source}`: study '{spec.name}', trial {best.number} of "
                  f"{len(study.trials)}, objective {best.value:.6g} on the search worlds.",
                  "Load with: tractor-sil run --config THIS_FILE; TRACTOR_SIL_PARAMS=THIS_FILE scripts/launch_sil.sh; "
                  "--ros-args --params-file THIS_FILE."]
        (out_dir / "tuned.yaml").write_text(tuned_parameter_file(spec, best.params, header), encoding="utf-8")
    if heldout is not None:
        with open(out_dir / "heldout.csv", "w", newline="", encoding="utf-8") as stream:
            writer = csv.DictWriter(stream, fieldnames=("gains", *COLUMNS))
            writer.writeheader()
            for label, entry in heldout.items():
                for row in entry["rows"]:
                    writer.writerow({"gains": label, **row})
    _plot_history(spec, study.trials, out_dir / "history.png")
    importances = _importances(study)
    if importances:
        _plot_importance(spec, importances, out_dir / "importance.png")
    (out_dir / "summary.md").write_text(summary_markdown(spec, study.trials, best, heldout, importances), encoding="utf-8")


def _importances(study: Any) -> dict[str, float]:
    """Optuna's PED-ANOVA importances (numpy only; fANOVA and MDI would need scikit-learn)."""
    import optuna
    from optuna.trial import TrialState

    complete = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    if len(complete) < 3:
        return {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            return dict(optuna.importance.get_param_importances(
                study, evaluator=optuna.importance.PedAnovaImportanceEvaluator()))
        except (ValueError, RuntimeError, ZeroDivisionError):
            return {}  # e.g. every trial the same value: nothing to attribute


def _plot_history(spec: TuneSpec, trials: Sequence[Any], path: Path) -> None:
    from optuna.trial import TrialState

    from tractor_sil.analyse.plots import DPI, _pyplot

    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8.0, 4.5))
    complete = [t for t in trials if t.state == TrialState.COMPLETE]
    if complete:
        ax.plot([t.number for t in complete], [t.value for t in complete], "o", ms=4, label="trial", color="tab:blue")
        best, running = [], math.inf
        for t in complete:
            running = min(running, t.value)
            best.append(running)
        ax.step([t.number for t in complete], best, where="post", color="tab:red", label="best so far")
        defaults = [t for t in complete if t.user_attrs.get("origin") == "defaults"]
        if defaults:
            ax.axhline(defaults[0].value, color="grey", ls="--", lw=1, label="defaults")
    pruned = [t.number for t in trials if t.state == TrialState.PRUNED]
    for number in pruned:
        ax.axvline(number, color="tab:orange", alpha=0.3, lw=1)
    if pruned:
        ax.plot([], [], color="tab:orange", alpha=0.5, label="pruned (run error)")
    if complete and min(t.value for t in complete) > 0:
        ax.set_yscale("log")  # a bad trial can be 100x the best
    ax.set_xlabel("trial")
    ax.set_ylabel("objective (" + " + ".join(t.label for t in spec.objective.terms) + ")")
    ax.set_title(f"Tuning {spec.name}: {spec.controller}, {len(trials)} trials")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def _plot_importance(spec: TuneSpec, importances: Mapping[str, float], path: Path) -> None:
    from tractor_sil.analyse.plots import DPI, _pyplot

    plt = _pyplot()
    names = list(importances)[::-1]
    fig, ax = plt.subplots(figsize=(7.0, 1.2 + 0.45 * len(names)))
    ax.barh(names, [importances[n] for n in names], color="tab:blue")
    ax.set_xlabel("importance (Optuna's PED-ANOVA, normalised)")
    ax.set_title(f"Tuning {spec.name}: which parameter mattered")
    ax.grid(True, axis="x", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def summary_markdown(spec: TuneSpec, trials: Sequence[Any], best: Any | None, heldout: dict[str, Any] | None,
                     importances: Mapping[str, float]) -> str:
    from optuna.trial import TrialState

    def f(value: Any) -> str:
        return "-" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.4g}"

    states = {s.name: sum(t.state == s for t in trials) for s in (TrialState.COMPLETE, TrialState.PRUNED)}
    evaluation = spec.evaluation
    lines = [f"# Tuning {spec.name}", "",
             f"Controller `{spec.controller}`, sampler {spec.sampler} (seed {spec.seed}); {len(trials)} trials "
             f"({states['COMPLETE']} complete, {states['PRUNED']} pruned). Each trial: {len(plan(evaluation))} runs "
             f"({', '.join(evaluation.scenarios)} x {', '.join(evaluation.realism)} x seeds {evaluation.seed}.."
             f"{evaluation.seed + evaluation.repeats - 1}). Objective (minimised): "
             + " + ".join(f"{t.weight:g} x {t.label}" for t in spec.objective.terms)
             + (f" + {spec.objective.missed_goal:g} x share of missed goals" if spec.objective.missed_goal else "")
             + (f" + {spec.objective.failed_check:g} x share of failed checks" if spec.objective.failed_check else "")
             + ".", ""]
    if best is None:
        return "\n".join(lines + ["No trial completed.", ""])
    defaults_trial = next((t for t in trials if t.user_attrs.get("origin") == "defaults" and t.state == TrialState.COMPLETE),
                          None)
    lines += [f"Best: trial {best.number}, objective {f(best.value)} on the search seeds"
              + (f" (the defaults: {f(defaults_trial.value)}, trial {defaults_trial.number})." if defaults_trial else "."),
              ""]
    if heldout is not None:
        tuned, base = heldout["tuned"], heldout["defaults"]
        validation = spec.validation
        gain = 1.0 - tuned["p95_path_max_after_10s"] / base["p95_path_max_after_10s"] if base["p95_path_max_after_10s"] else math.nan
        lines += [f"## Held out: seeds {validation.seed}..{validation.seed + validation.repeats - 1} "
                  f"({len(tuned['rows'])} runs each, draws the search never saw)", "",
                  "| gains | objective | p95 path max after 10 s [m] | " + " | ".join(spec.parameters[i].name for i in range(len(spec.parameters))) + " |",
                  "|---|---|---|" + "---|" * len(spec.parameters)]
        for label, entry in (("tuned", tuned), ("defaults", base)):
            lines.append(f"| {label} | {f(entry['objective'])} | {f(entry['p95_path_max_after_10s'])} | "
                         + " | ".join(f(entry["gains"][p.name]) if not isinstance(entry["gains"][p.name], (str, bool))
                                      else str(entry["gains"][p.name]) for p in spec.parameters) + " |")
        verdict = (f"{gain:.0%} lower than with the defaults" if gain >= 0 else f"{-gain:.0%} higher than with the "
                   "defaults (the search's best does not hold on new seeds: overfitted, or too few seeds)")
        lines += ["", f"Held-out p95 of the max path error after 10 s: {verdict}." if math.isfinite(gain) else "", "",
                  "| gains | realism | scenario | runs | success | path max: mean | p95 | max | path RMS: mean |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for label, entry in (("tuned", tuned), ("defaults", base)):
            for e in entry["summary"]:
                p, rms = e["path_max_after_10s"], e["path_rms_after_10s"]
                lines.append(f"| {label} | {e['realism']} | {e['scenario']} | {e['runs']} | {e['success']:.0%} | "
                             + (f"{p['mean']:.4f} | {p['p95']:.4f} | {p['max']:.4f} | {rms['mean']:.4f} |" if p and rms
                                else "- | - | - | - |"))
        lines.append("")
    if importances:
        lines += ["## Importance (PED-ANOVA)", "", "| parameter | importance |", "|---|---|"]
        lines += [f"| {name} | {value:.3f} |" for name, value in importances.items()]
        lines.append("")
    lines += ["Files: tuned.yaml (the best gains as a ROS 2 parameter file), trials.csv, heldout.csv, history.png, "
              "importance.png, study.journal (the Optuna journal; `--resume` goes on with it).", ""]
    return "\n".join(lines)
