"""Figures of a study's result table: metric distributions per group, metrics against a
swept parameter.

The functions take a plain :class:`pandas.DataFrame` (one row per run, columns as written
by :func:`ridelab.studies.sweep`) and column names, so they know nothing about studies.
matplotlib is imported inside them and used through its object API with the Agg canvas: no
pyplot state, no GUI backend, safe in worker threads and on headless machines.

No run disappears from a figure. Its statistics (boxes, means) are over the *ok* runs that
have a value, invalid ones included; those are marked with red hollow circles, caution ones
with hollow diamonds, and runs refused or failed (no value) are ``x`` marks along the bottom
of a parameter plot. Each group's tick or legend label says how many runs its panel rests on,
and a footer says per group how many of its runs were refused, failed, invalid or caution,
and why. The same facts are written beside the PNG as JSON (``box.json`` beside
``box.png``), so they can be read back.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ridelab._files import atomic_write, atomic_write_json
from ridelab.studies._outcomes import GroupTally, group_index, outcomes, tally

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["BOX_STATISTIC", "SCATTER_STATISTIC", "plot_metric_boxes", "plot_metric_vs"]

_MAX_COLS = 3
_PANEL_WIDTH = 4.2  # in
_MAX_FOOTER_GROUPS = 12
_LINE_IN = 0.15  # height of a footer line at 7.5 pt (in)
_INVALID: dict[str, Any] = dict(
    marker="o",
    linestyle="none",
    markerfacecolor="none",
    markeredgecolor="#d62728",
    markersize=6,
    markeredgewidth=1.2,
)
_CAUTION: dict[str, Any] = dict(
    marker="D", linestyle="none", markerfacecolor="none", markersize=4.5
)
_NO_VALUE: dict[str, Any] = dict(marker="x", linestyle="none", markersize=5, alpha=0.8)
_SERIES = ("C0", "C1", "C2", "C4", "C5", "C6", "C7", "C8", "C9")  # no red: red is invalid

BOX_STATISTIC = (
    "Boxes and means: the ok runs with a value, invalid ones included (red hollow circles; "
    "caution: hollow diamonds). Refused and failed runs have no value; per group:"
)
SCATTER_STATISTIC = (
    "Points and means: the ok runs with a value, invalid ones included (circled in red; "
    "caution: in hollow diamonds); refused and failed runs have no value (x along the "
    "bottom). Per group:"
)


def _figure(
    n_panels: int, footer_lines: int, *, width: float = _PANEL_WIDTH, height: float = 3.2
) -> tuple[Figure, Any]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    cols = min(_MAX_COLS, n_panels)
    rows = math.ceil(n_panels / cols)
    footer = _LINE_IN * (footer_lines + 0.5) if footer_lines else 0.0
    total = height * rows + footer
    fig = Figure(figsize=(width * cols, total))
    FigureCanvasAgg(fig)
    # Fixed margins (in inches, as fractions of the figure): a layout engine (constrained /
    # tight) draws every figure twice and doubled the time of a study's plots.
    fig.subplots_adjust(
        left=0.25 / cols + 0.03, right=0.98, bottom=(0.75 + footer) / total,
        top=1 - 0.64 / total, wspace=0.35, hspace=0.75,
    )  # fmt: skip
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    for ax in axes[n_panels:]:
        ax.set_visible(False)
    return fig, axes[:n_panels]


def _footer_lines(statistic: str, groups: list[GroupTally], n_panels: int) -> list[str]:
    """The footer's lines, wrapped to the width of a figure of ``n_panels`` panels."""
    import textwrap

    chars = int(_PANEL_WIDTH * min(_MAX_COLS, n_panels) * 17)  # ~17 characters an inch
    lines = textwrap.wrap(statistic, chars)
    for g in groups[:_MAX_FOOTER_GROUPS]:
        lines += textwrap.wrap(g.describe(), chars, initial_indent="  ", subsequent_indent="    ")
    if len(groups) > _MAX_FOOTER_GROUPS:
        lines.append(f"  ... {len(groups) - _MAX_FOOTER_GROUPS} more groups (see the .json)")
    return lines


def _footer(fig: Any, lines: list[str]) -> None:
    height = fig.get_figheight()
    fig.text(0.01, _LINE_IN * (len(lines) + 0.25) / height, "\n".join(lines),
             va="top", ha="left", fontsize=7.5, linespacing=1.35)  # fmt: skip


def _facts(
    name: str,
    statistic: str,
    metrics: Sequence[str],
    groups: list[GroupTally],
    used: dict[str, dict[str, int]],
) -> dict[str, Any]:
    """What the figure ``name`` states, per group, as data (its ``.json`` sidecar)."""
    return {
        "figure": name,
        "statistic": statistic,
        "metrics": list(metrics),
        "groups": [
            {
                "group": g.label,
                **g.counts(),
                "in_statistic": used[g.label],
                "reasons": {k: dict(v.most_common()) for k, v in g.reasons.items() if v},
                "label": g.describe(),
            }
            for g in groups
        ],
    }


def _write(fig: Any, path: str | Path, facts: dict[str, Any]) -> Path:
    """Save ``fig`` as the PNG ``path`` and ``facts`` beside it (``path`` with ``.json``)."""
    out = atomic_write(Path(path), lambda p: fig.savefig(p, format="png", dpi=100))
    atomic_write_json(out.with_suffix(".json"), facts)
    return out


def _group_rows(df: Any, by: Sequence[str], groups: list[GroupTally]) -> dict[str, Any]:
    """``{group label: boolean mask of its rows}`` (groups as :func:`tally` makes them)."""
    codes, _ = group_index(df, by)
    return {g.label: codes == i for i, g in enumerate(groups)}


def _legend_proxies(ax: Any, kinds: set[str]) -> None:
    from matplotlib.lines import Line2D

    handles, labels = ax.get_legend_handles_labels()
    extra = {
        "invalid": Line2D([], [], **_INVALID, label="invalid"),
        "caution": Line2D([], [], **_CAUTION, markeredgecolor="0.3", label="caution"),
        "no value": Line2D([], [], **_NO_VALUE, color="0.3", label="refused / failed"),
    }
    for kind in ("invalid", "caution", "no value"):
        if kind in kinds:
            handles.append(extra[kind])
            labels.append(extra[kind].get_label())
    if handles:
        ax.legend(handles, labels, fontsize="small")


def plot_metric_boxes(
    df: Any,
    metrics: Sequence[str],
    by: Sequence[str],
    path: str | Path,
    *,
    title: str | None = None,
    status: str = "status",
    verdict: str = "sim.verdict",
    reason: str = "reason",
) -> Path:
    """Save box plots of each metric, one box per group of ``by`` (one panel per metric).

    Every run of ``df`` is counted: a box is over its group's ok runs with a value in that
    metric (invalid ones included, and drawn over the box as red hollow circles; caution
    ones as hollow diamonds); the tick label says how many runs the box rests on, and the
    footer how many of the group's runs were refused, failed, invalid or caution, and why.
    ``path`` with ``.json`` holds the same counts.

    Parameters
    ----------
    df
        Result table, every run a row (a table without ``status`` counts every row as ok).
    metrics
        Metric columns, e.g. ``["rms.z", "suspension.max_ratio"]`` (SI units as in the table).
    by
        Grouping columns, e.g. ``["controller"]``; groups appear in order of first occurrence.
    path
        Output PNG.
    title
        Figure title.
    status, verdict, reason
        Column names of the run's status, verdict and reason.

    Returns
    -------
    pathlib.Path
        ``path``, written atomically (and its ``.json`` sidecar).

    Examples
    --------
    >>> import json, os, tempfile
    >>> import pandas as pd
    >>> df = pd.DataFrame({"controller": ["arc", "arc", "arc", "passive", "passive"],
    ...                    "status": ["ok", "ok", "refused", "ok", "ok"],
    ...                    "reason": [None, "travel", "unstable", None, None],
    ...                    "sim.verdict": ["valid", "invalid", None, "valid", "valid"],
    ...                    "rms.z": [0.010, 0.030, None, 0.012, 0.013]})
    >>> out = plot_metric_boxes(df, ["rms.z"], ["controller"],
    ...                         os.path.join(tempfile.mkdtemp(), "box.png"))
    >>> [g["label"] for g in json.loads(out.with_suffix(".json").read_text())["groups"]]
    ['arc: 2 of 3 runs (1 refused: unstable; 1 invalid: travel)', 'passive: 2 of 2 runs']
    """
    import numpy as np

    groups = tally(df, by, status=status, verdict=verdict, reason=reason)
    level = np.array(outcomes(df, status=status, verdict=verdict), dtype=object)
    has_result = np.isin(level, ["valid", "caution", "invalid"])
    rows = _group_rows(df, by, groups)
    footer = _footer_lines(BOX_STATISTIC, groups, len(metrics))
    fig, axes = _figure(len(metrics), len(footer))
    used: dict[str, dict[str, int]] = {g.label: {} for g in groups}
    for ax, metric in zip(axes, metrics, strict=True):
        values = df[metric].astype(float).to_numpy()
        data, ticks, kinds = [], [], set()
        for i, g in enumerate(groups, start=1):
            sel = rows[g.label] & has_result & ~np.isnan(values)
            data.append(values[sel])
            used[g.label][metric] = int(sel.sum())
            ticks.append(f"{g.label}\nn = {int(sel.sum())} of {g.runs}")
            for kind, style in (("invalid", _INVALID), ("caution", _CAUTION)):
                ys = values[sel & (level == kind)]
                if ys.size:  # spread across the box, deterministically, so that none hide
                    xs = i + 0.3 * (np.arange(ys.size) / max(1, ys.size - 1) - 0.5)
                    extra = {} if kind == "invalid" else {"markeredgecolor": "#ff7f0e"}
                    ax.plot(xs, ys, **style, **extra, zorder=3)
                    kinds.add(kind)
        ax.boxplot(data, tick_labels=ticks, showmeans=True)
        ax.set_title(metric)
        ax.grid(True, axis="y", alpha=0.3)
        ax.tick_params(axis="x", labelsize="small")
        if max(len(g.label) for g in groups) > 10:
            ax.tick_params(axis="x", labelrotation=30)
        if kinds:
            _legend_proxies(ax, kinds)
    _footer(fig, footer)
    if title:
        fig.suptitle(title, y=0.995)
    return _write(fig, path, _facts(Path(path).name, BOX_STATISTIC, metrics, groups, used))


def plot_metric_vs(
    df: Any,
    parameter: str,
    metrics: Sequence[str],
    hue: Sequence[str],
    path: str | Path,
    *,
    connect: bool = False,
    title: str | None = None,
    status: str = "status",
    verdict: str = "sim.verdict",
    reason: str = "reason",
) -> Path:
    """Save each metric against a swept parameter, one series per group of ``hue``.

    With ``connect`` (a grid parameter) the per-value means of the ok runs are joined by
    lines (broken where a value has no ok run), and the single runs shown faintly where
    there are several per value; otherwise (random draws) a scatter. Every run is drawn:
    invalid ones circled in red, caution ones in a hollow diamond, refused and failed ones
    (no value) as ``x`` along the bottom at their parameter value. The legend says
    how many runs each series rests on, the footer what became of the others.
    ``path`` with ``.json`` holds the same counts.

    Parameters
    ----------
    df
        Result table, every run a row.
    parameter
        Numeric swept column, e.g. ``"vehicle.M"`` or ``"theta1"``.
    metrics
        Metric columns, one panel each.
    hue
        Columns whose values make the series, e.g. ``["controller"]``.
    path
        Output PNG.
    connect
        Join the per-value means (for a grid parameter).
    title
        Figure title.
    status, verdict, reason
        Column names of the run's status, verdict and reason.

    Returns
    -------
    pathlib.Path
        ``path``, written atomically (and its ``.json`` sidecar).

    Examples
    --------
    >>> import json, os, tempfile
    >>> import pandas as pd
    >>> df = pd.DataFrame({"controller": ["arc", "arc"], "vehicle.M": [1100.0, 1300.0],
    ...                    "status": ["ok", "failed"], "reason": [None, "diverged"],
    ...                    "sim.verdict": ["valid", None], "rms.z": [0.01, None]})
    >>> out = plot_metric_vs(df, "vehicle.M", ["rms.z"], ["controller"],
    ...                      os.path.join(tempfile.mkdtemp(), "vs.png"), connect=True)
    >>> json.loads(out.with_suffix(".json").read_text())["groups"][0]["label"]
    'arc: 1 of 2 runs (1 failed: diverged)'
    """
    import numpy as np

    groups = tally(df, hue, status=status, verdict=verdict, reason=reason)
    level = np.array(outcomes(df, status=status, verdict=verdict), dtype=object)
    rows = _group_rows(df, hue, groups)
    footer = _footer_lines(SCATTER_STATISTIC, groups, len(metrics))
    fig, axes = _figure(len(metrics), len(footer))
    used: dict[str, dict[str, int]] = {g.label: {} for g in groups}
    x_all = df[parameter].astype(float).to_numpy()
    for ax, metric in zip(axes, metrics, strict=True):
        y_all = df[metric].astype(float).to_numpy()
        kinds: set[str] = set()
        for j, g in enumerate(groups):
            color = _SERIES[j % len(_SERIES)]
            mine = rows[g.label] & ~np.isnan(x_all)
            ok = mine & np.isin(level, ["valid", "caution", "invalid"]) & ~np.isnan(y_all)
            used[g.label][metric] = int(ok.sum())
            label = f"{g.label} ({int(ok.sum())} of {g.runs})"
            if connect:
                import pandas as pd

                xs = np.unique(x_all[mine])  # every value of the group: no ok run, no mean
                means = pd.Series(y_all[ok]).groupby(x_all[ok]).mean().reindex(xs)
                ax.plot(xs, means.to_numpy(), marker="o", color=color, label=label)
                if ok.sum() > np.isfinite(means.to_numpy()).sum():
                    ax.plot(x_all[ok], y_all[ok], ".", alpha=0.3, color=color)
            else:
                ax.plot(x_all[ok], y_all[ok], ".", alpha=0.5, markersize=4, color=color,
                        label=label)  # fmt: skip
            caution, invalid = ok & (level == "caution"), ok & (level == "invalid")
            if caution.any():
                ax.plot(x_all[caution], y_all[caution], **_CAUTION, markeredgecolor=color)
                kinds.add("caution")
            if invalid.any():
                ax.plot(x_all[invalid], y_all[invalid], **_INVALID, zorder=3)
                kinds.add("invalid")
            gone = mine & np.isin(level, ["refused", "failed"])
            if gone.any():  # no value: at their parameter value, along the bottom
                ax.plot(x_all[gone], np.full(int(gone.sum()), 0.03), **_NO_VALUE, color=color,
                        transform=ax.get_xaxis_transform(), clip_on=False)  # fmt: skip
                kinds.add("no value")
        ax.set_xlabel(parameter)
        ax.set_title(metric)
        ax.grid(True, alpha=0.3)
        if len(groups) > 1 or kinds:
            _legend_proxies(ax, kinds)
    _footer(fig, footer)
    if title:
        fig.suptitle(title, y=0.995)
    return _write(fig, path, _facts(Path(path).name, SCATTER_STATISTIC, metrics, groups, used))
