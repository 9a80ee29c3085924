"""``summary.md`` of a study and the choice of its plots (drawn by
:mod:`ridelab.reporting.study_plots`)."""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from functools import partial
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


def _series_columns(study: Study) -> list[str]:
    """The columns that make a plot's groups: road (if several) and controller."""
    return (["road"] if len(study.roads) > 1 else []) + ["controller"]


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
    """Write the study's figures into ``out``; returns (caption, path) pairs.

    Every run of ``df`` goes to the plots, which count and mark refused, failed and invalid
    runs (:mod:`ridelab.reporting.study_plots`); none are drawn when no run is ok. The
    figures are drawn at the same time on the cores (:func:`ridelab._fork.run_shared`:
    half a second to a second each for a thousand runs, most of it matplotlib's artists).
    """
    from ridelab._fork import run_shared
    from ridelab.reporting.study_plots import plot_metric_boxes, plot_metric_vs

    metrics = [m for m in study.summary_metrics if m in df]
    if not metrics or not bool((df["status"] == "ok").any()):
        return []
    by = _series_columns(study)
    params = _numeric_params(study, df)
    grid_keys = [k for k, _ in study.grid]
    figures: list[tuple[str, Path]] = []
    tasks: list[tuple[float, Callable[[], object]]] = []
    if study.random:  # distributions over random draws; a grid is drawn against its axis
        box = out / "box.png"
        figures.append((f"Distribution of the summary metrics by {' / '.join(by)}", box))
        tasks.append((1.0, partial(plot_metric_boxes, df, metrics, by, box, title=study.name)))
    for param in params:
        path = out / f"vs_{_slug(param)}.png"
        figures.append((f"Summary metrics against {param}", path))
        draw = partial(plot_metric_vs, df, param, metrics, by, path,
                       connect=param in grid_keys, title=study.name)  # fmt: skip
        tasks.append((1.0, draw))
    if len(tasks) > 1:  # what study_plots draws with, imported once before the processes fork
        import matplotlib.backends.backend_agg
        import matplotlib.figure  # noqa: F401
    run_shared(tasks)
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


def _cell(text: Any) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _row(cells: list[Any]) -> str:
    return "| " + " | ".join(_cell(c) for c in cells) + " |"


def _table(head: list[str], rows: list[list[Any]]) -> list[str]:
    return [_row(head), "|" + "---|" * len(head), *(_row(r) for r in rows), ""]


def _counted(counter: Any) -> str:
    return ", ".join(f"{k}: {n}" for k, n in counter.most_common())


def _values(study: Study, key: str, values: list[Any]) -> str:
    """The values of ``key`` the runs of one reason had: those of a grid key, the range of
    a random one."""
    import numpy as np

    grid = dict(study.grid)
    distinct = list(dict.fromkeys(values))
    numeric = [float(v) for v in distinct if isinstance(v, int | float) and not isinstance(v, bool)]
    if key in grid or len(distinct) <= 3 or len(numeric) != len(distinct):
        shown = ", ".join(_fmt(v) for v in distinct[:6]) + (" …" if len(distinct) > 6 else "")
        return f"`{key}` {shown}"
    return f"`{key}` {_fmt(float(np.min(numeric)))} … {_fmt(float(np.max(numeric)))}"


def _reason_groups(
    study: Study, df: Any, by: list[str], kinds: tuple[str, ...]
) -> list[tuple[Any, list[Any]]]:
    """The runs of ``kinds`` grouped by reason, each with its first table cells: kind,
    reason, runs, groups, the swept values and (the first 8) run ids."""
    from ridelab.studies._outcomes import by_reason

    swept = [k for k in study.swept_keys if k != "road.seed"]
    out = []
    for g in by_reason(df, by, swept=swept, kinds=kinds):
        params = "; ".join(_values(study, k, v) for k, v in g.values.items()) or "–"
        ids = ", ".join(str(i) for i in g.run_ids[:8]) + (" …" if g.runs > 8 else "")
        out.append((g, [g.kind, g.reason, g.runs, _counted(g.groups), params, ids]))
    return out


def _failures(study: Study, df: Any, by: list[str]) -> list[str]:
    from ridelab.studies._outcomes import UNSTABLE_HINT

    groups = _reason_groups(study, df, by, ("refused", "failed"))
    if not groups:
        return []
    rows = [[*cells, g.example or "–"] for g, cells in groups]
    lines = [
        "## Failures: refused and failed runs, by reason",
        "",
        "Refused: ridelab declined to simulate the run for what its inputs are; failed: the "
        "run was started and gave no result. Neither has a value in the tables or plots, "
        "and both are counted in *Runs per group*.",
        "",
        *_table(["status", "reason", "runs", "groups", "parameters", "run ids", "example"], rows),
    ]
    if any(g.reason == "unstable" for g, _ in groups):
        lines += [f"Runs refused as `unstable`: {UNSTABLE_HINT}.", ""]
    return lines


def _verdicts(study: Study, df: Any, by: list[str]) -> list[str]:
    groups = _reason_groups(study, df, by, ("invalid", "caution"))
    if not groups:
        return []
    rows = [[cells[0], f"`{cells[1]}`", *cells[2:]] for _, cells in groups]
    return [
        "## Invalid and caution results, by reason",
        "",
        "Ok runs whose verdict is not valid (`sim.verdict`; each reason's figure, threshold "
        "and advice are the `sim.reasons.*` columns of the table, where the study's "
        "`metrics` keep them). A run counts under each of its reasons. They are in the "
        "statistics above, and marked in the plots.",
        "",
        *_table(["verdict", "reason", "runs", "groups", "parameters", "run ids"], rows),
    ]


def _stats(v: Any) -> list[float | None]:
    """mean, std (sample, ddof 1), min, median, max of the array ``v``."""
    import numpy as np

    if not len(v):
        return [None] * 5
    std = float(np.std(v, ddof=1)) if len(v) > 1 else None
    return [float(np.mean(v)), std, float(np.min(v)), float(np.median(v)), float(np.max(v))]


def _results(study: Study, df: Any, by: list[str], metrics: list[str]) -> list[str]:
    import numpy as np

    from ridelab.studies._outcomes import group_index, outcomes, tally

    level = np.array(outcomes(df), dtype=object)
    has_value = np.isin(level, ["valid", "caution", "invalid"])
    not_invalid = np.isin(level, ["valid", "caution"])
    groups = tally(df, by)
    lines = ["## Results (SI units as in metrics.json)", ""]
    if all(g.runs == 1 for g in groups):  # one run per group: one table of every run
        lines += [
            "One run per group: every run is a row; a refused or failed one has no value.",
            "",
        ]
        head = [*(f"`{c}`" for c in by), "status", "`sim.verdict`", "reason",
                *(f"`{m}`" for m in metrics)]  # fmt: skip
        cols = [*by, "status", "sim.verdict", "reason", *metrics]
        rows = []
        for i, r in enumerate(df.reindex(columns=cols).itertuples(index=False, name=None)):
            shown = [v if has_value[i] or j < len(by) + 3 else None for j, v in enumerate(r)]
            rows.append([_fmt(v) if v is not None else "–" for v in shown])
        return lines + _table(head, rows)
    lines += [
        "Statistics are over the *ok* runs with a value (those that produced a result), "
        "invalid ones included; `n` is how many of the group's runs each rests on. The "
        "*not invalid* columns use only the valid and caution ones. Refused and failed "
        "runs have no value: they are counted in *Runs per group*.",
        "",
    ]
    codes, _ = group_index(df, by)
    head = [*(f"`{c}`" for c in by), "n", "mean", "std", "min", "median", "max",
            "n (not invalid)", "mean (not invalid)"]  # fmt: skip
    for metric in metrics:
        values = df[metric].astype(float).to_numpy()
        finite = ~np.isnan(values)
        rows = []
        for gi, g in enumerate(groups):
            mine = (codes == gi) & finite
            v, w = values[mine & has_value], values[mine & not_invalid]
            rows.append([
                *(_fmt(k) for k in g.key), f"{v.size} of {g.runs}", *(_fmt(x) for x in _stats(v)),
                f"{w.size} of {g.runs}", _fmt(float(w.mean()) if w.size else None),
            ])  # fmt: skip
        lines += [f"### `{metric}`", "", *_table(head, rows)]
    return lines


def _paired(study: Study, df: Any, by: list[str], metrics: list[str]) -> list[str]:
    """Each controller against the first on the same cars and roads: the runs of one car
    and road differ only in the controller (the controller varies fastest in the run order),
    so ``run_id // len(controllers)`` pairs them."""
    import numpy as np

    from ridelab.studies._outcomes import group_index, outcomes, tally

    if len(study.controllers) < 2 or not metrics:
        return []
    ref = study.controllers[0]
    rest = [c for c in by if c != "controller"]
    n_ctrl = len(study.controllers)
    # one row per pair, one column per controller (the table holds every run once)
    pair = df["run_id"].to_numpy() // n_ctrl
    which = df["controller"].map({c: i for i, c in enumerate(study.controllers)}).to_numpy()
    n_pairs = int(pair.max()) + 1 if len(df) else 0
    level = np.full((n_pairs, n_ctrl), "missing", dtype=object)
    level[pair, which] = outcomes(df)
    first = np.zeros(n_pairs, dtype=np.intp)  # a row of each pair: all share its group
    first[pair] = np.arange(len(df))
    if rest:
        codes, keys = group_index(df.iloc[first], rest)
    else:
        codes, keys = np.zeros(n_pairs, dtype=np.intp), [()]
    counts = {g.key: g for g in tally(df, [*rest, "controller"])}
    has = np.isin(level, ["valid", "caution", "invalid"])
    clean = np.isin(level, ["valid", "caution"])
    y = {}
    for m in metrics:
        y[m] = np.full((n_pairs, n_ctrl), np.nan)
        y[m][pair, which] = df[m].astype(float).to_numpy()
    rows = []
    for gi, gk in enumerate(keys):
        in_group = codes == gi
        for ci, c in enumerate(study.controllers[1:], start=1):
            t_ref, t_c = counts.get((*gk, ref)), counts.get((*gk, c))
            for m in metrics:
                a, b = y[m][:, 0], y[m][:, ci]
                finite = in_group & ~np.isnan(a) & ~np.isnan(b)
                p = finite & has[:, 0] & has[:, ci]
                q = finite & clean[:, 0] & clean[:, ci]
                rows.append([
                    *(_fmt(k) for k in gk), f"`{c}`", f"`{m}`", _ok_of(t_c), _ok_of(t_ref),
                    int(p.sum()), _fmt(float(b[p].mean()) if p.any() else None),
                    _fmt(float(a[p].mean()) if p.any() else None), _change(b[p], a[p]),
                    int(q.sum()), _change(b[q], a[q]),
                ])  # fmt: skip
    head = [*(f"`{c}`" for c in rest), "controller", "metric", "ok runs (this)",
            f"ok runs (`{ref}`)", "pairs", "mean (this)", f"mean (`{ref}`)", "change",
            "pairs (neither invalid)", "change (neither invalid)"]  # fmt: skip
    return [
        f"## Compared with `{ref}` on the same cars and roads",
        "",
        f"Each controller against `{ref}` over the *pairs*: the same car and road driven by "
        "both, each run ok with a value (invalid ones included; the last two columns leave "
        "them out). A pair in which either run was refused or failed is not compared; the "
        f"ok runs of each side are given beside it. change = mean (this) / mean (`{ref}`) "
        "- 1 over the pairs.",
        "",
        *_table(head, rows),
    ]


def _ok_of(t: Any) -> str:
    return f"{t.ok} of {t.runs}" if t is not None else "0 of 0"


def _change(this: Any, ref: Any) -> str:
    if not len(this) or not float(ref.mean()):
        return "–"  # nothing to compare, or a reference of zero
    return f"{100 * (float(this.mean()) / float(ref.mean()) - 1):+.1f} %"


def _counts(df: Any, by: list[str]) -> list[str]:
    from ridelab.studies._outcomes import COUNT_COLUMNS, tally

    groups = tally(df, by)
    rows = [[*(_fmt(k) for k in g.key), *g.counts().values()] for g in groups]
    if len(groups) > 1:
        (total,) = tally(df, [])
        rows.append(["**all**", *([""] * (len(by) - 1)), *total.counts().values()])
    return [
        "## Runs per group",
        "",
        "Every run of the study, whatever became of it: ok (a result; its verdict valid, "
        "caution or invalid) + refused + failed = runs.",
        "",
        *_table([*(f"`{c}`" for c in by), *COUNT_COLUMNS], rows),
    ]


def summary_text(study: Study, df: Any, figures: list[tuple[str, Path]]) -> str:
    """The Markdown summary: what was run, what became of every run (per group), per-group
    statistics and the comparison of controllers (each saying how many runs it rests on),
    refused and failed runs by reason, invalid results by reason, figures."""
    from ridelab.studies._outcomes import outcome_line

    roads = ", ".join(f"`{r.label}` ({r.name})" for r in study.roads)
    unstable = (
        "run, each an invalid result (`allow_unstable = true`)"
        if study.allow_unstable
        else "refused (`allow_unstable = false`)"
    )
    lines = [
        f"# Study `{study.name}`",
        "",
        *([study.description.strip(), ""] if study.description.strip() else []),
        f"- resolved study: `study.toml` (hash `{study.hash}`)",
        f"- base configuration: `{study.config.name}`; controllers: "
        + ", ".join(f"`{c}`" for c in study.controllers)
        + f"; roads: {roads}",
        f"- runs: {outcome_line(df)}; t_end = {study.t_end:g} s, "
        f"output_dt = {study.output_dt:g} s, seed = {study.seed}",
        f"- closed loops unstable on their plant: {unstable}",
        "",
        "## Swept parameters",
        "",
        *_swept_table(study),
        "",
    ]
    by = group_columns(study, df)
    lines += _counts(df, by)
    metrics = [m for m in study.summary_metrics if m in df]
    if metrics and bool((df["status"] == "ok").any()):
        lines += _results(study, df, by, metrics)
        lines += _paired(study, df, by, metrics)
    lines += _failures(study, df, _series_columns(study))  # the parameters say the rest
    lines += _verdicts(study, df, _series_columns(study))
    if figures:
        lines += ["## Figures", ""]
        for caption, path in figures:
            lines += [
                f"![{caption}]({path.name})",
                "",
                f"(what each figure's groups rest on, as data: `{path.with_suffix('.json').name}`)",
                "",
            ]
    lines += [
        "The full table is `results.parquet` / `results.csv`: one row per run "
        "(`status`, `reason`, `error`, swept values, metrics with `sim.verdict`).",
        "",
    ]
    return "\n".join(lines)


def write_summary(study: Study, df: Any, out: str | Path, *, plots: bool = True) -> list[Path]:
    """Write ``summary.md`` (and, with ``plots``, the PNG figures and their JSON sidecars)
    into ``out``."""
    out = Path(out)
    figures = make_plots(study, df, out) if plots else []
    path = atomic_write_text(out / "summary.md", summary_text(study, df, figures))
    return [path, *(q for _, p in figures for q in (p, p.with_suffix(".json")))]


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
