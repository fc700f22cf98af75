"""One exception root for the whole project, with a subclass per kind of bad input."""


class TractorSilError(Exception):
    """Root of every error the tractor SIL raises on purpose."""


class ConfigError(TractorSilError, ValueError):
    """A parameter file or parameter value is invalid; the message names the file and key."""


class ScenarioError(ConfigError):
    """A scenario file is invalid; the message names the file and the field."""


class BagError(TractorSilError):
    """A bag cannot be read or does not follow the topic contract."""
