"""Rows of the result table: flattening a run's metrics and typing the final DataFrame."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from ridelab.studies._spec import Study

__all__ = ["FIXED_AFTER", "FIXED_BEFORE", "build_frame", "flatten_metrics", "row_columns"]

FIXED_BEFORE = ("run_id", "sample", "controller", "road")
"""Columns ahead of the swept values."""

FIXED_AFTER = ("seed", "status", "reason", "error")
"""Columns after the swept values: the random road's seed (empty for other roads), the
``status`` (``ok``, ``refused`` or ``failed``), the ``reason`` without per-run numbers (why it
was refused or failed; for an ok run the codes of its verdict's reasons, empty when valid)
and the full message of a refused or failed run (empty when ok); see
:mod:`ridelab.studies._outcomes`. Metric columns follow (``sim.verdict`` among them)."""


def _plain(v: Any) -> Any:
    """A JSON-safe Python scalar (numpy scalars converted; other objects as text)."""
    if isinstance(v, bool | np.bool_):
        return bool(v)
    if isinstance(v, int | np.integer):
        return int(v)
    if isinstance(v, float | np.floating):
        return float(v)
    if v is None or isinstance(v, str):
        return v
    return str(v)


def flatten_metrics(metrics: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested metrics as one level: ``{"rms": {"z": 1}}`` -> ``{"rms.z": 1}``; list entries
    numbered from 1 like the contract's per-corner columns (``suspension.peak.1`` is FL)."""
    out: dict[str, Any] = {}
    for key, value in metrics.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten_metrics(value, name + "."))
        elif isinstance(value, list | tuple | np.ndarray):
            for i, item in enumerate(value, start=1):
                if isinstance(item, Mapping):
                    out.update(flatten_metrics(item, f"{name}.{i}."))
                else:
                    out[f"{name}.{i}"] = _plain(item)
        else:
            out[name] = _plain(value)
    return out


def non_finite(flat: Mapping[str, Any], groups: Iterable[str]) -> list[str]:
    """Names in ``groups`` (metric group prefixes) whose float value is NaN or infinite."""
    prefixes = tuple(g + "." for g in groups)
    return [
        k
        for k, v in flat.items()
        if k.startswith(prefixes) and isinstance(v, float) and not math.isfinite(v)
    ]


def row_columns(study: Study) -> list[str]:
    """Columns every row has, in table order (metric columns are added after these)."""
    return [*FIXED_BEFORE, *study.swept_keys, *FIXED_AFTER]


def build_frame(study: Study, rows: Iterable[Mapping[str, Any]]) -> Any:
    """The tidy result table: one row per run sorted by ``run_id``, typed columns.

    Metric columns come in the order they first appear in run-id order, so the same rows give
    the same table whatever order they were computed in. Booleans and integers with gaps
    (failed runs) become pandas' nullable ``boolean`` / ``Int64``.
    """
    import pandas as pd

    rows = sorted(rows, key=lambda r: r["run_id"])
    fixed = row_columns(study)
    kinds: dict[str, set[type]] = {}  # Python types seen per column, in first-seen order
    for r in rows:
        for k, v in r.items():
            if v is not None and not (isinstance(v, float) and v != v):
                kinds.setdefault(k, set()).add(type(v))
            else:
                kinds.setdefault(k, set())
    columns = fixed + [k for k in kinds if k not in fixed]
    df = pd.DataFrame.from_records(rows, columns=columns)
    for col in ("run_id", "sample"):
        df[col] = df[col].astype("int64")
    df["seed"] = df["seed"].astype("Int64")
    for col in ("reason", "error"):  # text, None where empty, whatever the other rows hold
        df[col] = df[col].astype(object).where(df[col].notna(), None)
    for col in columns[len(FIXED_BEFORE) :]:
        seen = kinds.get(col, set())
        if col in FIXED_AFTER or not seen <= {bool, int, float}:
            continue  # text (or mixed) stays as pandas makes it
        if seen == {bool}:
            df[col] = df[col].astype("boolean")
        elif seen == {int}:
            df[col] = df[col].astype("Int64")  # with gaps where runs failed
        else:
            df[col] = df[col].astype("float64")
    return df.reset_index(drop=True)
