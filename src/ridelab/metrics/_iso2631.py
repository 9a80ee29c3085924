"""ISO 2631-1 whole-body vibration: Wk and We frequency weightings, a_w, VDV, MTVV, crest
factor and the comfort-reaction scale of Annex C.

Weighting filters (ISO 2631-1:1997 Annex A; parameters as repeated in ISO 8041)
--------------------------------------------------------------------------------
Each weighting is a cascade of second-order analogue sections in ``s`` (rad/s):

* band limiting, high-pass ``s² / (s² + √2 ω1 s + ω1²)`` and low-pass
  ``ω2² / (s² + √2 ω2 s + ω2²)`` (Butterworth);
* acceleration-velocity transition ``(ω4²/ω3)(s + ω3) / (s² + (ω4/Q4) s + ω4²)``
  (acceleration-proportional below f4, velocity-proportional above);
* upward step ``(s² + (ω5/Q5) s + ω5²) / (s² + (ω6/Q6) s + ω6²)`` (the standard writes it
  as ``(1 + s/(Q5 ω5) + s²/ω5²)/(1 + s/(Q6 ω6) + s²/ω6²) · (ω5/ω6)²``, the same function).

=========  ====  ====  ====  ====  ====  ====  ====  ====  ====
weighting   f1    f2    f3    f4    Q4    f5    Q5    f6    Q6
=========  ====  ====  ====  ====  ====  ====  ====  ====  ====
Wk          0.4   100  12.5  12.5  0.63  2.37  0.91  3.35  0.91
We          0.4   100   1.0   1.0  0.63   –     –     –     –
=========  ====  ====  ====  ====  ====  ====  ====  ====  ====

Wk weights vertical (z) acceleration at the seat (m/s² → m/s²); We weights rotational
acceleration (rad/s² → rad/s²).

Digital realisation
-------------------
Each section is mapped by the bilinear transform **prewarped at its own characteristic
frequency** (f1 for the high-pass, f2 for the low-pass, f4 for the a-v transition, √(f5 f6)
for the step; capped at fs/4 for coarse grids): ``s = ω_p / tan(ω_p / (2 fs)) · (z-1)/(z+1)``.
Each section's response is then exact at DC, at its corner and (high-pass) at high
frequency, and the warping of the cascade's shape is second order in ``f/fs``. At fs = 1 kHz
the realised Wk and We differ from the analogue ones by at most 0.13 dB from 0.1 Hz to
80 Hz (plain bilinear: 0.30 dB at 80 Hz; matched-z: 0.29–0.59 dB), eight times inside the
±1 dB (+12 %/−11 %) that ISO 8041 allows a weighting realisation. The remaining error is
the zeros the bilinear map places at Nyquist for the strictly proper sections, which no
per-section prewarp removes; it shrinks as ``(f/fs)²``. (The ±1 dB is ISO 8041's limit for
a weighting's realisation inside its frequency range, as the implementer knows it; the
standard itself was not at hand.) :func:`weighting_error_db`
reports it for any rate, and the comfort metrics record it.

Evaluation quantities (ISO 2631-1 clauses 6.1, 6.3)
---------------------------------------------------
``a_w = (1/T ∫ a_w(t)² dt)^½`` (RMS), crest factor ``max|a_w(t)| / a_w``,
``VDV = (∫ a_w(t)⁴ dt)^¼`` (m/s^1.75), MTVV the largest 1 s running RMS. The basic RMS
method is adequate when the crest factor is ≤ 9, MTVV/a_w ≤ 1.5 and VDV/(a_w T^¼) ≤ 1.75.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Any

import numpy as np
from numba import njit

from ridelab._weightings import (
    _TWO_PI,
    WEIGHTINGS,
    Weighting,
    weighting_response,
    weighting_sections,
)
from ridelab.metrics._stats import vibration_stats

__all__ = [
    "COMFORT_REACTIONS",
    "SEAT_ROTATION_FACTORS",
    "WEIGHTINGS",
    "Weighting",
    "a_w",
    "comfort_reaction",
    "crest_factor",
    "mtvv",
    "vdv",
    "vibration_summaries",
    "vibration_summary",
    "weight",
    "weighting_error_db",
    "weighting_response",
    "weighting_sections",
    "weighting_sos",
    "weighting_valid_to_hz",
]

SEAT_ROTATION_FACTORS = {"roll": 0.63, "pitch": 0.40}
"""Multiplying factors k (m/rad) of the rotational axes at the seat surface for comfort
(ISO 2631-1 clause 8.2.2: rx 0.63, ry 0.40), used in the point vibration total value
``a_v = (a_wz² + (k_rx a_wrx)² + (k_ry a_wry)²)^½``. Quoted from the standard's text as
remembered by the implementer; no copy of ISO 2631-1 was at hand to check them."""

COMFORT_REACTIONS: tuple[tuple[float, float, str], ...] = (
    (0.0, 0.315, "not uncomfortable"),
    (0.315, 0.63, "a little uncomfortable"),
    (0.5, 1.0, "fairly uncomfortable"),
    (0.8, 1.6, "uncomfortable"),
    (1.25, 2.5, "very uncomfortable"),
    (2.0, math.inf, "extremely uncomfortable"),
)
"""ISO 2631-1 Annex C.2.3: approximate reactions to overall vibration total values (m/s²)
in public transport. The ranges overlap on purpose (the standard's own table). As for
:data:`SEAT_ROTATION_FACTORS`, transcribed without a copy of the standard at hand."""


def _fs_key(fs: float) -> float:
    fs = float(fs)
    if not (math.isfinite(fs) and fs > 0):
        from ridelab.errors import RidelabError

        raise RidelabError(f"sample rate fs must be a finite number > 0 Hz, got {fs!r}")
    # Runs with output_dt = 1e-3 give fs = 1000.0000000001 from t[1] - t[0]; one design each.
    return float(f"{fs:.9g}")


def _bilinear(b: np.ndarray, a: np.ndarray, fs: float) -> tuple[np.ndarray, np.ndarray]:
    """The bilinear map ``s = 2 fs (z - 1) / (z + 1)`` of ``b(s) / a(s)`` (coefficients
    highest power first), normalised to ``a[0] = 1``: the arithmetic of
    ``scipy.signal.bilinear`` (1.17), written here so that scoring a run does not import
    ``scipy.signal`` (a third of a second in each process; ``tests/test_metrics.py``
    compares the two)."""
    from numpy.polynomial import Polynomial

    b = np.trim_zeros(np.atleast_1d(np.asarray(b, dtype=float)), "f")
    a = np.trim_zeros(np.atleast_1d(np.asarray(a, dtype=float)), "f")
    fac = np.sqrt(fs * 2)
    zp1 = Polynomial((+1, 1)) / fac  # (z + 1) / fac, lowest power first
    zm1 = Polynomial((-1, 1)) * fac  # (z - 1) * fac
    n = max(len(a), len(b)) - 1
    num: Any = sum(b_ * zp1 ** (n - q) * zm1**q for q, b_ in enumerate(b[::-1]))
    den: Any = sum(a_ * zp1 ** (n - p) * zm1**p for p, a_ in enumerate(a[::-1]))
    bz, az = num.coef[::-1].copy(), np.trim_zeros(den.coef[::-1].copy(), "f")
    return bz / az[0], az / az[0]


@njit(cache=True, nogil=True)
def _sosfilt_rows(sos: np.ndarray, x: np.ndarray) -> None:
    """Filter each row of ``x`` (C-contiguous, in place) by the sections ``sos`` from rest:
    direct form II transposed, the operations of ``scipy.signal.sosfilt`` in its order."""
    n_sec = sos.shape[0]
    zi = np.zeros((n_sec, 2))
    for i in range(x.shape[0]):
        zi[:, :] = 0.0
        for n in range(x.shape[1]):
            x_cur = x[i, n]
            for s in range(n_sec):
                x_new = sos[s, 0] * x_cur + zi[s, 0]
                zi[s, 0] = sos[s, 1] * x_cur - sos[s, 4] * x_new + zi[s, 1]
                zi[s, 1] = sos[s, 2] * x_cur - sos[s, 5] * x_new
                x_cur = x_new
            x[i, n] = x_cur


def sos_filter(sos: np.ndarray, a: np.ndarray, axis: int = -1) -> np.ndarray:
    """``a`` filtered along ``axis`` by the second-order sections ``sos`` (rows ``[b0, b1,
    b2, 1, a1, a2]``) from a zero state, as ``scipy.signal.sosfilt(sos, a, axis)``.

    Examples
    --------
    A one-pole average ``y[n] = (x[n] + y[n-1]) / 2`` of a step:

    >>> sos = np.array([[0.5, 0.0, 0.0, 1.0, -0.5, 0.0]])
    >>> sos_filter(sos, np.ones(4)).tolist()
    [0.5, 0.75, 0.875, 0.9375]
    """
    sos = np.ascontiguousarray(sos, dtype=float)
    x = np.moveaxis(np.asarray(a, dtype=float), axis, -1)
    if x.size == 0:
        return np.moveaxis(x.copy(), -1, axis)
    shape = x.shape
    rows = np.array(x.reshape(-1, shape[-1]), order="C")  # a copy: filtered in place
    _sosfilt_rows(sos, rows)
    return np.moveaxis(rows.reshape(shape), -1, axis)


@lru_cache(maxsize=64)
def _sos(name: str, fs: float) -> np.ndarray:
    rows = []
    for b, a, fc in weighting_sections(name):
        fp = min(fc, 0.25 * fs)
        wp = _TWO_PI * fp
        k = wp / math.tan(wp / (2.0 * fs))  # s = k (z - 1)/(z + 1), exact at fp
        bz, az = _bilinear(b, a, fs=k / 2.0)
        bz = np.concatenate([np.zeros(3 - len(bz)), bz])
        rows.append(np.concatenate([bz / az[0], az / az[0]]))
    sos = np.array(rows)
    sos.setflags(write=False)  # shared by every caller through the cache
    return sos


def weighting_sos(name: str, fs: float) -> np.ndarray:
    """Digital weighting ``name`` at sample rate ``fs`` (Hz) as second-order sections.

    See the module docstring for the method. The design is cached per (name, fs); each
    call returns a fresh copy (the cached one is shared by every caller).

    Parameters
    ----------
    name
        ``"Wk"`` or ``"We"`` (:data:`WEIGHTINGS`).
    fs
        Sample rate (Hz).

    Returns
    -------
    numpy.ndarray
        Shape ``(n_sections, 6)``, rows ``[b0, b1, b2, 1, a1, a2]`` as
        :func:`scipy.signal.sosfilt` takes them.

    Examples
    --------
    >>> sos = weighting_sos("Wk", 1000.0)
    >>> sos.shape, sos[:, 3].tolist()
    ((4, 6), [1.0, 1.0, 1.0, 1.0])
    """
    return _sos(name, _fs_key(fs)).copy()


def _sos_response(sos: np.ndarray, f: np.ndarray, fs: float) -> np.ndarray:
    """The complex response of the sections ``sos`` at frequencies ``f`` (Hz)."""
    zm1 = np.exp(-1j * (_TWO_PI * f / fs))  # z^-1 on the unit circle
    h = np.ones_like(zm1)
    for b0, b1, b2, a0, a1, a2 in sos:
        h = h * ((b0 + zm1 * (b1 + zm1 * b2)) / (a0 + zm1 * (a1 + zm1 * a2)))
    return h


@lru_cache(maxsize=64)
def _error_curve(name: str, fs: float, f_lo: float, f_hi: float) -> tuple[np.ndarray, np.ndarray]:
    f = np.geomspace(f_lo, f_hi, 400)
    hd = _sos_response(_sos(name, fs), f, fs)
    err = np.abs(20.0 * np.log10(np.abs(hd) / np.abs(weighting_response(name, f))))
    return f, err


def _error_db(name: str, fs: float, f_lo: float, f_hi: float) -> float:
    return float(np.max(_error_curve(name, fs, f_lo, f_hi)[1]))


def weighting_error_db(name: str, fs: float, f_max: float = 80.0, f_min: float = 0.1) -> float:
    """Largest magnitude error (dB) of the digital weighting against the analogue one.

    Over ``f_min .. min(f_max, 0.45 fs)`` Hz (above 0.45 fs the digital filter cannot follow
    the analogue one at all). 0.13 dB for Wk and We at 1 kHz up to 80 Hz.

    Parameters
    ----------
    name
        ``"Wk"`` or ``"We"`` (:data:`WEIGHTINGS`).
    fs
        Sample rate (Hz).
    f_max, f_min
        Band compared (Hz).

    Examples
    --------
    >>> bool(weighting_error_db("Wk", 1000.0) < 0.15)      # dB
    True
    """
    fs = _fs_key(fs)
    return _error_db(name, fs, float(f_min), float(min(f_max, 0.45 * fs)))


def weighting_valid_to_hz(name: str, fs: float, tol_db: float = 1.0, f_max: float = 80.0) -> float:
    """Highest frequency (Hz, at most ``f_max``) up to which the digital weighting stays
    within ``tol_db`` of the analogue one (default the ±1 dB of ISO 8041).

    80 Hz at fs >= 500 Hz for Wk and We; on coarser grids, where the 100 Hz band limit lies
    beyond Nyquist, less (38 Hz for Wk at fs = 200 Hz).

    Parameters
    ----------
    name
        ``"Wk"`` or ``"We"`` (:data:`WEIGHTINGS`).
    fs
        Sample rate (Hz).
    tol_db
        Allowed magnitude error (dB).
    f_max
        Highest frequency considered (Hz).

    Examples
    --------
    >>> weighting_valid_to_hz("Wk", 1000.0), round(weighting_valid_to_hz("Wk", 200.0))   # Hz
    (80.0, 38)
    """
    fs = _fs_key(fs)
    f, err = _error_curve(name, fs, 0.1, float(min(f_max, 0.45 * fs)))
    bad = np.flatnonzero(err > tol_db)
    return float(f[-1] if bad.size == 0 else (f[bad[0] - 1] if bad[0] > 0 else 0.0))


def weight(a: np.ndarray, fs: float, name: str = "Wk", axis: int = 0) -> np.ndarray:
    """Frequency-weighted signal: ``a`` filtered by weighting ``name`` along ``axis``.

    Parameters
    ----------
    a
        Acceleration samples (m/s² for Wk, rad/s² for We), uniform at ``fs``; any shape.
    fs
        Sample rate (Hz).
    name
        ``"Wk"`` or ``"We"``.
    axis
        The time axis of ``a``.

    Returns
    -------
    numpy.ndarray
        Same shape and unit as ``a``; the filter starts at rest (zero initial state), which
        is consistent with a run that starts at rest.

    Examples
    --------
    Wk passes 5 Hz almost unchanged (gain 1.04):

    >>> t = np.arange(0, 10.0, 1e-3)                 # s, at 1 kHz
    >>> a = np.sin(2 * np.pi * 5 * t)               # m/s², 5 Hz
    >>> aw = weight(a, 1000.0, "Wk")
    >>> aw.shape, round(float(a_w(aw)), 2)           # m/s²; 0.71 unweighted
    ((10000,), 0.73)
    """
    return sos_filter(_sos(name, _fs_key(fs)), a, axis=axis)


def _duration(n: int, fs: float) -> float:
    return max(n - 1, 1) / fs


def a_w(aw: np.ndarray, axis: int = 0) -> np.ndarray:
    """RMS of a weighted signal over ``axis`` (same unit): ``(1/T ∫ a_w² dt)^½``.

    The mean of the samples' squares (rectangle rule), which for a uniformly sampled record
    is the definition's discrete form.

    Parameters
    ----------
    aw
        Weighted acceleration (m/s² or rad/s²), uniform in time along ``axis``.
    axis
        The time axis.

    Examples
    --------
    >>> t = np.arange(0, 10.0, 1e-3)                 # s, at 1 kHz
    >>> a = np.sin(2 * np.pi * 5 * t)               # m/s², 5 Hz
    >>> round(float(a_w(a)), 4)                 # A / sqrt(2)
    0.7071
    """
    aw = np.asarray(aw, dtype=float)
    return np.sqrt(np.mean(aw * aw, axis=axis))


def vdv(aw: np.ndarray, fs: float, axis: int = 0) -> np.ndarray:
    """Vibration dose value ``(∫ a_w⁴ dt)^¼`` (m/s^1.75 for m/s² input) over ``axis``.

    The integral is the rectangle rule ``Σ a_k⁴ / fs``, consistent with :func:`a_w`.

    Parameters
    ----------
    aw
        Weighted acceleration (m/s² or rad/s²), uniform in time along ``axis``.
    fs
        Sample rate (Hz).
    axis
        The time axis.

    Examples
    --------
    A sinusoid of amplitude A over a whole number of half periods T has
    ``VDV = A (3T/8)^¼``:

    >>> t = np.arange(0, 10.0, 1e-3)
    >>> round(float(vdv(2.0 * np.sin(2 * np.pi * 5 * t), 1000.0)), 4)
    2.7832
    """
    aw = np.asarray(aw, dtype=float)
    a2 = aw * aw
    return np.sum(a2 * a2, axis=axis) ** 0.25 / fs**0.25


def crest_factor(
    aw: np.ndarray, axis: int = 0, *, rms: np.ndarray | float | None = None
) -> np.ndarray:
    """``max|a_w(t)| / a_w`` (dimensionless); 0 for an all-zero signal.

    Parameters
    ----------
    aw
        Weighted acceleration (m/s² or rad/s²), uniform in time along ``axis``.
    axis
        The time axis.
    rms
        ``a_w(aw, axis)`` where the caller has it already; computed here when None.

    Examples
    --------
    >>> t = np.arange(0, 10.0, 1e-3)                 # s, at 1 kHz
    >>> a = np.sin(2 * np.pi * 5 * t)               # m/s², 5 Hz
    >>> round(float(crest_factor(a)), 4)           # sqrt(2) for a sinusoid
    1.4142
    >>> a[5000] = 10.0                              # one shock
    >>> round(float(crest_factor(a)), 1)
    14.0
    """
    aw = np.asarray(aw, dtype=float)
    rms = a_w(aw, axis=axis) if rms is None else np.asarray(rms, dtype=float)
    pk = np.max(np.abs(aw), axis=axis)
    return np.divide(pk, rms, out=np.zeros_like(rms), where=rms > 0)


def mtvv(aw: np.ndarray, fs: float, tau: float = 1.0, axis: int = 0) -> np.ndarray:
    """Maximum transient vibration value: the largest running RMS over windows of ``tau`` s.

    Linear (rectangular-window) integration, ISO 2631-1 eq. (3); records shorter than
    ``tau`` give their overall RMS.

    Parameters
    ----------
    aw
        Weighted acceleration (m/s² or rad/s²), uniform in time along ``axis``.
    fs
        Sample rate (Hz).
    tau
        Integration window (s); ISO 2631-1 uses 1 s.
    axis
        The time axis.

    Examples
    --------
    >>> t = np.arange(0, 10.0, 1e-3)                 # s, at 1 kHz
    >>> a = np.sin(2 * np.pi * 5 * t)               # m/s², 5 Hz
    >>> round(float(mtvv(a, 1000.0)), 4)            # steady: MTVV = a_w
    0.7071
    >>> a[5000] = 10.0
    >>> round(float(mtvv(a, 1000.0, tau=1.0)), 3)   # the 1 s window with the shock
    0.775
    """
    aw = np.moveaxis(np.asarray(aw, dtype=float), axis, 0)
    n = aw.shape[0]
    k = max(1, min(n, round(tau * fs)))
    # window sums C[j+k] - C[j] of the running sum C = [0, cumsum]: the first is cs[k-1]
    # itself, the others cs[k:] - cs[:-k]; the largest is divided by k once (division is
    # monotonic, so this is the largest of the window means, to the bit)
    cs = np.cumsum(aw * aw, axis=0)
    largest = cs[k - 1] if k == n else np.maximum(cs[k - 1], np.max(cs[k:] - cs[:-k], axis=0))
    return np.sqrt(np.maximum(largest / k, 0.0))


def comfort_reaction(value: float) -> str:
    """The ISO 2631-1 Annex C.2.3 reaction(s) for an overall vibration value (m/s²).

    Where the standard's ranges overlap both labels are given, joined by " / ".

    Parameters
    ----------
    value
        Overall vibration total value a_v (m/s²), ``>= 0``.

    Examples
    --------
    >>> comfort_reaction(0.2), comfort_reaction(0.55)
    ('not uncomfortable', 'a little uncomfortable / fairly uncomfortable')
    """
    v = float(value)
    if not math.isfinite(v) or v < 0:
        from ridelab.errors import RidelabError

        raise RidelabError(f"a vibration value must be a finite number >= 0 m/s^2, got {value!r}")
    # Ranges are [lo, hi): a value on a boundary belongs to the range it opens.
    labels = [name for lo, hi, name in COMFORT_REACTIONS if lo <= v < hi]
    return " / ".join(labels)


def vibration_summary(aw: np.ndarray, fs: float) -> dict[str, float]:
    """a_w, VDV, MTVV, crest factor and the basic-method checks of one weighted signal.

    Parameters
    ----------
    aw
        Weighted acceleration (N,), uniform at ``fs`` (Hz).
    fs
        Sample rate (Hz).

    Returns
    -------
    dict
        ``a_w`` (RMS), ``vdv``, ``mtvv``, ``crest_factor``, ``mtvv_ratio`` (MTVV/a_w),
        ``vdv_ratio`` (VDV/(a_w T^¼)) and ``basic_method_ok`` (crest ≤ 9, MTVV ratio ≤ 1.5,
        VDV ratio ≤ 1.75: the RMS alone describes the signal, ISO 2631-1 clause 6.3.3).

    Examples
    --------
    >>> t = np.arange(0, 10.0, 1e-3)                 # s, at 1 kHz
    >>> a = np.sin(2 * np.pi * 5 * t)               # m/s², 5 Hz
    >>> s = vibration_summary(a, 1000.0)
    >>> round(s["a_w"], 4), round(s["crest_factor"], 4), s["basic_method_ok"]
    (0.7071, 1.4142, True)
    """
    aw = np.asarray(aw, dtype=float)
    return vibration_summaries(aw.reshape(1, -1), fs)[0]


def vibration_summaries(rows: np.ndarray, fs: float, tau: float = 1.0) -> list[dict[str, Any]]:
    """:func:`vibration_summary` of each row of ``rows`` ``(k, N)``, from one compiled pass
    over them (:func:`ridelab.metrics._stats.vibration_stats`): :func:`a_w`, :func:`vdv`,
    :func:`mtvv` (over ``tau`` s) and :func:`crest_factor` by their definitions, the sums
    accumulated in time order.

    Examples
    --------
    >>> rows = np.vstack([np.sin(np.linspace(0, 20 * np.pi, 2001)), np.zeros(2001)])
    >>> [round(s["a_w"], 4) for s in vibration_summaries(rows, 100.0)]
    [0.7069, 0.0]
    """
    x = np.ascontiguousarray(rows, dtype=float)
    n = x.shape[1]
    if n == 0:
        from ridelab.errors import RidelabError

        raise RidelabError("a vibration summary needs at least one sample")
    window = max(1, min(n, round(tau * fs)))
    T = _duration(n, fs)
    out = []
    for s2, s4, pk, best in vibration_stats(x, window):
        rms = float(np.sqrt(s2 / n))
        v = float(s4**0.25 / fs**0.25)
        m = float(np.sqrt(max(best / window, 0.0)))
        cf = float(pk / rms) if rms > 0 else 0.0
        mtvv_ratio = m / rms if rms > 0 else 0.0
        vdv_ratio = v / (rms * T**0.25) if rms > 0 else 0.0
        out.append({
            "a_w": rms,
            "vdv": v,
            "mtvv": m,
            "crest_factor": cf,
            "mtvv_ratio": mtvv_ratio,
            "vdv_ratio": vdv_ratio,
            "basic_method_ok": bool(cf <= 9.0 and mtvv_ratio <= 1.5 and vdv_ratio <= 1.75),
        })  # fmt: skip
    return out
