"""The third-party Python modules the project imports: each one's pip distribution and rosdep key.

One table for the packages' declarations (``setup.py``, ``package.xml``; checked by
``test/test_declarations.py``) and for the hint a launcher prints when the Python that is to
run a node lacks a module, so both name the same package.
"""

from __future__ import annotations

# import name -> (pip distribution, rosdep key, or None where rosdep has none: pip only)
DISTRIBUTIONS: dict[str, tuple[str, str | None]] = {
    "numpy": ("numpy", "python3-numpy"),
    "yaml": ("pyyaml", "python3-yaml"),
    "scipy": ("scipy", "python3-scipy"),
    "shapely": ("shapely", "python3-shapely"),
    "pyproj": ("pyproj", "python3-pyproj"),
    "matplotlib": ("matplotlib", "python3-matplotlib"),
    "mpl_toolkits": ("matplotlib", "python3-matplotlib"),  # ships with matplotlib
    "tqdm": ("tqdm", "python3-tqdm"),
    "can": ("python-can", "python3-can"),
    "j1939": ("can-j1939", None),
    "rsplan": ("rsplan", None),
    "global_land_mask": ("global-land-mask", None),
    "rosbags": ("rosbags", None),
    "mcap": ("mcap", None),
    "zstandard": ("zstandard", None),
    "optuna": ("optuna", None),
    "skfuzzy": ("scikit-fuzzy", None),
    "distributed": ("dask", None),
    "pyarrow": ("pyarrow", None),
    "isoxml": ("isoxml", None),
    "defusedxml": ("defusedxml", "python3-defusedxml"),
    "pyogrio": ("pyogrio", None),
    "pynmeagps": ("pynmeagps", None),
}


def install_hint(module: str) -> str:
    """How to install the distribution of ``module`` for a ROS 2 install's Python (apt where a
    rosdep key exists, which is also the Debian/Ubuntu package name here; pip otherwise)."""
    top = module.split(".")[0]
    if top not in DISTRIBUTIONS:
        return f"install the Python module '{top}'"
    distribution, rosdep = DISTRIBUTIONS[top]
    if rosdep is not None:
        return f"sudo apt install {rosdep} (or: rosdep install --from-paths src --ignore-src -y)"
    return (f"pip install {distribution} (no Debian package; in a venv that sees the ROS packages: "
            "python3 -m venv --system-site-packages)")
