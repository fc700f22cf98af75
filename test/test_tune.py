"""Tuning studies: seeded (the same trials on one worker, two, a Dask cluster on loopback, and
after a SIGKILL and --resume), trials with a run error pruned with their reason, the held-out
validation beside the defaults, a tuned.yaml that `run --config` loads with effect, and bad
tuning SPECs as one line, exit 2."""

import csv
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("optuna", reason="optuna is not installed (requirements.txt has it)")

from tractor_sil.cli.main import main  # noqa: E402
from tractor_sil.study.tune.spec import load_tune_spec  # noqa: E402
from tractor_sil.study.tune.study import JOURNAL, score  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
TRIALS = 8
SMALL = f"""name: pp_small
controller: pure_pursuit
trials: {TRIALS}
startup_trials: 3
parameters:
  controller_node.baseline_lookahead_min: {{low: 0.4, high: 4.0, log: true}}
  controller_node.baseline_lookahead_gain: {{low: 0.0, high: 1.5}}
evaluation:
  scenarios: [curve]
  realism: [rtk]
  repeats: 2
  duration: 12.0
  parameters:
    dynamics_node.plant_mass_scale: {{uniform: [1.0, 1.3]}}
validation: {{repeats: 2}}
"""


def spec_file(tmp_path: Path, text: str = SMALL) -> Path:
    path = tmp_path / "tune.yaml"
    path.write_text(text)
    return path


def trials_of(out: Path) -> list[dict[str, str]]:
    """trials.csv without the wall time (the one column that may differ)."""
    with open(out / "trials.csv", newline="") as stream:
        return [{k: v for k, v in row.items() if k != "wall_s"} for row in csv.DictReader(stream)]


@pytest.fixture(scope="module")
def one_worker_study(tmp_path_factory) -> Path:
    """The uninterrupted study on one worker, the reference of the others."""
    folder = tmp_path_factory.mktemp("tune")
    out = folder / "one"
    assert main(["tune", str(spec_file(folder)), "--out", str(out), "--quiet"]) == 0
    return out


def test_the_held_out_check_runs_whole_scenarios_and_the_summary_says_the_search_window(one_worker_study):
    with open(one_worker_study / "heldout.csv", newline="") as stream:
        heldout = list(csv.DictReader(stream))
    assert all(float(r["sim_time_s"]) > 60.0 for r in heldout)  # the 83 s curve, not the search's 12 s
    assert all(r["reached_goal"] == "True" for r in heldout)
    summary = (one_worker_study / "summary.md").read_text()
    assert "**each searched over its first 12 s only**" in summary and "whole scenarios" in summary
    assert f"From {TRIALS} complete trials (few: read it as a hint)." in summary


def test_a_study_writes_its_outputs_and_starts_from_the_defaults(one_worker_study):
    rows = trials_of(one_worker_study)
    assert [int(r["number"]) for r in rows] == list(range(TRIALS))
    assert all(r["state"] == "COMPLETE" for r in rows)
    assert rows[0]["origin"] == "defaults" and float(rows[0]["baseline_lookahead_min"]) == 1.0
    assert len({(r["baseline_lookahead_min"], r["baseline_lookahead_gain"]) for r in rows}) == TRIALS
    values = [float(r["objective"]) for r in rows]
    assert values == [float(r["p95(path_max_after_10s)"]) for r in rows]  # a single term of weight 1
    for name in ("tuned.yaml", "trials.csv", "heldout.csv", "history.png", "importance.png", "summary.md", JOURNAL):
        assert (one_worker_study / name).is_file(), name
    summary = (one_worker_study / "summary.md").read_text()
    assert "## Held out: seeds 2..3" in summary and "| tuned |" in summary and "| defaults |" in summary
    with open(one_worker_study / "heldout.csv", newline="") as stream:
        heldout = list(csv.DictReader(stream))
    assert sorted({r["gains"] for r in heldout}) == ["defaults", "tuned"] and len(heldout) == 4
    assert {r["seed"] for r in heldout} == {"2", "3"}  # seeds the search (0, 1) never saw


def test_the_tuned_file_loads_with_run_config_and_its_values_take_effect(one_worker_study, tmp_path):
    import yaml

    from tractor_sil.config.parameters import load_parameters
    from tractor_sil.study.sweep.runs import execute
    from tractor_sil.study.sweep.spec import RunSpec

    tuned = one_worker_study / "tuned.yaml"
    document = yaml.safe_load(tuned.read_text())
    gains = document["controller_node"]["ros__parameters"]
    best = min(trials_of(one_worker_study), key=lambda r: float(r["objective"]))
    assert gains["baseline_lookahead_min"] == float(best["baseline_lookahead_min"])
    values = load_parameters(tuned)["controller_node"]
    assert values["controller"] == "pure_pursuit" and values["baseline_lookahead_gain"] == gains["baseline_lookahead_gain"]
    out = tmp_path / "run"
    assert main(["run", "--config", str(tuned), "--scenario", "curve", "--realism", "rtk", "--seed", "5",
                 "--duration", "12", "--no-bag", "--no-plots", "--quiet", "--out", str(out)]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["controller"] == "pure_pursuit"

    def sweep_run(overrides: dict) -> float:
        run = RunSpec("x", 0, "curve", "pure_pursuit", "dynamic", "rtk", 5, overrides, feasible_blends=False, duration=12.0)
        return execute(run)["path_max_after_10s"]

    tuned_overrides = {f"controller_node.{k}": v for k, v in gains.items() if k != "controller"}
    assert metrics["path_error"]["max_after_10s"] == sweep_run(tuned_overrides)  # the file's gains, exactly
    if tuned_overrides != {"controller_node.baseline_lookahead_min": 1.0, "controller_node.baseline_lookahead_gain": 0.5}:
        assert metrics["path_error"]["max_after_10s"] != sweep_run({})  # not the defaults' run


def read_journal(out: Path) -> list:
    """The journal's trials, read without writing (the study may be running)."""
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    if not (out / JOURNAL).exists():
        return []
    storage = JournalStorage(JournalFileBackend(str(out / JOURNAL)))
    try:
        return optuna.load_study(study_name="pp_small", storage=storage).get_trials(deepcopy=False)
    except KeyError:  # not created yet
        return []


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGKILL], ids=["SIGINT", "SIGKILL"])
def test_a_killed_study_resumes_with_every_trial_once_and_the_same_best(one_worker_study, tmp_path, signum):
    from optuna.trial import TrialState

    spec = spec_file(tmp_path)
    out = tmp_path / "killed"
    process = subprocess.Popen([sys.executable, "-m", "tractor_sil.cli", "tune", str(spec), "--workers", "2",
                                "--out", str(out), "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, cwd=ROOT)
    deadline = time.monotonic() + 180
    while sum(t.state == TrialState.COMPLETE for t in read_journal(out)) < 2:
        assert process.poll() is None, process.stderr.read()
        assert time.monotonic() < deadline, "no trials finished in time"
        time.sleep(0.05)
    process.send_signal(signum)
    assert process.wait(timeout=60) == (130 if signum == signal.SIGINT else -signal.SIGKILL)
    kept = [t for t in read_journal(out) if t.state == TrialState.COMPLETE]
    assert 2 <= len(kept) < TRIALS
    assert not (out / "tuned.yaml").exists()
    assert main(["tune", str(spec), "--workers", "2", "--out", str(out), "--resume", "--quiet"]) == 0
    trials = read_journal(out)
    assert [t.number for t in trials] == list(range(TRIALS)) and all(t.state == TrialState.COMPLETE for t in trials)
    assert trials_of(out) == trials_of(one_worker_study)  # the same study as in one go, on one worker
    assert (out / "tuned.yaml").read_text().splitlines()[2:] == (one_worker_study / "tuned.yaml").read_text().splitlines()[2:]


def test_a_dask_cluster_on_loopback_gives_the_same_trials(one_worker_study, tmp_path, dask_cluster):
    out = tmp_path / "dask"
    assert main(["tune", str(spec_file(tmp_path)), "--trials", "4", "--scheduler", dask_cluster,
                 "--out", str(out), "--quiet"]) == 0
    assert trials_of(out) == trials_of(one_worker_study)[:4]  # --trials 4: the same study's first four


def test_a_trial_whose_run_raises_is_pruned_with_its_reason(tmp_path, monkeypatch):
    import tractor_sil.study.sweep.runs as sweep

    simulate = sweep._simulate

    def fails_on_long_lookahead(run):
        if run.overrides.get("controller_node.baseline_lookahead_min", 0.0) > 1.5:
            raise FloatingPointError("the plant diverged")
        return simulate(run)

    monkeypatch.setattr(sweep, "_simulate", fails_on_long_lookahead)
    out = tmp_path / "o"
    assert main(["tune", str(spec_file(tmp_path)), "--trials", "5", "--out", str(out), "--quiet"]) == 0
    rows = trials_of(out)
    pruned = [r for r in rows if r["state"] == "PRUNED"]
    assert pruned and all(float(r["baseline_lookahead_min"]) > 1.5 for r in pruned)
    assert all("FloatingPointError: the plant diverged" in r["reason"] and r["objective"] == "" for r in pruned)
    assert all(r["state"] == "COMPLETE" for r in rows if float(r["baseline_lookahead_min"]) <= 1.5)


def test_the_objective_is_the_weighted_statistics_plus_the_penalties(tmp_path):
    text = SMALL.replace("validation: {repeats: 2}", """objective:
  terms:
    - {column: path_max_after_10s, statistic: max, weight: 2.0}
    - {column: path_rms_after_10s, statistic: p50}
  penalty: {missed_goal: 1.0, failed_check: 0.5}""")
    objective = load_tune_spec(spec_file(tmp_path, text)).objective
    rows = [{"status": "ok", "message": "", "path_max_after_10s": 0.1, "path_rms_after_10s": 0.01},
            {"status": "failed_check", "message": "did not reach the goal: ended 3 m from it; max path error ...",
             "path_max_after_10s": 0.3, "path_rms_after_10s": 0.03},
            {"status": "failed_check", "message": "max path error after 10 s is 0.2 m, above ...",
             "path_max_after_10s": 0.2, "path_rms_after_10s": 0.02},
            {"status": "ok", "message": "", "path_max_after_10s": 0.0, "path_rms_after_10s": 0.04}]
    value, parts = score(objective, rows)
    assert parts["max(path_max_after_10s)"] == 0.3 and parts["p50(path_rms_after_10s)"] == pytest.approx(0.025)
    assert parts["missed_goal_share"] == 0.25 and parts["failed_check_share"] == 0.5
    assert value == pytest.approx(2 * 0.3 + 0.025 + 1.0 * 0.25 + 0.5 * 0.5)


def test_a_p95_term_is_the_tail_of_the_trials_runs(tmp_path):
    import numpy as np

    text = SMALL.replace("validation: {repeats: 2}", "objective: {terms: [{column: path_max_after_10s, statistic: p95}]}")
    objective = load_tune_spec(spec_file(tmp_path, text)).objective
    values = [0.01 * i for i in range(1, 21)]
    rows = [{"status": "ok", "message": "", "path_max_after_10s": v} for v in values]
    value, parts = score(objective, rows)
    assert value == parts["p95(path_max_after_10s)"] == pytest.approx(float(np.percentile(values, 95)))
    assert np.mean(values) < value < max(values)


def test_the_example_studies_minimise_the_p95_and_their_tuned_files_load():
    from tractor_sil.config.parameters import load_parameters

    for spec_path in sorted((ROOT / "config" / "tuning").glob("*.yaml")):
        spec = load_tune_spec(spec_path)  # held-out seeds that overlap the search's are refused here
        assert [(t.column, t.statistic) for t in spec.objective.terms] == [("path_max_after_10s", "p95")], spec_path
        assert spec.validation.seed > spec.evaluation.seed + spec.evaluation.repeats - 1, spec_path
    tuned = sorted((ROOT / "config" / "tuned").glob("*_field.yaml"))
    assert tuned
    for path in tuned:
        spec = load_tune_spec(ROOT / "config" / "tuning" / path.name.replace("_field", ""))
        values = load_parameters([path])["controller_node"]  # every key known and in its range
        assert values["controller"] == spec.controller
        text = path.read_text()
        assert all(f"{p.name}:" in text for p in spec.parameters), path


LOOKAHEAD_MIN = "{low: 0.4, high: 4.0, log: true}"
LOOKAHEAD_GAIN = "  controller_node.baseline_lookahead_gain: {low: 0.0, high: 1.5}\n"
BAD = [  # (replace, by, the message's key and expectation)
    ("controller: pure_pursuit", "controler: pure_pursuit", "unknown key 'controler'; did you mean 'controller'?"),
    ("controller: pure_pursuit", "controller: pid", "'controller': expected one of"),
    ("_lookahead_gain:", "_lookahed:", "'parameters.controller_node.baseline_lookahed': expected controller_node.NAME"),
    ("high: 1.5}", "high: 0.0}", "'parameters.controller_node.baseline_lookahead_gain': expected low < high"),
    ("high: 1.5}", "high: 1.5, log: true}", "'parameters.controller_node.baseline_lookahead_gain': a log scale needs low > 0"),
    (LOOKAHEAD_MIN, "{low: -1.0, high: 4.0}", "'parameters.controller_node.baseline_lookahead_min.low': parameter "
     "'baseline_lookahead_min': expected a number in (0, 1e+06]"),
    ("  repeats: 2", "  repeats: 2\n  controllers: [paper]", "'evaluation.controllers': not allowed here"),
    ("  scenarios: [curve]", "  scenarios: [nowhere]", "evaluation: 'scenarios': unknown scenario 'nowhere'"),
    ("validation: {repeats: 2}", "validation: {seed: 1}", "'validation.seed': seeds 1..2 overlap the search's 0..1"),
    ("validation: {repeats: 2}", "objective: {terms: [{column: path_max_after_10s, statistic: p100}]}",
     "'objective.terms[0].statistic': expected mean, median, max or pNN"),
    ("validation: {repeats: 2}", "objective: {terms: [{column: path_max_after_10s, statistic: average}]}",
     "'objective.terms[0].statistic': expected mean, median, max or pNN (0 < NN < 100), got 'average'"),
    ("validation: {repeats: 2}", "objective: {terms: [{column: speed}]}", "'objective.terms[0].column': expected one of"),
    (LOOKAHEAD_GAIN, "sampler: cmaes\n", "'sampler': cmaes needs at least two numeric parameters"),
    ("baseline_lookahead_gain: {low: 0.0, high: 1.5}", "improved_speed_lead: {low: 0.0, high: 1.5}", "identified on the tractor"),
    ("    dynamics_node.plant_mass_scale: {uniform: [1.0, 1.3]}",
     "    dynamics_node.plant_mass_scale: {uniform: [1.0, 1.3]}\n    controller_node.baseline_lookahead_min: [1.0]",
     "'parameters.controller_node.baseline_lookahead_min': also set by 'evaluation.parameters'"),
]


@pytest.mark.parametrize("old, new, message", BAD, ids=[c[2][:48] for c in BAD])
def test_a_bad_tuning_spec_is_one_line_naming_the_key_exit_2_nothing_written(tmp_path, capsys, old, new, message):
    assert old in SMALL
    spec = spec_file(tmp_path, SMALL.replace(old, new, 1))
    out = tmp_path / "out"
    code = main(["tune", str(spec), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert str(spec) in err[0] and message in err[0], err[0]
    assert not out.exists()


def test_resume_refuses_a_study_made_from_another_spec(one_worker_study, tmp_path, capsys):
    import shutil

    out = tmp_path / "copy"
    shutil.copytree(one_worker_study, out)
    changed = spec_file(tmp_path, SMALL.replace("repeats: 2", "repeats: 3", 1))
    assert main(["tune", str(changed), "--out", str(out), "--resume", "--quiet"]) == 2
    assert "the study was made from another SPEC" in capsys.readouterr().err
    assert main(["tune", str(spec_file(tmp_path)), "--out", str(out), "--quiet"]) == 2  # no --resume: refused
    assert "exists already; use --resume" in capsys.readouterr().err


def test_the_benchs_tuning_study_counts_its_trials_and_runs():
    from tractor_sil.study.bench.sweeps import tuning_figures

    lines = []
    figures = tuning_figures(1, lines.append, duration=11.0)
    assert figures["trials"] == 1 and figures["runs"] == 8 + 2 * 8  # the trial's and the held-out runs
    assert figures["wall_s"] > 0 and figures["wall_over_shared_own"] > 0
    # the workers' CPU is counted (they end with the study): 24 runs cannot take none of it
    assert figures["workers_cpu_s"] > 0 and figures["idle_estimate_s"] >= figures["workers_cpu_s"] / 2
    assert "tuning study of 1 trials x 8 runs of 11 s" in lines[0]
