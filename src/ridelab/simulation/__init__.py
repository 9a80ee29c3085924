"""Simulation: compiled exponential-integrator kernels, the scipy reference path, SimResult."""

from ridelab.simulation._api import (
    MAX_OUTPUT_ROWS,
    MAX_PYTHON_SAMPLES,
    MAX_RUN_BYTES,
    MAX_SCIPY_SAMPLES,
    METHODS,
    simulate,
)
from ridelab.simulation._batch import BATCH_MAX_RUNS, cores, simulate_batch
from ridelab.simulation._bounds import stability_limit
from ridelab.simulation._check import ControllerCheck, check_controller
from ridelab.simulation._engine import load_kernels
from ridelab.simulation._prepared import Fast, PreparedLoop, Scipy, prepare
from ridelab.simulation._result import CSV_COLUMNS, SimResult
from ridelab.simulation._warm import (
    compiling_in_background,
    wait_for_kernels,
    warm_kernels_in_background,
)

__all__ = [
    "BATCH_MAX_RUNS",
    "CSV_COLUMNS",
    "MAX_OUTPUT_ROWS",
    "MAX_PYTHON_SAMPLES",
    "MAX_RUN_BYTES",
    "MAX_SCIPY_SAMPLES",
    "METHODS",
    "ControllerCheck",
    "Fast",
    "PreparedLoop",
    "Scipy",
    "SimResult",
    "check_controller",
    "compiling_in_background",
    "cores",
    "load_kernels",
    "prepare",
    "simulate",
    "simulate_batch",
    "stability_limit",
    "wait_for_kernels",
    "warm_kernels_in_background",
]
