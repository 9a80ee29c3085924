"""Studies at scale: parameter sweeps and Monte Carlo over cars, roads and controllers.

A study file (TOML; every key is in the study-file reference of the documentation) declares a base
configuration, controllers, roads, a grid over dotted keys and random draws; :func:`sweep`
runs it embedded (local worker processes) or on Dask, streams one row per run to disk as
results arrive, resumes an interrupted study, and writes ``results.parquet``,
``results.csv``, ``study.toml``, ``summary.md`` and plots.

>>> from ridelab.studies import load_study
>>> study = load_study({"controllers": ["arc"], "grid": {"vehicle.M": [1100.0, 1300.0]},
...                     "plant_only": ["vehicle.M"], "t_end": 2.0})
>>> study.n_runs
2
"""

from ridelab.studies._expand import Run
from ridelab.studies._parse import load_study
from ridelab.studies._runner import sweep
from ridelab.studies._schema import DERIVED_PARAMETERS, DISTRIBUTIONS, Distribution, RoadSpec
from ridelab.studies._spec import Study

__all__ = [
    "DERIVED_PARAMETERS",
    "DISTRIBUTIONS",
    "Distribution",
    "RoadSpec",
    "Run",
    "Study",
    "load_study",
    "sweep",
]
