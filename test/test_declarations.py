"""Each package declares what it imports, and imports what it declares.

The imports are read from the package's own modules (every ``import``, also those inside a
function that only one command needs); a package that imports a third-party module must list
its distribution in ``setup.py`` (``install_requires``, or an extra for an optional engine) and
its rosdep key in ``package.xml`` (or, for a distribution with no rosdep key, name it in a
comment there, so a ROS user knows to pip-install it). A declaration no module imports is stale.
"""

from __future__ import annotations

import ast
import re
import sys
from pathlib import Path

import pytest
from catkin_pkg.package import parse_package

from tractor_common.dependencies import DISTRIBUTIONS

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = sorted(p.name for p in (ROOT / "src").iterdir() if (p / "package.xml").is_file())

# Imported only through the ROS install (rclpy and the message packages: package.xml's exec_depends,
# checked in test_packaging.py), never from PyPI.
ROS_MODULES = {"rclpy", "rcl_interfaces", "std_srvs", "launch", "launch_ros", "ament_index_python"}
# Declared, but imported by another distribution on the package's behalf.
INDIRECT = {"tractor_sil": {"cmaes": "optuna's CMA-ES sampler (tune's `sampler: cmaes`) imports it",
                           "zstandard": "mcap's reader decompresses the bags' zstd chunks with it"}}


def imported_modules(package: str) -> dict[str, set[str]]:
    """Top-level names of everything the package's modules import (not the standard library,
    not the package itself) -> the files that import them."""
    found: dict[str, set[str]] = {}
    for path in (ROOT / "src" / package / package).rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.split(".")[0]
                if top not in sys.stdlib_module_names and top not in ("__future__", package):
                    found.setdefault(top, set()).add(path.name)
    return found


def declared_requirements(package: str) -> tuple[set[str], dict[str, set[str]]]:
    """``install_requires`` and ``extras_require`` of the package's setup.py, as distribution names."""
    tree = ast.parse((ROOT / "src" / package / "setup.py").read_text(encoding="utf-8"))
    call = next(n for n in ast.walk(tree) if isinstance(n, ast.Call) and getattr(n.func, "id", "") == "setup")
    keywords = {k.arg: ast.literal_eval(k.value) for k in call.keywords if k.arg in ("install_requires", "extras_require")}

    def names(requirements: list[str]) -> set[str]:
        return {re.split(r"[<>=!~\[; ]", r, maxsplit=1)[0].strip().lower() for r in requirements}

    extras = {extra: names(reqs) for extra, reqs in keywords.get("extras_require", {}).items()}
    return names(keywords.get("install_requires", [])), extras


@pytest.mark.parametrize("package", PACKAGES)
def test_every_import_is_declared_in_setup_py_and_package_xml(package):
    imports = imported_modules(package)
    required, extras = declared_requirements(package)
    optional = set().union(*extras.values()) if extras else set()
    manifest = parse_package(ROOT / "src" / package / "package.xml")
    exec_depends = {d.name for d in manifest.exec_depends}
    manifest_text = (ROOT / "src" / package / "package.xml").read_text(encoding="utf-8")
    missing = []
    for module, files in sorted(imports.items()):
        where = f"{package} imports {module} ({', '.join(sorted(files))})"
        if module in ROS_MODULES:
            if module not in exec_depends:
                missing.append(f"{where}: package.xml lacks <exec_depend>{module}</exec_depend>")
            continue
        if module.startswith("tractor_"):
            if module.lower() not in required:
                missing.append(f"{where}: setup.py install_requires lacks {module}")
            if module not in exec_depends:
                missing.append(f"{where}: package.xml lacks <exec_depend>{module}</exec_depend>")
            continue
        assert module in DISTRIBUTIONS, f"{where}: add it to DISTRIBUTIONS (its pip distribution and rosdep key)"
        distribution, rosdep = DISTRIBUTIONS[module]
        if distribution not in required | optional:
            missing.append(f"{where}: setup.py lacks {distribution} (install_requires, or an extra if optional)")
        if rosdep is not None and rosdep not in exec_depends:
            missing.append(f"{where}: package.xml lacks <exec_depend>{rosdep}</exec_depend>")
        if rosdep is None and distribution not in manifest_text:
            missing.append(f"{where}: package.xml does not name {distribution} (no rosdep key: say it is pip-installed)")
    assert not missing, "\n".join(missing)


@pytest.mark.parametrize("package", PACKAGES)
def test_nothing_is_declared_that_no_module_imports(package):
    imported = {DISTRIBUTIONS[m][0] if m in DISTRIBUTIONS else m.lower() for m in imported_modules(package)}
    required, extras = declared_requirements(package)
    indirect = INDIRECT.get(package, {})
    stale = sorted((required | set().union(*extras.values()) if extras else required) - imported - set(indirect))
    assert not stale, f"{package}/setup.py declares {stale}, which none of its modules imports"


def test_the_reader_sees_what_a_missing_declaration_looks_like(tmp_path, monkeypatch):
    """The check itself: a module that imports an undeclared distribution is found."""
    package = tmp_path / "src" / "demo_pkg"
    (package / "demo_pkg").mkdir(parents=True)
    (package / "demo_pkg" / "mod.py").write_text("def f():\n    import scipy.optimize\n    import os\n")
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    assert imported_modules("demo_pkg") == {"scipy": {"mod.py"}}
