"""Reading YAML files with errors that name the file and the line (never ``<unicode string>``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from tractor_common.errors import TractorSilError


def parse_yaml(text: str, where: str, error: type[TractorSilError]) -> Any:
    """``yaml.safe_load(text)``; a syntax error raises ``error`` as ``where:LINE:COLUMN: problem``.

    With libyaml's safe loader where PyYAML has it (the same documents, about 15x faster: every
    run of a sweep or a tuning study reads config/tractor.yaml, and the pure-Python loader took
    a tenth of a 60 s run's time)."""
    import yaml  # local: only the file readers need PyYAML

    try:
        return yaml.load(text, Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        problem = getattr(exc, "problem", None) or type(exc).__name__
        context = getattr(exc, "context", None)
        detail = f"{problem} ({context})" if context else str(problem)
        if mark is not None:
            raise error(f"{where}:{mark.line + 1}:{mark.column + 1}: not valid YAML: {detail}") from exc
        raise error(f"{where}: not valid YAML: {detail}") from exc


def read_yaml(path: Path | str, what: str, error: type[TractorSilError]) -> Any:
    """Read and parse the YAML file ``path`` (``what`` says what it is, for the messages)."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise error(f"{path}: cannot read {what}: {exc.strerror or exc}") from exc
    return parse_yaml(text, str(path), error)
