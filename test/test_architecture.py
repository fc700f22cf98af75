"""The house's layers (``.importlinter``): kept by the code, and broken by what they forbid."""

from __future__ import annotations

import functools
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = sorted(p.name for p in (ROOT / "src").iterdir() if (p / "package.xml").is_file())
MAX_MODULE_LINES = 600  # a module longer than this holds more than one job


def lint_imports(src: Path) -> subprocess.CompletedProcess:
    """``lint-imports`` with the project's contracts, on the packages under ``src``."""
    linter = Path(sys.executable).parent / "lint-imports"
    if not linter.exists():
        pytest.skip("import-linter is a test dependency (scripts/test.sh installs requirements-test.txt)")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(str(src / name) for name in PACKAGES)}
    return subprocess.run([str(linter), "--no-cache", "--no-logo", str(ROOT / ".importlinter")], cwd=src.parent,
                          env=env, capture_output=True, text=True, timeout=300)


def test_every_contract_is_kept():
    result = lint_imports(ROOT / "src")
    assert result.returncode == 0, result.stdout + result.stderr
    assert " 0 broken" in result.stdout


def copy_of_src(tmp_path: Path) -> Path:
    src = tmp_path / "src"
    shutil.copytree(ROOT / "src", src, ignore=shutil.ignore_patterns("__pycache__", "*.egg-info", "test"))
    return src


def add_import(src: Path, module: str, line: str) -> None:
    """Append a function importing ``line`` to ``module`` (a lazy import counts as any other)."""
    path = src / module.split(".")[0] / Path(*module.split(".")).with_suffix(".py")
    path.write_text(path.read_text(encoding="utf-8") + f"\n\ndef _injected():\n    {line}\n", encoding="utf-8")


def test_an_upward_import_a_ros_import_in_the_core_and_a_module_outside_every_floor_are_refused(tmp_path):
    src = copy_of_src(tmp_path)
    add = functools.partial(add_import, src)
    add("tractor_sil.config.files", "from tractor_sil.run.session import run_scenario")  # a floor imports upwards
    add("tractor_path_planner.trajectory", "from tractor_dynamics.model import PlantParams")  # a node imports another
    add("tractor_fuzzy_pid.fuzzy", "import rclpy")  # the core needs ROS
    (src / "tractor_sil" / "tractor_sil" / "loose.py").write_text('"""on no floor"""\n', encoding="utf-8")
    result = lint_imports(src)
    assert result.returncode != 0
    out = " ".join(result.stdout.split())
    for named in ("tractor_sil.config.files -> tractor_sil.run.session",
                  "tractor_path_planner.trajectory -> tractor_dynamics.model",
                  "tractor_fuzzy_pid.fuzzy -> rclpy",
                  "tractor_sil.loose"):
        assert named in out, f"{named!r} not named in:\n{result.stdout}"
    assert "No cycles are allowed in tractor_sil" in out  # config -> run -> config


def test_an_import_cycle_inside_a_package_is_refused(tmp_path):
    src = copy_of_src(tmp_path)
    add_import(src, "tractor_common.angles", "from tractor_common.messages import MessageError")
    result = lint_imports(src)
    assert result.returncode != 0
    out = " ".join(result.stdout.split())
    assert "No cycles are allowed in tractor_common" in out and ".messages -> .angles" in out


def test_no_module_of_the_bringup_holds_more_than_one_job():
    long = {str(p.relative_to(ROOT)): n for p in (ROOT / "src" / "tractor_sil" / "tractor_sil").rglob("*.py")
            if (n := len(p.read_text(encoding="utf-8").splitlines())) > MAX_MODULE_LINES}
    assert not long, f"modules over {MAX_MODULE_LINES} lines: {long}"
