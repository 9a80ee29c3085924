"""Figures, tables and reports: the only part of ridelab that imports matplotlib.

Each figure lives in its own module (the road PSD check in ``reporting/road_psd.py``, for
one) and imports matplotlib inside its function, so importing ridelab stays fast. The
public names below write a run's or a road's files.
"""

from ridelab.reporting._run_files import timeseries_csv, write_run
from ridelab.reporting.road_files import write_road

__all__ = ["timeseries_csv", "write_road", "write_run"]
