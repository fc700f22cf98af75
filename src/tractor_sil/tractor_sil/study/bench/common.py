"""What every section of the bench shares: the scenarios and controllers it runs, a target, how
a figure is shown on the page, and the machine the figures were measured on."""

from __future__ import annotations

import datetime
import os
import platform
from dataclasses import dataclass
from typing import Any

SCENARIOS = ("straight", "curve", "n_shape")
CONTROLLERS = ("paper", "improved", "pure_pursuit", "stanley")


@dataclass(frozen=True)
class Target:
    name: str
    value: float | None
    limit: str
    met: bool


def machine() -> dict[str, Any]:
    import numpy

    return {
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "date": datetime.datetime.now().isoformat(timespec="seconds"),
    }


def figure(x: Any, digits: int = 4) -> str:
    """A figure of the page with ``digits`` decimals; ``-`` for one not measured."""
    return "-" if x is None else f"{x:.{digits}f}"
