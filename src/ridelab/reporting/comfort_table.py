"""Markdown comfort table: ISO 2631-1 values, road holding and effort of several runs with
their improvement over a baseline (the table that sits next to the paper's Table I)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

__all__ = ["COMFORT_ROWS", "comfort_table"]

COMFORT_ROWS: dict[str, tuple[str, str]] = {
    "comfort.seats.cg.a_w": ("a_w vertical at CG (Wk)", "m/s^2"),
    "comfort.seats.*.a_w": ("a_w vertical, worst seat (Wk)", "m/s^2"),
    "comfort.seats.cg.vdv": ("VDV vertical at CG", "m/s^1.75"),
    "comfort.rotation.pitch.a_w": ("a_w pitch (We)", "rad/s^2"),
    "comfort.rotation.roll.a_w": ("a_w roll (We)", "rad/s^2"),
    "comfort.a_v": ("a_v at CG (vertical + rotations)", "m/s^2"),
    "road_holding.max_rms_ratio": ("tyre load RMS / static (max)", "-"),
    "road_holding.max_peak_ratio": ("tyre load peak / static (max)", "-"),
    "suspension.max_ratio": ("suspension travel peak / limit", "-"),
    "effort.mech_energy_positive": ("actuator work on the car", "J"),
    "effort.supply_energy": ("hydraulic supply energy", "J"),
}
"""Default rows: metric path -> (label, unit)."""


def _fmt(v: float) -> str:
    if isinstance(v, float) and math.isnan(v):
        return "–"
    if v == 0:
        return "0"
    return f"{v:.4g}"


def _metrics_of(run: Any) -> Mapping[str, Any]:
    return run if isinstance(run, Mapping) else run.metrics


def comfort_table(
    runs: Mapping[str, Any],
    baseline: str = "passive",
    rows: Mapping[str, tuple[str, str]] | Sequence[str] | None = None,
) -> str:
    """The comfort table of ``runs`` as Markdown text.

    Parameters
    ----------
    runs
        ``{name: SimResult or metrics mapping}``, including ``baseline``.
    baseline
        The run the improvement column(s) compare against.
    rows
        Metric paths (see :func:`ridelab.metrics.metric_value`) or ``{path: (label,
        unit)}``; default :data:`COMFORT_ROWS`.

    Returns
    -------
    str
        A Markdown table: one row per metric, a column per run, then "<run> vs <baseline>"
        improvement columns (%, positive = smaller = better), and a last row with the
        ISO 2631-1 Annex C reaction for each run's ``a_v``.
    """
    from ridelab.metrics import improvement_table

    if rows is None:
        spec = COMFORT_ROWS
    elif isinstance(rows, Mapping):
        spec = dict(rows)
    else:
        spec = {p: COMFORT_ROWS.get(p, (p, "")) for p in rows}
    table = improvement_table(runs, baseline, {p: u for p, (_, u) in spec.items()})
    names = list(runs)
    pct_cols = [c for c in table.columns if c.endswith("(%)")]
    header = ["metric", "unit", *names, *[c.replace(" (%)", " %") for c in pct_cols]]
    lines = [
        "| " + " | ".join(header) + " |",
        "|" + "|".join(["---", "---"] + ["---:"] * (len(header) - 2)) + "|",
    ]
    for path, (label, unit) in spec.items():
        vals = [_fmt(float(table.loc[path, n])) for n in names]
        pcts = []
        for c in pct_cols:
            v = float(table.loc[path, c])
            pcts.append("–" if math.isnan(v) else f"{v:+.1f}")
        lines.append("| " + " | ".join([label, unit, *vals, *pcts]) + " |")
    reactions = []
    for n in names:
        comfort = _metrics_of(runs[n]).get("comfort", {})
        reactions.append(str(comfort.get("a_v_reaction", "–")))
    last = ["ISO 2631-1 reaction (a_v)", "", *reactions, *([""] * len(pct_cols))]
    lines.append("| " + " | ".join(last) + " |")
    return "\n".join(lines) + "\n"
