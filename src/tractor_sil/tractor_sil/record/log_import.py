"""A foreign log (a CSV export of an autosteer ECU, a data logger's file, an NMEA 0183 recording)
read into SI arrays and written as a bag of the topic contract (docs/real_logs.md).

The bag, what ``identify`` and ``validate`` read (docs/interfaces.md, "An imported log"):
``/tractor/odom`` (the rear-axle centre in ENU: the antenna's lever arm removed with the
heading), ``/tractor/joint_states`` (``front_steer``; ``rear_wheel`` only with a wheel speed),
the steering command on ``/tractor/cmd/ackermann`` (an angle; a curvature kappa becomes
``atan(kappa * wheelbase)``) or ``/tractor/cmd/steer`` (a rate, ``/tractor/cmd/drive`` beside
it), ``/tractor/imu/data``, ``/tractor/engaged`` at the start and at every change and
``/tractor/parameters`` (node ``log_import``: the log's identity). Only the topics the log has are written, every message at
the log's own time. The bag is written in a folder beside ``--out`` and moved into place
whole, so a refused log leaves nothing behind.
"""

from __future__ import annotations

import csv
import datetime
import json
import math
import os
import re
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tractor_common.params import did_you_mean
from tractor_sil.record.column_map import ColumnMap, load_column_map
from tractor_sil.record.log_checks import check_time_steps, motion_warnings, summarise_segments
from tractor_sil.record.log_table import MISSING_CELLS, SIGNALS, LogError, LogTable


@dataclass
class ImportSummary:
    """What ``import-log`` prints."""

    table: LogTable
    column_map: ColumnMap
    segments: list[tuple[float, float]]  # [s] log time of each segment's first and last row
    rate_hz: float
    duration_s: float
    engaged_s: float | None
    counts: dict[str, int]
    out: Path

    @property
    def missing(self) -> list[str]:
        return [s for s in SIGNALS if s not in self.table.present]

    def lines(self) -> list[str]:
        t = self.table
        what = "NMEA 0183" if t.kind == "nmea" else f"CSV, delimiter {t.delimiter!r}"
        lines = [f"{t.source} ({what}): {t.rows} rows, {self.rate_hz:.1f} Hz, {self.duration_s:.2f} s"]
        if t.dropped:
            where = f": {', '.join(t.dropped_lines)}{', ...' if t.dropped > len(t.dropped_lines) else ''}" \
                if t.dropped_lines else ""
            lines.append(f"  dropped: {t.dropped} rows with a cell that holds no number (NaN or empty){where}")
        gap = self.column_map.max_gap
        lines.append(f"  segments: {len(self.segments)}" + (
            f" (the log split at gaps longer than max_gap {gap:g} s: {summarise_segments(self.segments)})"
            if len(self.segments) > 1 else ""))
        if self.engaged_s is not None:
            lines.append(f"  engaged: {self.engaged_s:.2f} s of {self.duration_s:.2f} s")
        lines.append(f"  signals: {', '.join(t.present)}")
        lines.append(f"  missing: {', '.join(self.missing) or 'none'} (left out of the bag)")
        if "steering_command" in t.present:
            kind = self.column_map.command_kind
            extra = f" (angle = atan(curvature * {self.column_map.wheelbase:g} m))" if kind == "curvature" else ""
            lines.append(f"  steering command: {kind}{extra}")
        lines += [f"  note: {note}" for note in t.notes]
        lines += [f"  warning: {warning}" for warning in t.warnings]
        lines.append("  topics: " + ", ".join(f"{topic} {n}" for topic, n in self.counts.items()))
        lines.append(f"wrote {self.out}")
        return lines


# --- reading -----------------------------------------------------------------------------------


def is_nmea(path: Path) -> bool:
    """The file's first non-empty line is an NMEA sentence (``$GPGGA,...``)."""
    try:
        with open(path, encoding="ascii", errors="replace") as stream:
            for line in stream:
                if line.strip():
                    return line.lstrip().startswith(("$", "!"))
    except OSError as exc:
        raise LogError(f"{path}: cannot read the log: {exc.strerror or exc}") from exc
    return False


def _delimiter(path: Path, lines: list[str], cmap: ColumnMap) -> str:
    if cmap.delimiter is not None:
        return cmap.delimiter
    sample = "\n".join(lines[:20])
    candidates = ";\t|" if cmap.decimal == "," else ",;\t|"  # a decimal comma separates no columns
    try:
        return csv.Sniffer().sniff(sample, delimiters=candidates + " ").delimiter
    except csv.Error:
        if not any(c in lines[0] for c in candidates):
            return " " if len(lines[0].split()) > 1 else candidates[0]  # columns aligned with spaces, or one column
        raise LogError(f"{path}: cannot tell the delimiter of the columns; give it in the column map "
                       "(delimiter: ';')") from None


def _numbers(path: Path, cells: list[str], column: str, what: str, lines: list[int], decimal: str) -> np.ndarray:
    """A column's cells as float64; a cell of text names its line."""
    if decimal == ",":
        cells = [c.replace(",", ".") for c in cells]
    cells = ["nan" if c.strip().lower() in MISSING_CELLS else c for c in cells]
    try:
        return np.asarray(cells, dtype=np.float64)
    except ValueError:
        for i, cell in enumerate(cells):
            try:
                float(cell)
            except ValueError:
                hint = " (a decimal comma? give decimal: ',' in the column map)" if re.fullmatch(
                    r"\s*[-+]?\d+,\d+\s*", cell) else ""
                raise LogError(f"{path}:{lines[i]}: column '{column}' ({what}): expected a number, "
                               f"got {cell.strip()!r}{hint}") from None
        raise


def _matches(cells: list[str], values: tuple[Any, ...]) -> np.ndarray:
    """1.0 where a cell is one of ``values`` (numbers compare as numbers: '3.0' is 3), else 0.0,
    NaN where the cell is empty."""
    numbers = {float(v) for v in values if isinstance(v, (int, float)) and not isinstance(v, bool)}
    texts = {str(v).strip().lower() for v in values if not isinstance(v, bool)}
    for v in values:  # YAML reads on, yes, true (and off, no, false) as booleans: each stands for all three
        if isinstance(v, bool):
            texts |= {"true", "yes", "on"} if v else {"false", "no", "off"}
    out = np.zeros(len(cells))
    for i, cell in enumerate(cells):
        text = cell.strip().lower()
        if text in ("", "nan"):
            out[i] = math.nan
            continue
        hit = text in texts
        if not hit and numbers:
            try:
                hit = float(text) in numbers
            except ValueError:
                hit = False
        out[i] = 1.0 if hit else 0.0
    return out


def read_csv_log(path: Path, cmap: ColumnMap) -> LogTable:
    """The CSV log ``path`` (a header row, then one row per sample) read through ``cmap``."""
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise LogError(f"{path}: cannot read the log: {exc.strerror or exc}") from exc
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:  # a Windows terminal's export: its column names in cp1252 ("Lenkwinkel [°]")
        text = raw.decode("cp1252", errors="replace")
    lines = text.splitlines()
    skipped = 0
    while skipped < len(lines) and (not lines[skipped].strip() or lines[skipped].lstrip().startswith("#")):
        skipped += 1  # a logger's preamble of comments
    lines = lines[skipped:]
    if len(lines) < 2:
        raise LogError(f"{path}: expected a header row and at least one row of data")
    if cmap.time is None:
        raise LogError(f"{path}: the column map has no 'time' (e.g. time: {{column: t, unit: s}})")
    delimiter = _delimiter(path, lines, cmap)
    reader = csv.reader(lines, delimiter=delimiter, skipinitialspace=True)
    header = [name.strip() for name in next(reader)]
    body, line_of = [], []  # the data rows, and the file's line of each
    for row in reader:
        if any(cell.strip() for cell in row):
            body.append(row)
            line_of.append(skipped + reader.line_num)
    if not body:
        raise LogError(f"{path}: expected a header row and at least one row of data")
    index = {name: i for i, name in enumerate(header)}
    for column, what in cmap.columns().items():
        if column not in index:
            other = other_delimiter(lines[0], delimiter, list(cmap.columns()))
            if other is not None:
                raise LogError(f"{path}: column '{column}' ({what}) is not in the log: its header is delimited by "
                               f"{other!r}, not {delimiter!r}; give delimiter: {other!r} in the column map (or "
                               "leave the key out to have it told)")
            shown = ", ".join(header[:25]) + (", ..." if len(header) > 25 else "")
            raise LogError(f"{path}: column '{column}' ({what}) is not in the log{did_you_mean(column, header)} "
                           f"(its columns: {shown})")

    def cells(column: str) -> list[str]:
        i = index[column]
        return [row[i] if i < len(row) else "" for row in body]

    def numbers(column: str, what: str) -> np.ndarray:
        return _numbers(path, cells(column), column, what, line_of, cmap.decimal)

    values: dict[str, np.ndarray] = {}
    present = ["time"]
    t = cmap.time
    if t.seconds:
        seconds, nanoseconds = numbers(t.seconds, "time seconds"), numbers(t.nanoseconds, "time nanoseconds")
        timed = np.isfinite(seconds) & np.isfinite(nanoseconds)
        time_ns = (np.round(np.where(timed, seconds, 0.0)).astype(np.int64) * 1_000_000_000
                   + np.round(np.where(timed, nanoseconds, 0.0)).astype(np.int64))
    elif t.unit == "iso":
        time_ns, timed = iso_times(path, cells(t.column), t.column, line_of)
    else:
        from tractor_sil.record.column_map import TIME_UNITS

        time_s = numbers(t.column, "time") * TIME_UNITS[t.unit]
        timed = np.isfinite(time_s)
        time_ns = np.round(np.where(timed, time_s, 0.0) * 1e9).astype(np.int64)
    for name, signal in cmap.signals.items():
        values[name] = signal.to_si(numbers(signal.column, name))
        present.append(name)
    if cmap.command is not None:
        values["steering_command"] = cmap.command.to_si(numbers(cmap.command.column, "steering_command"))
        present.append("steering_command")
    if cmap.position is not None:
        a, b = (s.to_si(numbers(s.column, f"position.{s.name}")) for s in cmap.position)
        values["latitude" if cmap.geodetic else "east"], values["longitude" if cmap.geodetic else "north"] = a, b
        present.append("position")
    warnings = []
    for key, spec in (("engaged", cmap.engaged), ("reverse", cmap.direction)):
        if spec is not None:
            values[key] = _matches(cells(spec[0]), spec[1])
            present.append("engaged" if key == "engaged" else "direction")
            if key == "engaged" and not np.any(values[key] > 0.5):
                warnings.append(unmatched_state(spec[0], spec[1], cells(spec[0])))
    column_of = {name: signal.column for name, signal in cmap.signals.items()}
    column_of |= {"steering_command": cmap.command.column} if cmap.command else {}
    column_of |= dict(zip(("latitude", "longitude") if cmap.geodetic else ("east", "north"),
                          (s.column for s in cmap.position))) if cmap.position else {}
    column_of |= {key: spec[0] for key, spec in (("engaged", cmap.engaged), ("reverse", cmap.direction)) if spec}
    for key, array in values.items():
        if len(array) and not np.isfinite(array).any():
            raise LogError(f"{path}: column '{column_of[key]}' ({SIGNAL_NAME.get(key, key)}) holds no value in any of "
                           f"its {len(array)} rows; leave the signal out of the column map if the log lacks it")
    notes = hold_sparse(values, timed)
    finite = timed.copy()
    for array in values.values():
        finite &= np.isfinite(array)
    dropped = int(len(body) - finite.sum())
    if not finite.any():
        raise LogError(f"{path}: no row holds a number in every column the map reads ({len(body)} rows)")
    dropped_lines = []
    for k in np.flatnonzero(~finite)[:5]:
        empty = [column_of[key] for key, array in values.items() if not np.isfinite(array[k])]
        empty = empty or list(t.columns)
        dropped_lines.append(f"line {line_of[k]} (column '{empty[0]}')")
    lines_of_rows = np.asarray(line_of)[finite]
    values = {k: v[finite] for k, v in values.items()}
    time_ns = time_ns[finite]
    check_time(path, time_ns, lines_of_rows)
    check_time_steps(path, time_ns, lines_of_rows, cmap, header)
    order = [s for s in SIGNALS if s in present]
    return LogTable(Path(path), "csv", time_ns, values, order, len(body), dropped, delimiter, notes=notes,
                    dropped_lines=dropped_lines, warnings=warnings)


SIGNAL_NAME = {"reverse": "direction"}


def other_delimiter(header: str, delimiter: str, columns: list[str]) -> str | None:
    """Another delimiter that splits the header row into cells holding more of the map's columns."""
    def hits(d: str) -> int:
        cells = {c.strip().strip('"') for c in header.split(d)}
        return sum(column in cells for column in columns)

    best = max((d for d in ",;\t|" if d != delimiter), key=hits)
    return best if hits(best) > hits(delimiter) else None


def unmatched_state(column: str, values: tuple[Any, ...], cells: list[str], shown: int = 6) -> str:
    """The warning for an engaged column none of whose rows holds one of ``values``."""
    distinct: list[str] = []
    for cell in cells:
        text = cell.strip()
        if text and text not in distinct:
            distinct.append(text)
            if len(distinct) > shown:
                break
    listed = ", ".join(distinct[:shown]) + (", ..." if len(distinct) > shown else "")
    return (f"engaged ('{column}'): no row holds {' or '.join(repr(v) for v in values)}, so the log is never "
            f"engaged; the column holds {listed or 'nothing'} (give engaged: values: [...] from these)")


def hold_sparse(values: dict[str, np.ndarray], timed: np.ndarray) -> list[str]:
    """A signal empty in more than half of the timed rows is one logged at a lower rate than the
    rows (a 10 Hz fix in a 50 Hz log): each of its samples is held until the next (what a
    controller reading it sees), instead of dropping the rows between. Returns the notes."""
    notes = []
    rows = int(timed.sum())
    for key, array in values.items():
        logged = np.isfinite(array) & timed
        if 0 < logged.sum() < 0.5 * rows:
            index = np.maximum.accumulate(np.where(logged, np.arange(len(array)), -1))
            values[key] = np.where(index >= 0, array[np.maximum(index, 0)], np.nan)
            name = "position" if key in ("east", "north", "latitude", "longitude") else SIGNAL_NAME.get(key, key)
            note = (f"{name} is logged in {int(logged.sum())} of {rows} rows: each of its values is held until "
                    "the next")
            if note not in notes:
                notes.append(note)
    return notes


ISO_TIME = re.compile(r"^(?P<base>.*?\d{1,2}:\d{2}:\d{2})(?:[.,](?P<fraction>\d+))?\s*(?P<zone>Z|[+-]\d{2}(?::?\d{2})?)?$")


def iso_time_ns(text: str) -> int | None:
    """An ISO 8601 date and time (``2024-05-01T12:00:00.02Z``, ``2024-05-01 12:00:00,020+02:00``)
    as epoch nanoseconds, every digit of the fraction kept; UTC unless it names a zone; a time
    of day alone counts from 1970-01-01. None if it is none of these."""
    match = ISO_TIME.match(text.strip())
    if not match:
        return None
    base, zone = match["base"].strip(), match["zone"] or ""
    if "-" not in base and "/" not in base:
        base = "1970-01-01T" + base
    try:
        when = datetime.datetime.fromisoformat(base.replace(" ", "T", 1) + ("+00:00" if zone == "Z" else zone))
    except ValueError:
        return None
    if when.tzinfo is None:
        when = when.replace(tzinfo=datetime.timezone.utc)
    fraction = (match["fraction"] or "")[:9].ljust(9, "0")
    return int(when.timestamp()) * 1_000_000_000 + int(fraction)


def iso_times(path: Path, cells: list[str], column: str, lines: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """The ISO 8601 times of a column (epoch ns) and where there is one; a cell of other text
    names its line."""
    stamps, timed = np.zeros(len(cells), dtype=np.int64), np.zeros(len(cells), dtype=bool)
    for i, cell in enumerate(cells):
        if cell.strip().lower() in MISSING_CELLS:
            continue
        ns = iso_time_ns(cell)
        if ns is None:
            raise LogError(f"{path}:{lines[i]}: column '{column}' (time): expected an ISO 8601 date and time "
                           f"such as 2024-05-01T12:00:00.020Z, got {cell.strip()!r}")
        stamps[i], timed[i] = ns, True
    return stamps, timed


def check_time(path: Path, time_ns: np.ndarray, lines: np.ndarray) -> None:
    """The log's time must not run backwards (the line where it does is named) nor before 1970."""
    if time_ns[0] < 0:
        raise LogError(f"{path}:{lines[0]}: time {time_ns[0] / 1e9:.6f} s is negative; a bag's time starts at 0")
    back = np.flatnonzero(np.diff(time_ns) < 0)
    if back.size:
        i = int(back[0]) + 1
        raise LogError(f"{path}:{lines[i]}: time runs backwards ({time_ns[i] / 1e9:.6f} s after "
                       f"{time_ns[i - 1] / 1e9:.6f} s on the row before)")


def read_log(path: Path, column_map: Path | None) -> tuple[LogTable, ColumnMap]:
    """The log ``path`` (CSV, or NMEA 0183 told by its first line) and its column map, checked."""
    path = Path(path)
    if not path.is_file():
        raise LogError(f"{path}: {'is a folder, not a log file' if path.is_dir() else 'no such log file'}")
    nmea = is_nmea(path)
    if column_map is None and not nmea:
        raise LogError(f"{path}: a CSV log needs --columns MAP.yaml (config/logs/example.yaml shows one)")
    cmap = load_column_map(column_map, nmea)
    if nmea:
        from tractor_sil.record.nmea_log import read_nmea_log

        table = read_nmea_log(path, cmap)
    else:
        table = read_csv_log(path, cmap)
    to_local_frame(table, cmap)
    return table, cmap


# --- the log in the bag's frames ---------------------------------------------------------------


def wrap(angle: np.ndarray) -> np.ndarray:
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


def to_local_frame(table: LogTable, cmap: ColumnMap) -> None:
    """ENU positions and headings, the speed's sign, the rear axle instead of the antenna."""
    v = table.values
    if "latitude" in v:
        from tractor_dynamics.driver_sensors import LocalTangentPlane

        origin = cmap.origin or (float(v["latitude"][0]), float(v["longitude"][0]))
        plane = LocalTangentPlane(origin[0], origin[1], 0.0)
        east, north, _ = plane.to_enu(v.pop("latitude"), v.pop("longitude"), np.zeros(len(table.time_ns)))
        v["east"], v["north"] = np.asarray(east, dtype=float), np.asarray(north, dtype=float)
        table.origin = origin
    elif "east" in v:
        # the odom frame's origin: the map's, else the log's first position (its own frame shifted)
        table.local_origin = cmap.local_origin or (float(v["east"][0]), float(v["north"][0]))
        v["east"], v["north"] = v["east"] - table.local_origin[0], v["north"] - table.local_origin[1]
    if "heading" in v:
        # compass: 0 = north, clockwise -> ENU yaw = pi/2 - heading
        v["heading"] = wrap(np.pi / 2.0 - v["heading"] if cmap.heading_convention == "compass" else v["heading"])
    if "reverse" in v:
        for key in ("speed", "speed_command"):
            if key in v:
                v[key] = np.where(v["reverse"] > 0.5, -np.abs(v[key]), v[key])
    if "east" in v and "heading" not in v:
        v["heading"] = track_heading(v["east"], v["north"], v.get("reverse"))
        table.notes.append("no heading in the log: the yaw is the direction of the antenna's track")
    table.warnings += motion_warnings((table.time_ns - table.time_ns[0]) / 1e9, v, cmap)
    if "east" in v and any(cmap.antenna[:2]):
        # rear axle = antenna - R(yaw) (x, y): the lever arm turned with the heading (flat ground)
        ax, ay = cmap.antenna[0], cmap.antenna[1]
        c, s = np.cos(v["heading"]), np.sin(v["heading"])
        v["east"] = v["east"] - (c * ax - s * ay)
        v["north"] = v["north"] - (s * ax + c * ay)


def track_heading(east: np.ndarray, north: np.ndarray, reverse: np.ndarray | None, step: float = 0.05) -> np.ndarray:
    """The direction of travel [rad, ENU] from consecutive positions further apart than ``step``
    [m] (held between them; turned by pi in reverse)."""
    de, dn = np.diff(east, append=east[-1]), np.diff(north, append=north[-1])
    moving = np.hypot(de, dn) > step
    yaw = np.arctan2(dn, de)
    if reverse is not None:
        yaw = np.where(reverse > 0.5, yaw + np.pi, yaw)
    if not moving.any():
        return np.zeros_like(east)
    index = np.where(moving, np.arange(len(east)), -1)
    index = np.maximum.accumulate(index)
    index[index < 0] = int(np.flatnonzero(moving)[0])
    return wrap(yaw[index])


def segments_of(time_ns: np.ndarray, max_gap: float) -> list[tuple[int, int]]:
    """(first, last) row of each stretch without a step longer than ``max_gap`` [s]."""
    breaks = np.flatnonzero(np.diff(time_ns) > max_gap * 1e9)
    starts = [0, *(int(b) + 1 for b in breaks)]
    ends = [*(int(b) for b in breaks), len(time_ns) - 1]
    return list(zip(starts, ends))


def engaged_time(time_ns: np.ndarray, engaged: np.ndarray, segments: list[tuple[int, int]]) -> float:
    """[s] engaged within the segments: each step counted at its first row's state."""
    total = 0.0
    for a, b in segments:
        steps = np.diff(time_ns[a:b + 1]) / 1e9
        total += float(np.sum(steps[engaged[a:b] > 0.5]))
    return total


def log_identity(table: LogTable, cmap: ColumnMap, segments: list[tuple[float, float]]) -> dict[str, Any]:
    """The bag's identity (``/tractor/parameters``, node ``log_import``)."""
    return {
        "source": str(table.source), "format": table.kind,
        "column_map": json.loads(json.dumps(cmap.document, default=str)),  # YAML's dates as text
        "wheelbase": cmap.wheelbase, "antenna": list(cmap.antenna),
        "steering_command_kind": cmap.command_kind if "steering_command" in table.present else None,
        "heading_convention": cmap.heading_convention, "origin": list(table.origin) if table.origin else None,
        "origin_east_north": list(table.local_origin) if table.local_origin else None,
        "segments": [[a, b] for a, b in segments], "max_gap": cmap.max_gap,
        "signals_present": list(table.present), "signals_missing": [s for s in SIGNALS if s not in table.present],
        "rows": table.rows, "rows_dropped": table.dropped, "delimiter": table.delimiter or None,
    }


# --- writing -----------------------------------------------------------------------------------


def check_new_path(out: Path, what: str) -> None:
    """``--out`` must not exist yet (an empty folder is taken): nothing is overwritten. Its
    parent folder is made when the output is written."""
    out = Path(out)
    if out.exists() and (out.is_file() or any(out.iterdir())):
        raise LogError(f"--out {out}: exists already; choose another --out for the {what}")
    if out.parent.exists() and not out.parent.is_dir():
        raise LogError(f"--out {out}: {out.parent} is a file, not a folder")


def move_into_place(written: Path, out: Path) -> None:
    if out.is_dir():
        out.rmdir()  # the empty folder check_new_path took
    os.replace(written, out)


def import_log(log: Path, column_map: Path | None, out: Path) -> ImportSummary:
    """``tractor-sil import-log``: read ``log`` through ``column_map`` and write the bag ``out``."""
    from tractor_sil.record.log_bag import write_log_bag

    out = Path(out)
    check_new_path(out, "bag")
    table, cmap = read_log(log, column_map)
    rows = segments_of(table.time_ns, cmap.max_gap)
    segments = [(table.time_ns[a] / 1e9, table.time_ns[b] / 1e9) for a, b in rows]
    identity = log_identity(table, cmap, segments)
    out.parent.mkdir(parents=True, exist_ok=True)  # only once the log has been read
    scratch = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        counts = write_log_bag(table, cmap, identity, scratch / "bag")
        move_into_place(scratch / "bag", out)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    steps = np.diff(table.time_ns) / 1e9
    within = np.concatenate([steps[a:b] for a, b in rows]) if len(table.time_ns) > 1 else np.zeros(0)
    rate = 1.0 / float(np.median(within)) if within.size and np.median(within) > 0 else 0.0
    duration = float(sum(b - a for a, b in segments))
    engaged = engaged_time(table.time_ns, table.values["engaged"], rows) if "engaged" in table.values else None
    return ImportSummary(table, cmap, segments, rate, duration, engaged, counts, out)
