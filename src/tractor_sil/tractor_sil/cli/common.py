"""What every command of ``tractor-sil`` shares: exit codes, option parsing, the progress bar."""

from __future__ import annotations

import datetime
import json
import sys
import threading
import time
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
    """Progress on stderr: on a terminal, simulated time and ETA with tqdm, then each stage of
    the work after the loop (metrics, field figures, plots) as it starts; elsewhere (a log, CI)
    a line a minute at most, saying how far the run or which stage it is in, so a long field run
    is never silent for minutes and a short one prints nothing."""

    QUIET_S = 60.0  # [s] off a terminal: the longest silence

    def __init__(self, label: str, enabled: bool) -> None:
        self.label = label
        self.enabled = enabled
        self.terminal = enabled and sys.stderr.isatty()
        self.bar: Any = None
        self.total_s = 0.0
        self.fraction = 0.0
        self.current = "simulating"
        self.started = self.last_line = time.monotonic()
        self._heartbeat: threading.Event | None = None

    def start(self, total_s: float) -> None:
        self.total_s = total_s
        if self.terminal:
            from tqdm import tqdm

            self.bar = tqdm(total=round(total_s, 1), desc=self.label, unit="sim s", leave=False,
                            bar_format="{desc} {bar} {n:.0f}/{total:.0f} sim s [{elapsed}<{remaining}]")
        elif self.enabled and self._heartbeat is None:
            self._heartbeat = threading.Event()
            threading.Thread(target=self._beat, args=(self._heartbeat,), daemon=True).start()

    def __call__(self, fraction: float) -> None:
        self.fraction = min(fraction, 1.0)
        if self.bar is not None:
            self.bar.n = round(self.fraction * self.bar.total, 1)
            self.bar.refresh()

    def stage(self, name: str) -> None:
        """The work has moved on to ``name`` (after the simulation loop)."""
        self.current = name
        if self.bar is not None:
            self.bar.close()
            self.bar = None
        if self.terminal:
            print(f"\r{self.label}: {name}...\033[K", end="", file=sys.stderr, flush=True)

    def _line(self) -> str:
        elapsed = time.monotonic() - self.started
        if self.current == "simulating":
            return (f"tractor-sil: {self.label}: simulated {self.fraction * self.total_s:.0f} of {self.total_s:.0f} s "
                    f"({100.0 * self.fraction:.0f} %) after {elapsed:.0f} s")
        return f"tractor-sil: {self.label}: {self.current} ({elapsed:.0f} s since the start)"

    def _beat(self, stop: threading.Event) -> None:
        while not stop.wait(self.QUIET_S):
            print(self._line(), file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None
        if self.terminal and self.current != "simulating":
            print("\r\033[K", end="", file=sys.stderr, flush=True)
        if self._heartbeat is not None:
            self._heartbeat.set()
            self._heartbeat = None


def write_json(path: Path, data: dict[str, Any]) -> None:
    path.write_text(json.dumps(data, indent=2, sort_keys=False) + "\n", encoding="utf-8")
