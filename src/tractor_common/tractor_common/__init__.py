"""Shared, ROS-free pieces of the tractor SIL: parameters, samples, scenarios, message conversion."""

from tractor_common.errors import ConfigError, ScenarioError, TractorSilError

__all__ = ["ConfigError", "ScenarioError", "TractorSilError"]
