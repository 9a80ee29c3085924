"""The result table: what one run's row holds, and the typed DataFrame of all rows.

A row is a run's identity (:data:`FIXED_BEFORE`, the swept values), what became of it
(:data:`FIXED_AFTER`: ``status``, ``reason``, ``error``, classified by
:mod:`ridelab.studies._outcomes`) and the metrics the study keeps, flattened. Workers make
rows (:mod:`ridelab.studies._worker`), the store keeps them, :func:`build_frame` types them.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from ridelab.studies._expand import Run, run_inputs
from ridelab.studies._outcomes import failure_reason, verdict_reason
from ridelab.studies._schema import keep_metric
from ridelab.studies._spec import Study

__all__ = [
    "FINITE_GROUPS",
    "FIXED_AFTER",
    "FIXED_BEFORE",
    "base_row",
    "build_frame",
    "error_row",
    "failed_row",
    "flatten_metrics",
    "non_finite",
    "result_row",
    "row_columns",
]

FIXED_BEFORE = ("run_id", "sample", "controller", "road")
"""Columns ahead of the swept values."""

FIXED_AFTER = ("seed", "status", "reason", "error")
"""Columns after the swept values: the random road's seed (empty for other roads), the
``status`` (``ok``, ``refused`` or ``failed``), the ``reason`` without per-run numbers (why it
was refused or failed; for an ok run the codes of its verdict's reasons, empty when valid)
and the full message of a refused or failed run (empty when ok); see
:mod:`ridelab.studies._outcomes`. Metric columns follow (``sim.verdict`` among them)."""

FINITE_GROUPS = ("rms", "peak", "suspension")
"""Metric groups defined for every controller: a NaN or infinity there fails the run (other
metrics may legitimately be undefined, e.g. a ratio for the passive car, and stay NaN)."""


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


def base_row(study: Study, run: Run) -> dict[str, Any]:
    """The identifying columns of a run's row (metrics and status are added to it)."""
    row: dict[str, Any] = {
        "run_id": run.run_id,
        "sample": run.sample,
        "controller": run.controller,
        "road": run.road,
    }
    row.update(run.values)
    row["seed"] = run_inputs(study, run).seed
    return row


def failed_row(study: Study, run: Run, status: str, reason: str, error: str) -> dict[str, Any]:
    """The row of a run that gave no result: ``status`` ``refused`` or ``failed``, a
    ``reason`` without per-run numbers and the full ``error`` message."""
    return {**base_row(study, run), "status": status, "reason": reason, "error": error}


def error_row(study: Study, run: Run, exc: BaseException) -> dict[str, Any]:
    """The row of a run that raised ``exc``: refused or failed, by
    :func:`~ridelab.studies._outcomes.failure_reason`."""
    status, reason = failure_reason(exc)
    return failed_row(study, run, status, reason, f"{type(exc).__name__}: {exc}")


def result_row(
    study: Study, run: Run, flat: Mapping[str, Any], sim: Mapping[str, Any]
) -> dict[str, Any]:
    """The row of a simulated run: ``flat`` its metrics flattened (:func:`flatten_metrics`),
    ``sim`` their ``sim`` group (verdict and reasons). ``ok`` with the verdict's reason, or
    ``failed`` (``non_finite``) where a metric of :data:`FINITE_GROUPS` is NaN or infinite;
    then the metric columns the study keeps."""
    row = base_row(study, run)
    bad = non_finite(flat, FINITE_GROUPS)
    if bad:
        row.update(status="failed", reason="non_finite",
                   error=f"non-finite metric(s): {', '.join(bad)}")  # fmt: skip
    else:
        row.update(status="ok", reason=verdict_reason(sim), error=None)
    row.update((k, v) for k, v in flat.items() if keep_metric(k, study.metrics))
    return row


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
