"""Robustness report of one controller: stability margins as files.

:func:`write_robustness` turns a :class:`~ridelab.analysis.StabilityMargins` into
``margins.csv`` (one row per parameter), ``margins.json`` (everything, ``to_dict()``),
``margin_curves.png`` (max Re eig against each parameter ratio), ``stability_map.png`` (a
two-parameter map with its stable boundary) and ``robustness.md``. matplotlib is imported
inside the plotting functions and used through its object API on the Agg canvas.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, BinaryIO

import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = [
    "CSV_COLUMNS",
    "margins_csv",
    "plot_margin_curves",
    "plot_stability_map",
    "robustness_markdown",
    "write_robustness",
]

CSV_COLUMNS = (
    "controller", "parameter", "nominal", "lower", "upper", "lower_bound", "upper_bound",
    "lower_mode_hz", "lower_mode_states", "upper_mode_hz", "upper_mode_states",
    "lower_confirmed", "upper_confirmed", "note",
)  # fmt: skip
"""Columns of ``margins.csv``: ratios to nominal; modes in Hz; ``*_confirmed`` is empty
unless the boundary was checked in the time domain (``confirm=True``)."""

MAP_POINTS = 31
"""Grid points per axis of a map computed by :func:`write_robustness`."""

_SYMLOG_LINTHRESH = 1.0  # 1/s: linear around zero, logarithmic beyond


def _figure(width: float, height: float) -> Figure:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Any, path: str | Path | BinaryIO) -> Any:
    target = path if hasattr(path, "write") else Path(path)
    fig.savefig(target, format="png", dpi=110)
    return target


def plot_margin_curves(result: Any, path: str | Path | BinaryIO) -> Any:
    """Save max Re eig (1/s, symmetric-log axis) against the ratio to nominal, one curve per
    parameter, with the zero line and the boundaries found (dotted)."""
    fig = _figure(7.5, 4.6)
    ax = fig.add_subplot()
    ax.axhline(0.0, color="k", lw=1.0, label="stability boundary (Re = 0)")
    ax.axvline(1.0, color="0.6", lw=0.8, ls="--")
    for p in result.params:
        (line,) = ax.plot(p.ratios, p.max_real, lw=1.6, label=p.key)
        for b, how in ((p.lower, p.lower_bound), (p.upper, p.upper_bound)):
            if how == "instability":
                ax.axvline(b, color=line.get_color(), ls=":", lw=1.2)
    ax.set_yscale("symlog", linthresh=_SYMLOG_LINTHRESH)
    ax.set_xlabel("parameter / nominal")
    ax.set_ylabel("max Re eig of the closed loop (1/s)")
    what = " (worst over theta_hat)" if len(result.theta_hats) > 1 else ""
    ax.set_title(f"{result.controller} on {result.config}: stability margins{what}", fontsize=10)
    ax.grid(True, alpha=0.3)
    if result.params:
        ax.legend(fontsize=8, loc="best")
    else:
        ax.text(0.5, 0.5, "no per-parameter intervals", ha="center", transform=ax.transAxes)
    return _save(fig, path)


def plot_stability_map(
    result: Any, smap: Any, path: str | Path | BinaryIO, *, message: str = ""
) -> Any:
    """Save a two-parameter map of max Re eig (diverging colours, stable blue) with the
    stable boundary (contour Re = 0), the nominal point and, when both keys are in the
    result's box, the box. ``smap`` None draws ``message`` instead."""
    from matplotlib.colors import SymLogNorm

    fig = _figure(6.4, 5.2)
    ax = fig.add_subplot()
    if smap is None:
        ax.text(0.5, 0.5, message or "no map", ha="center", va="center", wrap=True,
                transform=ax.transAxes)  # fmt: skip
        ax.set_axis_off()
        return _save(fig, path)
    X, Y, Z = smap.grids()
    finite = Z[np.isfinite(Z)]
    vmax = float(np.max(np.abs(finite))) if finite.size else 1.0
    vmax = max(vmax, 2.0 * _SYMLOG_LINTHRESH)
    norm = SymLogNorm(linthresh=_SYMLOG_LINTHRESH, vmin=-vmax, vmax=vmax)
    mesh = ax.pcolormesh(X, Y, Z, cmap="coolwarm", norm=norm, shading="nearest")
    fig.colorbar(mesh, ax=ax, label="max Re eig (1/s)")
    if np.nanmin(Z) < 0.0 < np.nanmax(Z):
        ax.contour(X, Y, Z, levels=[0.0], colors="k", linewidths=1.6)
    ax.plot([1.0], [1.0], marker="+", color="k", ms=12, mew=2, ls="none", label="nominal")
    box = getattr(result, "box", None)
    if box is not None and smap.param_x in box.box and smap.param_y in box.box:
        (x0, x1), (y0, y1) = box.box[smap.param_x], box.box[smap.param_y]
        ax.plot([x0, x1, x1, x0, x0], [y0, y0, y1, y1, y0], color="k", ls="--", lw=1.0,
                label="box")  # fmt: skip
    ax.set_xlabel(f"{smap.param_x} / nominal")
    ax.set_ylabel(f"{smap.param_y} / nominal")
    ax.set_title(
        f"{result.controller}: max Re eig; black line: stable boundary (Re = 0)", fontsize=10
    )
    ax.legend(fontsize=8, loc="upper right")
    return _save(fig, path)


def _num(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, tuple | list):
        return " ".join(_num(x) for x in v)
    v = float(v)
    return "" if not math.isfinite(v) else f"{v:.10g}"


def _confirmed(p: Any, side: str) -> str:
    for c in p.confirmations:
        if c.side == side:
            return "agrees" if c.agrees else "disagrees"
    return ""


def margins_csv(result: Any) -> str:
    """``margins.csv``: one row per parameter (:data:`CSV_COLUMNS`)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    for p in result.params:
        lc, uc = p.lower_crossing, p.upper_crossing
        w.writerow([
            result.controller, p.key, _num(p.nominal), _num(p.lower), _num(p.upper),
            p.lower_bound, p.upper_bound,
            _num(lc.frequency_hz) if lc else "", " ".join(lc.states) if lc else "",
            _num(uc.frequency_hz) if uc else "", " ".join(uc.states) if uc else "",
            _confirmed(p, "lower"), _confirmed(p, "upper"), p.note,
        ])  # fmt: skip
    return buf.getvalue()


def _ratio(v: float) -> str:
    return f"{v:.4f}" if math.isfinite(v) else "–"


def robustness_markdown(result: Any, *, map_note: str = "") -> str:
    """``robustness.md``: the intervals, the closest boundary, the box, the checks."""
    r = result
    out = [f"# Robustness of `{r.controller}` on `{r.config}`", ""]
    verdict = "stable" if r.nominal_stable else "**UNSTABLE** (every interval is empty)"
    out.append(f"Nominal plant: max Re eig {r.nominal_max_real:+.4g} 1/s, {verdict}.")
    if r.theta_hats:
        ths = ", ".join(f"{t:.4g}" for t in r.theta_hats)
        out.append(
            f"The force loop is linearised at theta_hat in {{{ths}}} N/m^5; a plant counts as "
            "stable only if the loop is stable at each of them."
        )
    out += [
        "",
        f"Ratios to nominal searched over [{r.ratio_range[0]:g}, {r.ratio_range[1]:g}], "
        f'boundaries by bisection to {r.tol:g}. "range": stable up to the end of the '
        'searched range; "instability": the loop loses stability there.',
        "",
        "| parameter | nominal | lower | upper | bounded by | crossing mode |",
        "|---|---|---|---|---|---|",
    ]
    for p in r.params:
        modes = []
        for side, c in (("lower", p.lower_crossing), ("upper", p.upper_crossing)):
            if c is not None:
                modes.append(f"{side}: {c.describe()}")
        mode = "; ".join(modes) or "–"
        if p.note:
            mode += f" ({p.note})"
        out.append(
            f"| `{p.key}` | {_num(p.nominal)} | {_ratio(p.lower)} | {_ratio(p.upper)} | "
            f"{p.lower_bound} / {p.upper_bound} | {mode} |"
        )
    out.append("")
    if r.closest is not None:
        c = r.closest
        out.append(
            f"**Closest boundary:** `{c['key']}` ({c['side']}) at ratio {c['ratio']:.4f}, "
            f"{c['distance']:.2%} from nominal."
        )
    elif r.params:
        out.append("**Closest boundary:** none inside the searched range.")
    checks = [(p.key, c) for p in r.params for c in p.confirmations]
    if checks:
        out += [
            "",
            "## Time-domain checks (bump, 3 s)",
            "",
            "| parameter | side | inside | accepted, stable | outside | refused | outside run | "
            "limits exceeded | verdict |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for key, c in checks:
            run = "diverged" if c.outside_diverged else f"stable={c.outside_stable}"
            out.append(
                f"| `{key}` | {c.side} | {c.inside_ratio:.4f} | {c.inside_accepted}, "
                f"{c.inside_stable} | {c.outside_ratio:.4f} | {c.outside_refused} | {run} | "
                f"{', '.join(c.outside_limits) or '–'} | {'agrees' if c.agrees else 'DISAGREES'} |"
            )
    if r.box is not None:
        b = r.box
        out += ["", "## Box", "", "| parameter | lo | hi | worst |", "|---|---|---|---|"]
        for k, (lo, hi) in b.box.items():
            out.append(f"| `{k}` | {lo:.4g} | {hi:.4g} | {b.worst_point[k]:.4g} |")
        state = "stable at every point evaluated" if b.stable else "**UNSTABLE** somewhere"
        out += [
            "",
            f"{b.n_evaluated} points ({len(b.vertices)} vertices, a Latin hypercube with seed "
            f"{b.seed}, a local search): {state}; worst max Re eig {b.worst_max_real:+.4g} 1/s "
            f"({b.worst_mode.describe()}).",
        ]
    out += ["", "## Figures", "", "![margin curves](margin_curves.png)", ""]
    out.append("![stability map](stability_map.png)")
    if map_note:
        out += ["", map_note]
    out.append("")
    return "\n".join(out)


def _default_map(result: Any, points: int) -> tuple[Any, str]:
    keys = [p.key for p in result.params]
    if result.box is not None:
        keys += [k for k in result.box.box if k not in keys]
    if len(keys) < 2:
        return None, "a stability map needs two parameters"
    if getattr(result, "_evaluator", None) is None:
        return None, "this result keeps no loop to map"
    kx, ky = keys[0], keys[1]
    grids = []
    for k in (kx, ky):
        lo, hi = result.ratio_range
        if result.box is not None and k in result.box.box:  # show the whole box too
            lo, hi = min(lo, result.box.box[k][0]), max(hi, result.box.box[k][1])
        grids.append(np.linspace(lo, hi, points))
    return result.stability_map(kx, ky, grids[0], grids[1]), ""


def write_robustness(
    result: Any,
    out_dir: str | Path,
    *,
    stability_map: Any = None,
    map_points: int = MAP_POINTS,
) -> list[Path]:
    """Write the robustness files of one controller's result into ``out_dir``.

    Parameters
    ----------
    result
        A :class:`~ridelab.analysis.StabilityMargins`.
    out_dir
        Output directory (created if needed).
    stability_map
        A :class:`~ridelab.analysis.StabilityMap` to draw; default the result's own map
        (``map_params=``), else one computed on the first two parameters (per-parameter
        keys, then box keys) over the ratio range (widened to the box),
        ``map_points`` x ``map_points``. With fewer than two keys the figure says so.

    Returns
    -------
    list of pathlib.Path
        ``margins.csv``, ``margins.json``, ``margin_curves.png``, ``stability_map.png``,
        ``robustness.md``, each written atomically after everything is computed.
    """
    from ridelab._files import atomic_write, atomic_write_json, atomic_write_text, prepare_out_dir

    smap, note = stability_map, ""
    if smap is None:
        smap = result.map
    if smap is None:
        smap, note = _default_map(result, int(map_points))
    data = result.to_dict()
    if data.get("map") is None and smap is not None:
        data["map"] = smap.to_dict()
    curves, grid = io.BytesIO(), io.BytesIO()
    plot_margin_curves(result, curves)
    plot_stability_map(result, smap, grid, message=note)
    text_csv = margins_csv(result)
    text_md = robustness_markdown(result, map_note=note)
    out = prepare_out_dir(out_dir)

    def png(data: bytes) -> Callable[[Path], None]:
        def write(path: Path) -> None:
            path.write_bytes(data)

        return write

    return [
        atomic_write_text(out / "margins.csv", text_csv),
        atomic_write_json(out / "margins.json", data),
        atomic_write(out / "margin_curves.png", png(curves.getvalue())),
        atomic_write(out / "stability_map.png", png(grid.getvalue())),
        atomic_write_text(out / "robustness.md", text_md),
    ]
