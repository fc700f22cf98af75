"""ament_python package tractor_driver (also installable with pip, without ROS)."""

import warnings

from setuptools import find_packages, setup

# colcon builds ament_python packages with `setup.py install` (`setup.py develop` with
# --symlink-install), as ROS 2 Jazzy does; setuptools calls both deprecated. The choice is
# colcon's, and the warnings would make every build look failed ("had stderr output").
warnings.filterwarnings("ignore", message=r"(setup\.py install|easy_install command) is deprecated")

package_name = "tractor_driver"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["tractor_common", "python-can>=4.0"],
    # can-j1939 has no rosdep key: a hard requirement would stop every node that imports python-can
    # in a ROS install without it (colcon's entry points resolve each requirement once a library
    # imports pkg_resources, as Debian's python-can does); the bridge runs with address_claim: false
    extras_require={"address-claim": ["can-j1939>=2.0"]},
    zip_safe=True,
    maintainer="tractor SIL team",
    maintainer_email="tractor-sil@example.com",
    description="A real tractor's driver interfaces: the ISO 11783-7 guidance bridge and a simulated steering ECU.",
    license="Apache-2.0",
    python_requires=">=3.10",
    entry_points={"console_scripts": ["guidance_bridge_node = tractor_driver.guidance_bridge_node:main"]},
)
