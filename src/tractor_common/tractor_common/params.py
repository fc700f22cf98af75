"""Declared parameters, written once and used by the rclpy nodes and the ROS-free runner.

Every node lists its parameters as :class:`ParamSpec` rows. The rclpy node declares them with
a ``ParameterDescriptor`` built from the row; the runner and ``tractor-sil`` validate the same
ROS 2 parameter file (``node_name: ros__parameters: {...}``) against the same rows. So a
parameter has one name, default, unit and range wherever it is read.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tractor_common.errors import ConfigError

ParamValue = bool | int | float | str


@dataclass(frozen=True)
class ParamSpec:
    """One declared parameter.

    Attributes:
        name: Parameter name as declared in ROS.
        default: Default value; its Python type is the parameter's type.
        description: What it is, for ``ros2 param describe``.
        unit: SI unit, or ``""`` for dimensionless and strings.
        min_value: Inclusive lower bound for numbers (``None``: unbounded).
        max_value: Inclusive upper bound for numbers (``None``: unbounded).
        choices: Allowed values for strings (empty: any string).
        min_exclusive: ``True`` if ``min_value`` itself is not allowed (e.g. ``dt > 0``).
    """

    name: str
    default: ParamValue
    description: str
    unit: str = ""
    min_value: float | None = None
    max_value: float | None = None
    choices: tuple[str, ...] = ()
    min_exclusive: bool = False

    @property
    def kind(self) -> type:
        return type(self.default)

    def full_description(self) -> str:
        """Description with unit and range, as shown by ``ros2 param describe``."""
        text = self.description
        if self.unit:
            text += f" [{self.unit}]"
        if self.choices:
            text += f" (one of: {', '.join(self.choices)})"
        return text

    def expected(self) -> str:
        """Human-readable statement of what a valid value is."""
        if self.choices:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        kind = {bool: "a boolean", int: "an integer", float: "a number", str: "a string"}[self.kind]
        if self.min_value is None and self.max_value is None:
            return kind
        low = "-inf" if self.min_value is None else f"{self.min_value:g}"
        high = "inf" if self.max_value is None else f"{self.max_value:g}"
        left = "(" if self.min_exclusive or self.min_value is None else "["
        return f"{kind} in {left}{low}, {high}]" + (f" {self.unit}" if self.unit else "")

    def check(self, value: Any, where: str) -> ParamValue:
        """Return ``value`` converted to the parameter's type, or raise :class:`ConfigError`.

        ``where`` names the file and node for the message, e.g. ``"config/tractor.yaml:
        controller_node"``.
        """
        kind = self.kind
        bad = f"{where}: parameter '{self.name}': expected {self.expected()}, got {value!r}"
        if kind is bool:
            if not isinstance(value, bool):
                raise ConfigError(bad)
            return value
        if kind is str:
            if not isinstance(value, str):
                raise ConfigError(bad)
            if self.choices and value not in self.choices:
                raise ConfigError(bad + did_you_mean(value, self.choices))
            return value
        # Numbers: ROS 2 would refuse an integer for a double parameter from YAML only when it
        # is declared with a strict type; accept ints for floats as rclpy's YAML loader does.
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(bad)
        if kind is int and not isinstance(value, int):
            raise ConfigError(bad)
        number = kind(value)
        if not math.isfinite(number):
            raise ConfigError(bad)
        if self.min_value is not None:
            if number < self.min_value or (self.min_exclusive and number == self.min_value):
                raise ConfigError(bad)
        if self.max_value is not None and number > self.max_value:
            raise ConfigError(bad)
        return number


def defaults(specs: Sequence[ParamSpec]) -> dict[str, ParamValue]:
    """The default value of every parameter, by name."""
    return {spec.name: spec.default for spec in specs}


# Parameters every ROS 2 node has or that ``ros2 param dump`` writes; the nodes leave them to
# rclpy and the runner ignores them.
ROS_BUILTIN_PARAMETERS = ("use_sim_time", "start_type_description_service", "qos_overrides")

# The tractor's geometry and limits: one value for every node that declares them. A parameter
# file sets them once under ``/**`` (or identically under every node, as ``ros2 param dump``
# writes them).
TRACTOR_PARAMETERS = ("wheelbase", "max_steer_angle", "max_steer_rate", "max_speed")
WILDCARD = "/**"


def tractor_parameter(name: str) -> ParamSpec:
    """The one declaration of a tractor parameter (Table 2's wheelbase, the actuator limits)."""
    rows = {
        "wheelbase": ParamSpec("wheelbase", 2.0, "Tractor wheelbase L, front to rear axle (Table 2)", "m", 0.0, 20.0, min_exclusive=True),
        "max_steer_angle": ParamSpec("max_steer_angle", math.radians(35.0), "Steering-angle limit |phi| (35 deg)", "rad", 0.0, 1.5, min_exclusive=True),
        "max_steer_rate": ParamSpec("max_steer_rate", 1.0, "Steering-rate limit |phi'| of the steering cylinder", "rad/s", 0.0, 20.0, min_exclusive=True),
        "max_speed": ParamSpec("max_speed", 3.0, "Speed limit |v1| of the drive", "m/s", 0.0, 30.0, min_exclusive=True),
    }
    return rows[name]


def did_you_mean(word: str, known: Sequence[str]) -> str:
    """``"; did you mean 'NAME'?"`` with the known name closest to a misspelt ``word``, or
    ``""`` when none is close: the tail of an error message."""
    import difflib

    close = difflib.get_close_matches(word, known, n=1, cutoff=0.6)
    return f"; did you mean '{close[0]}'?" if close else ""


def unknown_parameter(key: str, known: Sequence[str], where: str) -> ConfigError:
    """The error for an unknown parameter, with the closest known name when there is one."""
    hint = did_you_mean(key, known) or f" ({len(known)} known: `tractor-sil params` lists them)"
    return ConfigError(f"{where}: unknown parameter '{key}'{hint}")


def resolve(
    specs: Sequence[ParamSpec], overrides: Mapping[str, Any], where: str
) -> dict[str, ParamValue]:
    """Defaults updated with ``overrides``; unknown keys and bad values raise :class:`ConfigError`."""
    return defaults(specs) | _checked_values(specs, overrides, where)


def _parameter_block(block: Any, where: str) -> dict[str, Any]:
    if not isinstance(block, dict) or set(block) != {"ros__parameters"}:
        raise ConfigError(f"{where}: expected exactly one key 'ros__parameters'")
    params = block["ros__parameters"] or {}
    if not isinstance(params, dict):
        raise ConfigError(f"{where}.ros__parameters: expected a mapping")
    return params


def load_parameter_file(
    path: Path, node_specs: Mapping[str, Sequence[ParamSpec]]
) -> dict[str, dict[str, ParamValue]]:
    """Read and validate a ROS 2 parameter file for the given nodes, on top of the defaults.

    Accepts what ROS 2 accepts and writes: ``node_name:`` or ``/node_name:`` blocks (``ros2
    param dump`` writes the leading slash), a ``/**:`` block that applies to every node that
    declares the parameter, and integers for floating-point parameters.

    Args:
        path: The YAML file (``node_name: ros__parameters: {...}`` per node).
        node_specs: The parameter rows of each node name that may appear.

    Returns:
        Every node's complete parameter values (defaults where the file says nothing).

    Raises:
        ConfigError: Unreadable or empty YAML, unknown node or parameter, wrong type or range,
        or a tractor parameter (:data:`TRACTOR_PARAMETERS`) that would differ between nodes.
    """
    base = {node: defaults(specs) for node, specs in node_specs.items()}
    return apply_parameter_file(base, path, node_specs)


def apply_parameter_file(
    values: Mapping[str, Mapping[str, ParamValue]], path: Path, node_specs: Mapping[str, Sequence[ParamSpec]]
) -> dict[str, dict[str, ParamValue]]:
    """``values`` with the parameter file ``path`` layered on top, as ROS layers several
    ``--params-file``s: what the file sets wins (a ``/**`` value for every node that declares
    it, a node's block for that node), the rest stays as it was. A tractor parameter given to
    some nodes only is accepted when the nodes it does not reach already have that value (a
    ``ros2 param dump`` of one node); otherwise it is refused: set it once under ``/**``."""
    from tractor_common.yaml_file import read_yaml

    document = read_yaml(path, "parameter file", ConfigError)
    if document is None or document == {}:
        raise ConfigError(f"{path}: the parameter file is empty; expected node_name: ros__parameters: {{...}} "
                          f"(or {WILDCARD}: for every node)")
    if not isinstance(document, dict):
        raise ConfigError(f"{path}: expected a mapping of node names, got {type(document).__name__}")
    wildcard: dict[str, Any] = {}
    blocks: dict[str, dict[str, Any]] = {}
    for key, block in document.items():
        name = str(key)
        if name == WILDCARD:
            wildcard = _parameter_block(block, f"{path}: {WILDCARD}")
            continue
        node = name[1:] if name.startswith("/") else name
        if node not in node_specs:
            raise ConfigError(f"{path}: unknown node '{name}' (expected one of: {', '.join(node_specs)})")
        if node in blocks:
            raise ConfigError(f"{path}: node '{node}' appears twice")
        blocks[node] = _parameter_block(block, f"{path}: {name}")
    declared_anywhere = {spec.name for specs in node_specs.values() for spec in specs}
    for key in wildcard:
        if key not in declared_anywhere and key not in ROS_BUILTIN_PARAMETERS:
            raise unknown_parameter(key, sorted(declared_anywhere), f"{path}: {WILDCARD}")
    result: dict[str, dict[str, ParamValue]] = {}
    for node, specs in node_specs.items():
        # As in ROS, a wildcard value applies to the nodes that declare that parameter.
        declared = {spec.name for spec in specs}
        merged = {k: v for k, v in wildcard.items() if k in declared}
        merged.update(blocks.get(node, {}))
        result[node] = dict(values.get(node) or defaults(specs))
        result[node].update(_checked_values(specs, merged, f"{path}: {node}"))
    _check_tractor_parameters(path, wildcard, blocks, node_specs, result)
    return result


def _checked_values(specs: Sequence[ParamSpec], given: Mapping[str, Any], where: str) -> dict[str, ParamValue]:
    """``given`` validated against ``specs`` (ROS's own parameters left out)."""
    by_name = {spec.name: spec for spec in specs}
    checked: dict[str, ParamValue] = {}
    for key, value in given.items():
        if key in ROS_BUILTIN_PARAMETERS:
            continue
        spec = by_name.get(key)
        if spec is None:
            raise unknown_parameter(key, sorted(by_name), where)
        checked[key] = spec.check(value, where)
    return checked


def _check_tractor_parameters(
    path: Path, wildcard: Mapping[str, Any], blocks: Mapping[str, Mapping[str, Any]],
    node_specs: Mapping[str, Sequence[ParamSpec]], result: Mapping[str, Mapping[str, ParamValue]],
) -> None:
    """After a file is applied, every node that declares a tractor parameter has the same value."""
    for key in TRACTOR_PARAMETERS:
        declaring = [node for node, specs in node_specs.items() if any(s.name == key for s in specs)]
        given = {node: blocks[node][key] for node in declaring if key in blocks.get(node, {})}
        if not given:
            continue
        if len({_same_number(result[node][key]) for node in declaring}) > 1:
            said = ", ".join(f"{v!r} under {n}" for n, v in given.items())
            if key in wildcard:
                said += f", {wildcard[key]!r} under {WILDCARD}"
            others = [node for node in declaring if node not in given]
            if others:
                said += ", " + " and ".join(f"{result[node][key]!r} for {node}" for node in others)
            raise ConfigError(
                f"{path}: '{key}' is a tractor parameter shared by {', '.join(declaring)} and must be "
                f"the same for all of them ({said}); set it once under {WILDCARD}"
            )


def _same_number(value: Any) -> Any:
    """2 and 2.0 are one value; anything else compares as written."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    return repr(value)
