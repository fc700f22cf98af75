"""The ament_python packages: manifests, entry points, and what colcon sees."""

import os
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
    "tractor_path_planner": {"rclpy", "geometry_msgs", "nav_msgs", "std_msgs", "tractor_common"},
    "tractor_fuzzy_pid": {"rclpy", "nav_msgs", "sensor_msgs", "geometry_msgs", "std_msgs", "diagnostic_msgs", "std_srvs",
                          "tractor_common"},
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


ROS_SETUP = Path("/opt/ros/jazzy/setup.bash")


def _venv_colcon() -> str | None:
    beside_python = Path(sys.executable).parent / "colcon"
    return str(beside_python) if beside_python.exists() else shutil.which("colcon")


@pytest.mark.parametrize("python", ["venv", "ros"])
@pytest.mark.parametrize("mode", ["install", "symlink-install"])
def test_colcon_build_prints_no_warning(python, mode, tmp_path):
    """`colcon build` as a newcomer runs it, with the venv's setuptools and with the one of the
    ROS install's Python (Debian's): no package may have stderr output, which colcon's summary
    reports as if the build had failed."""
    build = [f"--log-base={tmp_path / 'log'}", "build", f"--base-paths={ROOT / 'src'}",
             f"--build-base={tmp_path / 'build'}", f"--install-base={tmp_path / 'install'}",
             "--event-handlers", "console_cohesion-", "summary+"]
    if mode == "symlink-install":
        build.append("--symlink-install")
    # PYTHONDONTWRITEBYTECODE makes distutils say that it skips byte-compiling: that is the
    # environment's choice (set on some CI machines), not a warning about the packages.
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    if python == "venv":
        colcon = _venv_colcon()
        assert colcon, "colcon is a test dependency (scripts/test.sh installs colcon-common-extensions)"
        command = [colcon, *build]
    else:
        if not (ROS_SETUP.exists() and Path("/usr/bin/colcon").exists()):
            pytest.skip("no ROS 2 Jazzy with the system colcon (/opt/ros/jazzy, /usr/bin/colcon)")
        env = {k: v for k, v in env.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
        env["PATH"] = "/usr/bin:/bin"
        command = ["bash", "-c", f'set +u; source {ROS_SETUP}; exec /usr/bin/colcon "$@"', "colcon", *build]
    result = subprocess.run(command, cwd=tmp_path, env=env, capture_output=True, text=True, check=False, timeout=900)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "packages finished" in result.stdout and "stderr output" not in result.stdout, result.stdout
    for log in (tmp_path / "log").glob("latest_build/*/stderr.log"):
        assert log.read_text() == "", f"{log.parent.name}: {log.read_text()}"
    if mode == "install":
        # Every file of config/ is installed beside the launch file, where `ros2 launch` and the
        # nodes find the scenarios, fields, sweeps and profiles.
        share = tmp_path / "install" / "tractor_sil" / "share" / "tractor_sil"
        config = ROOT / "config"
        missing = [str(p.relative_to(config)) for p in config.rglob("*")
                   if p.is_file() and not (share / "config" / p.relative_to(config)).is_file()]
        assert not missing, f"not installed under {share / 'config'}: {missing}"
