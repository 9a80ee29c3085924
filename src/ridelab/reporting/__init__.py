"""Figures, tables and reports: the only part of ridelab that imports matplotlib.

Each figure lives in its own module (e.g. :mod:`ridelab.reporting.road_psd`) and imports
matplotlib inside its function, so importing ridelab stays fast.
"""

from ridelab.reporting._run_files import timeseries_csv, write_run
from ridelab.reporting.road_files import write_road

__all__ = ["timeseries_csv", "write_road", "write_run"]
