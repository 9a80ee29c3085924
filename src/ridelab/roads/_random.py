"""Random road profiles with an ISO 8608 spectrum: four generators and a coherence model.

All four generators target the displacement PSD ``Gd(n) = G0 (n/n0)^-2`` (one-sided, m³;
conventions in :mod:`ridelab.roads._iso8608`) and produce *spatial* profiles on a uniform grid
that the road reads piecewise linearly. Three of them use the grid ``dx = V dt`` (m) of the
``dt`` the caller passes, so their road depends on that step; ``band-limited`` uses a grid
fixed by its band, so its road does not.

``white-velocity`` (the paper, spec Sec. 5)
    ``dyo/dt = 2 pi n0 sqrt(G0 V) w(t)`` with ``w`` white noise of unit *one-sided* PSD
    (1 per Hz). Discretised with the velocity held constant over each step: the step
    increments are independent, ``yo[k+1] - yo[k] = v_k dt`` with
    ``v_k ~ N(0, (2 pi n0)² G0 V / (2 dt))``. The variance of a white sequence is its one-sided
    PSD times the Nyquist bandwidth ``1/(2 dt)``, so the sampled velocity has the flat
    one-sided PSD ``4 pi² n0² G0 V`` (m²/s²/Hz) up to Nyquist, and the displacement
    samples have ``Gd(n) = G0 n0² / n² · (x / sin x)²`` with ``x = pi n dx``: the ISO target
    within 0.15 dB for ``n <= 1/(10 dx)`` (the band :attr:`RandomRoad.valid_band` claims).
    Its displacement is a random walk: the level wanders without bound as the run grows.
``filtered``
    ``dyo/dx = -2 pi n_c yo + 2 pi n0 sqrt(G0) w(x)``: white noise through a first-order
    *low-cut* filter with cut-off ``n_c`` (m⁻¹), ``Gd(n) = G0 n0² / (n² + n_c²)``, flat below
    ``n_c`` and the ISO line above it **all the way up to the grid's Nyquist frequency**
    ``1/(2 V dt)``: its slope (road velocity) spectrum is flat there. It is limited at the low
    end only, *not* band-limited above: its content above ISO 8608's band (n > 2.83 m⁻¹) and
    its velocity RMS depend on ``dt`` (the velocity variance grows as ``1/dt``: 1.00 m/s at
    1 ms, 1.42 m/s at 0.5 ms for class C at 20 m/s). Discretised exactly (an AR(1) recursion
    whose coefficient is the filter's decay over one step) and started from the stationary
    distribution, so the profile is stationary from its first sample.
``harmonic``
    A sum of sinusoids with deterministic amplitudes ``sqrt(2 Gd(n_k) dn)`` and independent
    uniform random phases at the FFT frequencies ``n_k`` inside ISO 8608's band
    0.011–2.83 m⁻¹, built by one inverse real FFT **on the** ``V dt`` **grid**: the band's top
    is clipped to that grid's Nyquist frequency, the linear interpolation between its nodes
    keeps ``sinc²(n V dt)`` of each amplitude (-0.09 dB of PSD at 2.83 m⁻¹ for 1 ms at 20
    m/s), its interpolation images above the band grow as ``(V dt)²`` in RMS (2.6 µm for
    class C at 1 ms and 20 m/s), and a different ``dt`` gives a different road for the same
    seed. The period is at least ``10 / n_lo`` (909 m for the ISO band) so the lowest octave
    holds many components. The samples carry no power outside the band.
``band-limited``
    The harmonic construction on a grid fixed in space by the band, ``dx = 1 / (OVERSAMPLE
    n_hi)`` (0.0221 m for ISO 8608's band), whatever ``dt`` the caller passes, so the same
    seed gives the same road function at any simulation step; the road is then read on the
    time grid ``dx / V``. Each amplitude is divided by ``sinc²(n_k dx)``, the linear
    interpolation's response, so that the *continuous* piecewise-linear road has the ISO
    line exactly inside the band ``(n_lo, n_hi)`` (m⁻¹; at speed V the temporal band
    ``(V n_lo, V n_hi)`` Hz, 0.22–56.6 Hz at 20 m/s) and nothing below it. The period is at
    least ``10 / n_lo``. Above the band, the interpolation images are the only power; their
    bound (derived below) is 0.43 % of the road's velocity variance and a relative
    ``2.1e-4`` of its displacement RMS for the ISO band (3.2 µm of a class C road's 15 mm).

    *Image bound.* The piecewise-linear profile is the samples convolved with a triangle of
    half-width ``dx``, whose transform is ``dx sinc²(n dx)``; the samples of a line at
    ``n_k`` repeat at ``n_k + m/dx`` (all integers m). With ``u = n_k dx <= 1/OVERSAMPLE``
    and ``sin(pi (u + m)) = ±sin(pi u)``, the image ``m != 0`` has ``(u / (u + m))⁴`` of the
    in-band line's displacement power and ``(u / (u + m))²`` of its slope power. Summed over
    m (``sum_m sinc⁴(u + m) = (2 + cos 2 pi u) / 3`` and ``sum_m 1/(u + m)² = pi² / sin²(pi
    u)``)::

        E_d(u) = (2 + cos 2 pi u) / (3 sinc⁴ u) - 1 ~ (pi⁴/45) u⁴     (displacement)
        E_v(u) = 1 / sinc²(u) - 1                  ~ (pi²/3) u²      (slope, velocity)

    Both ratios ``E_d / u⁴`` and ``E_v / u²`` grow with u, so on the band
    ``E_d <= c_d u⁴`` and ``E_v <= c_v u²`` with ``c_d = E_d(1/OVERSAMPLE) OVERSAMPLE⁴``
    (2.25) and ``c_v = E_v(1/OVERSAMPLE) OVERSAMPLE²`` (3.32). Integrated over the ISO line::

        var_out(z)     <= c_d dx⁴ G0 n0² (n_hi³ - n_lo³) / 3                    (m²)
        var_out(dz/dx) <= c_v dx² (2 pi)² G0 n0² (n_hi³ - n_lo³) / 3
                        ~ c_v / (3 OVERSAMPLE²) x the in-band slope variance     (0.43 %)

    and the road velocity is ``V dz/dx``. The cap on the samples a band-limited road may
    need (the grid over ``max(run, 10 / n_lo)``) is ``MAX_SAMPLES`` (1e8) per track, as for any
    sampled road.

Left/right tracks are independent by default. With ``coherence="isotropic"`` the right
track is mixed per frequency from the left one and an independent one,
``R(n) = rho(n) L(n) + sqrt(1 - rho(n)²) I(n)``, with ``rho`` the isotropic-surface
coherence (:func:`~ridelab.roads.isotropic_coherence`): its cross-spectrum with the
left track is ``rho Gd`` and its PSD stays ``Gd``. For the two time-domain generators the
mixing is done on the driving white noise (a common linear filter keeps the coherence).
The left track is the same with either setting (same seed).
"""

from __future__ import annotations

import math
from functools import cached_property
from numbers import Integral

import numpy as np

from ridelab.errors import RoadError
from ridelab.roads._iso8608 import (
    ISO8608_BAND,
    N0,
    PAPER_G0,
    class_G0,
    classify_G0,
    isotropic_coherence,
)
from ridelab.roads._sampled import MAX_SAMPLES, SampledRoad, check_grid
from ridelab.vehicles import Vehicle

__all__ = [
    "COHERENCES",
    "METHODS",
    "OVERSAMPLE",
    "RandomRoad",
    "band_grid_spacing",
    "generate_tracks",
    "grid_breakpoints",
    "make_rng",
]

METHODS = ("white-velocity", "filtered", "harmonic", "band-limited")
"""Random-road generators (see the module docstring)."""

OVERSAMPLE = 16
"""``band-limited``: grid nodes per shortest wavelength of the band, ``dx = 1/(OVERSAMPLE
n_hi)``. The interpolation images then carry at most 0.43 % of the velocity variance (RMS
+0.21 %, a fifth of the 1 % to which the road is the same at any step; measured 0.43 %) and
``2.1e-4`` of the displacement RMS; 8 would give 1.8 % (RMS +0.9 %), 32 0.11 % at twice the
samples. For ISO 8608's band: 0.0221 m, a 1.1 ms grid at 20 m/s."""

COHERENCES = ("independent", "isotropic")
"""Left/right track models."""

_MIN_PERIODS = 10.0  # harmonic, band-limited: FFT period >= this many of the longest wavelength


def band_grid_spacing(n_hi: float) -> float:
    """Profile spacing (m) of a ``band-limited`` road whose band ends at ``n_hi`` (m⁻¹):
    ``1 / (OVERSAMPLE n_hi)``, fixed in space, whatever the simulation step.

    Examples
    --------
    >>> round(band_grid_spacing(2.83), 5)      # m, ISO 8608's band
    0.02208
    """
    return 1.0 / (OVERSAMPLE * float(n_hi))


def make_rng(seed: int | np.random.Generator) -> np.random.Generator:
    """The generator for ``seed``: a non-negative int (new PCG64 stream) or a Generator (used
    as is, and advanced). Never the global RNG; ``None`` is refused so that every road can be
    reproduced from what the caller passed."""
    if isinstance(seed, np.random.Generator):
        return seed
    if isinstance(seed, Integral) and not isinstance(seed, bool) and int(seed) >= 0:
        return np.random.default_rng(int(seed))
    raise RoadError(
        f"seed must be a non-negative int or a numpy.random.Generator, got {seed!r} "
        "(random roads are reproducible: the same seed gives the same road)"
    )


def grid_breakpoints(road: SampledRoad) -> tuple[float, ...]:
    """The times in (0, t_end) at which a wheel of a sampled road passes a grid node.

    A sampled road is linear between its nodes, so its slope jumps at each of these times;
    an integrator that steps across them (the scipy reference, LSODA) loses its order there
    and needs many times the evaluations: it must restart at every one (``Road.breakpoints``).
    """
    ks = np.arange(road.profiles.shape[1]) - road._i0
    t = (np.unique(road._delays)[:, None] + ks[None, :] * road.dt).ravel()
    t = np.unique(np.round(t, 12))
    return tuple(float(v) for v in t[(t > 0.0) & (t < road.t_end)])


def _fast_len(n: int) -> int:
    """Noise record length for ``n`` samples: the next length the real FFT handles fast.

    The time-domain generators draw this many (a fraction of a percent more than needed)
    whether or not the tracks are mixed, so the left track is the same either way, and the
    FFT of the isotropic mixing never hits a slow prime length.
    """
    from scipy import fft

    return fft.next_fast_len(max(n, 1), real=True)


def _mix(left: np.ndarray, other: np.ndarray, rho: np.ndarray) -> np.ndarray:
    """Per-frequency mix ``rho L + sqrt(1 - rho²) O`` (complex spectra, same shape as rho)."""
    return rho * left + np.sqrt(np.clip(1.0 - rho * rho, 0.0, None)) * other


def _correlate_noise(e: np.ndarray, dx: float, coherence: str, track_width: float) -> np.ndarray:
    """Give row 1 of the white noise ``e`` (shape ``(2, N)``) the coherence ``rho`` with row 0.

    Done on the FFT of the whole record, i.e. circularly; the kernel of ``rho`` is a few
    track widths long, so the wrap-around touches only metres of a record of kilometres, and a
    circularly stationary Gaussian record is still a valid stationary sample.
    """
    if coherence == "independent" or e.shape[0] < 2:
        return e
    from scipy import fft

    n_pts = e.shape[1]
    spec = fft.rfft(e, axis=-1)
    rho = isotropic_coherence(fft.rfftfreq(n_pts, d=dx), track_width)
    right = fft.irfft(_mix(spec[0], spec[1], rho), n=n_pts)
    return np.stack([e[0], right])


def _lag0_correlation(cutoff: float, track_width: float) -> float:
    """Correlation of the two tracks' values for the filtered spectrum with isotropic rho.

    ``c = ∫ rho(n) Gd(n) dn / ∫ Gd(n) dn`` with ``Gd ∝ 1/(n² + n_c²)``: used to draw
    correlated stationary initial values.
    """
    from scipy.integrate import quad

    num, _ = quad(
        lambda n: float(isotropic_coherence(np.array([n]), track_width)[0]) / (n * n + cutoff**2),
        0.0,
        np.inf,
        limit=200,
    )
    return num / (math.pi / (2.0 * cutoff))


def _period_samples(n_samples: int, dx: float, n_lo: float) -> int:
    """FFT length of a sum-of-sines road: covers the run and at least ``10 / n_lo`` m."""
    from scipy import fft

    return int(fft.next_fast_len(max(n_samples, math.ceil(_MIN_PERIODS / (n_lo * dx))), real=True))


def _sum_of_sines(
    n_samples: int,
    dx: float,
    band: tuple[float, float],
    *,
    G0: float,
    rng: np.random.Generator,
    n_tracks: int,
    coherence: str,
    track_width: float,
    compensate: bool,
) -> np.ndarray:
    """``harmonic`` and ``band-limited``: lines at the FFT frequencies inside ``band``
    (below the grid's Nyquist), amplitudes ``sqrt(2 Gd dn)``, uniform random phases; the
    first ``n_samples`` of one period, shape ``(n_tracks, n_samples)``.

    ``compensate``: divide each amplitude by ``sinc²(n dx)``, the response of the linear
    interpolation between the nodes, so that the continuous piecewise-linear road, not its
    samples, has the ISO line in the band.
    """
    from scipy import fft

    n_lo, n_hi = band
    n_fft = _period_samples(n_samples, dx, n_lo)
    freqs = fft.rfftfreq(n_fft, d=dx)
    # Nyquist bin excluded: a cosine there has no free phase.
    k = np.flatnonzero((freqs >= n_lo) & (freqs <= n_hi) & (freqs < 0.5 / dx))
    amp = np.sqrt(2.0 * G0 * (freqs[k] / N0) ** -2.0 / (n_fft * dx))
    if compensate:
        amp /= np.sinc(freqs[k] * dx) ** 2  # np.sinc(x) = sin(pi x) / (pi x)
    phase = rng.uniform(0.0, 2.0 * np.pi, size=(n_tracks, k.size))
    coef = np.zeros((n_tracks, freqs.size), dtype=complex)
    # norm="forward": z_j = sum_k c_k e^{2 pi i k j / N} + c.c., so c_k = A_k e^{i phi} / 2.
    coef[:, k] = 0.5 * amp * np.exp(1j * phase)
    if n_tracks == 2 and coherence == "isotropic":
        rho = isotropic_coherence(freqs[k], track_width)
        coef[1, k] = _mix(coef[0, k], coef[1, k], rho)
    return fft.irfft(coef, n=n_fft, axis=-1, norm="forward")[:, :n_samples]


def generate_tracks(
    method: str,
    n_samples: int,
    dx: float,
    *,
    G0: float,
    rng: np.random.Generator,
    n_tracks: int = 2,
    coherence: str = "independent",
    track_width: float = 1.5,
    cutoff: float = 0.011,
    band: tuple[float, float] = ISO8608_BAND,
) -> np.ndarray:
    """Spatial road profiles (m), shape ``(n_tracks, n_samples)``, with PSD ``G0 (n/n0)^-2``.

    Parameters
    ----------
    method
        ``"white-velocity"``, ``"filtered"``, ``"harmonic"`` or ``"band-limited"`` (module
        docstring).
    n_samples
        Samples per track, spaced ``dx`` apart.
    dx
        Sample spacing (m): ``V dt`` for a road read at speed V and step dt;
        ``band-limited``: ``1 / (16 band[1])`` or finer (coarser is refused), whatever the
        step.
    G0
        ``Gd(n0)`` (m³).
    rng
        Source of randomness; the draws for track 0 do not depend on ``n_tracks``.
    n_tracks
        1 (half and quarter car) or 2 (left, right).
    coherence
        ``"independent"`` or ``"isotropic"`` (tracks ``track_width`` m apart).
    cutoff
        ``filtered`` only: the low cut-off spatial frequency ``n_c`` (m⁻¹).
    band
        ``harmonic`` and ``band-limited``: the spatial-frequency band (m⁻¹); ``harmonic``
        clips it to the grid's Nyquist ``1/(2 dx)``.
    track_width
        ``isotropic`` only: distance between the tracks (m).

    Returns
    -------
    numpy.ndarray
        Profiles, raw (the first sample is not moved to zero); the road between samples is
        their linear interpolant.

    Raises
    ------
    RoadError
        An unknown method; ``band-limited``: a ``dx`` too coarse for the band, or a band and
        length that need more than 1e8 samples per track (the cap of every sampled road).

    Examples
    --------
    >>> z = generate_tracks("white-velocity", 1000, 0.02, G0=256e-6,
    ...                     rng=np.random.default_rng(0), coherence="isotropic")
    >>> z.shape                 # (left, right) x samples, m
    (2, 1000)
    >>> same = generate_tracks("white-velocity", 1000, 0.02, G0=256e-6,
    ...                        rng=np.random.default_rng(0), coherence="isotropic")
    >>> bool(np.array_equal(z, same))     # the seed decides the road
    True
    """
    if method == "white-velocity":
        # Random-walk increments v_k dt with var(v_k) = (2 pi n0)² G0 V / (2 dt), i.e. a step
        # std of pi n0 sqrt(2 G0 V dt) = pi n0 sqrt(2 G0 dx): written in dx, V drops out.
        e = rng.standard_normal((n_tracks, _fast_len(n_samples - 1)))
        e = _correlate_noise(e, dx, coherence, track_width)[:, : n_samples - 1]
        out = np.empty((n_tracks, n_samples))
        out[:, 0] = 0.0
        np.cumsum(e * (math.pi * N0 * math.sqrt(2.0 * G0 * dx)), axis=1, out=out[:, 1:])
        return out
    if method == "filtered":
        from scipy.signal import lfilter

        # Column 0 standardises the initial value, columns 1.. are the innovations; one draw
        # keeps track 0 identical whatever n_tracks is.
        e = rng.standard_normal((n_tracks, 1 + _fast_len(n_samples - 1)))
        phi = math.exp(-2.0 * math.pi * cutoff * dx)
        sigma = math.sqrt(math.pi * N0**2 * G0 / (2.0 * cutoff))  # stationary std (m)
        z0 = sigma * e[:, 0]
        if n_tracks == 2 and coherence == "isotropic":
            c = _lag0_correlation(cutoff, track_width)
            z0 = np.array([z0[0], c * z0[0] + math.sqrt(1.0 - c * c) * z0[1]])
        innov = _correlate_noise(e[:, 1:], dx, coherence, track_width)[:, : n_samples - 1]
        # -expm1 keeps 1 - phi² accurate when the cut-off wavelength is many steps long.
        gain = sigma * math.sqrt(-math.expm1(-4.0 * math.pi * cutoff * dx))
        out = np.empty((n_tracks, n_samples))
        out[:, 0] = z0
        out[:, 1:] = lfilter([gain], [1.0, -phi], innov, axis=1, zi=(phi * z0)[:, None])[0]
        return out
    if method == "harmonic":
        return _sum_of_sines(
            n_samples, dx, band, G0=G0, rng=rng, n_tracks=n_tracks, coherence=coherence,
            track_width=track_width, compensate=False,
        )  # fmt: skip
    if method == "band-limited":
        n_lo, n_hi = band
        if dx > band_grid_spacing(n_hi) * (1.0 + 1e-9):
            raise RoadError(
                f"band-limited road: dx = {dx:.4g} m is coarser than 1/(OVERSAMPLE n_hi) = "
                f"{band_grid_spacing(n_hi):.4g} m for n_hi = {n_hi:g} 1/m (the image bound "
                "needs it); use band_grid_spacing(n_hi) or finer"
            )
        n_fft = _period_samples(n_samples, dx, n_lo)
        if n_fft > MAX_SAMPLES:
            raise RoadError(
                f"band-limited road: band {n_lo:g}..{n_hi:g} 1/m needs {n_fft:.3g} samples per "
                f"track (dx = {dx:.3g} m over max({n_samples * dx:.4g} m of run, 10/n_lo = "
                f"{_MIN_PERIODS / n_lo:.4g} m)), more than the limit {MAX_SAMPLES:.0e}; raise "
                "n_lo, lower n_hi or shorten the run"
            )
        return _sum_of_sines(
            n_samples, dx, band, G0=G0, rng=rng, n_tracks=n_tracks, coherence=coherence,
            track_width=track_width, compensate=True,
        )  # fmt: skip
    raise RoadError(f"unknown random-road method {method!r}; use one of {', '.join(METHODS)}")


def _positive(name: str, value: float) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise RoadError(f"random road: {name} must be a finite value > 0, got {value}")
    return value


class RandomRoad(SampledRoad):
    """A random road with an ISO 8608 spectrum, sampled for one car and one run.

    Each track (left, right; one track for half and quarter cars) is one spatial profile; a
    rear wheel reads its track's profile ``(a + b)/V`` later than the front wheel, i.e. it
    rides over the same road, not a new one. Behind the front axle's starting point the track
    is level by default (``lead_in``), as for the paper's bump: the rear wheels meet the
    random road at ``t = (a + b)/V`` and the car starts at rest with every wheel at height 0.

    Parameters
    ----------
    vehicle
        The car: corner count and tracks, wheelbase delay, speed ``V`` (m/s), track width.
    t_end
        Run length (s) the road must cover.
    dt
        Grid step (s); the profile spacing is ``V dt`` (m). Use the simulation's output step.
        ``band-limited`` only checks it: its grid is fixed in space by the band,
        ``dx = 1/(16 n_hi)``, and read in time every ``dx / V`` (the road's ``dt``
        attribute), so its road is the same whatever step is passed. It refuses a band and
        run that would need more than 1e8 samples per track.
    method
        ``"white-velocity"`` (paper, default), ``"filtered"`` (low-cut only: its content
        above the ISO band and its velocity depend on ``dt``), ``"harmonic"`` (on the
        ``V dt`` grid) or ``"band-limited"`` (ISO line exactly inside ``band``, nothing
        below and only interpolation images above, independent of ``dt``); the methods
        are compared in the roads tutorial of the documentation.
    road_class
        ISO 8608 class "A" … "H": ``G0`` is the class's geometric mean ``16e-6 · 4^k`` m³.
    G0
        Explicit ``Gd(n0)`` (m³), instead of ``road_class``. Neither given: the paper's
        ``256e-6`` m³, which the paper calls "grade D" but is ISO 8608 class **C**'s mean.
    seed
        Non-negative int or ``numpy.random.Generator``; the same int gives the same road bit
        for bit. ``None`` is refused (it would not be reproducible). ``describe()`` records
        the int (None when a Generator was passed: record its seed yourself).
    coherence
        ``"independent"`` (default, spec Sec. 5) or ``"isotropic"`` left/right tracks.
    track_width
        Distance between the wheel tracks (m) for the coherence; default ``c + d``.
    cutoff
        ``filtered``: cut-off spatial frequency ``n_c`` (m⁻¹), default 0.011 (ISO band's
        lower end, 91 m wavelength).
    band
        ``harmonic`` and ``band-limited``: spatial-frequency band (m⁻¹), default ISO 8608's
        (0.011, 2.83), i.e. ``(V n_lo, V n_hi)`` Hz at speed V (0.22–56.6 Hz at 20 m/s).
        ``harmonic`` clips the upper end to the grid's Nyquist ``1/(2 V dt)``;
        ``band-limited`` keeps it and sets its grid from it.
    zero_start
        Shift each track so that it is 0 under the front axle at ``t = 0`` (default), so the
        run starts from rest on level road; the shift is a constant and changes no spectrum.
    lead_in
        Level track behind the front axle's start (default): the rear wheels read the
        front's height at ``t = 0`` until they reach the start line. ``False``: the generated
        road continues behind, so the rear wheels start on random road (and, unless the
        initial state matches, with a start-up transient).

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> from ridelab.vehicles import build_vehicle
    >>> car = build_vehicle(load_config("sun2013"))
    >>> road = RandomRoad(car, t_end=10.0, road_class="D", method="harmonic", seed=1)
    >>> road.displacement(np.array([0.0, 5.0])).shape
    (2, 4)

    A band-limited road is the same road at any simulation step:

    >>> a = RandomRoad(car, t_end=10.0, dt=1e-3, method="band-limited", seed=1)
    >>> b = RandomRoad(car, t_end=10.0, dt=2.5e-4, method="band-limited", seed=1)
    >>> bool(np.array_equal(a.profiles, b.profiles)), round(a.dx, 5), a.describe()["band_hz"]
    (True, 0.02208, [0.22, 56.6])
    """

    name = "random"

    def __init__(
        self,
        vehicle: Vehicle,
        *,
        t_end: float | None,
        dt: float = 1e-3,
        method: str = "white-velocity",
        road_class: str | None = None,
        G0: float | None = None,
        seed: int | np.random.Generator = 0,
        coherence: str = "independent",
        track_width: float | None = None,
        cutoff: float = 0.011,
        band: tuple[float, float] = ISO8608_BAND,
        zero_start: bool = True,
        lead_in: bool = True,
    ) -> None:
        t_end, dt = check_grid(t_end, dt, "random")
        method = str(method).strip().lower().replace("_", "-")
        if method not in METHODS:
            raise RoadError(
                f"unknown random-road method {method!r}; use one of {', '.join(METHODS)}"
            )
        if road_class is not None and G0 is not None:
            raise RoadError(f"random road: give road_class ({road_class!r}) or G0 ({G0}), not both")
        if road_class is not None:
            G0 = class_G0(road_class)
        else:
            G0 = PAPER_G0 if G0 is None else _positive("G0 (m^3)", G0)
        if coherence not in COHERENCES:
            raise RoadError(f"unknown coherence {coherence!r}; use one of {', '.join(COHERENCES)}")
        p = vehicle.params
        V = _positive("vehicle speed V (m/s)", p.V)
        track_width = _positive(
            "track_width (m)", (p.c + p.d) if track_width is None else track_width
        )
        cutoff = _positive("cutoff (1/m)", cutoff)
        try:
            n_lo, n_hi = (float(v) for v in band)
        except (TypeError, ValueError):
            raise RoadError(
                f"random road: band must be (n_lo, n_hi) in 1/m, got {band!r}"
            ) from None
        if not (math.isfinite(n_hi) and 0 < n_lo < n_hi):
            raise RoadError(f"random road: band needs 0 < n_lo < n_hi (1/m), got {band!r}")
        if method == "band-limited":
            dx = band_grid_spacing(n_hi)
            dt = dx / V  # the road's own grid in time, whatever step the caller runs
        else:
            dx = V * dt
        if method == "harmonic" and n_lo >= 0.5 / dx:
            raise RoadError(
                f"random road: band starts at {n_lo} 1/m, above the grid's Nyquist frequency "
                f"1/(2 V dt) = {0.5 / dx:.3g} 1/m; use a smaller dt"
            )
        rng = make_rng(seed)

        # Grid in front-axle time: i0 steps before tau = 0 (covering the longest wheel delay),
        # then up to one step past t_end so t_end itself is an interior point.
        delays = np.asarray(vehicle.corner_delay, dtype=float)
        i0 = math.ceil(float(np.max(delays)) / dt - 1e-9)
        n_samples = i0 + math.ceil(t_end / dt - 1e-9) + 2
        rows = np.asarray(vehicle.corner_track, dtype=np.intp)
        n_tracks = int(rows.max()) + 1
        profiles = generate_tracks(
            method,
            n_samples,
            dx,
            G0=G0,
            rng=rng,
            n_tracks=n_tracks,
            coherence=coherence,
            track_width=track_width,
            cutoff=cutoff,
            band=(n_lo, n_hi),
        )
        if zero_start:
            profiles -= profiles[:, i0 : i0 + 1]
        if lead_in:
            profiles[:, :i0] = profiles[:, i0 : i0 + 1]
        super().__init__(
            vehicle.n_corners,
            profiles=profiles,
            dt=dt,
            i0=i0,
            rows=rows,
            delays=delays,
            t_end=t_end,
        )
        self.V, self.G0, self.method, self.coherence = V, G0, method, coherence
        self.road_class = None if road_class is None else str(road_class).strip().upper()
        self.seed = seed if isinstance(seed, Integral) else None
        self.track_width, self.cutoff = track_width, cutoff
        self.band = (n_lo, n_hi if method == "band-limited" else min(n_hi, 0.5 / dx))
        self.zero_start, self.lead_in = bool(zero_start), bool(lead_in)

    @cached_property
    def breakpoints(self) -> tuple[float, ...]:
        """Every time a wheel passes a grid node (:func:`grid_breakpoints`): the profile is
        piecewise linear, so the road's slope jumps there."""
        return grid_breakpoints(self)

    @property
    def dx(self) -> float:
        """Profile sample spacing ``V dt`` (m), ``dt`` the road's grid step (for
        ``band-limited``, ``1/(16 n_hi)``, not the step it was built with)."""
        return self.V * self.dt

    @property
    def distance(self) -> np.ndarray:
        """Position along the track of each profile sample (m), 0 under the front axle at t = 0."""
        return self.grid_times * self.V

    @property
    def valid_band(self) -> tuple[float, float]:
        """Spatial-frequency band (m⁻¹) where the PSD follows ``G0 (n/n0)^-2`` within 0.2 dB.

        white-velocity: ``(0, 1/(10 dx))`` (the discrete random walk's ``(x/sin x)²`` error);
        filtered: ``(10 n_c, 1/(10 dx))`` (the filter's knee; aliasing near Nyquist);
        harmonic: its band (its samples; the interpolated road is ``sinc⁴(n dx)`` lower);
        band-limited: its band (the interpolated road, exactly). Estimates at the lowest
        frequencies need a long record.
        """
        top = 0.1 / self.dx
        if self.method == "white-velocity":
            return (0.0, top)
        if self.method == "filtered":
            return (10.0 * self.cutoff, top)
        return self.band

    def describe(self) -> dict:
        d = {
            **super().describe(),
            "method": self.method,
            "G0": self.G0,
            "road_class": self.road_class,
            "iso8608_class": classify_G0(self.G0),
            "seed": self.seed,
            "coherence": self.coherence,
            "V": self.V,
            "valid_band": list(self.valid_band),
            "zero_start": self.zero_start,
            "lead_in": self.lead_in,
        }
        if self.coherence == "isotropic":
            d["track_width"] = self.track_width
        if self.method == "filtered":
            d["cutoff"] = self.cutoff
        if self.method in ("harmonic", "band-limited"):
            d["band"] = list(self.band)
        if self.method == "band-limited":
            d["band_hz"] = [round(self.V * n, 12) for n in self.band]
            d["grid_dx"] = self.dx
        return d
