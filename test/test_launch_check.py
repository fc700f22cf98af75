"""What the launchers check before a node starts (``python3 -m tractor_sil.cli.launch_check``):
a module the run's nodes will import but the ROS Python lacks is one line naming its package."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# Run the check in a Python where `hidden` cannot be imported, as on a ROS install without it.
PROBE = "import sys; sys.modules[{hidden!r}] = None; from tractor_sil.cli.launch_check import main; sys.exit(main(sys.argv[1:]))"


def check_without(hidden: str, *arguments: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", PROBE.format(hidden=hidden), "check", *arguments],
                          capture_output=True, text=True, timeout=120, cwd=ROOT)


@pytest.fixture(scope="module")
def planned_field(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("plan") / "rect"
    subprocess.run([sys.executable, "-m", "tractor_sil.cli", "plan", str(ROOT / "config/fields/rectangle.yaml"),
                    "--out", str(out), "--no-plot"], check=True, capture_output=True, timeout=300)
    return out / "scenario.yaml"


def test_a_planned_field_without_scipy_is_one_line_naming_the_package(planned_field):
    result = check_without("scipy", "config/tractor.yaml", str(planned_field))
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    errors = [line for line in result.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1
    assert "'scipy'" in errors[0] and "python3-scipy" in errors[0] and "rosdep install" in errors[0]


def test_driver_sensors_without_pyproj_and_isobus_without_python_can_are_refused_before_the_start():
    sensors = check_without("pyproj", "config/tractor.yaml", "config/scenarios/straight.yaml", "--driver-sensors")
    assert sensors.returncode == 2 and "'pyproj'" in sensors.stderr and "python3-pyproj" in sensors.stderr
    isobus = check_without("can", "config/tractor.yaml", "config/scenarios/straight.yaml", "--command-interface", "isobus")
    assert isobus.returncode == 2 and "'can'" in isobus.stderr and "python3-can" in isobus.stderr
    fine = check_without("can", "config/tractor.yaml", "config/scenarios/straight.yaml")  # float64 needs no CAN
    assert fine.returncode == 0, fine.stderr


def test_a_pip_only_module_is_named_with_pip():
    from tractor_common.dependencies import install_hint

    assert install_hint("rsplan").startswith("pip install rsplan")
    assert install_hint("scipy.special").startswith("sudo apt install python3-scipy")
