"""A sweep into its folder: :func:`run_sweep` appends each finished run to results.csv (so a
killed sweep keeps them and ``--resume`` runs only the rest, re-evaluating the rows if only the
thresholds changed), then writes the summary; :func:`read_results` reads results.csv back.
"""

from __future__ import annotations

import csv
import json
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from tractor_common.errors import ConfigError
from tractor_sil.study.sweep.engines import dask_engine, local_engine
from tractor_sil.study.sweep.spec import (
    COLUMNS,
    GOAL_FAILURE,
    ID_COLUMNS,
    STATUS_ERROR,
    STATUS_FAILED,
    STATUS_OK,
    RunSpec,
    SweepSpec,
    Thresholds,
    plan,
)
from tractor_sil.study.sweep.summary import write_summary

# What a resumed sweep may change in its SPEC: the thresholds re-evaluate the rows already there
# (every other key changes the runs themselves); the name and the file's path change nothing.
RESUMABLE_CHANGES = ("name", "source", "thresholds")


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
