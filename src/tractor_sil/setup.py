"""ament_python package tractor_sil (also installable with pip, without ROS)."""

import warnings
from glob import glob

from setuptools import find_packages, setup

# colcon builds ament_python packages with `setup.py install` (`setup.py develop` with
# --symlink-install), as ROS 2 Jazzy does; setuptools calls both deprecated. The choice is
# colcon's, and the warnings would make every build look failed ("had stderr output").
warnings.filterwarnings("ignore", message=r"(setup\.py install|easy_install command) is deprecated")

package_name = "tractor_sil"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
        # config -> ../../config (the repo's config/), installed for `ros2 launch` and pip users
        ("share/" + package_name + "/config", glob("config/*.yaml")),
        ("share/" + package_name + "/config/scenarios", glob("config/scenarios/*.yaml")),
        ("share/" + package_name + "/config/realism", glob("config/realism/*.yaml")),
        ("share/" + package_name + "/config/excitation", glob("config/excitation/*.yaml")),
        ("share/" + package_name + "/config/localisation", glob("config/localisation/*.yaml")),
        ("share/" + package_name + "/config/tuning", glob("config/tuning/*.yaml")),
    ],
    install_requires=["tractor_common", "tractor_dynamics", "tractor_path_planner", "tractor_fuzzy_pid", "tractor_driver", "rosbags>=0.11", "mcap>=1.1", "matplotlib>=3.5", "shapely>=2.0", "tqdm>=4.60", "optuna>=4.0", "cmaes>=0.12", "scipy>=1.10"],
    zip_safe=True,
    maintainer="tractor SIL team",
    maintainer_email="tractor-sil@example.com",
    description="Bringup of the tractor SIL: launch file, ROS-free simulation runner, bag tools, metrics and CLI.",
    license="Apache-2.0",
    python_requires=">=3.10",
    entry_points={"console_scripts": ["tractor-sil = tractor_sil.cli:main"]},
)
