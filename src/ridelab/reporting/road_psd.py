"""Road PSD figure: the generated (or measured) road's spectrum against ISO 8608."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ridelab.roads import (
    ISO8608_BAND,
    ISO8608_CLASSES,
    N0,
    classify_G0,
    fit_psd,
    iso8608_psd,
    profile_psd,
)

__all__ = ["plot_road_psd"]


def plot_road_psd(
    t: np.ndarray,
    displacement: np.ndarray,
    path: str | Path,
    *,
    V: float | None,
    labels: list[str] | None = None,
    G0: float | None = None,
    title: str | None = None,
    band: tuple[float, float] = ISO8608_BAND,
) -> Path:
    """Save a log-log plot of the road's displacement PSD with the ISO 8608 class bands.

    The PSD is one-sided, by Welch's method (:func:`ridelab.roads.profile_psd`), in
    spatial frequency ``n = f / V``. Grey lines are the class limits ``Gd(n0) = 8e-6 · 4^k``
    m³ with waviness 2 (class letters between them), the shaded region is outside ISO
    8608's band, and a dashed line is the target ``G0 (n/n0)^-2`` when ``G0`` is given. Each
    curve's legend entry gives its fitted waviness and level at ``n0`` over the band.

    Parameters
    ----------
    t
        Sample times (s), shape ``(N,)``, uniform.
    displacement
        Elevations (m), shape ``(N, k)``: one curve per column.
    path
        Output PNG (written as PNG whatever its suffix).
    V
        Vehicle speed (m/s) to convert time to distance; ``None`` plots against temporal
        frequency (Hz) without the ISO lines.
    labels
        One legend label per column.
    G0
        Target ``Gd(n0)`` (m³), or None.
    title
        Figure title.
    band
        ISO band (m⁻¹) shaded and used for the fit.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    t = np.asarray(t, dtype=float)
    w = np.asarray(displacement, dtype=float).reshape(t.size, -1)
    labels = labels or [f"road{i + 1}" for i in range(w.shape[1])]
    dt = float(t[1] - t[0])
    spatial = V is not None
    dx = V * dt if V is not None else dt

    # Figure + Agg canvas directly, not pyplot: no global figure state, no GUI backend.
    fig = Figure(figsize=(7.5, 5.0), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    n_min, n_max = np.inf, 0.0
    for col, label in zip(w.T, labels, strict=True):
        n, G = profile_psd(col, dx)
        keep = (n > 0) & (G > 0)
        if not np.any(keep):
            continue
        n_min, n_max = min(n_min, n[keep][0]), max(n_max, n[keep][-1])
        text = label
        fit_band = (max(band[0], 4.0 * n[1]), min(band[1], 0.1 / dx)) if spatial else None
        if fit_band is not None and fit_band[0] < fit_band[1] / 2 and np.all(G[keep] > 0):
            slope, level = fit_psd(n[keep], G[keep], fit_band)
            if np.isfinite(level) and level > 0:
                text += f": w = {-slope:.2f}, Gd(n0) = {level:.3g} m³ (class {classify_G0(level)})"
        ax.loglog(n[keep], G[keep], lw=0.8, label=text)
    if not np.isfinite(n_min):
        n_min, n_max = band if spatial else (0.1, 10.0)

    if spatial:
        lo, hi = min(n_min, band[0]), max(n_max, band[1])
        grid = np.geomspace(lo, hi, 50)
        for k in range(9):  # class limits: A's lower limit ... H's upper limit
            ax.loglog(grid, iso8608_psd(grid, 8e-6 * 4.0**k), color="0.75", lw=0.6, zorder=0)
        x_text = band[0] * 1.6  # class letters near the long-wave end of the band
        for name, mean in ISO8608_CLASSES.items():
            ax.text(
                x_text,
                float(iso8608_psd(x_text, mean)),
                name,
                color="0.45",
                ha="left",
                va="center",
                fontsize=8,
            )
        ax.axvspan(lo, band[0], color="0.93", zorder=-1)
        ax.axvspan(band[1], hi, color="0.93", zorder=-1)
        if G0 is not None:
            ax.loglog(
                grid,
                iso8608_psd(grid, G0),
                "k--",
                lw=1.4,
                label=f"target Gd(n0) = {G0:.3g} m³ (ISO 8608 class {classify_G0(G0)}), "
                f"n0 = {N0} 1/m",
            )
        ax.set_xlim(lo, hi)
        # From a decade under class A's lower limit at the top frequency to a decade over H's
        # upper limit at the bottom one: the classes fill the plot, and a band-limited road's
        # numerically-zero tail (1e-25 m³) does not squash them into a sliver.
        ax.set_ylim(float(iso8608_psd(hi, 8e-6)) / 10, float(iso8608_psd(lo, 8e-6 * 4.0**8)) * 10)
        ax.set_xlabel("spatial frequency n (1/m)")
        ax.set_ylabel("displacement PSD Gd(n) (m³), one-sided")
    else:
        ax.set_xlabel("frequency f (Hz)")
        ax.set_ylabel("displacement PSD (m²/Hz), one-sided")
    ax.grid(True, which="both", lw=0.3, alpha=0.5)
    ax.legend(fontsize=7, loc="lower left")
    if title:
        ax.set_title(title)
    path = Path(path)
    fig.savefig(path, format="png", dpi=120)
    return path
