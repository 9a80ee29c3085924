"""Errors a user can cause. The CLI turns each into one line on stderr and exit code 2."""

from __future__ import annotations

__all__ = [
    "ConfigError",
    "DesignError",
    "InvariantError",
    "OutputError",
    "RidelabError",
    "RoadError",
    "SimulationError",
    "StudyError",
]


class RidelabError(Exception):
    """Base of every error caused by user input; its message says what was wrong."""


class ConfigError(RidelabError, ValueError):
    """A parameter, preset or override is invalid."""


class DesignError(RidelabError):
    """An H-infinity design is infeasible, uncertified or was asked for wrongly."""


class RoadError(RidelabError, ValueError):
    """A road description or road file is invalid."""


class SimulationError(RidelabError):
    """A simulation was asked for with invalid settings or failed numerically."""


class StudyError(RidelabError, ValueError):
    """A study (sweep / Monte Carlo) file is invalid."""


class OutputError(RidelabError, OSError):
    """An output file or directory cannot be written: permissions, a full disk, a name too
    long, a path that is not a directory, or another ridelab process writing into it.

    Also an :class:`OSError`, so code that tolerates failed writes (the design cache) keeps
    doing so.
    """


class InvariantError(RidelabError):
    """An internal invariant did not hold: a bug in ridelab (please report it). Raised
    instead of a bare ``assert``, which ``python -O`` would remove."""
