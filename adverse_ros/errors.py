"""One exception hierarchy for the whole core. Messages are one line, meant for users."""


class AdverseError(Exception):
    """Base of every error the core raises on purpose."""


class ConfigError(AdverseError, ValueError):
    """A configuration value or argument is invalid; the message names the field and range."""


class PatternError(ConfigError):
    """An attack pattern is malformed or out of range."""


class WeightsError(AdverseError):
    """Driver weights are missing or do not match the network architecture."""


class BagError(AdverseError):
    """A bag file is missing, malformed or lacks a required topic."""


class EpisodeError(AdverseError):
    """An episode could not run or complete (e.g. the driver went silent)."""
