"""An NMEA 0183 recording (GGA, RMC, VTG, HDT, ZDA) read into a :class:`LogTable`, with pynmeagps.

pynmeagps parses and checks every sentence (its checksum, its fields' types) as the standard
defines them, talker ids included (GP, GN, GL, ...), so the sentences' many variants are not
re-implemented here. One row per epoch: the sentences that carry a time (GGA, RMC) open or
join the epoch of their time, those without one (VTG, HDT) join the latest. The date comes from
RMC or ZDA (without one the time is seconds of 1970-01-01); a time of day that jumps back by
more than 12 h is the next day.

Row values: position (GGA's fix, else RMC's), speed (RMC's knots, else VTG's km/h), heading
(HDT's true heading, else the course over ground of RMC or VTG, said in the notes).
"""

from __future__ import annotations

import datetime
import math
from pathlib import Path
from typing import Any

import numpy as np

from tractor_sil.record.column_map import ColumnMap
from tractor_sil.record.log_table import SIGNALS, LogError, LogTable

SENTENCES = ("GGA", "RMC", "VTG", "HDT", "ZDA")
KNOT = 1852.0 / 3600.0  # [m/s]
DAY_NS = 86_400 * 1_000_000_000


def _number(value: Any) -> float:
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else math.nan


def _sentences(path: Path) -> tuple[list[Any], int]:
    """The parsed GGA/RMC/VTG/HDT sentences of the file and how many lines failed their check."""
    from pynmeagps import VALCKSUM, NMEAMessageError, NMEAParseError, NMEAReader, NMEATypeError

    parsed, bad = [], 0
    try:
        lines = Path(path).read_text(encoding="ascii", errors="replace").splitlines()
    except OSError as exc:
        raise LogError(f"{path}: cannot read the log: {exc.strerror or exc}") from exc
    for line in lines:
        line = line.strip()
        if not line.startswith("$") or line[3:6] not in SENTENCES:
            continue
        try:
            parsed.append(NMEAReader.parse(line, validate=VALCKSUM))
        except (NMEAParseError, NMEAMessageError, NMEATypeError, ValueError):
            bad += 1
    return parsed, bad


def read_nmea_log(path: Path, cmap: ColumnMap) -> LogTable:
    """The epochs of the NMEA file ``path``; positions stay geodetic (the caller projects them)."""
    sentences, bad = _sentences(path)
    epochs: list[dict[str, Any]] = []
    dated: tuple[int, datetime.date] | None = None  # the first epoch with a date (RMC, ZDA), and the date
    for message in sentences:
        kind = message.msgID
        if kind in ("GGA", "RMC"):
            if not isinstance(message.time, datetime.time):
                continue  # no time: no fix yet
            if not epochs or epochs[-1]["tod"] != message.time:
                epochs.append({"tod": message.time})
            if kind == "RMC" and isinstance(message.date, datetime.date) and dated is None:
                dated = (len(epochs) - 1, message.date)
            epoch = epochs[-1]
            if kind == "GGA" and int(_number(message.quality) or 0) > 0:
                epoch["latitude"], epoch["longitude"] = _number(message.lat), _number(message.lon)
            elif kind == "RMC" and message.status == "A":
                epoch.setdefault("latitude", _number(message.lat))
                epoch.setdefault("longitude", _number(message.lon))
                epoch["speed"] = _number(message.spd) * KNOT
                epoch.setdefault("course", _number(message.cog))
        elif epochs and kind == "VTG":
            epochs[-1].setdefault("speed", _number(message.sogk) / 3.6)
            epochs[-1].setdefault("course", _number(message.cogt))
        elif epochs and kind == "ZDA" and dated is None:
            try:
                dated = (len(epochs) - 1, datetime.date(int(message.year), int(message.month), int(message.day)))
            except (TypeError, ValueError):
                pass
        elif epochs and kind == "HDT":
            epochs[-1]["heading"] = _number(message.headingT)
    if not epochs:
        failed = f", {bad} failed their checksum or fields' check" if bad else ""
        raise LogError(f"{path}: no GGA or RMC sentence with a time (of {len(sentences)} sentences read{failed})")
    notes = [] if dated is not None else ["no RMC or ZDA sentence with a date: the time is seconds of the day"]
    if bad:
        notes.append(f"{bad} sentences failed their checksum or fields' check and were left out")
    of_day, days = [], []  # each epoch's time of day [ns] and the days since the first epoch's
    for epoch in epochs:
        tod = epoch["tod"]
        ns = ((tod.hour * 60 + tod.minute) * 60 + tod.second) * 1_000_000_000 + tod.microsecond * 1000
        days.append(days[-1] + (ns < of_day[-1] - DAY_NS // 2) if days else 0)  # past midnight
        of_day.append(ns)
    first_day = dated[1] - datetime.timedelta(days=days[dated[0]]) if dated else datetime.date(1970, 1, 1)
    start_ns = int(datetime.datetime.combine(first_day, datetime.time(0), datetime.timezone.utc).timestamp()) * 10**9
    time_ns = [start_ns + ns + day * DAY_NS for ns, day in zip(of_day, days)]
    values: dict[str, np.ndarray] = {}
    present = ["time"]

    def column(key: str) -> np.ndarray:
        return np.array([epoch.get(key, math.nan) for epoch in epochs], dtype=np.float64)

    if any("latitude" in e for e in epochs):
        values["latitude"], values["longitude"] = column("latitude"), column("longitude")
        present.append("position")
    if any("speed" in e for e in epochs):
        values["speed"] = column("speed")
        present.append("speed")
    source = "heading" if any("heading" in e for e in epochs) else "course"
    if any(source in e for e in epochs):
        values["heading"] = np.pi / 2.0 - np.radians(column(source))  # true (compass) -> ENU yaw
        present.append("heading")
        if source == "course":
            notes.append("no HDT sentence: the heading is the course over ground (RMC/VTG)")
    finite = np.ones(len(epochs), dtype=bool)
    for array in values.values():
        finite &= np.isfinite(array)
    if not finite.any():
        raise LogError(f"{path}: no epoch holds every signal ({', '.join(present[1:])})")
    stamps = np.asarray(time_ns, dtype=np.int64)[finite]
    back = np.flatnonzero(np.diff(stamps) < 0)
    if back.size:
        raise LogError(f"{path}: epoch {int(back[0]) + 2}: time runs backwards")
    order = [s for s in SIGNALS if s in present]
    return LogTable(Path(path), "nmea", stamps, {k: v[finite] for k, v in values.items()}, order, len(epochs),
                    int((~finite).sum()), "", notes=notes)
