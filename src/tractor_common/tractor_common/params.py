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
            if not isinstance(value, str) or (self.choices and value not in self.choices):
                raise ConfigError(bad)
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


def resolve(
    specs: Sequence[ParamSpec], overrides: Mapping[str, Any], where: str
) -> dict[str, ParamValue]:
    """Defaults updated with ``overrides``; unknown keys and bad values raise :class:`ConfigError`."""
    by_name = {spec.name: spec for spec in specs}
    values = defaults(specs)
    for key, value in overrides.items():
        if key in ("use_sim_time",):  # every ROS node has it; the runner always uses sim time
            continue
        spec = by_name.get(key)
        if spec is None:
            known = ", ".join(sorted(by_name))
            raise ConfigError(f"{where}: unknown parameter '{key}' (known: {known})")
        values[key] = spec.check(value, where)
    return values


def load_parameter_file(
    path: Path, node_specs: Mapping[str, Sequence[ParamSpec]]
) -> dict[str, dict[str, ParamValue]]:
    """Read and validate a ROS 2 parameter file for the given nodes.

    Args:
        path: The YAML file (``node_name: ros__parameters: {...}`` per node).
        node_specs: The parameter rows of each node name that may appear.

    Returns:
        Every node's complete parameter values (defaults where the file says nothing).

    Raises:
        ConfigError: Unreadable YAML, unknown node or parameter, wrong type or range.
    """
    import yaml  # local: only the parameter-file readers need PyYAML

    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read parameter file: {exc.strerror or exc}") from exc
    try:
        document = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {_yaml_problem(exc)}") from exc
    if document is None:
        document = {}
    if not isinstance(document, dict):
        raise ConfigError(f"{path}: expected a mapping of node names, got {type(document).__name__}")
    wildcard_block = document.get("/**") or {}
    wildcard = wildcard_block.get("ros__parameters") or {} if isinstance(wildcard_block, dict) else {}
    if not isinstance(wildcard, dict):
        raise ConfigError(f"{path}: /**.ros__parameters: expected a mapping")
    result: dict[str, dict[str, ParamValue]] = {}
    for node, block in document.items():
        if node == "/**":  # ROS 2 wildcard block: applies to every node
            continue
        if node not in node_specs:
            raise ConfigError(
                f"{path}: unknown node '{node}' (expected one of: {', '.join(node_specs)})"
            )
        if not isinstance(block, dict) or set(block) != {"ros__parameters"}:
            raise ConfigError(f"{path}: {node}: expected exactly one key 'ros__parameters'")
        params = block["ros__parameters"] or {}
        if not isinstance(params, dict):
            raise ConfigError(f"{path}: {node}.ros__parameters: expected a mapping")
        # As in ROS, a wildcard value applies to the nodes that declare that parameter.
        declared = {spec.name for spec in node_specs[node]}
        merged = {k: v for k, v in wildcard.items() if k in declared}
        merged.update(params)
        result[node] = resolve(node_specs[node], merged, f"{path}: {node}")
    for node, specs in node_specs.items():
        result.setdefault(node, defaults(specs))
    return result


def _yaml_problem(exc: Exception) -> str:
    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None) or str(exc)
    if mark is not None:
        return f"{problem} at line {mark.line + 1}, column {mark.column + 1}"
    return str(problem)
