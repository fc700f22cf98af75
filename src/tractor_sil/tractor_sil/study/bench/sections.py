"""The bench's registry: its sections in the order they run, and the orders of their targets and
of their parts of the page.

A section is a module giving three functions, registered here as a :class:`Section`: its run
``(quick, log) -> entry`` measures (logging a heading, then a line per figure) and returns its
entry of the result; its targets ``entry -> [Target]`` check it; its markdown ``entry -> lines``
gives its part of docs/benchmarks.md, led by a blank line (``entry`` None: a result without it).
Adding a section is adding its module and its line in ``SECTIONS``: it runs last, and its
targets and its lines come after the others' unless ``TARGET_ORDER`` and ``PAGE_ORDER`` place
it. Those two keep the orders the bench has always had.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from typing import Any

from tractor_sil.study.bench.accuracy import accuracy_markdown, accuracy_section, accuracy_targets
from tractor_sil.study.bench.acquisition import acquisition_markdown, acquisition_section, acquisition_targets
from tractor_sil.study.bench.common import Target
from tractor_sil.study.bench.farm_data import farm_data_markdown, farm_data_section, farm_data_targets
from tractor_sil.study.bench.field_report import field_page, field_targets
from tractor_sil.study.bench.fields import field_section
from tractor_sil.study.bench.full_field import full_field_markdown, full_field_section, full_field_targets
from tractor_sil.study.bench.identification import identify_page, identify_section, identify_targets
from tractor_sil.study.bench.interfaces import interface_targets, interfaces_markdown, interfaces_section
from tractor_sil.study.bench.log_import import log_import_markdown, log_import_section, log_import_targets
from tractor_sil.study.bench.realism import realism_markdown, realism_section, realism_targets
from tractor_sil.study.bench.speed import speed_markdown, speed_section, speed_targets


@dataclass(frozen=True)
class Section:
    name: str  # the key of its entry in the result (and the JSON)
    run: Callable[[bool, Callable[[str], None]], Any]  # (quick, log) -> its entry
    targets: Callable[[Any], list[Target]]  # its entry -> its targets
    markdown: Callable[[Any], list[str]]  # its entry, or None -> its lines of the page


SECTIONS = (
    Section("accuracy", accuracy_section, accuracy_targets, accuracy_markdown),
    Section("realism", realism_section, realism_targets, realism_markdown),
    Section("identify", identify_section, identify_targets, identify_page),
    Section("command_interfaces", interfaces_section, interface_targets, interfaces_markdown),
    Section("speed", speed_section, speed_targets, speed_markdown),
    Section("fields", field_section, partial(field_targets, target=Target), field_page),
    Section("full_field", full_field_section, full_field_targets, full_field_markdown),
    Section("farm_data", farm_data_section, farm_data_targets, farm_data_markdown),
    Section("log_import", log_import_section, log_import_targets, log_import_markdown),
    Section("acquisition", acquisition_section, acquisition_targets, acquisition_markdown),
)
TARGET_ORDER = ("accuracy", "speed", "realism", "command_interfaces", "fields", "identify")
PAGE_ORDER = ("accuracy", "realism", "command_interfaces", "speed", "fields", "identify")


def in_order(names: Sequence[str]) -> list[Section]:
    """The sections named in ``names``, in that order, then the others in their order of ``SECTIONS``."""
    return [s for name in names for s in SECTIONS if s.name == name] + [s for s in SECTIONS if s.name not in names]
