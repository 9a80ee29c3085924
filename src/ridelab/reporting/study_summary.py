"""``summary.md`` of a study and the choice of its plots (drawn by
:mod:`ridelab.reporting.study_plots`)."""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ridelab._files import atomic_write_text
from ridelab.studies import Study, load_study
from ridelab.studies import sweep as run_study

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["group_columns", "summary_text", "write_summary"]

MAX_GROUPS = 24
"""Grid keys join the grouping of the summary tables while there are at most this many groups."""

MAX_PARAMETER_PLOTS = 6


def _fmt(v: Any) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "–"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def group_columns(study: Study, df: Any) -> list[str]:
    """Columns the summary groups by: road (if several), controller, then grid keys while
    the number of groups stays small."""
    cols = (["road"] if len(study.roads) > 1 else []) + ["controller"]
    n = len(study.roads) * len(study.controllers)
    for key, values in study.grid:
        if n * len(values) > MAX_GROUPS:
            break
        cols.append(key)
        n *= len(values)
    return cols


def _numeric_params(study: Study, df: Any) -> list[str]:
    import pandas as pd

    out = []
    for key in study.swept_keys:
        if key == "road.seed" or key not in df:
            continue  # a seed is an identity, not an axis
        if pd.api.types.is_numeric_dtype(df[key]) and not pd.api.types.is_bool_dtype(df[key]):
            out.append(key)
    return out[:MAX_PARAMETER_PLOTS]


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "_", text).strip("_")


def make_plots(study: Study, df: Any, out: Path) -> list[tuple[str, Path]]:
    """Write the study's figures into ``out``; returns (caption, path) pairs."""
    from ridelab.reporting.study_plots import plot_metric_boxes, plot_metric_vs

    metrics = [m for m in study.summary_metrics if m in df]
    ok = df[df["status"] == "ok"]
    if not metrics or ok.empty:
        return []
    figures = []
    by = (["road"] if len(study.roads) > 1 else []) + ["controller"]
    if study.random:  # distributions over random draws; a grid is drawn against its axis
        path = plot_metric_boxes(ok, metrics, by, out / "box.png", title=study.name)
        figures.append((f"Distribution of the summary metrics by {' / '.join(by)}", path))
    for param in _numeric_params(study, ok):
        grid_keys = [k for k, _ in study.grid]
        path = plot_metric_vs(
            ok, param, metrics, by, out / f"vs_{_slug(param)}.png",
            connect=param in grid_keys, title=study.name,
        )  # fmt: skip
        figures.append((f"Summary metrics against {param}", path))
    return figures


def _swept_table(study: Study) -> list[str]:
    lines = ["| key | swept as | values | changes |", "|---|---|---|---|"]
    for key, values in study.grid:
        shown = ", ".join(_fmt(v) for v in values[:12]) + (" …" if len(values) > 12 else "")
        lines.append(f"| `{key}` | grid | {shown} | {_changes(study, key)} |")
    for key, dist in study.random:
        lines.append(
            f"| `{key}` | random (n = {study.n}) | {dist.describe()} | {_changes(study, key)} |"
        )
    return lines if len(lines) > 2 else ["Nothing is swept: one run per controller and road."]


def _changes(study: Study, key: str) -> str:
    if key.startswith("road."):
        return "road"
    if key in study.plant_only:
        return "plant only (the controller keeps the base design)"
    return "design model and plant"


def summary_text(study: Study, df: Any, figures: list[tuple[str, Path]]) -> str:
    """The Markdown summary: what was run, per-group statistics, failures, figures."""
    n_ok = int((df["status"] == "ok").sum())
    n_failed = len(df) - n_ok
    roads = ", ".join(f"`{r.label}` ({r.name})" for r in study.roads)
    lines = [
        f"# Study `{study.name}`",
        "",
        *([study.description.strip(), ""] if study.description.strip() else []),
        f"- resolved study: `study.toml` (hash `{study.hash}`)",
        f"- base configuration: `{study.config.name}`; controllers: "
        + ", ".join(f"`{c}`" for c in study.controllers)
        + f"; roads: {roads}",
        f"- runs: {len(df)} ({n_ok} ok, {n_failed} failed); t_end = {study.t_end:g} s, "
        f"output_dt = {study.output_dt:g} s, seed = {study.seed}",
        "",
        "## Swept parameters",
        "",
        *_swept_table(study),
        "",
    ]
    metrics = [m for m in study.summary_metrics if m in df]
    ok = df[df["status"] == "ok"]
    if metrics and not ok.empty:
        by = group_columns(study, df)
        lines += ["## Results (ok runs; SI units as in metrics.json)", ""]
        if ok.groupby(by, sort=False).size().max() == 1:  # one run per group: one table
            head = " | ".join(f"`{c}`" for c in [*by, *metrics])
            lines += [f"| {head} |", "|" + "---|" * (len(by) + len(metrics))]
            for row in ok[[*by, *metrics]].itertuples(index=False):
                lines.append("| " + " | ".join(_fmt(v) for v in row) + " |")
            lines.append("")
            metrics = []
        for metric in metrics:
            lines += [f"### `{metric}`", ""]
            head = " | ".join(f"`{c}`" for c in by)
            lines += [
                f"| {head} | n | mean | std | min | median | max |",
                "|" + "---|" * (len(by) + 6),
            ]
            for key, g in ok.groupby(by, sort=False):
                key = key if isinstance(key, tuple) else (key,)
                v = g[metric].astype(float).dropna()
                cells = " | ".join(_fmt(k) for k in key)
                std = float(v.std()) if len(v) > 1 else None
                stats = [float(v.mean()), std, float(v.min()), float(v.median()), float(v.max())]
                lines.append(
                    f"| {cells} | {len(v)} | " + " | ".join(_fmt(s) for s in stats) + " |"
                    if len(v)
                    else f"| {cells} | 0 | – | – | – | – | – |"
                )
            lines.append("")
    if n_failed:
        failed = df[df["status"] != "ok"]
        lines += ["## Failures", "", "| reason | runs | first run ids |", "|---|---|---|"]
        for reason, g in failed.groupby("error", sort=False, dropna=False):
            ids = ", ".join(str(i) for i in g["run_id"].head(8))
            text = str(reason).replace("|", "\\|").replace("\n", " ")
            lines.append(f"| {text} | {len(g)} | {ids} |")
        lines.append("")
    if figures:
        lines += ["## Figures", ""]
        for caption, path in figures:
            lines += [f"![{caption}]({path.name})", ""]
    lines += [
        "The full table is `results.parquet` / `results.csv`: one row per run "
        "(`status`, `error`, swept values, metrics).",
        "",
    ]
    return "\n".join(lines)


def write_summary(study: Study, df: Any, out: str | Path, *, plots: bool = True) -> list[Path]:
    """Write ``summary.md`` (and, with ``plots``, the PNG figures) into ``out``."""
    out = Path(out)
    figures = make_plots(study, df, out) if plots else []
    path = atomic_write_text(out / "summary.md", summary_text(study, df, figures))
    return [path, *(p for _, p in figures)]


def sweep(
    study: Any, *, out: str | Path | None = None, plots: bool = True, **options: Any
) -> pd.DataFrame:
    """Run a study (:func:`ridelab.studies.sweep`) and, with ``out``, write its summary.

    The study runner writes the data (``results.parquet``, ``results.csv``, ``study.toml``);
    this adds ``summary.md`` and the PNG plots, which belong to the reporting layer.

    Parameters
    ----------
    study : a :class:`~ridelab.studies.Study`, a study TOML path or a mapping.
    out : output directory (None: in memory, no files).
    plots : whether to draw the PNG plots into ``out``.
    **options : the other keywords of :func:`ridelab.studies.sweep`.

    Returns
    -------
    pandas.DataFrame
        One row per run (see :func:`ridelab.studies.sweep`).

    Examples
    --------
    >>> import os, tempfile
    >>> out = tempfile.mkdtemp()
    >>> df = sweep({"controllers": ["passive"], "road": {"name": "bump", "start": 0.1},
    ...             "grid": {"vehicle.M": [1100.0, 1300.0]}, "t_end": 0.5}, out=out, workers=1)
    >>> len(df), df["status"].tolist()
    (2, ['ok', 'ok'])
    >>> sorted(f for f in os.listdir(out) if f.endswith((".md", ".png", ".csv")))
    ['results.csv', 'summary.md', 'vs_vehicle_M.png']
    """
    study = study if isinstance(study, Study) else load_study(study)
    df = run_study(study, out=out, **options)
    if out is not None:
        write_summary(study, df, out, plots=plots)
    return df
