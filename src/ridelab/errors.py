"""Errors a user can cause. The CLI turns each into one line on stderr and exit code 2."""

from __future__ import annotations

__all__ = [
    "BenchError",
    "ConfigError",
    "ControllerError",
    "DesignError",
    "InvariantError",
    "OutputError",
    "RidelabError",
    "RoadError",
    "SimulationError",
    "StudyError",
]


class RidelabError(Exception):
    """Base of every error caused by user input; its message says what was wrong.

    Examples
    --------
    >>> import ridelab
    >>> try:
    ...     ridelab.load_config("sun2031")
    ... except ridelab.RidelabError as exc:
    ...     print(type(exc).__name__, "-", exc)
    ConfigError - unknown preset 'sun2031' (and no such file); presets: sun2013, ...
    """


class ConfigError(RidelabError, ValueError):
    """A parameter, preset or override is invalid.

    Examples
    --------
    >>> import ridelab
    >>> ridelab.load_config("sun2013", {"vehicle.M": -5.0})
    Traceback (most recent call last):
    ...
    ridelab.errors.ConfigError: vehicle.M must be > 0 (kg), got -5.0
    """


class DesignError(RidelabError):
    """An H-infinity design is infeasible, uncertified or was asked for wrongly.

    Examples
    --------
    >>> from ridelab.synthesis import GeneralisedPlant
    >>> GeneralisedPlant(A=[[1.0, 0.0]], B1=[[1.0]], B2=[[1.0]], C1=[[1.0]], C2=[[1.0]],
    ...                  D11=[[0.0]], D12=[[0.0]], D21=[[0.0]], D22=[[0.0]])
    Traceback (most recent call last):
    ...
    ridelab.errors.DesignError: plant matrix A must be square and non-empty, got (1, 2)
    """


class RoadError(RidelabError, ValueError):
    """A road description or road file is invalid.

    Examples
    --------
    >>> import ridelab
    >>> car = ridelab.build_vehicle(ridelab.load_config("sun2013"))
    >>> ridelab.make_road("cobbles", car)
    Traceback (most recent call last):
    ...
    ridelab.errors.RoadError: unknown road 'cobbles'; known roads: bump, file, pothole, random
    """


class SimulationError(RidelabError):
    """A simulation was asked for with invalid settings or failed numerically.

    Examples
    --------
    >>> import ridelab
    >>> ridelab.simulate("sun2013", "passive", "bump", t_end=-1.0)
    Traceback (most recent call last):
    ...
    ridelab.errors.SimulationError: t_end must be a finite number > 0 s, got -1.0
    """


class ControllerError(ConfigError, SimulationError):
    """A controller's own code failed or broke its contract: a factory, ``step``, ``reset``
    or ``command`` (a plugin's or a subclass's) raised, or returned something that is not
    what the contract asks for (a finite real force array of the right shape). The message
    names the controller, the call and what was wrong; the original exception is chained
    (``__cause__``; the CLI shows it with ``--debug``). It is a ConfigError (as a broken
    plugin was before) and a SimulationError (as a bad ``step`` output was before).

    Examples
    --------
    >>> import ridelab
    >>> ridelab.simulate("sun2013", "math:sqrt")
    Traceback (most recent call last):
    ...
    ridelab.errors.ControllerError: controller 'math:sqrt': its factory ... raised TypeError: ...
    """


class StudyError(RidelabError, ValueError):
    """A study (sweep / Monte Carlo) file is invalid.

    Examples
    --------
    >>> import ridelab
    >>> ridelab.load_study({"controllers": ["passive"], "grdi": {"vehicle.M": [1100.0]}})
    Traceback (most recent call last):
    ...
    ridelab.errors.StudyError: unknown study key 'grdi'; known keys: name, description, ...
    """


class BenchError(RidelabError, ValueError):
    """A bench suite, a controller given to the bench, or a scorecard to compare is invalid.

    Examples
    --------
    >>> from ridelab.benchmark import load_suite
    >>> load_suite({"suite": "mine", "version": 1, "scenarios": {}})
    Traceback (most recent call last):
    ...
    ridelab.errors.BenchError: suite 'mine': scenarios is empty; give at least one ...
    """


class OutputError(RidelabError, OSError):
    """An output file or directory cannot be written: permissions, a full disk, a name too
    long, a path that is not a directory, or another ridelab process writing into it.

    Also an :class:`OSError`, so code that tolerates failed writes (the design cache) keeps
    doing so.

    Examples
    --------
    >>> import os, tempfile
    >>> import ridelab
    >>> from ridelab.reporting import write_run
    >>> res = ridelab.simulate("sun2013-quarter", "passive", "bump", t_end=0.01)
    >>> not_a_dir = os.path.join(tempfile.mkdtemp(), "file")
    >>> open(not_a_dir, "w").close()
    >>> write_run(res, not_a_dir)
    Traceback (most recent call last):
    ...
    ridelab.errors.OutputError: output path '...file' exists and is not a directory
    """


class InvariantError(RidelabError):
    """An internal invariant did not hold: a bug in ridelab (please report it). Raised
    instead of a bare ``assert``, which ``python -O`` would remove.

    Examples
    --------
    >>> issubclass(InvariantError, RidelabError)       # the CLI reports it in one line too
    True
    """
