"""Fault injection for the ROS-free runner: what a real network and a real driver do wrong.

* ``drop``: lose a fraction of the messages of a topic (seeded, so runs stay repeatable);
* ``delay``: deliver a topic's messages late (the recorder, like any subscriber, gets them late);
* ``freeze``: the odometry driver hangs for an interval and republishes its last message,
  same stamp and pose;
* ``odom_noise``: Gaussian noise on the odometry position [m] and yaw [rad].
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, field

from tractor_common.errors import ConfigError
from tractor_common.topics import TOPIC_BY_KEY


@dataclass(frozen=True)
class FaultPlan:
    drop: dict[str, float] = field(default_factory=dict)  # topic key -> fraction in [0, 1]
    delay: dict[str, float] = field(default_factory=dict)  # topic key -> seconds >= 0
    freeze_start: float | None = None  # [s] sim time the odometry freezes
    freeze_duration: float = 0.0  # [s]
    odom_position_noise: float = 0.0  # [m] standard deviation
    odom_yaw_noise: float = 0.0  # [rad] standard deviation
    seed: int = 0

    def __post_init__(self) -> None:
        for kind, table in (("drop", self.drop), ("delay", self.delay)):
            for key, value in table.items():
                if key not in TOPIC_BY_KEY:
                    raise ConfigError(f"--{kind} {key}: unknown topic (expected one of: {', '.join(TOPIC_BY_KEY)})")
                if not math.isfinite(value) or value < 0.0 or (kind == "drop" and value > 1.0):
                    expected = "a fraction in [0, 1]" if kind == "drop" else "seconds >= 0"
                    raise ConfigError(f"--{kind} {key}: expected {expected}, got {value!r}")
        for name in ("freeze_duration", "odom_position_noise", "odom_yaw_noise"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0.0:
                raise ConfigError(f"fault '{name}': expected a number >= 0, got {value!r}")

    @property
    def active(self) -> bool:
        return bool(self.drop or self.delay or self.freeze_start is not None or self.odom_position_noise or self.odom_yaw_noise)

    def frozen(self, t: float) -> bool:
        return self.freeze_start is not None and self.freeze_start <= t < self.freeze_start + self.freeze_duration

    def rng(self) -> random.Random:
        return random.Random(self.seed)


def parse_topic_values(items: list[str] | None, flag: str) -> dict[str, float]:
    """``["odom:0.1", "cmd_drive:0.5"]`` -> ``{"odom": 0.1, "cmd_drive": 0.5}`` (CLI flags)."""
    result: dict[str, float] = {}
    for item in items or []:
        key, sep, value = item.partition(":")
        key = TOPIC_BY_KEY[key].key if key in TOPIC_BY_KEY else next(
            (t.key for t in TOPIC_BY_KEY.values() if t.name == key), key
        )
        try:
            result[key] = float(value) if sep else math.nan
        except ValueError:
            result[key] = math.nan
        if not sep or math.isnan(result[key]):
            raise ConfigError(f"{flag} {item}: expected TOPIC:NUMBER, e.g. {flag} odom:0.1")
    return result


def parse_interval(text: str | None, flag: str) -> tuple[float | None, float]:
    """``"100:2.5"`` -> (100.0, 2.5): start [s] and duration [s]."""
    if text is None:
        return None, 0.0
    start, sep, duration = text.partition(":")
    try:
        values = float(start), float(duration)
    except ValueError:
        values = (math.nan, math.nan)
    if not sep or not all(math.isfinite(v) and v >= 0 for v in values):
        raise ConfigError(f"{flag} {text}: expected START:DURATION in seconds, e.g. {flag} 100:2")
    return values
