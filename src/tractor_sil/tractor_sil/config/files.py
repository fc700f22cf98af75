"""The project's files under ``config/``: where the folder is, and scenarios, realism profiles and
excitation programmes by name or path.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from tractor_common.errors import ConfigError
from tractor_common.scenario import Scenario, load_scenario

CONFIG_ENV = "TRACTOR_SIL_CONFIG_DIR"


def config_dir() -> Path:
    """The ``config/`` folder: $TRACTOR_SIL_CONFIG_DIR, the source tree's, or the installed one."""
    if os.environ.get(CONFIG_ENV):
        return Path(os.environ[CONFIG_ENV])
    here = Path(__file__).resolve()
    candidates = [parent / "config" for parent in here.parents]
    # Installed: <prefix>/lib/pythonX/site-packages/tractor_sil/ and <prefix>/share/tractor_sil/config
    # (a colcon install's prefix is install/tractor_sil; pip's is sys.prefix).
    candidates += [parent / "share" / "tractor_sil" / "config" for parent in here.parents]
    candidates.append(Path(sys.prefix) / "share" / "tractor_sil" / "config")
    for candidate in candidates:
        if (candidate / "tractor.yaml").is_file() and (candidate / "scenarios").is_dir():
            return candidate.resolve()  # src/tractor_sil/config is a link to the repo's config/
    raise ConfigError(
        f"cannot find the config folder (tractor.yaml and scenarios/); set {CONFIG_ENV}"
    )


def default_parameter_file() -> Path:
    return config_dir() / "tractor.yaml"


def _named_file(name_or_path: str, folder_name: str, what: str) -> Path:
    """A YAML file of ``config/<folder_name>/`` from its name, or a path to a YAML file."""
    candidate = Path(name_or_path)
    if folder_name == "scenarios" and candidate.suffix.lower() in (".geojson", ".json"):
        raise ConfigError(field_file_hint(candidate))
    if candidate.suffix in (".yaml", ".yml"):
        if not candidate.is_file():
            raise ConfigError(f"{candidate}: no such {what}")
        return candidate
    folder = config_dir() / folder_name
    path = folder / f"{name_or_path}.yaml"
    if not path.is_file():
        from tractor_common.params import did_you_mean

        names = [p.stem for p in sorted(folder.glob("*.yaml"))]
        hint = did_you_mean(name_or_path, names)
        raise ConfigError(f"unknown {what.removesuffix(' file')} '{name_or_path}'{hint} (in {folder}: {', '.join(names)})")
    return path


def field_file_hint(path: Path) -> str:
    """What to run instead of a field file or a plan's GeoJSON given as a scenario."""
    beside = path.parent / "scenario.yaml"
    if beside.is_file():
        return (f"{path}: is a plan's GeoJSON (or a field file), not a scenario; run the plan's scenario: "
                f"--scenario {beside}")
    return (f"{path}: is a field file, not a scenario; plan it first (tractor-sil plan {path} --out DIR), "
            f"then run DIR/scenario.yaml")


def scenario_path(name_or_path: str) -> Path:
    """A scenario file from its name (``n_shape``) or a path to a YAML file."""
    return _named_file(name_or_path, "scenarios", "scenario file")


def excitation_path(name_or_path: str) -> Path:
    """An excitation programme from its name (``steering``) or a path to a YAML file."""
    return _named_file(name_or_path, "excitation", "excitation programme")


def realism_path(name_or_path: str) -> Path:
    """A realism profile from its name (``field``) or a path to a YAML file."""
    return _named_file(name_or_path, "realism", "realism profile")


def resolve_scenario(name_or_path: str) -> Scenario:
    return load_scenario(scenario_path(name_or_path))


def list_scenarios() -> list[Scenario]:
    return [load_scenario(p) for p in sorted((config_dir() / "scenarios").glob("*.yaml"))]
