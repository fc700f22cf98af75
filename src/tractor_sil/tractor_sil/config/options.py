"""Checks of the command-line options every job takes the same way: numbers and ``--out`` folders."""

from __future__ import annotations

import math
from pathlib import Path

from tractor_common.errors import ConfigError


def check_number(value: float | None, option: str, *, minimum: float = 0.0, inclusive: bool = False) -> None:
    """A numeric option must be finite and above ``minimum`` (or equal, with ``inclusive``)."""
    if value is None:
        return
    ok = math.isfinite(value) and (value >= minimum if inclusive else value > minimum)
    if not ok:
        bound = f">= {minimum:g}" if inclusive else f"> {minimum:g}"
        raise ConfigError(f"{option}: expected a finite number {bound}, got {value!r}")


def check_out_dir(out_dir: Path, what: str, outputs: tuple[str, ...]) -> None:
    """``--out`` must be a folder that does not hold ``outputs`` of an earlier run (they would
    be overwritten, or mixed with this one's)."""
    if out_dir.exists() and not out_dir.is_dir():
        raise ConfigError(f"--out {out_dir}: is a file; expected a folder for the {what}")
    there = [name for name in outputs if (out_dir / name).exists()]
    if there:
        raise ConfigError(f"--out {out_dir}: holds an earlier {what} already ({', '.join(there)}); choose another --out")
