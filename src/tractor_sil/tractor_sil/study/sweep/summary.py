"""A sweep's summary: rows grouped by :func:`group_axes`, their statistics (:func:`summarise`),
and :func:`write_summary`'s summary.md, results.parquet and summary.png.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from tractor_common.errors import TractorSilError
from tractor_sil.study.sweep.spec import STATUS_ERROR, STATUS_OK, SweepSpec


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
