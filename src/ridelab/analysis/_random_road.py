"""Stationary RMS responses on an ISO 8608 random road, computed in the frequency domain.

A track's displacement PSD in time at speed V is ``Gq(f) = Gd(f/V) / V`` (one-sided,
m²/Hz; conventions of :mod:`ridelab.roads._iso8608`), ``Gd(n) = G0 (n/n0)^-2`` (the
``white-velocity``, ``harmonic`` and ``band-limited`` generators; the last two only inside
their band, zero outside) or ``G0 n0² / (n² + n_c²)`` (``filtered``, low-cut only: the ISO
line continues up to the grid's Nyquist frequency). A rear wheel reads its track's profile ``τ_i``
later, so the response of an output to track k is ``Y_k(jω) = Σ_{i on k} G_i(jω) e^{−jω τ_i}``
with ``G_i`` the per-wheel response (:func:`~ridelab.analysis.wheel_response`). With
left/right cross-spectrum ``ρ(n) Gd`` (``ρ = 0`` for independent tracks, the
isotropic-surface coherence otherwise), Parseval gives

    var(y) = ∫ ( |Y_L|² + |Y_R|² + 2 ρ Re(Y_L conj(Y_R)) ) Gq(f) df.

The road the engine integrates (``dt``)
---------------------------------------
The fast engine reads the road at its integration nodes ``dt`` apart and integrates
their linear interpolant. For the white-velocity road (built on the same grid) that
interpolant is exactly a random walk with *held* velocity, whose PSD is ``Gq · sinc²(f dt)``
at every frequency (the zero-order hold's). For the harmonic road, a sampled sinusoid's
linear interpolant keeps ``sinc²(f dt)`` of its amplitude, so the PSD is
``Gq · sinc⁴(f dt)`` in the band (images near multiples of 1/dt, above 900 Hz at 1 kHz, are
left out). The band-limited road is the ISO line itself in its band, on a grid of its own;
the engine's interpolant at ``dt`` keeps ``sinc²(f dt)`` of each amplitude again, so its PSD
is ``Gq · sinc⁴(f dt)`` in the band too (the road's images, at most 0.43 % of its velocity
variance, are left out). The filtered road is treated like the white-velocity one (its
increments are nearly independent at the step scale). ``dt=None``: the continuous road.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ridelab.analysis._frequency import linear_loop, wheel_response
from ridelab.errors import RidelabError

__all__ = ["random_road_rms"]


def random_road_rms(
    config: Any,
    controller: Any = "passive",
    *,
    outputs: Sequence[str] | None = None,
    method: str = "white-velocity",
    G0: float | None = None,
    road_class: str | None = None,
    band: tuple[float, float] = (0.011, 2.83),
    cutoff: float = 0.011,
    f_range: tuple[float, float] | None = None,
    coherence: str = "independent",
    track_width: float | None = None,
    dt: float | None = None,
    n_freqs: int = 4000,
    plant: Any = None,
    design: Any = None,
    theta_hat: float | None = None,
    use_cache: bool = True,
) -> dict[str, float]:
    """RMS of each output on a stationary random road with ``Gd(n) = G0 (n/n0)^-2``.

    Parameters
    ----------
    config, controller, plant, design, theta_hat, use_cache
        As for :func:`~ridelab.analysis.frequency_response`.
    outputs
        Output names (default all); units are those of the response times m.
    method
        The road generator (:data:`ridelab.roads.METHODS`): ``"white-velocity"`` (the
        paper's), ``"filtered"``, ``"harmonic"`` or ``"band-limited"``.
    G0, road_class
        ``Gd(n0)`` (m³) or an ISO 8608 class; neither: the paper's 256e-6 m³.
    band
        ``harmonic`` and ``band-limited``: the spatial band (m⁻¹), default ISO 8608's
        0.011–2.83; the PSD is the ISO line inside it and zero outside.
    cutoff
        ``filtered``: the cut-off spatial frequency ``n_c`` (m⁻¹).
    f_range
        Integration band (Hz) for the white-velocity and filtered roads; default 0.01 Hz to
        1 kHz, or to ``20/dt`` with ``dt`` (the hold's sinc² has decayed 400-fold). Body
        displacement diverges at low frequency on the white-velocity road (a random walk),
        so its value depends on the lower end.
    coherence
        ``"independent"`` or ``"isotropic"`` left/right tracks (``track_width`` m apart,
        default c + d).
    dt
        Step (s) at which the engine reads the road piecewise linearly (the fast engine's
        integration step, ``SimResult.info["dt"]``); None: the ideal continuous road.
    n_freqs
        Points of the log-spaced integration grid.
    track_width
        Distance (m) between the left and right tracks of an ``isotropic`` road.

    Returns
    -------
    dict
        ``{output: rms}``.

    Examples
    --------
    The passive car on the paper's random road (ISO 8608 class C, 20 m/s):

    >>> rms = random_road_rms("sun2013", "passive", outputs=["heave_acc", "deflection1"])
    >>> round(rms["heave_acc"], 2), round(rms["deflection1"] * 1000, 1)    # m/s², mm
    (0.8, ...)
    """
    from ridelab.roads import METHODS, N0, PAPER_G0, class_G0, isotropic_coherence

    if G0 is not None and road_class is not None:
        raise RidelabError(f"give G0 ({G0}) or road_class ({road_class!r}), not both")
    g0 = class_G0(road_class) if road_class is not None else (PAPER_G0 if G0 is None else G0)
    if not (np.isfinite(g0) and g0 > 0):
        raise RidelabError(f"G0 must be a finite value > 0 m^3, got {G0!r}")
    if coherence not in ("independent", "isotropic"):
        raise RidelabError(f"coherence must be 'independent' or 'isotropic', got {coherence!r}")
    loop = linear_loop(
        config, controller, plant=plant, design=design, theta_hat=theta_hat, use_cache=use_cache
    )
    car = loop.vehicle
    V = float(car.params.V)
    if method in ("harmonic", "band-limited"):
        lo, hi = band[0] * V, band[1] * V
        if dt is not None and method == "harmonic":
            hi = min(hi, 0.5 / dt)  # the generator keeps only lines below Nyquist
    elif method in ("white-velocity", "filtered"):
        lo, hi = f_range if f_range is not None else (0.01, 1000.0 if dt is None else 20.0 / dt)
    else:
        raise RidelabError(
            f"unknown random-road method {method!r}; use one of {', '.join(METHODS)}"
        )
    if not (0 < lo < hi):
        raise RidelabError(f"empty frequency band ({lo:g} .. {hi:g} Hz)")
    f = np.geomspace(lo, hi, int(n_freqs))
    names = loop.outputs if outputs is None else tuple(outputs)
    unknown = [o for o in names if o not in loop.outputs]
    if unknown:
        raise RidelabError(f"unknown output(s) {unknown}; known: {', '.join(loop.outputs)}")
    idx = [loop.outputs.index(o) for o in names]
    G = wheel_response(loop, f)[:, idx, :]  # (nf, no, m)
    delay = np.exp(-2j * np.pi * f[:, None] * np.asarray(car.corner_delay)[None, :])  # (nf, m)
    track = np.asarray(car.corner_track)
    Y = [np.sum(G[:, :, track == k] * delay[:, None, track == k], axis=2) for k in np.unique(track)]
    power = sum(np.abs(y) ** 2 for y in Y)
    if coherence == "isotropic" and len(Y) == 2:
        B = float(car.params.c + car.params.d) if track_width is None else float(track_width)
        rho = isotropic_coherence(f / V, B)
        power = power + 2.0 * rho[:, None] * np.real(Y[0] * np.conj(Y[1]))
    if method == "filtered":
        S = g0 * N0**2 * V / (f**2 + (cutoff * V) ** 2)  # one-sided m^2/Hz
    else:
        S = g0 * N0**2 * V / f**2
    if dt is not None:
        # np.sinc(x) = sin(pi x)/(pi x); the powers are explained in the module docstring.
        S = S * np.sinc(f * dt) ** (4 if method in ("harmonic", "band-limited") else 2)
    # ∫ g df = ∫ g f d(ln f): the trapezoid on the log grid resolves every decade alike.
    var = np.asarray(np.trapezoid(power * (S * f)[:, None], np.log(f), axis=0), dtype=float)
    return {name: float(np.sqrt(v)) for name, v in zip(names, var, strict=True)}
