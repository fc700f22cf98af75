"""Shared fixtures of the graph-level tests: one recorded run of the main job."""

from pathlib import Path

import pytest

from tractor_sil.cli import main


@pytest.fixture(scope="session")
def main_job_run(tmp_path_factory) -> Path:
    """`tractor-sil run --scenario n_shape` (the README's main job) into a temporary folder."""
    out = tmp_path_factory.mktemp("main_job") / "run"
    assert main(["run", "--scenario", "n_shape", "--out", str(out), "--quiet"]) == 0
    return out
