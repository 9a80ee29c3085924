"""Bode magnitude plots of the road-to-body transmissibilities, and the ``ridelab freq``
report (PNG + CSV) built from them."""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path
from typing import Any, BinaryIO, cast

import numpy as np

__all__ = [
    "DEFAULT_PANELS",
    "FREQUENCY_FILES",
    "SENSITIVE_BAND",
    "frequency_csv",
    "plot_frequency_response",
    "write_frequency_report",
]

FREQUENCY_FILES = ("frequency_response.png", "frequency_response.csv")
"""The files :func:`write_frequency_report` writes, in the order it returns them."""

SENSITIVE_BAND = (4.0, 8.0)
"""Hz: the band where humans are most sensitive to vertical whole-body vibration (the
maximum of the ISO 2631-1 Wk weighting); shaded in the plots."""

DEFAULT_PANELS: tuple[tuple[str, str], ...] = (
    ("heave_acc", "heave"),
    ("pitch_acc", "pitch"),
    ("roll_acc", "roll"),
    ("heave_acc", "in-phase"),
    ("deflection1", "wheel1"),
    ("tyre_load1", "wheel1"),
)
"""(output, road pattern) of each panel of the default figure; panels whose output or
pattern the vehicle lacks (half and quarter cars) are left out."""

_STYLES = ("-", "--", ":", "-.")

_LABELS = {
    "heave_acc": "heave acceleration",
    "pitch_acc": "pitch acceleration",
    "roll_acc": "roll acceleration",
    "heave": "heave",
    "pitch": "pitch",
    "roll": "roll",
}


def _label(output: str) -> str:
    if output in _LABELS:
        return _LABELS[output]
    for stem, text in (
        ("deflection", "suspension deflection"),
        ("tyre_load", "dynamic tyre load"),
        ("force", "actuator force"),
    ):
        if output.startswith(stem):
            return f"{text} {output[len(stem) :]}"
    return output


def _panels(
    responses: Sequence[Any], panels: Sequence[tuple[str, str]] | None
) -> list[tuple[str, str]]:
    first = responses[0]
    wanted = DEFAULT_PANELS if panels is None else tuple(panels)
    have = [(o, i) for o, i in wanted if all(o in r.outputs and i in r.inputs for r in responses)]
    if not have:
        from ridelab.errors import RidelabError

        raise RidelabError(
            f"none of the panels {list(wanted)} is available; outputs: "
            f"{', '.join(first.outputs)}; inputs: {', '.join(first.inputs)}"
        )
    return have


def plot_frequency_response(
    responses: Sequence[Any],
    path: str | Path | BinaryIO,
    *,
    panels: Sequence[tuple[str, str]] | None = None,
    db: bool = False,
    title: str | None = None,
) -> Path | BinaryIO:
    """Save Bode magnitude plots (PNG) of one or more closed loops, one curve each.

    Parameters
    ----------
    responses
        :class:`~ridelab.analysis.FrequencyResponse` objects (one per controller) on any
        frequency grids.
    path
        Output file (PNG), or a binary file object to write the PNG into.
    panels
        ``(output, input)`` pairs, one panel each; default :data:`DEFAULT_PANELS`.
    db
        Magnitude in dB re 1 unit (``20 log10 |G|``) instead of absolute on a log axis.
    title
        Figure title.

    Returns
    -------
    pathlib.Path or file object
        ``path``.

    Notes
    -----
    Frequency axis log, 0.1–50 Hz. The shaded band is :data:`SENSITIVE_BAND`.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    responses = list(responses)
    have = _panels(responses, panels)
    ncol = min(3, len(have))
    nrow = -(-len(have) // ncol)
    # Figure + Agg canvas directly, not pyplot: no global state, no GUI backend.
    fig = Figure(figsize=(4.6 * ncol, 3.6 * nrow), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrow, ncol, squeeze=False)
    for ax, (out, inp) in zip(axes.flat, have, strict=False):
        unit = responses[0].units[out]
        ax.axvspan(*SENSITIVE_BAND, color="0.88", zorder=0, label="4–8 Hz (ISO 2631-1)")
        for k, r in enumerate(responses):
            mag = r.magnitude(out, inp)
            # Distinct dashes: closed loops often overlap (ARC on top of the ideal actuator).
            style = {"label": r.controller, "linestyle": _STYLES[k % len(_STYLES)]}
            if db:
                with np.errstate(divide="ignore"):
                    ax.semilogx(r.freqs, 20.0 * np.log10(mag), **style)
            else:
                ax.loglog(r.freqs, mag, **style)
        ax.set_xlim(0.1, 50.0)
        ax.set_xlabel("frequency (Hz)")
        ax.set_ylabel(f"|G| (dB re 1 {unit})" if db else f"|G| ({unit})")
        pattern = responses[0].patterns[inp].description
        ax.set_title(f"{_label(out)} / road '{inp}'\n({pattern})", fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
    for ax in list(axes.flat)[len(have) :]:
        ax.set_visible(False)
    axes.flat[0].legend(fontsize=8, loc="best")
    fig.suptitle(
        title
        or "Road-to-body transmissibility (per m of road input); shaded: 4–8 Hz, where "
        "humans are most sensitive to vertical vibration (ISO 2631-1)",
        fontsize=10,
    )
    # a file object is anything with write(); anything else names a file
    target = cast(BinaryIO, path) if hasattr(path, "write") else Path(path)
    fig.savefig(target, format="png", dpi=110)
    return target


def frequency_csv(responses: Sequence[Any], panels: Sequence[tuple[str, str]] | None = None) -> str:
    """The plotted magnitudes as CSV text: ``freq_hz`` then one column per (controller,
    output, input), named ``"<controller>:<output>/<input> [<unit>]"``. All responses must
    share one frequency grid."""
    responses = list(responses)
    have = _panels(responses, panels)
    f = responses[0].freqs
    for r in responses[1:]:
        if r.freqs.shape != f.shape or not np.allclose(r.freqs, f):
            from ridelab.errors import RidelabError

            raise RidelabError("frequency_csv needs responses on one frequency grid")
    names = ["freq_hz"]
    cols = [f]
    for r in responses:
        for out, inp in have:
            names.append(f"{r.controller}:{out}/{inp} [{r.units[out]}]")
            cols.append(r.magnitude(out, inp))
    buf = io.StringIO()
    buf.write(",".join(names) + "\n")
    np.savetxt(buf, np.column_stack(cols), delimiter=",", fmt="%.10g")
    return buf.getvalue()


def write_frequency_report(
    config: Any,
    out_dir: str | Path,
    *,
    controllers: Sequence[str] = ("passive", "ideal", "arc"),
    freqs: np.ndarray | Sequence[float] | None = None,
) -> list[Path]:
    """Compute the frequency responses of ``controllers`` and write them to ``out_dir``.

    Files (each written atomically, after everything is computed):
    ``frequency_response.png`` (:func:`plot_frequency_response`, default panels) and
    ``frequency_response.csv`` (:func:`frequency_csv`).

    Parameters
    ----------
    config
        Design model (Config, preset name or TOML path).
    out_dir
        Output directory (created if needed).
    controllers
        Controller names, one curve each.
    freqs
        Frequencies (Hz); default 400 log-spaced points 0.1–50 Hz.

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    from ridelab._files import atomic_write, atomic_write_text, prepare_out_dir
    from ridelab.analysis import frequency_response
    from ridelab.errors import RidelabError

    if not controllers:
        raise RidelabError("write_frequency_report needs at least one controller")
    responses = [frequency_response(config, c, freqs=freqs) for c in controllers]
    csv_text = frequency_csv(responses)
    png = io.BytesIO()
    plot_frequency_response(responses, png)
    out = prepare_out_dir(out_dir)
    data = png.getvalue()

    def write_png(p: Path) -> None:
        p.write_bytes(data)

    png_name, csv_name = FREQUENCY_FILES
    return [atomic_write(out / png_name, write_png), atomic_write_text(out / csv_name, csv_text)]
