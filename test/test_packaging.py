"""The ament_python packages: manifests, entry points, and what colcon sees."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from catkin_pkg.package import parse_package

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = {
    "tractor_common": set(),
    "tractor_dynamics": {"rclpy", "nav_msgs", "sensor_msgs", "std_msgs", "rosgraph_msgs", "tractor_common"},
    "tractor_path_planner": {"rclpy", "geometry_msgs", "nav_msgs", "tractor_common"},
    "tractor_fuzzy_pid": {"rclpy", "nav_msgs", "sensor_msgs", "geometry_msgs", "std_msgs", "diagnostic_msgs", "tractor_common"},
    "tractor_driver": {"rclpy", "sensor_msgs", "std_msgs", "tractor_common"},
    "tractor_sil": {"tractor_dynamics", "tractor_path_planner", "tractor_fuzzy_pid", "ros2bag", "rosbag2_storage_mcap"},
}


@pytest.mark.parametrize("name", sorted(PACKAGES))
def test_package_manifest_is_format_3_ament_python_with_its_exec_depends(name):
    package = parse_package(ROOT / "src" / name / "package.xml")
    assert package.package_format == 3 and package.name == name
    assert package.get_build_type() == "ament_python"
    assert PACKAGES[name] <= {d.name for d in package.exec_depends}
    assert (ROOT / "src" / name / "resource" / name).is_file()


def test_colcon_lists_exactly_the_projects_packages():
    beside_python = Path(sys.executable).parent / "colcon"
    colcon = str(beside_python) if beside_python.exists() else shutil.which("colcon")
    assert colcon, "colcon is a test dependency (scripts/test.sh installs colcon-common-extensions)"
    result = subprocess.run([colcon, "list", "--names-only"], cwd=ROOT, capture_output=True, text=True, check=True)
    assert sorted(result.stdout.split()) == sorted(PACKAGES)


def test_node_entry_points_are_declared():
    for package, node in (("tractor_dynamics", "dynamics_node"), ("tractor_path_planner", "planner_node"),
                          ("tractor_fuzzy_pid", "controller_node")):
        setup = (ROOT / "src" / package / "setup.py").read_text()
        assert f"{node} = {package}.{node}:main" in setup
        assert (ROOT / "src" / package / package / f"{node}.py").is_file()
