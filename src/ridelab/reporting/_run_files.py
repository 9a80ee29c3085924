"""Writing one run to disk: ``timeseries.csv`` and ``metrics.json`` (the contract)."""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Any

import numpy as np

from ridelab._files import atomic_write_many, config_hash

__all__ = ["RUN_FILES", "run_hash", "timeseries_csv", "write_run"]

RUN_FILES = ("timeseries.csv", "metrics.json")
"""The files of one run (plus ``manifest.json``, naming them with :func:`run_hash`)."""

_RUN_FACTS = ("controller", "road", "design_config", "method", "dt", "output_dt", "seed")


def timeseries_csv(result: Any) -> str:
    """The contract CSV (header + one row per output time) as text; full float precision.
    A controller's extra columns follow the contract ones.

    Parameters
    ----------
    result
        A :class:`~ridelab.simulation.SimResult`.

    Examples
    --------
    >>> import ridelab
    >>> res = ridelab.simulate("sun2013", "passive", "bump", t_end=0.01)
    >>> lines = timeseries_csv(res).splitlines()
    >>> len(lines), lines[0][:24]          # header + t = 0, 1 ms, ..., 10 ms
    (12, 't,z,theta,phi,y1,y2,y3,y')
    """
    cols = getattr(result, "all_columns", result.columns)
    data = np.column_stack(list(cols.values()))
    buf = io.StringIO()
    buf.write(",".join(cols) + "\n")
    np.savetxt(buf, data, delimiter=",", fmt="%.10g")
    return buf.getvalue()


def run_hash(result: Any) -> str:
    """Hash of what a run was made from: the plant configuration, the controller, the road
    and the grid (not its wall time); ``manifest.json`` records it for both files."""
    from ridelab.config import Config, config_to_dict

    info = getattr(result, "info", {}) or {}
    cfg = getattr(result, "config", None)
    data = {
        "plant": config_to_dict(cfg) if isinstance(cfg, Config) else repr(cfg),
        **{key: info.get(key) for key in _RUN_FACTS},
        "n_rows": len(result.t),
    }
    axes = getattr(result, "axes", "ridelab")
    if axes != "ridelab":  # the same run in other signs is other files (ridelab's hash as before)
        data["axes"] = axes
    return config_hash(data)


def write_run(result: Any, out_dir: str | Path, *, axes: str | None = None) -> list[Path]:
    """Write ``timeseries.csv`` and ``metrics.json`` of a run into ``out_dir``.

    ``axes`` (``"ridelab"`` or ``"iso8855"``; default the result's own, ridelab's unless it
    was converted) is the sign convention of the body angles in both files: the run is
    written as ``result.in_axes(axes)``, whose angle columns are named ``theta_iso8855``
    etc. and whose ``metrics.json`` records the convention under ``"axes"``.

    Everything is computed before anything is written; both files are written to temporary
    files and renamed together, with ``manifest.json`` naming them last, so they appear
    together or not at all (a full disk at ``metrics.json`` leaves neither). The directory is
    locked while it is written: a concurrent writer fails with an OutputError.

    Parameters
    ----------
    result
        A :class:`~ridelab.simulation.SimResult`.
    out_dir
        Folder; created if missing.
    axes
        ``"ridelab"`` or ``"iso8855"``; None: the result's own.

    Examples
    --------
    >>> import json, tempfile
    >>> import ridelab
    >>> res = ridelab.simulate("sun2013", "passive", "bump", t_end=0.01)
    >>> paths = write_run(res, tempfile.mkdtemp(), axes="iso8855")
    >>> [p.name for p in paths]
    ['timeseries.csv', 'metrics.json']
    >>> json.loads(paths[1].read_text())["axes"]["convention"]
    'iso8855'
    """
    if axes is not None:
        result = result.in_axes(axes)
    csv_text = timeseries_csv(result)
    metrics = result.metrics
    metrics_text = json.dumps(metrics, indent=2, allow_nan=True) + "\n"
    return atomic_write_many(
        out_dir,
        [
            ("timeseries.csv", lambda p: p.write_text(csv_text, encoding="utf-8")),
            ("metrics.json", lambda p: p.write_text(metrics_text, encoding="utf-8")),
        ],
        writer="ridelab simulate",
        config_hash=run_hash(result),
    )
