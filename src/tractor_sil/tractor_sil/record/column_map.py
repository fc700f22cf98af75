"""A foreign log's column map: which column holds which signal, in which unit and convention.

A column map is a small YAML file (``config/logs/example.yaml`` documents every key). Each
signal names its ``column`` and ``unit``; ``scale`` and ``offset`` apply after the unit, so a
value in SI is ``unit(raw) * scale + offset`` and a right-positive steering angle in degrees is
``{unit: deg, scale: -1}``. Headings are turned into ENU (CCW from east) after that: a compass
heading (0 = north, clockwise) is ``yaw = pi/2 - heading``.

:func:`column_map_from_document` checks every key (unknown keys and units are refused with the
closest known one), so a map that loads is one :mod:`tractor_sil.record.log_import` can apply.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tractor_common.errors import ConfigError
from tractor_common.params import did_you_mean

# unit -> factor to SI, per kind of quantity
ANGLE_UNITS = {"rad": 1.0, "deg": math.pi / 180.0}
RATE_UNITS = {"rad/s": 1.0, "deg/s": math.pi / 180.0}
SPEED_UNITS = {"m/s": 1.0, "km/h": 1.0 / 3.6, "knot": 1852.0 / 3600.0, "mph": 0.44704}
LENGTH_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}
CURVATURE_UNITS = {"1/m": 1.0, "1/km": 0.001}
WHEEL_SPEED_UNITS = {"rad/s": 1.0, "deg/s": math.pi / 180.0, "rpm": 2.0 * math.pi / 60.0}
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
GEODETIC_UNITS = {"deg": 1.0}

# signal -> (units, default unit); the commanded steering's units depend on its kind
SIGNAL_UNITS: dict[str, tuple[dict[str, float], str]] = {
    "steering_angle": (ANGLE_UNITS, "rad"),
    "speed": (SPEED_UNITS, "m/s"),
    "speed_command": (SPEED_UNITS, "m/s"),
    "heading": (ANGLE_UNITS, "rad"),
    "yaw_rate": (RATE_UNITS, "rad/s"),
    "roll": (ANGLE_UNITS, "rad"),
    "pitch": (ANGLE_UNITS, "rad"),
    "wheel_speed": (WHEEL_SPEED_UNITS, "rad/s"),
}
COMMAND_UNITS = {"angle": (ANGLE_UNITS, "rad"), "curvature": (CURVATURE_UNITS, "1/m"), "rate": (RATE_UNITS, "rad/s")}
COMMAND_KINDS = tuple(COMMAND_UNITS)
CONVENTIONS = ("enu", "compass")

SIGNAL_KEYS = ("column", "unit", "scale", "offset")
TOP_KEYS = ("time", "steering_command", "position", "engaged", "direction", "antenna", "tractor", "origin",
            "delimiter", "decimal", "max_gap", *SIGNAL_UNITS)
NMEA_KEYS = ("antenna", "tractor", "origin", "max_gap")  # an NMEA log names its own signals
DEFAULT_MAX_GAP = 0.5  # [s] a longer step between two rows splits the log into segments


@dataclass(frozen=True)
class Signal:
    """One logged signal: SI value = raw * factor * scale + offset."""

    name: str
    column: str
    unit: str
    factor: float  # the unit's factor to SI
    scale: float = 1.0
    offset: float = 0.0

    def to_si(self, raw: Any) -> Any:
        return raw * (self.factor * self.scale) + self.offset

    def from_si(self, value: Any) -> Any:
        return (value - self.offset) / (self.factor * self.scale)


@dataclass(frozen=True)
class TimeColumns:
    """The log's time: one column in ``unit`` (``iso``: ISO 8601 text), or whole seconds plus
    nanoseconds in two columns."""

    column: str = ""
    unit: str = "s"
    seconds: str = ""
    nanoseconds: str = ""

    @property
    def columns(self) -> tuple[str, ...]:
        return (self.seconds, self.nanoseconds) if self.seconds else (self.column,)


@dataclass(frozen=True)
class ColumnMap:
    time: TimeColumns | None
    signals: dict[str, Signal] = field(default_factory=dict)  # steering_angle, speed, heading, ...
    command: Signal | None = None
    command_kind: str = "angle"
    heading_convention: str = "enu"
    position: tuple[Signal, Signal] | None = None  # (east, north) [m] or (latitude, longitude) [deg]
    geodetic: bool = False  # position is latitude/longitude
    engaged: tuple[str, tuple[Any, ...]] | None = None  # column, the values that mean engaged
    direction: tuple[str, tuple[Any, ...]] | None = None  # column, the values that mean reverse
    antenna: tuple[float, float, float] = (0.0, 0.0, 0.0)  # [m] from the rear-axle centre, x forward, y left
    wheelbase: float | None = None  # [m]
    origin: tuple[float, float] | None = None  # latitude, longitude [deg] of the odom frame's origin
    local_origin: tuple[float, float] | None = None  # east, north [m] of the log's frame at the odom origin
    delimiter: str | None = None  # None: sniffed
    decimal: str = "."
    max_gap: float = DEFAULT_MAX_GAP
    document: dict[str, Any] = field(default_factory=dict)  # as written, for the bag's identity

    def columns(self) -> dict[str, str]:
        """Every column the map reads -> what it is for (the error messages name it)."""
        used = {c: "time" for c in (self.time.columns if self.time else ())}
        used |= {s.column: name for name, s in self.signals.items()}
        if self.command is not None:
            used[self.command.column] = "steering_command"
        for signal in self.position or ():
            used[signal.column] = f"position.{signal.name}"
        for key, spec in (("engaged", self.engaged), ("direction", self.direction)):
            if spec is not None:
                used[spec[0]] = key
        return used


def _unknown(keys: Mapping[str, Any], known: tuple[str, ...], where: str) -> None:
    for key in keys:
        if key not in known:
            hint = did_you_mean(str(key), known) or f" (known: {', '.join(known)})"
            raise ConfigError(f"{where}: unknown key '{key}'{hint}")


def _mapping(value: Any, where: str, example: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise ConfigError(f"{where}: expected a mapping such as {example}, got {value!r}")
    return value


def _text(value: Any, where: str) -> str:
    if not isinstance(value, (str, int)) or isinstance(value, bool) or str(value) == "":
        raise ConfigError(f"{where}: expected a column name, got {value!r}")
    return str(value)


def _number(value: Any, where: str, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(f"{where}: expected a number, got {value!r}")
    if positive and value <= 0.0:
        raise ConfigError(f"{where}: expected a number > 0, got {value!r}")
    return float(value)


def _unit(value: Any, units: dict[str, float], default: str, where: str) -> tuple[str, float]:
    unit = default if value is None else str(value)
    if unit not in units:
        hint = did_you_mean(unit, tuple(units))
        raise ConfigError(f"{where}: unknown unit '{unit}'{hint} (expected {' | '.join(units)})")
    return unit, units[unit]


def _signal(name: str, value: Any, units: dict[str, float], default: str, where: str,
            extra: tuple[str, ...] = ()) -> Signal:
    spec = _mapping(value, where, "{column: NAME, unit: " + default + "}")
    _unknown(spec, SIGNAL_KEYS + extra, where)
    if "column" not in spec:
        raise ConfigError(f"{where}: missing key 'column' (the log's column of {name})")
    unit, factor = _unit(spec.get("unit"), units, default, f"{where}.unit")
    scale = _number(spec.get("scale", 1.0), f"{where}.scale")
    if scale == 0.0:
        raise ConfigError(f"{where}.scale: expected a nonzero number, got 0")
    return Signal(name, _text(spec["column"], f"{where}.column"), unit, factor, scale,
                  _number(spec.get("offset", 0.0), f"{where}.offset"))


def _time(value: Any, where: str) -> TimeColumns:
    spec = _mapping(value, where, "{column: t, unit: s} or {seconds: t_s, nanoseconds: t_ns}")
    if "seconds" in spec or "nanoseconds" in spec:
        _unknown(spec, ("seconds", "nanoseconds"), where)
        for key in ("seconds", "nanoseconds"):
            if key not in spec:
                raise ConfigError(f"{where}: missing key '{key}' (two-column time: whole seconds and nanoseconds)")
        return TimeColumns(seconds=_text(spec["seconds"], f"{where}.seconds"),
                           nanoseconds=_text(spec["nanoseconds"], f"{where}.nanoseconds"))
    _unknown(spec, ("column", "unit"), where)
    if "column" not in spec:
        raise ConfigError(f"{where}: missing key 'column' (or 'seconds' and 'nanoseconds')")
    unit, _ = _unit(spec.get("unit"), {**TIME_UNITS, "iso": 0.0}, "s", f"{where}.unit")
    return TimeColumns(column=_text(spec["column"], f"{where}.column"), unit=unit)


def _values(value: Any, where: str, key: str) -> tuple[Any, ...]:
    spec_values = value if isinstance(value, list) else [value]
    if not spec_values or any(isinstance(v, (dict, list)) or v is None for v in spec_values):
        raise ConfigError(f"{where}.{key}: expected a list of the column's values, e.g. [3], got {value!r}")
    return tuple(spec_values)


def _state(value: Any, where: str, key: str, example: str) -> tuple[str, tuple[Any, ...]]:
    spec = _mapping(value, where, example)
    _unknown(spec, ("column", key), where)
    for needed in ("column", key):
        if needed not in spec:
            raise ConfigError(f"{where}: missing key '{needed}' (e.g. {example})")
    return _text(spec["column"], f"{where}.column"), _values(spec[key], where, key)


def _position(value: Any, where: str) -> tuple[tuple[Signal, Signal], bool]:
    spec = _mapping(value, where, "{east: E, north: N, unit: m} or {latitude: LAT, longitude: LON}")
    geodetic = "latitude" in spec or "longitude" in spec
    names = ("latitude", "longitude") if geodetic else ("east", "north")
    _unknown(spec, (*names, "unit"), where)
    for name in names:
        if name not in spec:
            raise ConfigError(f"{where}: missing key '{name}'")
    units = GEODETIC_UNITS if geodetic else LENGTH_UNITS
    unit, factor = _unit(spec.get("unit"), units, "deg" if geodetic else "m", f"{where}.unit")
    return tuple(Signal(n, _text(spec[n], f"{where}.{n}"), unit, factor) for n in names), geodetic  # type: ignore[return-value]


def _triple(value: Any, where: str) -> tuple[float, float, float]:
    spec = _mapping(value, where, "{x: 1.2, y: 0.0, z: 3.0}")
    _unknown(spec, ("x", "y", "z"), where)
    return tuple(_number(spec.get(k, 0.0), f"{where}.{k}") for k in ("x", "y", "z"))  # type: ignore[return-value]


def column_map_from_document(document: Any, where: str, nmea: bool = False) -> ColumnMap:
    """The checked column map of a parsed YAML ``document`` (``where`` names the file)."""
    if document is None:
        document = {}
    doc = _mapping(document, where, "time: {column: t, unit: s}")
    if nmea:
        for key in doc:
            if key not in NMEA_KEYS:
                raise ConfigError(f"{where}: key '{key}' does not apply to an NMEA log, which names its own signals "
                                  f"(it takes {', '.join(NMEA_KEYS)})")
    _unknown(doc, TOP_KEYS, where)
    signals = {name: _signal(name, doc[name], *SIGNAL_UNITS[name], f"{where}: {name}")
               for name in SIGNAL_UNITS if name in doc and name != "heading"}
    heading_convention = "enu"
    if "heading" in doc:
        spec = _mapping(doc["heading"], f"{where}: heading", "{column: H, unit: deg, convention: compass}")
        heading_convention = str(spec.get("convention", "enu"))
        if heading_convention not in CONVENTIONS:
            raise ConfigError(f"{where}: heading.convention: unknown convention '{heading_convention}'"
                              f"{did_you_mean(heading_convention, CONVENTIONS)} (expected compass | enu)")
        signals["heading"] = _signal("heading", doc["heading"], *SIGNAL_UNITS["heading"], f"{where}: heading",
                                     ("convention",))
    command, kind = None, "angle"
    if "steering_command" in doc:
        spec = _mapping(doc["steering_command"], f"{where}: steering_command", "{column: C, unit: deg, kind: angle}")
        kind = str(spec.get("kind", "angle"))
        if kind not in COMMAND_KINDS:
            raise ConfigError(f"{where}: steering_command.kind: unknown kind '{kind}'{did_you_mean(kind, COMMAND_KINDS)} "
                              f"(expected {' | '.join(COMMAND_KINDS)})")
        unit = spec.get("unit")
        other = next((k for k, (units, _) in COMMAND_UNITS.items() if k != kind and unit in units and
                      unit not in COMMAND_UNITS[kind][0]), None)
        if other is not None:
            article = "an" if other[0] in "aeiou" else "a"
            raise ConfigError(f"{where}: steering_command.unit: '{unit}' is a unit of {article} {other} command, not of "
                              f"kind {kind} (expected {' | '.join(COMMAND_UNITS[kind][0])}; or kind: {other})")
        command = _signal("steering_command", spec, *COMMAND_UNITS[kind], f"{where}: steering_command", ("kind",))
    position, geodetic = _position(doc["position"], f"{where}: position") if "position" in doc else (None, False)
    tractor = _mapping(doc.get("tractor", {}), f"{where}: tractor", "{wheelbase: 2.9}")
    _unknown(tractor, ("wheelbase",), f"{where}: tractor")
    wheelbase = _number(tractor["wheelbase"], f"{where}: tractor.wheelbase", True) if "wheelbase" in tractor else None
    if kind == "curvature" and wheelbase is None:
        raise ConfigError(f"{where}: steering_command.kind curvature needs tractor.wheelbase [m] (angle = atan(curvature * wheelbase))")
    origin, local_origin = None, None
    if "origin" in doc:
        spec = _mapping(doc["origin"], f"{where}: origin", "{latitude: 52.0, longitude: 5.6} or {east: 0, north: 0}")
        local = "east" in spec or "north" in spec
        names = ("east", "north") if local else ("latitude", "longitude")
        _unknown(spec, names, f"{where}: origin")
        for key in names:
            if key not in spec:
                raise ConfigError(f"{where}: origin: missing key '{key}' [{'m' if local else 'deg'}]")
        point = tuple(_number(spec[k], f"{where}: origin.{k}") for k in names)
        if local and (geodetic or nmea):
            raise ConfigError(f"{where}: origin: a log of latitudes and longitudes takes origin {{latitude, longitude}}")
        origin, local_origin = (None, point) if local else (point, None)
    delimiter = doc.get("delimiter")
    if delimiter is not None and (not isinstance(delimiter, str) or len(delimiter) != 1):
        raise ConfigError(f"{where}: delimiter: expected one character such as ',' ';' or '\\t', got {delimiter!r}")
    decimal = doc.get("decimal", ".")
    if decimal not in (".", ","):
        raise ConfigError(f"{where}: decimal: expected '.' or ',', got {decimal!r}")
    if decimal == "," and delimiter == ",":
        raise ConfigError(f"{where}: decimal ',' needs another delimiter (e.g. delimiter: ';')")
    return ColumnMap(
        time=_time(doc["time"], f"{where}: time") if "time" in doc else None,
        signals=signals, command=command, command_kind=kind, heading_convention=heading_convention,
        position=position, geodetic=geodetic,
        engaged=_state(doc["engaged"], f"{where}: engaged", "values", "{column: state, values: [3]}") if "engaged" in doc else None,
        direction=_state(doc["direction"], f"{where}: direction", "reverse", "{column: gear, reverse: [-1]}")
        if "direction" in doc else None,
        antenna=_triple(doc["antenna"], f"{where}: antenna") if "antenna" in doc else (0.0, 0.0, 0.0),
        wheelbase=wheelbase, origin=origin, local_origin=local_origin,  # type: ignore[arg-type]
        delimiter=delimiter, decimal=decimal,
        max_gap=_number(doc.get("max_gap", DEFAULT_MAX_GAP), f"{where}: max_gap", True),
        document=dict(doc),
    )


def load_column_map(path: Path | str | None, nmea: bool = False) -> ColumnMap:
    """The column map in the YAML file ``path`` (None: an empty map, for an NMEA log)."""
    from tractor_common.yaml_file import read_yaml

    if path is None:
        return column_map_from_document({}, "column map", nmea)
    return column_map_from_document(read_yaml(path, "column map", ConfigError), str(path), nmea)
