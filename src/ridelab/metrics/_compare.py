"""Improvement of any set of runs against a baseline run (usually the passive car)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["DEFAULT_COMPARISON", "improvement_table", "metric_value"]

DEFAULT_COMPARISON: dict[str, str] = {
    "rms.z": "m",
    "rms.theta": "rad",
    "rms.phi": "rad",
    "rms.z_acc": "m/s^2",
    "rms.theta_acc": "rad/s^2",
    "rms.phi_acc": "rad/s^2",
    "comfort.seats.cg.a_w": "m/s^2",
    "comfort.seats.cg.vdv": "m/s^1.75",
    "comfort.seats.cg.mtvv": "m/s^2",
    "comfort.seats.*.a_w": "m/s^2",
    "comfort.rotation.pitch.a_w": "rad/s^2",
    "comfort.rotation.roll.a_w": "rad/s^2",
    "comfort.a_v": "m/s^2",
    "suspension.max_ratio": "-",
    "suspension.rms": "m",
    "road_holding.max_rms_ratio": "-",
    "road_holding.max_peak_ratio": "-",
    "effort.mech_energy_positive": "J",
    "effort.mech_power_positive_mean": "W",
    "effort.supply_energy": "J",
}
"""Metrics compared by default (dotted paths into ``metrics.json``) and their units; all are
"smaller is better". ``*`` takes the largest value over the keys at that level (the worst
seat); a list-valued metric (one value per corner) is reduced to its largest entry."""


def _metrics_of(run: Any) -> Mapping[str, Any]:
    if isinstance(run, Mapping):
        return run
    m = getattr(run, "metrics", None)
    if isinstance(m, Mapping):
        return m
    from ridelab.errors import RidelabError

    raise RidelabError(
        f"a run must be a SimResult or a metrics mapping (metrics.json), got {type(run).__name__}"
    )


def _reduce(value: Any) -> float:
    if isinstance(value, bool):
        return float(value)
    if isinstance(value, int | float):
        return float(value)
    if isinstance(value, Sequence) and not isinstance(value, str) and value:
        return max(_reduce(v) for v in value)
    return math.nan


def metric_value(metrics: Mapping[str, Any], path: str) -> float:
    """The value at dotted ``path`` of a metrics mapping; NaN where it does not exist.

    ``*`` as a path element takes the largest value over all keys at that level; a list is
    reduced to its largest entry.

    Parameters
    ----------
    metrics
        A ``metrics.json`` mapping (:func:`~ridelab.run_metrics`).
    path
        Dotted path, e.g. ``"rms.z"`` or ``"suspension.peak"``; ``*`` for any key.

    Examples
    --------
    >>> metric_value({"a": {"x": {"v": 1.0}, "y": {"v": 3.0}}}, "a.*.v")
    3.0
    """
    parts = path.split(".")

    def walk(node: Any, i: int) -> float:
        if i == len(parts):
            return _reduce(node)
        if not isinstance(node, Mapping):
            return math.nan
        key = parts[i]
        if key == "*":
            vals = [walk(v, i + 1) for v in node.values()]
            vals = [v for v in vals if not math.isnan(v)]
            return max(vals) if vals else math.nan
        return walk(node[key], i + 1) if key in node else math.nan

    return walk(metrics, 0)


def improvement_table(
    runs: Mapping[str, Any],
    baseline: str = "passive",
    metrics: Sequence[str] | Mapping[str, str] | None = None,
) -> pd.DataFrame:
    """Values of each run and their improvement over ``baseline``, as a DataFrame.

    Parameters
    ----------
    runs
        ``{name: run}``; a run is a :class:`~ridelab.simulation.SimResult` or a metrics
        mapping (e.g. a loaded ``metrics.json``). Must contain ``baseline``.
    baseline
        The run the others are compared with.
    metrics
        Dotted metric paths (see :func:`metric_value`), or ``{path: unit}``; default
        :data:`DEFAULT_COMPARISON`.

    Returns
    -------
    pandas.DataFrame
        Index ``metric`` (the paths). Columns: ``unit``, one column of values per run (in
        the order given), then ``"<run> vs <baseline> (%)"`` for each other run:
        ``100 (baseline − value) / |baseline|``, positive where the run is smaller (better);
        NaN where the baseline is 0 or a metric is missing.

    Examples
    --------
    >>> t = improvement_table({"passive": {"rms": {"z": 2.0}}, "arc": {"rms": {"z": 1.5}}},
    ...                       metrics=["rms.z"])
    >>> float(t.loc["rms.z", "arc vs passive (%)"])
    25.0
    """
    import pandas as pd

    from ridelab.errors import RidelabError

    if baseline not in runs:
        raise RidelabError(
            f"baseline run {baseline!r} is not among the runs ({', '.join(map(str, runs))})"
        )
    if metrics is None:
        units: Mapping[str, str] = DEFAULT_COMPARISON
    elif isinstance(metrics, Mapping):
        units = dict(metrics)
    else:
        units = {p: DEFAULT_COMPARISON.get(p, "") for p in metrics}
    values = {
        name: [metric_value(_metrics_of(run), p) for p in units] for name, run in runs.items()
    }
    table = pd.DataFrame({"unit": list(units.values()), **values}, index=list(units))
    table.index.name = "metric"
    base = table[baseline]
    for name in runs:
        if name == baseline:
            continue
        # pandas divides by 0 without a warning; those entries are then masked to NaN.
        pct = 100.0 * (base - table[name]) / base.abs()
        table[f"{name} vs {baseline} (%)"] = pct.where(base != 0.0)
    return table
