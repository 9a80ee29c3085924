"""Figures of a study's result table: metric distributions per group, metrics against a
swept parameter.

The functions take a plain :class:`pandas.DataFrame` (one row per run, columns as written
by :func:`ridelab.studies.sweep`) and column names, so they know nothing about studies.
matplotlib is imported inside them and used through its object API with the Agg canvas: no
pyplot state, no GUI backend, safe in worker threads and on headless machines.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ridelab._files import atomic_write

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["plot_metric_boxes", "plot_metric_vs"]

_MAX_COLS = 3


def _figure(n_panels: int, *, width: float = 4.2, height: float = 3.2) -> tuple[Figure, Any]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    cols = min(_MAX_COLS, n_panels)
    rows = math.ceil(n_panels / cols)
    fig = Figure(figsize=(width * cols, height * rows))
    FigureCanvasAgg(fig)
    # Fixed margins: a layout engine (constrained / tight) draws every figure twice and
    # doubled the time of a study's plots.
    fig.subplots_adjust(
        left=0.25 / cols + 0.03, right=0.98, bottom=0.22 / rows, top=1 - 0.2 / rows,
        wspace=0.35, hspace=0.7,
    )  # fmt: skip
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    for ax in axes[n_panels:]:
        ax.set_visible(False)
    return fig, axes[:n_panels]


def _labels(df: Any, by: Sequence[str]) -> list[str]:
    return [" / ".join(str(v) for v in row) for row in df[list(by)].itertuples(index=False)]


def _save(fig: Any, path: str | Path) -> Path:
    return atomic_write(Path(path), lambda p: fig.savefig(p, format="png", dpi=100))


def plot_metric_boxes(
    df: Any,
    metrics: Sequence[str],
    by: Sequence[str],
    path: str | Path,
    *,
    title: str | None = None,
) -> Path:
    """Save box plots of each metric, one box per group of ``by`` (one panel per metric).

    Parameters
    ----------
    df
        Result table (rows with NaN in a metric are left out of that panel).
    metrics
        Metric columns, e.g. ``["rms.z", "suspension.max_ratio"]`` (SI units as in the table).
    by
        Grouping columns, e.g. ``["controller"]``; groups appear in order of first occurrence.
    path
        Output PNG.
    title
        Figure title.

    Returns
    -------
    pathlib.Path
        ``path``, written atomically.
    """
    fig, axes = _figure(len(metrics))
    labels = _labels(df, by)
    order = list(dict.fromkeys(labels))
    for ax, metric in zip(axes, metrics, strict=True):
        data = []
        for g in order:
            sel = [lab == g for lab in labels]
            values = df.loc[sel, metric].astype(float)
            data.append(values[values.notna()].to_numpy())
        ax.boxplot(data, tick_labels=order, showmeans=True)
        ax.set_title(metric)
        ax.grid(True, axis="y", alpha=0.3)
        if max(len(g) for g in order) > 10:
            ax.tick_params(axis="x", labelrotation=30)
    if title:
        fig.suptitle(title, y=0.995)
    return _save(fig, path)


def plot_metric_vs(
    df: Any,
    parameter: str,
    metrics: Sequence[str],
    hue: Sequence[str],
    path: str | Path,
    *,
    connect: bool = False,
    title: str | None = None,
) -> Path:
    """Save each metric against a swept parameter, one series per group of ``hue``.

    With ``connect`` (a grid parameter) the per-value means are joined by lines, and the
    single runs shown faintly where there are several per value; otherwise (random draws)
    a scatter.

    Parameters
    ----------
    df
        Result table.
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

    Returns
    -------
    pathlib.Path
        ``path``, written atomically.
    """
    fig, axes = _figure(len(metrics))
    labels = _labels(df, hue)
    order = list(dict.fromkeys(labels))
    x_all = df[parameter].astype(float)
    for ax, metric in zip(axes, metrics, strict=True):
        for g in order:
            sel = [lab == g for lab in labels]
            x = x_all[sel]
            y = df.loc[sel, metric].astype(float)
            ok = x.notna() & y.notna()
            x, y = x[ok], y[ok]
            if connect:
                means = y.groupby(x).mean()
                ax.plot(means.index, means.to_numpy(), marker="o", label=g)
                if len(y) > len(means):
                    ax.plot(x, y, ".", alpha=0.3, color=ax.lines[-1].get_color())
            else:
                ax.plot(x, y, ".", alpha=0.5, markersize=4, label=g)
        ax.set_xlabel(parameter)
        ax.set_title(metric)
        ax.grid(True, alpha=0.3)
        if len(order) > 1:
            ax.legend(fontsize="small")
    if title:
        fig.suptitle(title, y=0.995)
    return _save(fig, path)
