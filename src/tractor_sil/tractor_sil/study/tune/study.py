"""A tuning study: each trial's gains proposed by a seeded sampler (TPE or CMA-ES), run on the
evaluation worlds by the sweep engine and scored (:func:`score`); the Optuna journal, resume,
and the held-out validation of the best gains and the defaults (:func:`run_study`).
"""

from __future__ import annotations

import json
import math
import random
import time
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from tractor_common.errors import ConfigError
from tractor_sil.study.sweep.engines import dask_engine, pooled_engine
from tractor_sil.study.sweep.spec import GOAL_FAILURE, STATUS_ERROR, STATUS_FAILED, RunSpec, SweepSpec, plan
from tractor_sil.study.sweep.summary import summarise
from tractor_sil.study.tune.outputs import write_outputs, write_trials_csv
from tractor_sil.study.tune.spec import Objective, TuneSpec

JOURNAL = "study.journal"


class TrialFailed(Exception):
    """A trial that cannot be scored (a run error): pruned with this reason."""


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
