"""What every command of ``tractor-sil`` shares: exit codes, option parsing, the progress bar."""

from __future__ import annotations

import datetime
import json
import sys
from pathlib import Path
from typing import Any

from tractor_common.errors import ConfigError

EXIT_OK, EXIT_CHECK_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130


def _new_run_dir(scenario: str) -> Path:
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    base = Path("runs") / f"{scenario}-{stamp}"
    candidate, n = base, 1
    while candidate.exists():
        n += 1
        candidate = base.with_name(f"{base.name}-{n}")
    return candidate


def number(text: str | None, option: str) -> float | None:
    """A numeric option's value (range checks are the job's, so they are the same for every caller)."""
    if text is None:
        return None
    try:
        return float(text)
    except ValueError:
        raise ConfigError(f"{option}: expected a number, got {text!r}") from None


def integer(text: str, option: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise ConfigError(f"{option}: expected an integer >= 0, got {text!r}")
    return value


class ProgressBar:
    """Simulated time and ETA on stderr with tqdm, only on a terminal (never in logs)."""

    def __init__(self, label: str, enabled: bool) -> None:
        self.label = label
        self.enabled = enabled and sys.stderr.isatty()
        self.bar: Any = None

    def start(self, total_s: float) -> None:
        if self.enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=round(total_s, 1), desc=self.label, unit="sim s", leave=False,
                            bar_format="{desc} {bar} {n:.0f}/{total:.0f} sim s [{elapsed}<{remaining}]")

    def __call__(self, fraction: float) -> None:
        if self.bar is not None:
            self.bar.n = round(min(fraction, 1.0) * self.bar.total, 1)
            self.bar.refresh()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def write_json(path: Path, data: dict[str, Any]) -> None:
    path.write_text(json.dumps(data, indent=2, sort_keys=False) + "\n", encoding="utf-8")
