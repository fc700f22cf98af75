"""ament_python package tractor_sil (also installable with pip, without ROS)."""

import warnings
from glob import glob
from pathlib import Path

from setuptools import find_packages, setup

# colcon builds ament_python packages with `setup.py install` (`setup.py develop` with
# --symlink-install), as ROS 2 Jazzy does; setuptools calls both deprecated. The choice is
# colcon's, and the warnings would make every build look failed ("had stderr output").
warnings.filterwarnings("ignore", message=r"(setup\.py install|easy_install command) is deprecated")

package_name = "tractor_sil"


def config_data_files() -> list[tuple[str, list[str]]]:
    """Every folder of config/ (-> ../../config, the repo's config/), installed for `ros2 launch`
    and pip users; walked, so that a new folder (fields, sweeps, ...) cannot be forgotten."""
    folders = sorted({path.parent for path in Path("config").rglob("*") if path.is_file()})
    return [("share/" + package_name + "/" + folder.as_posix(),
             sorted(path.as_posix() for path in folder.iterdir() if path.is_file())) for folder in folders]


setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
        *config_data_files(),
    ],
    install_requires=["tractor_common", "tractor_dynamics", "tractor_path_planner", "tractor_fuzzy_pid", "tractor_driver", "rosbags>=0.11.9", "mcap>=1.1", "zstandard>=0.21", "matplotlib>=3.5", "shapely>=2.0", "tqdm>=4.60", "optuna>=4.0", "cmaes>=0.12", "scipy>=1.10", "numpy>=1.24", "pyyaml", "pynmeagps>=1.0"],
    # sweeps and tuning on a Dask cluster (--scheduler), and results.parquet beside results.csv
    extras_require={"dask": ["dask[distributed]>=2024.1"], "parquet": ["pyarrow>=14"],
                    # report --export: a run's covered area as a shapefile
                    "farmdata": ["pyogrio>=0.7"]},
    zip_safe=True,
    maintainer="tractor SIL team",
    maintainer_email="tractor-sil@example.com",
    description="Bringup of the tractor SIL: launch file, ROS-free simulation runner, bag tools, metrics and CLI.",
    license="Apache-2.0",
    python_requires=">=3.10",
    entry_points={"console_scripts": ["tractor-sil = tractor_sil.cli.main:main"]},
)
