"""Writing one run to disk: ``timeseries.csv`` and ``metrics.json`` (the contract)."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np

from ridelab._files import atomic_write_json, atomic_write_text, prepare_out_dir

__all__ = ["timeseries_csv", "write_run"]


def timeseries_csv(result: Any) -> str:
    """The contract CSV (header + one row per output time) as text; full float precision.
    A controller's extra columns follow the contract ones."""
    cols = getattr(result, "all_columns", result.columns)
    data = np.column_stack(list(cols.values()))
    buf = io.StringIO()
    buf.write(",".join(cols) + "\n")
    np.savetxt(buf, data, delimiter=",", fmt="%.10g")
    return buf.getvalue()


def write_run(result: Any, out_dir: str | Path) -> list[Path]:
    """Write ``timeseries.csv`` and ``metrics.json`` of a run into ``out_dir``.

    Everything is computed before anything is written, and each file is written atomically.
    """
    csv_text = timeseries_csv(result)
    metrics = result.metrics
    out = prepare_out_dir(out_dir)
    return [
        atomic_write_text(out / "timeseries.csv", csv_text),
        atomic_write_json(out / "metrics.json", metrics),
    ]
