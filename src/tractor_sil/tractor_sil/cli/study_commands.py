"""``tractor-sil bench``, ``sweep`` and ``tune``: the studies of many runs."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from tractor_common.errors import ConfigError
from tractor_sil.cli.common import EXIT_CHECK_FAILED, EXIT_INTERRUPTED, EXIT_OK, _new_run_dir, integer, write_json


def cmd_bench(args: argparse.Namespace) -> int:
    from tractor_sil.config.files import config_dir
    from tractor_sil.study.bench.run import markdown, run_bench

    if args.write_docs and args.quick:
        raise ConfigError("--write-docs: only a full bench may rewrite docs/benchmarks.md; drop --quick")
    result = run_bench(quick=args.quick)
    if args.json is not None:
        write_json(args.json, result)
        print(f"wrote {args.json}")
    tables = [args.markdown] if args.markdown is not None else []
    if args.write_docs:
        tables.append(config_dir().resolve().parent / "docs" / "benchmarks.md")
    for table in tables:
        table.write_text(markdown(result), encoding="utf-8")
        print(f"wrote {table}")
    print("targets:")
    for target in result["targets"]:
        value = "-" if target["value"] is None else f"{target['value']:.4g}"
        print(f"  {'MET    ' if target['met'] else 'NOT MET'} {target['name']}: {value} (target {target['limit']})")
    missed = [t for t in result["targets"] if not t["met"]]
    if args.check and missed:
        print(f"tractor-sil: check failed: {len(missed)} of {len(result['targets'])} targets not met", file=sys.stderr)
        return EXIT_CHECK_FAILED
    return EXIT_OK


def cmd_sweep(args: argparse.Namespace) -> int:
    from tractor_sil.run.session import stop_on_signals
    from tractor_sil.study.sweep.results import run_sweep
    from tractor_sil.study.sweep.spec import STATUS_ERROR, STATUS_OK, load_spec, plan

    workers = integer(args.workers, "--workers")
    if workers < 1:
        raise ConfigError(f"--workers: expected an integer >= 1, got {args.workers!r}")
    spec = load_spec(args.spec)
    out = args.out or _new_run_dir(f"sweep-{spec.name}")
    total = len(plan(spec))
    bar = None
    if not args.quiet and sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=total, desc=spec.name, unit="run", leave=False)
    failed = 0

    def progress(row: dict[str, Any]) -> None:
        nonlocal failed
        failed += row["status"] != STATUS_OK
        if bar is not None:
            bar.update(1)
            bar.set_postfix(failed=failed)

    with stop_on_signals() as stop:
        def progress_or_stop(row: dict[str, Any]) -> None:
            progress(row)
            if stop():
                raise KeyboardInterrupt
        try:
            outcome = run_sweep(spec, out, workers=workers, scheduler=args.scheduler, resume=args.resume,
                                progress=progress_or_stop)
        finally:
            if bar is not None:
                bar.close()
    rows = outcome.rows
    errors = sum(r["status"] == STATUS_ERROR for r in rows)
    if not args.quiet:
        if not outcome.interrupted:
            print((out / "summary.md").read_text(encoding="utf-8"), end="")
        print(f"{'interrupted: ' if outcome.interrupted else ''}{len(rows)} of {total} runs in {out / 'results.csv'} "
              f"({outcome.ran} run now in {outcome.wall_s:.1f} s, {outcome.skipped} already there; "
              f"{sum(r['status'] != STATUS_OK for r in rows)} not ok, {errors} errors)")
    return EXIT_INTERRUPTED if outcome.interrupted else EXIT_OK


def cmd_tune(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from tractor_sil.run.session import stop_on_signals
    from tractor_sil.study.sweep.spec import plan
    from tractor_sil.study.tune.spec import load_tune_spec
    from tractor_sil.study.tune.study import run_study

    workers = integer(args.workers, "--workers")
    if workers < 1:
        raise ConfigError(f"--workers: expected an integer >= 1, got {args.workers!r}")
    spec = load_tune_spec(args.spec)
    if args.seed is not None:
        spec = replace(spec, seed=integer(args.seed, "--seed"))
    trials = spec.trials if args.trials is None else integer(args.trials, "--trials")
    if trials < 1:
        raise ConfigError(f"--trials: expected an integer >= 1, got {args.trials!r}")
    out = args.out or _new_run_dir(f"tune-{spec.name}")
    runs_per_trial = len(plan(spec.evaluation))
    bar = None
    if not args.quiet and sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=trials, desc=spec.name, unit="trial", leave=False)
    best = [float("inf")]
    runs = [0]

    def progress(event: str, value: Any) -> None:
        if event == "run":
            runs[0] += 1
        elif value.value is not None:
            best[0] = min(best[0], value.value)
        if bar is not None:
            if event == "trial":
                bar.update(1)
            bar.set_postfix(best=f"{best[0]:.4g}", run=f"{runs[0] % runs_per_trial or runs_per_trial}/{runs_per_trial}")

    with stop_on_signals() as stop:
        def progress_or_stop(event: str, value: Any) -> None:
            progress(event, value)
            if stop():
                raise KeyboardInterrupt
        try:
            outcome = run_study(spec, out, trials=trials, workers=workers, scheduler=args.scheduler, resume=args.resume,
                                progress=progress_or_stop)
        finally:
            if bar is not None:
                bar.close()
    if not args.quiet:
        if not outcome.interrupted and (out / "summary.md").exists():
            print((out / "summary.md").read_text(encoding="utf-8"), end="")
        print(f"{'interrupted: ' if outcome.interrupted else ''}{len(outcome.trials)} of {trials} trials in {out} "
              f"({outcome.ran} run now in {outcome.wall_s:.1f} s)")
    return EXIT_INTERRUPTED if outcome.interrupted else EXIT_OK
