"""Figures of the Sun et al. (2013) reproduction: Figs. 3-5 and the extensions.

Each function draws one figure from a :class:`~ridelab.experiments.Reproduction`, saves it
as PNG and PDF, and returns the paths. matplotlib (Agg) is imported inside the functions.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ridelab._files import atomic_write

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["DRAW_SECONDS", "FIGURES", "draw_all", "drawing_tasks", "figure_paths"]

STYLE = {
    "passive": {"color": "0.35", "linestyle": ":", "label": "passive"},
    "backstepping": {"color": "tab:blue", "linestyle": "-.", "label": "backstepping-H∞"},
    "arc": {"color": "tab:red", "linestyle": "-", "label": "ARC-H∞"},
}
"""Line styles of the paper (dotted, dash-dot, solid) with one colour per system throughout."""

_BODY = (("z", "heave z (m)"), ("theta", "pitch θ (rad)"), ("phi", "roll φ (rad)"))


def _pyplot() -> Any:  # the matplotlib.pyplot module
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update(
        {"font.size": 9, "axes.grid": True, "grid.alpha": 0.3, "lines.linewidth": 1.2}
    )
    return plt


_DPI = 150
"""The figures' resolution: their PNGs, and the draw their layout is found by."""


def _save(fig: Figure, out: Path, stem: str) -> list[Path]:
    """``fig`` as PNG and PDF, cropped to its tight box. The layout and the box are found
    once, by a draw at the PNG's dpi, and kept for both files: ``bbox_inches="tight"``
    would lay the figure out and draw it again for each (10-15 % of the seven figures'
    drawing time, measured). The PNG is the same pixels as with ``"tight"``; the PDF's
    page is the box measured at the PNG's dpi rather than at the PDF's 72, a few points
    wider or narrower (up to 5 pt on these figures)."""
    import matplotlib

    fig.set_dpi(_DPI)
    fig.draw_without_rendering()
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]  # Agg
    box = fig.get_tightbbox(renderer).padded(matplotlib.rcParams["savefig.pad_inches"])
    fig.set_layout_engine("none")  # the positions just found
    paths = []
    for ext in ("png", "pdf"):
        path = out / f"{stem}.{ext}"

        def save(p: Path, ext: str = ext) -> None:
            fig.savefig(p, format=ext, dpi=_DPI, bbox_inches=box)

        atomic_write(path, save)
        paths.append(path)
    return paths


def _body_panels(rep: Any) -> tuple[tuple[str, str], ...]:
    """The body coordinates the car has (heave; + pitch for a half car; + roll)."""
    labels = rep.bump["passive"].vehicle.body_labels
    return tuple(p for p in _BODY if p[0] in labels)


def _rows(plt: Any, n: int) -> tuple[Figure, np.ndarray]:
    fig, axes = plt.subplots(n, 1, figsize=(6.5, 0.6 + 2.0 * n), sharex=True, squeeze=False)
    return fig, axes[:, 0]


def fig3_body_motion(rep: Any, out: Path) -> list[Path]:
    """Fig. 3: heave, pitch and roll on the bump for the three systems."""
    plt = _pyplot()
    panels = _body_panels(rep)
    fig, axes = _rows(plt, len(panels))
    for ax, (key, label) in zip(axes, panels, strict=True):
        for name, res in rep.bump.items():
            ax.plot(res.t, res.columns[key], **STYLE[name])
        ax.set_ylabel(label)
    axes[-1].set_xlabel("time t (s)")
    axes[0].legend(loc="upper right", ncols=3)
    axes[0].set_title("Body motion on the bump (paper Fig. 3)")
    paths = _save(fig, out, "fig3_body_motion")
    plt.close(fig)
    return paths


def fig4_suspension(rep: Any, out: Path) -> list[Path]:
    """Fig. 4: the four suspension spaces with the +-y_max limits."""
    plt = _pyplot()
    y_max = rep.config.vehicle.y_max
    corners = rep.bump["passive"].vehicle.corner_names
    nrows, ncols = (2, 2) if len(corners) == 4 else (1, len(corners))
    fig, axes = plt.subplots(
        nrows, ncols, figsize=(3.75 * ncols, 0.7 + 2.5 * nrows), sharex=True, sharey=True,
        squeeze=False, layout="constrained",
    )  # fmt: skip
    for i, ax in enumerate(axes.flat):
        for name, res in rep.bump.items():
            ax.plot(res.t, res.deflection[:, i], **STYLE[name])
        for sign in (1, -1):
            ax.axhline(sign * y_max, color="k", linestyle="--", linewidth=0.8)
        ax.set_title(f"suspension space {i + 1} ({corners[i]})")
    for ax in axes[:, 0]:
        ax.set_ylabel("Δy (m)")
    for ax in axes[-1]:
        ax.set_xlabel("time t (s)")
    axes.flat[0].legend(loc="lower right", fontsize=7)
    fig.suptitle(f"Suspension spaces on the bump against ±y_max = {y_max:g} m (paper Fig. 4)")
    paths = _save(fig, out, "fig4_suspension")
    plt.close(fig)
    return paths


def fig5_mass(rep: Any, out: Path) -> list[Path]:
    """Fig. 5: ARC with plant body masses around the design value."""
    plt = _pyplot()
    panels = _body_panels(rep)
    fig, axes = _rows(plt, len(panels))
    styles = ("-", "--", ":")
    for ax, (key, label) in zip(axes, panels, strict=True):
        for (M, res), ls in zip(rep.mass.items(), styles * 3, strict=False):
            ax.plot(res.t, res.columns[key], linestyle=ls, label=f"M = {M:g} kg")
        ax.set_ylabel(label)
    axes[-1].set_xlabel("time t (s)")
    axes[0].legend(loc="upper right", ncols=3)
    axes[0].set_title(
        f"ARC-H∞ designed for M = {rep.config.vehicle.M:g} kg on other plants (paper Fig. 5)"
    )
    paths = _save(fig, out, "fig5_mass")
    plt.close(fig)
    return paths


def ext_theta_hat(rep: Any, out: Path) -> list[Path]:
    """theta_hat with the paper's gain and with normalised adaptation."""
    plt = _pyplot()
    c = rep.config.controller
    fig, ax = plt.subplots(figsize=(6.5, 3.2))
    runs = (
        (f"paper r = {c.r:g}", rep.adaptation["paper"], "-"),
        (f"normalised (r_norm = {c.r_norm:g})", rep.adaptation["normalised"], "--"),
    )
    for label, res, ls in runs:
        ax.plot(res.t, res.theta_hat, linestyle=ls, color="tab:red", label=label)
    ax.axhline(rep.config.actuator.alpha, color="k", linewidth=0.8, label="true θ1")
    for bound in (c.theta_min, c.theta_max):
        ax.axhline(bound, color="0.5", linestyle=":", linewidth=0.8)
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("θ̂1 (N/m⁵)")
    ax.set_title("Adaptation of θ1 on the bump (bounds dotted)")
    ax.legend(loc="center right", fontsize=7)
    paths = _save(fig, out, "ext_theta_hat")
    plt.close(fig)
    return paths


def ext_tracking_error(rep: Any, out: Path) -> list[Path]:
    """Force tracking error e1 = f - Fa of the two force loops on the bump."""
    plt = _pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(6.5, 4.5), sharex=True)
    for ax, name in zip(axes, ("backstepping", "arc"), strict=True):
        res = rep.bump[name]
        for i in range(res.vehicle.n_corners):
            ax.plot(res.t, res.e1[:, i], label=f"e1,{i + 1}")
        ax.set_ylabel("e1 (N)")
        ax.set_title(STYLE[name]["label"])
    axes[-1].set_xlabel("time t (s)")
    axes[0].legend(ncols=4, fontsize=7)
    paths = _save(fig, out, "ext_tracking_error")
    plt.close(fig)
    return paths


def ext_actuator(rep: Any, out: Path) -> list[Path]:
    """ARC actuator forces and valve openings against their physical limits."""
    plt = _pyplot()
    res = rep.bump["arc"]
    act = rep.config.actuator
    fig, axes = plt.subplots(2, 1, figsize=(6.5, 5.0), sharex=True)
    for i in range(res.vehicle.n_corners):
        axes[0].plot(res.t, res.f[:, i], label=f"f{i + 1}")
        axes[1].plot(res.t, res.u[:, i], label=f"u{i + 1}")
    fl = rep.config.design.force_limit
    if fl is not None:
        for s in (1, -1):
            axes[0].axhline(s * fl, color="k", linestyle="--", linewidth=0.8)
    axes[0].set_title(
        f"ARC forces (design force bound ±{fl:g} N dashed; cylinder limit Ps·A = "
        f"{act.Ps * act.A:.3g} N)"
        if fl is not None
        else "ARC forces"
    )
    if act.xv_max is not None:
        for s in (1, -1):
            axes[1].axhline(s * act.xv_max, color="k", linestyle="--", linewidth=0.8)
    limit_note = " (travel limit dashed)" if act.xv_max else " (no travel limit in the paper)"
    axes[1].set_title("valve openings" + limit_note)
    axes[0].set_ylabel("force f (N)")
    axes[1].set_ylabel("spool opening u (m)")
    axes[1].set_xlabel("time t (s)")
    axes[0].legend(ncols=4, fontsize=7)
    paths = _save(fig, out, "ext_actuator")
    plt.close(fig)
    return paths


def ext_mismatch(rep: Any, out: Path) -> list[Path]:
    """ARC against backstepping across the true theta1 (the controllers keep theta0)."""
    plt = _pyplot()
    df = rep.mismatch[rep.mismatch["status"] == "ok"]
    panels = (
        ("bump_peak_z", "bump: peak heave (m)"),
        ("random_rms_z_acc", "random road: RMS heave acc. (m/s²)"),
        ("random_rms_e1", "random road: RMS force error e1 (N)"),
    )
    fig, axes = plt.subplots(1, 3, figsize=(10.0, 3.4), layout="constrained")
    for name in ("backstepping", "arc"):
        d = df[df["system"] == name]
        for ax, (col, _) in zip(axes, panels, strict=True):
            ax.plot(d["theta1"] / 1e12, d[col], marker="o", markersize=3, **STYLE[name])
    for ax, (_, label) in zip(axes, panels, strict=True):
        ax.axvline(rep.config.controller.theta0 / 1e12, color="k", linewidth=0.8, linestyle="--")
        ax.set_xlabel("true θ1 (10¹² N/m⁵)")
        ax.set_ylabel(label)
    axes[0].legend(fontsize=7)
    fig.suptitle("θ1 mismatch: ARC against backstepping (dashed: the controllers' θ0)")
    paths = _save(fig, out, "ext_theta1_mismatch")
    plt.close(fig)
    return paths


FIGURES = {
    "fig3_body_motion": (fig3_body_motion, "Fig. 3 — heave, pitch and roll on the bump."),
    "fig4_suspension": (fig4_suspension, "Fig. 4 — suspension spaces against ±y_max."),
    "fig5_mass": (fig5_mass, "Fig. 5 — ARC-H∞ on plants with other body masses."),
    "ext_theta_hat": (ext_theta_hat, "θ̂1 with the paper's gain and normalised adaptation."),
    "ext_tracking_error": (ext_tracking_error, "Force tracking error e1 of both force loops."),
    "ext_actuator": (ext_actuator, "ARC actuator forces and valve openings against limits."),
    "ext_theta1_mismatch": (ext_mismatch, "ARC against backstepping across the true θ1."),
}
"""name -> (drawing function, caption)."""


DRAW_SECONDS = {
    "fig3_body_motion": 0.55, "fig4_suspension": 0.56, "fig5_mass": 0.29,
    "ext_theta_hat": 0.18, "ext_tracking_error": 0.26, "ext_actuator": 0.35,
    "ext_theta1_mismatch": 0.5,
}  # fmt: skip
"""Seconds each figure took to draw and save (PNG and PDF), measured on the 2-core machine:
the weights :func:`drawing_tasks` shares the drawing out by (only their ratios matter)."""


def figure_paths(out: Path) -> dict[str, list[Path]]:
    """name -> [png, pdf]: the files each figure is saved to in ``out``."""
    return {name: [out / f"{name}.{ext}" for ext in ("png", "pdf")] for name in FIGURES}


def drawing_tasks(rep: Any, out: Path) -> list[tuple[float, Callable[[], object]]]:
    """Each figure's drawing into ``out`` with its weight (:data:`DRAW_SECONDS`), the
    tasks that share the drawing out over the cores."""
    return [(DRAW_SECONDS.get(name, 0.3), partial(fn, rep, out))
            for name, (fn, _) in FIGURES.items()]  # fmt: skip


def draw_all(rep: Any, out: Path) -> dict[str, list[Path]]:
    """Draw every figure into ``out`` (shared out over the cores); returns name -> [png,
    pdf]."""
    from ridelab._fork import run_shared

    run_shared(drawing_tasks(rep, out))
    return figure_paths(out)


def pixel_variance(png: Path) -> float:
    """Variance of a PNG's pixel values (0 for a blank image); used to check figures."""
    import matplotlib.image

    return float(np.var(matplotlib.image.imread(png)))
