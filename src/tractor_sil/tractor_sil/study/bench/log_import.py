"""The bench's import-log section: how long `tractor-sil import-log` takes on a 60 s autosteer log
at 50 Hz (3000 rows: every signal of config/logs/example.yaml), and `export-log` back; the
target that such a log imports in 5 s."""

from __future__ import annotations

import math
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from tractor_sil.study.bench.common import Target

TARGET_IMPORT_S = 5.0  # [s] a 60 s log at 50 Hz
LOG_ROWS, LOG_RATE = 3000, 50.0
REPEATS = 3  # the best of three, as the speed section times


def ecu_log(path: Path, rows: int = LOG_ROWS, rate: float = LOG_RATE) -> Path:
    """A synthetic log in the example map's columns: a sine of the steering, a straight east."""
    lines = ["t_s,t_ns,steer_target,steer_meas,gnss_speed,ant_e,ant_n,gnss_course,gyro_z,state"]
    for i in range(rows):
        t = i / rate
        ns = round(t * 1e9)
        lines.append(f"{1_700_000_000 + ns // 10**9},{ns % 10**9},{5 * math.sin(t):.4f},{5 * math.sin(t - 0.1):.4f},"
                     f"4.86,{1.35 * t:.4f},0.0,90.0,0.0,{3 if t > 5.0 else 1}")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def log_import_section(quick: bool, log: Callable[[str], None]) -> dict[str, Any]:
    from tractor_sil.config.files import config_dir
    from tractor_sil.record.log_export import export_log
    from tractor_sil.record.log_import import import_log

    log(f"import-log ({LOG_ROWS} rows at {LOG_RATE:g} Hz, config/logs/example.yaml):")
    column_map = config_dir() / "logs" / "example.yaml"
    imports, exports = [], []
    with tempfile.TemporaryDirectory() as folder:
        source = ecu_log(Path(folder) / "log.csv")
        for n in range(1 if quick else REPEATS):
            started = time.perf_counter()
            import_log(source, column_map, Path(folder) / f"bag{n}")
            imports.append(time.perf_counter() - started)
            started = time.perf_counter()
            export_log(Path(folder) / f"bag{n}", column_map, Path(folder) / f"back{n}.csv")
            exports.append(time.perf_counter() - started)
    entry = {"rows": LOG_ROWS, "rate_hz": LOG_RATE, "repeats": len(imports), "import_s": min(imports),
             "export_s": min(exports)}
    log(f"  import {entry['import_s']:.2f} s, export {entry['export_s']:.2f} s")
    return entry


def log_import_targets(entry: dict[str, Any]) -> list[Target]:
    return [Target(f"import-log of a {LOG_ROWS}-row {LOG_RATE:g} Hz log [s]", entry["import_s"],
                   f"<= {TARGET_IMPORT_S:g}", entry["import_s"] <= TARGET_IMPORT_S)]


def log_import_markdown(entry: dict[str, Any] | None) -> list[str]:
    repeats = entry["repeats"] if entry else REPEATS
    lines = ["", f"## import-log and export-log (docs/real_logs.md; {LOG_ROWS} rows at {LOG_RATE:g} Hz, best of "
             f"{repeats})", "", "| import-log [s] | export-log [s] |", "|---|---|"]
    if entry:
        lines.append(f"| {entry['import_s']:.2f} | {entry['export_s']:.2f} |")
    return lines
