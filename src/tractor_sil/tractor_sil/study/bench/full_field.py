"""The bench's full-field section: the irregular example field's whole plan driven as a user drives
it (``tractor-sil plan``, then ``tractor-sil run`` recording its bag, then ``tractor-sil report``
of that bag, each its own process), and what it costs beside the simulation loop: the work after
the loop (metrics, field figures, plots), the report of the bag, the bag's size, the process's
real-time factor. The full bench only (a few minutes); the quick one leaves it out.

The targets are per 10 000 s simulated (a long day's field), so they hold for a field of any
size: the loop's time and the bag grow with the run, the work after it must stay a small share.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from tractor_sil.study.bench.common import Target, figure

FIELD = "irregular.geojson"
PER_S = 10_000.0  # [s] simulated: the targets' run length
TARGET_AFTER_LOOP = 0.15  # the process's time beyond its loop, over the loop's
TARGET_REPORT_S = 60.0  # [s] report of the bag, per PER_S simulated
TARGET_BAG_MB = 0.4 * 1.4 * 1024  # [MB] per PER_S simulated (40 % of an uncompressed field bag's 1.4 GiB)
TARGET_PROCESS_RTF = 40.0


def _cli(*arguments: str) -> float:
    """Run ``tractor-sil`` in its own process; its wall time [s]."""
    started = time.perf_counter()
    subprocess.run([sys.executable, "-m", "tractor_sil.cli", *arguments], check=True, capture_output=True, text=True)
    return time.perf_counter() - started


def full_field_section(quick: bool, log: Callable[[str], None]) -> dict[str, Any] | None:
    if quick:
        return None
    from tractor_sil.config.files import config_dir

    log(f"full field ({FIELD}, the whole plan, improved under rtk, recorded):")
    with tempfile.TemporaryDirectory() as folder:
        plan, run, report = Path(folder) / "plan", Path(folder) / "run", Path(folder) / "report"
        _cli("plan", str(config_dir() / "fields" / FIELD), "--out", str(plan), "--no-plot")
        process_s = _cli("run", "--scenario", str(plan / "scenario.yaml"), "--controller", "improved", "--realism", "rtk",
                         "--seed", "1", "--out", str(run), "--quiet")
        metrics = json.loads((run / "metrics.json").read_text())
        report_s = _cli("report", str(run), "--out", str(report))
        bag_mb = sum(p.stat().st_size for p in (run / "bag").iterdir()) / 1e6
    sim_s, loop_s = float(metrics["sim_time_s"]), float(metrics["wall_time_s"])
    entry = {"field": FIELD, "sim_time_s": sim_s, "loop_s": loop_s, "process_s": process_s, "report_s": report_s,
             "bag_mb": bag_mb, "after_loop_share": (process_s - loop_s) / loop_s, "process_rtf": sim_s / process_s,
             "report_s_per_10000": report_s * PER_S / sim_s, "bag_mb_per_10000": bag_mb * PER_S / sim_s,
             "path_max_after_10s": metrics["path_error"]["max_after_10s"], "reached_goal": metrics["reached_goal"]}
    log(f"  {sim_s:.0f} s simulated: loop {loop_s:.1f} s, process {process_s:.1f} s (after the loop "
        f"{100 * entry['after_loop_share']:.1f} % of it, RTF {entry['process_rtf']:.0f}x); report {report_s:.1f} s; "
        f"bag {bag_mb:.0f} MB")
    return entry


def full_field_targets(entry: dict[str, Any] | None) -> list[Target]:
    if entry is None:
        return []
    return [
        Target("full field: the process beyond its loop, over the loop", entry["after_loop_share"],
               f"<= {TARGET_AFTER_LOOP:g}", entry["after_loop_share"] <= TARGET_AFTER_LOOP),
        Target("full field: report of the bag per 10 000 s simulated [s]", entry["report_s_per_10000"],
               f"<= {TARGET_REPORT_S:g} s", entry["report_s_per_10000"] <= TARGET_REPORT_S),
        Target("full field: the bag per 10 000 s simulated [MB]", entry["bag_mb_per_10000"],
               f"<= {TARGET_BAG_MB:.0f} MB", entry["bag_mb_per_10000"] <= TARGET_BAG_MB),
        Target("full field: process real-time factor", entry["process_rtf"], f">= {TARGET_PROCESS_RTF:g}",
               entry["process_rtf"] >= TARGET_PROCESS_RTF),
    ]


def full_field_markdown(entry: dict[str, Any] | None) -> list[str]:
    if entry is None:
        return []
    e = entry
    return [
        "",
        f"## A whole field, recorded (`{e['field']}`'s plan, improved under rtk, seed 1)",
        "",
        "Each step its own `tractor-sil` process, as a user runs it; the targets per 10 000 s simulated.",
        "",
        "| simulated [s] | loop [s] | process [s] | after the loop / loop | process RTF | report [s] | "
        "report per 10 000 s [s] | bag [MB] | bag per 10 000 s [MB] | path max after 10 s [m] |",
        "|---|---|---|---|---|---|---|---|---|---|",
        f"| {e['sim_time_s']:.0f} | {e['loop_s']:.1f} | {e['process_s']:.1f} | {figure(e['after_loop_share'], 3)} | "
        f"{e['process_rtf']:.0f} | {e['report_s']:.1f} | {e['report_s_per_10000']:.0f} | {e['bag_mb']:.0f} | "
        f"{e['bag_mb_per_10000']:.0f} | {figure(e['path_max_after_10s'])} |",
    ]
