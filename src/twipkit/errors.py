"""Exceptions raised by twipkit.

Every error that bad input can cause is a :class:`TwipError`; its message says what was
expected and what was given. The command line turns one into a single line and exit code 2.
"""

from __future__ import annotations

__all__ = [
    "ConfigError",
    "DesignError",
    "LogError",
    "ParameterError",
    "SimulationError",
    "TwipError",
]


class TwipError(ValueError):
    """Base class of every error twipkit raises on bad input."""


class ParameterError(TwipError):
    """A robot parameter (file, preset or argument) is missing, unknown or out of range."""


class ConfigError(TwipError):
    """A scenario, sweep or command-line option is malformed."""


class DesignError(TwipError):
    """A controller or estimator cannot be designed as asked (uncontrollable, singular, ...)."""


class SimulationError(TwipError):
    """A simulation cannot be set up as asked (a run that falls is a status, not an error)."""


class LogError(TwipError):
    """A robot log (CSV + sidecar TOML) is missing, malformed or not described."""
