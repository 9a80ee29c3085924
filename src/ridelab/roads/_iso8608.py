"""ISO 8608 road classes, the target displacement PSD, the left/right coherence model and
the spectral estimates used to check generated roads.

Conventions (used everywhere in :mod:`ridelab.roads`)
-----------------------------------------------------
* Spatial frequency ``n`` in cycles per metre (m⁻¹); reference ``n0 = 0.1 m⁻¹``.
* PSDs are **one-sided**: ``∫_0^∞ Gd(n) dn`` is the profile's variance (m²), so ``Gd`` is in
  m²/(m⁻¹) = m³. In time at speed V, ``Gq(f) = Gd(f/V) / V`` (m²/Hz) and the road velocity
  has ``Gv(f) = (2 pi f)² Gq(f)``; for ``Gd = G0 (n/n0)^-2`` that is flat,
  ``Gv = 4 pi² n0² G0 V`` (m²/s²/Hz).
* ISO 8608 classes A–H are given by their **geometric mean** ``Gd(n0) = 16e-6 · 4^k`` m³
  (k = 0 for A … 7 for H) with waviness 2; a class spans a factor 2 either side of its mean
  (e.g. C: 128e-6 … 512e-6 m³). Simulations use the mean; some tools wrongly use the upper
  limit, which is 6 dB rougher.

The paper (spec Sec. 5) uses ``G0 = 256e-6 m³`` and calls it "grade D (poor)" citing ISO 2631.
In ISO 8608, 256e-6 m³ is the geometric mean of class **C** (D is 1024e-6 m³). ridelab keeps
the paper's number as the replication default (:data:`PAPER_G0`) and names it class C.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from ridelab.errors import RoadError

__all__ = [
    "ISO8608_BAND",
    "ISO8608_CLASSES",
    "N0",
    "PAPER_G0",
    "class_G0",
    "class_limits",
    "classify_G0",
    "fit_psd",
    "iso8608_psd",
    "isotropic_coherence",
    "log_band_average",
    "profile_psd",
]

N0 = 0.1
"""Reference spatial frequency of ISO 8608 (m⁻¹)."""

ISO8608_BAND = (0.011, 2.83)
"""Spatial-frequency band of ISO 8608 classification (m⁻¹): wavelengths 91 m … 0.35 m."""

ISO8608_CLASSES: dict[str, float] = {name: 16e-6 * 4.0**k for k, name in enumerate("ABCDEFGH")}
"""Geometric-mean ``Gd(n0)`` (m³) of each ISO 8608 class, A (very good) … H (very poor)."""

PAPER_G0 = 256e-6
"""The paper's ``Gq(n0)`` (m³), the replication default. ISO 8608 class C's geometric mean;
the paper's label "grade D" is a mislabel (see the module docstring)."""


def class_G0(name: str) -> float:
    """Geometric-mean ``Gd(n0)`` (m³) of ISO 8608 class ``name`` ("A" … "H", any case).

    Parameters
    ----------
    name
        ISO 8608 class, ``"A"`` ... ``"H"``.

    Examples
    --------
    >>> class_G0("C")
    0.000256
    """
    key = str(name).strip().upper()
    if key not in ISO8608_CLASSES:
        raise RoadError(
            f"unknown ISO 8608 road class {name!r}; use one of {', '.join(ISO8608_CLASSES)}"
        )
    return ISO8608_CLASSES[key]


def class_limits(name: str) -> tuple[float, float]:
    """Lower and upper ``Gd(n0)`` (m³) of ISO 8608 class ``name``: half and twice its mean.

    ISO 8608 leaves class A open below and H open above; the factor-2 limits are returned
    for them too, which is what plots and :func:`classify_G0` use.

    Parameters
    ----------
    name
        ISO 8608 class, ``"A"`` ... ``"H"``.

    Examples
    --------
    >>> class_limits("C")      # m³
    (0.000128, 0.000512)
    """
    g = class_G0(name)
    return g / 2.0, g * 2.0


def classify_G0(G0: float) -> str:
    """The ISO 8608 class whose band ``[mean/2, 2 mean)`` holds ``G0`` (m³).

    Values below A's band are reported as "A" and above H's as "H" (ISO 8608's open ends).

    Parameters
    ----------
    G0
        PSD level ``Gd(n0)`` (m³), finite and > 0.

    Examples
    --------
    >>> classify_G0(256e-6), classify_G0(1024e-6)
    ('C', 'D')
    """
    if not (math.isfinite(G0) and G0 > 0):
        raise RoadError(f"G0 must be a finite positive PSD level (m^3), got {G0}")
    k = math.floor(math.log(G0 / 8e-6, 4.0))  # 8e-6 = lower limit of A
    return "ABCDEFGH"[min(max(k, 0), 7)]


def iso8608_psd(n: ArrayLike, G0: float, waviness: float = 2.0) -> np.ndarray:
    """ISO 8608 displacement PSD ``Gd(n) = G0 (n / n0)^-w`` (m³, one-sided) at n (m⁻¹).

    Parameters
    ----------
    n
        Spatial frequencies (m⁻¹), any shape, ``> 0``.
    G0
        Level ``Gd(n0)`` at ``n0 = 0.1 m⁻¹`` (m³).
    waviness
        Exponent ``w`` (dimensionless); ISO 8608 uses 2.

    Examples
    --------
    >>> iso8608_psd([0.1, 1.0], class_G0("C")).tolist()     # m³: a decade down, 100x less
    [0.000256, 2.56e-06]
    """
    return G0 * (np.asarray(n, dtype=float) / N0) ** (-waviness)


def isotropic_coherence(n: np.ndarray, track_width: float) -> np.ndarray:
    """Left/right coherence of an isotropic road surface with waviness 2 (dimensionless).

    ``rho(n) = z K1(z)``, ``z = 2 pi n B``, with ``B`` the lateral distance between the
    wheel tracks (m) and ``K1`` the modified Bessel function of the second kind.

    ``rho`` is the cross-spectrum of the two tracks divided by their (equal) auto-spectrum;
    it is real because an isotropic surface is symmetric. The magnitude-squared coherence
    that :func:`scipy.signal.coherence` estimates is ``rho²``. ``rho(0) = 1`` (long waves are
    common to both tracks) and it falls to 0.5 at ``n ≈ 0.20 / B`` (0.13 m⁻¹, a 7.5 m wavelength,
    for B = 1.5 m).

    Derivation: an isotropic surface is described by one 2-D spectrum ``S(|k|)`` (Dodds &
    Robson 1973, J. Sound Vib. 31(2):175-183; Kamash & Robson 1978, J. Sound Vib.
    57(1):89-100). A track's 1-D PSD is ``G(n) = ∫ S(sqrt(n² + m²)) dm`` and the cross-spectrum
    of two tracks ``B`` apart is ``∫ S(sqrt(n² + m²)) cos(2 pi m B) dm``. ``G ∝ n^-2`` requires
    ``S ∝ |k|^-3``, and the ratio of the two integrals is ``z K1(z)`` (Gradshteyn & Ryzhik
    3.771.2). The test suite checks this against the integrals by quadrature. Measured roads
    are usually *less* coherent at long wavelengths than isotropy predicts (Bogsjö 2007,
    Veh. Syst. Dyn. 45(suppl.)); it is the textbook model, not a universal one.

    Parameters
    ----------
    n
        Spatial frequencies (m⁻¹), any shape, ``n >= 0``.
    track_width
        Distance between the left and right wheel tracks ``B`` (m), ``> 0``.

    Returns
    -------
    numpy.ndarray
        ``rho(n)``, same shape as ``n``, in ``(0, 1]``.

    Examples
    --------
    >>> isotropic_coherence(np.array([0.0, 0.2 / 1.5]), track_width=1.5).round(2).tolist()
    [1.0, 0.5]
    """
    from scipy.special import k1

    z = 2.0 * np.pi * np.asarray(n, dtype=float) * track_width
    out = np.ones_like(z)
    pos = z > 0
    # k1 overflows nowhere for z > 0; z*K1(z) -> 1 as z -> 0, so z = 0 is set to 1 exactly.
    out[pos] = z[pos] * k1(z[pos])
    return out


def profile_psd(
    z: np.ndarray, dx: float, *, nperseg: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """One-sided displacement PSD of a sampled profile by Welch's method.

    Hann window, 50 % overlap, linear detrend per segment (so integrated-white-noise roads,
    whose level wanders, do not leak their trend into the estimate).

    Parameters
    ----------
    z
        Profile elevations (m), shape ``(N,)``, equally spaced ``dx`` apart.
    dx
        Sample spacing (m); for a road sampled in time, ``V * dt``.
    nperseg
        Segment length (samples). Default: the largest power of two ``<= N/8`` (at least
        about 16 averages), capped at 2**16 and raised to ``min(N, 256)``.

    Returns
    -------
    n, Gd
        Spatial frequencies (m⁻¹) and PSD (m³), both shape ``(nperseg // 2 + 1,)``.

    Examples
    --------
    A class C profile, 3.3 km sampled every 5 cm, measured back:

    >>> from ridelab.roads import generate_tracks
    >>> z = generate_tracks("harmonic", 2**16, 0.05, G0=class_G0("C"), n_tracks=1,
    ...                     rng=np.random.default_rng(1))[0]
    >>> n, G = profile_psd(z, dx=0.05)
    >>> n.shape, classify_G0(fit_psd(n, G, (0.05, 2.0))[1])
    ((4097,), 'C')
    """
    from scipy.signal import welch

    z = np.asarray(z, dtype=float)
    if nperseg is None:
        nperseg = 2 ** max(int(math.log2(max(z.size // 8, 1))), 0)
        nperseg = min(max(nperseg, min(z.size, 256)), 2**16)
    n, G = welch(z, fs=1.0 / dx, window="hann", nperseg=nperseg, detrend="linear")
    return n, G


def fit_psd(
    n: np.ndarray, G: np.ndarray, band: tuple[float, float], *, per_decade: int = 10
) -> tuple[float, float]:
    """Fit ``G = G0 (n/n0)^slope`` to a PSD over ``band`` (m⁻¹); return ``(slope, G0)``.

    Welch bins are linearly spaced, so a plain least-squares fit in log-log would be ruled
    by the high-frequency end. The bins are therefore first averaged in ``per_decade``
    logarithmic bands (power averaged, then logged) and the fit weights every band equally.

    Parameters
    ----------
    n
        Spatial frequencies (m⁻¹) of the PSD bins.
    G
        PSD (m³), same shape as ``n``.
    band
        ``(low, high)`` spatial frequencies (m⁻¹) of the fit.
    per_decade
        Logarithmic bands per decade.

    Returns
    -------
    slope
        Fitted log-log slope (``-waviness``); ISO 8608 roads have -2.
    G0
        Fitted level at ``n0 = 0.1 m⁻¹`` (m³), extrapolated if ``n0`` is outside ``band``.

    Examples
    --------
    >>> n = np.linspace(0.01, 3.0, 300)
    >>> slope, G0 = fit_psd(n, iso8608_psd(n, 1e-3), (0.05, 2.0))
    >>> round(slope, 1), round(G0 / 1e-3, 1)     # band averaging biases them by a few %
    (-2.0, 1.0)
    """
    centres, levels = log_band_average(n, G, band, per_decade=per_decade)
    slope, intercept = np.polyfit(np.log10(centres / N0), np.log10(levels), 1)
    return float(slope), float(10.0**intercept)


def log_band_average(
    n: np.ndarray, G: np.ndarray, band: tuple[float, float], *, per_decade: int = 10
) -> tuple[np.ndarray, np.ndarray]:
    """Average PSD bins ``G(n)`` in logarithmic bands across ``band`` (m⁻¹).

    Returns the geometric band centres (m⁻¹) and the mean PSD in each non-empty band.
    """
    lo, hi = band
    n_bands = max(round(per_decade * math.log10(hi / lo)), 1)
    edges = np.geomspace(lo, hi, n_bands + 1)
    idx = np.searchsorted(edges, n, side="right") - 1
    keep = (idx >= 0) & (idx < n_bands) & (n > 0)
    counts = np.bincount(idx[keep], minlength=n_bands)
    sums = np.bincount(idx[keep], weights=G[keep], minlength=n_bands)
    full = counts > 0
    centres = np.sqrt(edges[:-1] * edges[1:])[full]
    return centres, sums[full] / counts[full]
