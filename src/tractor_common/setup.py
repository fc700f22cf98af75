"""ament_python package tractor_common (also installable with pip, without ROS)."""

import warnings

from setuptools import find_packages, setup

# colcon builds ament_python packages with `setup.py install` (`setup.py develop` with
# --symlink-install), as ROS 2 Jazzy does; setuptools calls both deprecated. The choice is
# colcon's, and the warnings would make every build look failed ("had stderr output").
warnings.filterwarnings("ignore", message=r"(setup\.py install|easy_install command) is deprecated")

package_name = "tractor_common"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    # numpy >= 1.24: the ROS Python's (Debian bookworm, ROS 2 Jazzy) is 1.24, and the nodes run on
    # it; Debian's python-can imports pkg_resources, which checks this requirement when a node's
    # console script starts, and a higher floor there would stop the ISOBUS nodes. The venv's
    # requirements.txt asks for 1.26 or newer.
    install_requires=["numpy>=1.24", "pyyaml"],
    zip_safe=True,
    maintainer="tractor SIL team",
    maintainer_email="tractor-sil@example.com",
    description="Shared ROS-free pieces of the tractor SIL: parameters, samples, scenarios, message conversion.",
    license="Apache-2.0",
    python_requires=">=3.10",
    entry_points={"console_scripts": []},
)
