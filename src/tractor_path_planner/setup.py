"""ament_python package tractor_path_planner (also installable with pip, without ROS)."""

import warnings

from setuptools import find_packages, setup

# colcon builds ament_python packages with `setup.py install` (`setup.py develop` with
# --symlink-install), as ROS 2 Jazzy does; setuptools calls both deprecated. The choice is
# colcon's, and the warnings would make every build look failed ("had stderr output").
warnings.filterwarnings("ignore", message=r"(setup\.py install|easy_install command) is deprecated")

package_name = "tractor_path_planner"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["tractor_common", "numpy>=1.24", "pyyaml", "scipy>=1.10", "pyproj>=3.4", "shapely>=2.0"],
    # No rosdep key for these two: as hard requirements they would stop planner_node in a ROS install
    # without them (colcon's entry points resolve every requirement once a library imports
    # pkg_resources); `pip install tractor_path_planner[fields]` brings them (requirements.txt does)
    # farm files (tractor-sil plan of ISOXML, shapefiles, KML/KMZ, GeoPackages): only those readers import them
    extras_require={"fields": ["rsplan>=1.0.10", "global-land-mask>=1.0"],
                    "farmdata": ["isoxml>=0.0.4", "defusedxml>=0.7", "pyogrio>=0.7"]},
    zip_safe=True,
    maintainer="tractor SIL team",
    maintainer_email="tractor-sil@example.com",
    description="Timed reference trajectories (trapezoidal segments, blended corners) and the planner ROS 2 node.",
    license="Apache-2.0",
    python_requires=">=3.10",
    entry_points={"console_scripts": ["planner_node = tractor_path_planner.planner_node:main"]},
)
