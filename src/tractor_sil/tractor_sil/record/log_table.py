"""A foreign log read into SI arrays (:class:`LogTable`): what the CSV and NMEA readers give the
bag writer, and the errors they raise."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tractor_common.errors import ConfigError

LOG_NODE = "log_import"
# Every signal a log may carry, in the order the summary names them.
SIGNALS = ("time", "steering_command", "steering_angle", "speed", "speed_command", "position", "heading",
           "yaw_rate", "roll", "pitch", "wheel_speed", "engaged", "direction")
MISSING_CELLS = ("", "na", "n/a", "nan", "null", "none", "-")


class LogError(ConfigError):
    """A log cannot be imported; the message names the file, the line and the column."""


@dataclass
class LogTable:
    """A log's rows in SI, ready for the bag: what :func:`read_log` returns.

    ``values`` holds the signals present: ``steering_command`` (rad, 1/m or rad/s by the
    command's kind), ``steering_angle`` [rad], ``speed`` and ``speed_command`` [m/s, negative
    in reverse], ``east``/``north`` [m] (the antenna, ENU), ``heading`` [rad, ENU yaw],
    ``yaw_rate`` [rad/s], ``roll``/``pitch`` [rad], ``wheel_speed`` [rad/s], ``engaged`` and
    ``reverse`` (0/1).
    """

    source: Path
    kind: str  # "csv" | "nmea"
    time_ns: np.ndarray  # int64 log time of each row
    values: dict[str, np.ndarray]
    present: list[str]  # of SIGNALS
    rows: int  # data rows in the file
    dropped: int = 0  # rows left out: a cell without a number (NaN, empty)
    delimiter: str = ""
    origin: tuple[float, float] | None = None  # latitude, longitude of the odom origin (a geodetic log)
    local_origin: tuple[float, float] | None = None  # east, north of the odom origin in the log's frame [m]
    notes: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)  # a signal at odds with the others (log_checks)
    dropped_lines: list[str] = field(default_factory=list)  # the first few dropped rows: "line 12 (column 'v')"


def imported_log_hint(bag: Path) -> str:
    """What to run on ``bag`` instead, if it is an imported log (``/tractor/parameters`` of node
    ``log_import``): a log has no controller's topics to report on or replay. Else ''."""
    from tractor_common.messages import parameters_from_msg
    from tractor_common.topics import TOPIC_BY_KEY
    from tractor_sil.record.bag import read_bag

    topic = TOPIC_BY_KEY["parameters"].name
    try:
        for message in read_bag(bag, {topic}).messages:
            if parameters_from_msg(message.message).get("node") == LOG_NODE:
                return ("; it is an imported log (no controller, no reference): 'tractor-sil identify BAG' "
                        "fits its steering, 'tractor-sil validate BAG --realism PROFILE' checks the simulator "
                        "against it")
    except Exception:  # noqa: BLE001 - only a hint: the caller's own error stands
        return ""
    return ""
