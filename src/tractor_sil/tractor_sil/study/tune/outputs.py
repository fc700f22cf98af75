"""A tuning study's outputs: trials.csv, tuned.yaml (:func:`tuned_parameter_file`), heldout.csv,
history.png, importance.png (PED-ANOVA) and summary.md (:func:`summary_markdown`).
"""

from __future__ import annotations

import csv
import math
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from tractor_sil.study.sweep.spec import COLUMNS, plan
from tractor_sil.study.tune.spec import TuneSpec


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
             f"{evaluation.seed + evaluation.repeats - 1}), "
             + (f"**each searched over its first {evaluation.duration:g} s only**" if evaluation.duration is not None
                else "each over its whole scenario")
             + "; the held-out runs below last their whole scenarios. Objective (minimised): "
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
                  f"({len(tuned['rows'])} runs each, draws the search never saw, whole scenarios)", "",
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
        lines += ["## Importance (PED-ANOVA)", "",
                  f"From {states['COMPLETE']} complete trials" + (" (few: read it as a hint)" if states["COMPLETE"] < 30 else "")
                  + ".", "", "| parameter | importance |", "|---|---|"]
        lines += [f"| {name} | {value:.3f} |" for name, value in importances.items()]
        lines.append("")
    lines += ["Files: tuned.yaml (the best gains as a ROS 2 parameter file), trials.csv, heldout.csv, history.png, "
              "importance.png, study.journal (the Optuna journal; `--resume` goes on with it).", ""]
    return "\n".join(lines)
