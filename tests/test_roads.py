"""Road inputs: spectra against ISO 8608, wheelbase delay, coherence, determinism, the
paper's bump (eq. 18) in closed form, CSV profiles, writing road.csv, and a conformance test
over the road registry.

Conventions checked here (see ridelab.roads._iso8608): PSDs are one-sided, spatial
frequency n in 1/m, Gd in m³, n0 = 0.1 1/m; the white-velocity road's velocity PSD is
4 pi² n0² G0 V (m²/s²/Hz, one-sided).
"""

from __future__ import annotations

import functools
import json
import math
import os
import stat

import numpy as np
import pytest
from scipy import integrate
from scipy.signal import csd, welch

from ridelab.config import load_config
from ridelab.errors import ConfigError, RoadError
from ridelab.reporting import write_road
from ridelab.roads import (
    ISO8608_BAND,
    ISO8608_CLASSES,
    METHODS,
    N0,
    PAPER_G0,
    ROADS,
    BumpRoad,
    FileRoad,
    PotholeRoad,
    RandomRoad,
    class_G0,
    class_limits,
    classify_G0,
    fit_psd,
    iso8608_psd,
    isotropic_coherence,
    make_road,
    profile_psd,
    road_from_options,
)
from ridelab.roads._iso8608 import log_band_average
from ridelab.vehicles import build_vehicle


@pytest.fixture(scope="module")
def cars():
    return {
        "full": build_vehicle(load_config("sun2013")),
        "half": build_vehicle(load_config("sun2013-half")),
        "quarter": build_vehicle(load_config("sun2013-quarter")),
    }


@pytest.fixture(scope="module")
def full(cars):
    return cars["full"]


def grid(t_end: float, dt: float) -> np.ndarray:
    return np.arange(math.floor(t_end / dt + 1e-9) + 1) * dt


# --------------------------------------------------------------------------------------
# ISO 8608 classes
# --------------------------------------------------------------------------------------


def test_iso_classes_are_geometric_means_16e6_times_4_to_the_k():
    assert list(ISO8608_CLASSES) == list("ABCDEFGH")
    for k, name in enumerate("ABCDEFGH"):
        assert class_G0(name) == pytest.approx(16e-6 * 4.0**k, rel=1e-15)
        assert class_G0(name.lower()) == class_G0(name)
        lo, hi = class_limits(name)
        assert (lo, hi) == pytest.approx((8e-6 * 4.0**k, 32e-6 * 4.0**k), rel=1e-15)
        assert classify_G0(class_G0(name)) == name
        assert classify_G0(lo * 1.0001) == name and classify_G0(hi * 0.9999) == name


def test_paper_G0_is_class_C_not_D():
    # The paper calls 256e-6 m³ "grade D"; in ISO 8608 it is class C's geometric mean.
    assert PAPER_G0 == class_G0("C") and classify_G0(PAPER_G0) == "C"
    assert class_G0("D") == 1024e-6
    assert RandomRoad(build_vehicle(load_config("sun2013")), t_end=1.0).G0 == PAPER_G0


def test_iso_psd_line():
    n = np.array([0.01, 0.1, 1.0])
    np.testing.assert_allclose(iso8608_psd(n, 256e-6), 256e-6 * np.array([100.0, 1.0, 0.01]))


def test_welch_convention_is_one_sided_density():
    # Known answer: white noise of variance s² sampled every dx has one-sided PSD 2 s² dx.
    rng = np.random.default_rng(0)
    dx, s = 0.05, 0.3
    n, G = profile_psd(s * rng.standard_normal(2**18), dx, nperseg=2**10)
    level = np.mean(G[1:-1])
    # 127 segments x 511 bins: the mean is good to well under 1 %.
    assert level == pytest.approx(2 * s**2 * dx, rel=0.01)
    assert n[-1] == pytest.approx(0.5 / dx)


# --------------------------------------------------------------------------------------
# Spectra
# --------------------------------------------------------------------------------------

SPEC_DT = 0.002  # s: dx = 0.04 m at 20 m/s, Nyquist 12.5 1/m, 1/(10 dx) = 2.5 1/m
SPEC_T = 4200.0  # s: 84 km, 2.1e6 samples: ~256 Welch segments of 655 m
SPEC_NPERSEG = 2**14  # resolution 1.5e-3 1/m, 7 bins below ISO's 0.011


def _test_band(road: RandomRoad, dn: float) -> tuple[float, float]:
    """The band a generator claims (valid_band), less what Welch cannot resolve: 13 bins
    (the linear detrend and the Hann window bias the first few) at the bottom, and 4 bins
    (Hann's main lobe is +-2) inside a hard band edge of the harmonic and band-limited roads."""
    lo, hi = road.valid_band
    hi = min(hi, ISO8608_BAND[1])
    if road.method in ("harmonic", "band-limited"):
        lo, hi = lo + 4 * dn, hi - 4 * dn
    return max(lo, 13 * dn), hi


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("seed, road_class", [(1, "A"), (2, "C"), (3, "E"), (4, "H")])
def test_displacement_psd_matches_iso8608(cars, method, seed, road_class, record_check):
    road = RandomRoad(
        cars["quarter"], t_end=SPEC_T, dt=SPEC_DT, method=method, road_class=road_class, seed=seed
    )
    z = road.displacement(grid(SPEC_T, SPEC_DT))[:, 0]
    # read every SPEC_DT, i.e. V SPEC_DT apart (the band-limited road's own grid is finer)
    n, G = profile_psd(z, road.V * SPEC_DT, nperseg=SPEC_NPERSEG)
    band = _test_band(road, n[1])
    slope, level = fit_psd(n, G, band)
    G0 = class_G0(road_class)
    level_db = 10 * math.log10(level / G0)
    print(f"{method} {road_class}: band {band[0]:.4f}-{band[1]:.3f} 1/m, slope {slope:.4f}, "
          f"level {level_db:+.3f} dB")  # fmt: skip
    assert abs(slope + 2.0) <= 0.1, slope  # the waviness tolerance
    record_check(
        abs(level_db),
        1.0,
        bound="<=",
        quantity=f"{method} road, class {road_class}: |level - G0| (dB) of the fitted PSD line",
        reference="ISO 8608 class geometric mean G0 n^-2",
    )
    assert abs(level_db) <= 1.0, level_db  # the level tolerance
    # Stronger: every tenth-decade band within 1 dB of the line (estimation scatter is
    # ~0.1-0.2 dB with this many averages, so 1 dB leaves room only for a real error).
    centres, levels = log_band_average(n, G, band)
    dev_db = 10 * np.log10(levels / iso8608_psd(centres, G0))
    assert np.max(np.abs(dev_db)) <= 1.0, dev_db


def test_white_velocity_road_velocity_psd_is_flat(cars):
    V = cars["quarter"].params.V
    road = RandomRoad(cars["quarter"], t_end=SPEC_T / 2, dt=SPEC_DT, road_class="D", seed=9)
    z = road.displacement(grid(SPEC_T / 2, SPEC_DT))[:, 0]
    v = np.diff(z) / SPEC_DT  # the exact slope of the piecewise-linear road on each step
    target = 4 * math.pi**2 * N0**2 * road.G0 * V  # one-sided, m²/s²/Hz
    # Variance = one-sided PSD x Nyquist bandwidth 1/(2 dt); chi-square: rel. std sqrt(2/N),
    # N = 1.05e6, so 1 % is > 7 sigma.
    assert np.var(v) == pytest.approx(target / (2 * SPEC_DT), rel=0.01)
    f, Gv = welch(v, fs=1 / SPEC_DT, nperseg=2**12)
    flat = Gv[1:-1]
    assert 10 * math.log10(np.mean(flat) / target) == pytest.approx(0.0, abs=0.1)
    # Flat over the whole band up to Nyquist: 10 bands a decade, each within 0.5 dB
    # (~500 segments x >= 2 bins per band: scatter < 0.2 dB) and no log-log slope.
    centres, levels = log_band_average(f[1:-1], flat, (f[2], f[-2]))
    assert np.max(np.abs(10 * np.log10(levels / target))) <= 0.5
    slope = np.polyfit(np.log10(centres), np.log10(levels), 1)[0]
    assert abs(slope) <= 0.02, slope


def test_filtered_road_is_stationary_from_its_first_sample(cars):
    # Initial values over many seeds have the stationary variance pi n0² G0 / (2 n_c).
    road_kw = dict(t_end=0.1, dt=1e-3, method="filtered", G0=256e-6, zero_start=False)
    z0 = np.array(
        [RandomRoad(cars["quarter"], seed=s, **road_kw).profiles[0, 0] for s in range(400)]
    )
    expected = math.pi * N0**2 * 256e-6 / (2 * 0.011)
    # Sample variance of 400 normals: rel. std sqrt(2/400) = 7 %; 30 % is > 4 sigma, and a
    # start from zero (the usual mistake) would give 0.
    assert np.var(z0) == pytest.approx(expected, rel=0.30)


# --------------------------------------------------------------------------------------
# Wheelbase delay, tracks, coherence
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("method", METHODS)
def test_rear_wheels_follow_the_front_track_by_the_wheelbase(full, method):
    dt = 1e-3
    road = RandomRoad(full, t_end=20.0, dt=dt, method=method, seed=4)
    w = road.displacement(grid(20.0, dt))
    lag = round(full.params.wheelbase_delay / dt)
    assert lag == 130  # (1.2 + 1.4) / 20 s = 0.13 s
    # Same samples, not similar ones: exact equality. The band-limited road's nodes are not
    # on the 1 ms grid: there the two reads round t - delay differently (1e-16 s).
    if method == "band-limited":
        same = functools.partial(np.testing.assert_allclose, rtol=0, atol=1e-12)
    else:
        same = np.testing.assert_array_equal
    same(w[lag:, 2], w[:-lag, 0])
    same(w[lag:, 3], w[:-lag, 1])
    assert not np.array_equal(w[:, 0], w[:, 1])  # independent left and right tracks
    np.testing.assert_array_equal(w[0, :2], [0.0, 0.0])  # zero_start: level under the front
    assert np.all(w[: lag + 1, 2:] == 0.0)  # lead_in: level road behind the start line
    behind = RandomRoad(full, t_end=20.0, dt=dt, method=method, seed=4, lead_in=False)
    wb = behind.displacement(grid(20.0, dt))
    np.testing.assert_array_equal(wb[:, :2], w[:, :2])  # the same road ahead ...
    assert np.all(wb[:lag, 2:] != 0.0)  # ... and random road behind
    same(wb[lag:, 2:], wb[:-lag, :2])


def test_rear_delay_when_it_is_not_a_whole_number_of_steps():
    car = build_vehicle(load_config("sun2013", overrides={"vehicle.V": 23.0}))
    d = car.params.wheelbase_delay  # 0.11304... s, not a multiple of dt
    road = RandomRoad(car, t_end=10.0, dt=1e-3, method="harmonic", seed=2)
    t = np.random.default_rng(0).uniform(d, 10.0, 500)
    rear = road.displacement(t)[:, 2:]
    front = road.displacement(t - d)[:, :2]
    # The rear reads the front track's samples at the same grid position; only the rounding
    # of t - d differs between the two calls.
    np.testing.assert_allclose(rear, front, rtol=0, atol=1e-12)


def _increment_correlation_expected(road: RandomRoad) -> float:
    """E[corr(diff L, diff R)] = ∫ rho w dn / ∫ w dn, w the increments' spectrum shape.

    White-velocity and filtered: increments white up to Nyquist (w = 1). Harmonic: in-band
    only, with w = sinc²(pi n dx) from differencing an n^-2 spectrum; band-limited: the
    same divided by the sinc⁴ its samples are pre-compensated with.
    """
    if road.coherence == "independent":
        return 0.0
    banded = road.method in ("harmonic", "band-limited")
    lo, hi = road.band if banded else (0.0, 0.5 / road.dx)

    def w(n):
        if not banded:
            return 1.0
        return np.sinc(n * road.dx) ** (2 if road.method == "harmonic" else -2)

    def rho_w(n):
        return isotropic_coherence(np.array([n]), road.track_width)[0] * w(n)

    num = integrate.quad(rho_w, lo, hi, limit=200)[0]
    return num / integrate.quad(w, lo, hi, limit=200)[0]


@pytest.fixture(
    scope="module", params=[(m, c) for m in METHODS for c in ("independent", "isotropic")]
)
def two_track_road(request, full):
    method, coherence = request.param
    return RandomRoad(
        full, t_end=2000.0, dt=SPEC_DT, method=method, road_class="C", seed=5, coherence=coherence
    )


def test_left_right_increment_correlation(two_track_road):
    road = two_track_road
    L, R = road.profiles
    r = np.corrcoef(np.diff(L), np.diff(R))[0, 1]
    expected = _increment_correlation_expected(road)
    # Sample correlation of N pairs has std <= 1/sqrt(N_eff); N_eff = N for white
    # increments, N * (band / Nyquist) for the band-limited harmonic road. 5 sigma: a
    # false alarm 1 in 1.7 million.
    banded = road.method in ("harmonic", "band-limited")
    frac = (road.band[1] - road.band[0]) * 2 * road.dx if banded else 1.0
    bound = 5.0 / math.sqrt(frac * (L.size - 1))
    print(f"{road.method}/{road.coherence}: r = {r:.5f}, expected {expected:.5f} +- {bound:.4f}")
    assert abs(r - expected) <= bound


def test_left_right_coherence_spectrum(two_track_road):
    road = two_track_road
    L, R = road.profiles
    nperseg = 2**13
    kw = dict(fs=1 / road.dx, nperseg=nperseg, detrend="linear")
    n, Pxy = csd(L, R, **kw)
    _, Pxx = welch(L, **kw)
    _, Pyy = welch(R, **kw)
    band = (0.02, 1.0)  # rho from 0.97 down to 0.02 for a 1.5 m track width
    _, sxy = log_band_average(n, Pxy.real, band)
    _, sxx = log_band_average(n, Pxx, band)
    _, syy = log_band_average(n, Pyy, band)
    # Welch bins per band, binned as log_band_average does ([lo, hi) per band).
    edges = np.geomspace(*band, round(10 * math.log10(band[1] / band[0])) + 1)
    counts = np.histogram(n, edges)[0]
    counts = counts[counts > 0]
    rho_hat = sxy / np.sqrt(sxx * syy)
    if road.coherence == "isotropic":
        rho = isotropic_coherence(n, road.track_width)
        _, weighted = log_band_average(n, rho * np.sqrt(Pxx * Pyy), band)
        model = weighted / np.sqrt(sxx * syy)
    else:
        model = np.zeros_like(rho_hat)
    # Std of a coherence estimate from K independent segments and M bins is about
    # (1 - rho²) / sqrt(2 K M) (Carter, Knapp & Nuttall 1973); K counts non-overlapping
    # segments only (conservative). 4 sigma plus 0.005 for the O(1/K) bias.
    K = L.size // nperseg
    tol = 4 * (1 - model**2) / np.sqrt(2 * K * counts) + 0.005
    assert np.all(np.abs(rho_hat - model) <= tol), np.abs(rho_hat - model) / tol


def test_isotropic_coherence_matches_its_defining_integrals():
    # Independent computation: for S(|k|) ∝ |k|^-3 the two-track cross-spectrum over the
    # auto-spectrum is ∫ (n²+m²)^-3/2 cos(2 pi m B) dm / ∫ (n²+m²)^-3/2 dm (the latter 1/n²).
    B = 1.5
    for n in (0.005, 0.05, 0.2, 1.0):
        num = integrate.quad(
            lambda m, n=n: (n * n + m * m) ** -1.5, 0, np.inf, weight="cos", wvar=2 * np.pi * B
        )[0]
        assert isotropic_coherence(np.array([n]), B)[0] == pytest.approx(num * n * n, rel=1e-6)
    assert isotropic_coherence(np.array([0.0]), B)[0] == 1.0


def test_left_track_is_the_same_whatever_the_coherence_and_car(cars):
    for method in METHODS:
        kw = dict(t_end=5.0, dt=1e-3, method=method, seed=8)
        ind = RandomRoad(cars["full"], **kw).profiles
        iso = RandomRoad(cars["full"], coherence="isotropic", **kw).profiles
        half = RandomRoad(cars["half"], **kw).profiles
        np.testing.assert_array_equal(ind[0], iso[0])
        assert not np.array_equal(ind[1], iso[1])
        # The half car rides the full car's left track (same seed, same wheelbase).
        np.testing.assert_array_equal(half[0], ind[0])


# --------------------------------------------------------------------------------------
# Determinism
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("method", METHODS)
def test_same_seed_same_road_bit_for_bit(full, method):
    t = grid(10.0, 1e-3)
    kw = dict(t_end=10.0, method=method, road_class="D")
    a = RandomRoad(full, seed=7, **kw).displacement(t)
    np.random.seed(123)  # noqa: NPY002 - the legacy global RNG must play no part
    b = RandomRoad(full, seed=7, **kw).displacement(t)
    c = RandomRoad(full, seed=np.random.default_rng(7), **kw).displacement(t)
    d = RandomRoad(full, seed=8, **kw).displacement(t)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, c)  # an int seed is default_rng(seed)
    # Only the level lead-in coincides: front at t = 0, rear up to t = 0.13 s (131 samples).
    assert np.count_nonzero(a == d) == 2 * 1 + 2 * 131


def test_global_rng_is_not_touched(full):
    state = np.random.get_state()  # noqa: NPY002 - checking the legacy global RNG
    for method in METHODS:
        RandomRoad(full, t_end=1.0, method=method, coherence="isotropic", seed=1)
    after = np.random.get_state()  # noqa: NPY002
    assert state[0] == after[0] and np.array_equal(state[1], after[1]) and state[2:] == after[2:]


# --------------------------------------------------------------------------------------
# The paper's bump (eq. 18)
# --------------------------------------------------------------------------------------


def eq18(t: np.ndarray, h: float, onset: float) -> np.ndarray:
    """Paper eq. (18) shifted to ``onset``: (h/2)(1 - cos 8 pi (t - onset)) for 0.25 s."""
    tau = t - onset
    return np.where((tau >= 0) & (tau <= 0.25), h / 2 * (1 - np.cos(8 * np.pi * tau)), 0.0)


def test_bump_is_eq18_with_rear_delay(full):
    road = BumpRoad(full)
    t = np.linspace(0.0, 2.0, 20001)
    w = road.displacement(t)
    heights, onsets = [0.04, 0.03, 0.04, 0.03], [1.0, 1.0, 1.13, 1.13]
    for i in range(4):
        np.testing.assert_allclose(w[:, i], eq18(t, heights[i], onsets[i]), rtol=0, atol=1e-15)
    dv = [8 * np.pi * h / 2 * np.sin(8 * np.pi * (t - o)) * ((t >= o) & (t <= o + 0.25))
          for h, o in zip(heights, onsets, strict=True)]  # fmt: skip
    np.testing.assert_allclose(road.velocity(t), np.array(dv).T, rtol=0, atol=1e-14)
    assert road.breakpoints == pytest.approx((1.0, 1.13, 1.25, 1.38), abs=1e-12)


@pytest.mark.parametrize("onset_index", [0, 2])
def test_bump_kinks_one_sided_derivatives(full, onset_index):
    # (1 - cos) is C1 at its ends: value 0 and slope 0 on both sides; the *second* derivative
    # jumps between 0 and (h/2)(8 pi)². Checked by one-sided finite differences of the
    # displacement itself (not of velocity()), which are O(eps) accurate.
    road = BumpRoad(full)
    h, eps = 0.04, 1e-5
    jump = h / 2 * (8 * np.pi) ** 2  # 12.6 m/s²
    for t0, inside_right in ((1.0, True), (1.25, False)):
        t0 += road.onsets[onset_index] - 1.0
        y = lambda s: road.displacement(np.array([s]))[0, onset_index]  # noqa: E731
        assert y(t0) == pytest.approx(0.0, abs=1e-15)
        right1 = (y(t0 + eps) - y(t0)) / eps
        left1 = (y(t0) - y(t0 - eps)) / eps
        # |slope| <= y'' eps / 2 = 6e-5 m/s for a smooth C1 join.
        assert abs(right1) <= jump * eps and abs(left1) <= jump * eps
        right2 = (y(t0 + 2 * eps) - 2 * y(t0 + eps) + y(t0)) / eps**2
        left2 = (y(t0) - 2 * y(t0 - eps) + y(t0 - 2 * eps)) / eps**2
        # Second differences are exact for the quadratic leading term; y''' eps terms
        # and rounding (1e-17 / 1e-10) stay below 1e-3 relative.
        assert right2 == pytest.approx(jump if inside_right else 0.0, rel=1e-3, abs=1e-3)
        assert left2 == pytest.approx(0.0 if inside_right else jump, rel=1e-3, abs=1e-3)


def test_bump_length_and_pothole(full, cars):
    assert BumpRoad(full, length=5.0).width == pytest.approx(0.25)  # 5 m at 20 m/s
    assert BumpRoad(full).width == 0.25  # unchanged default
    with pytest.raises(RoadError, match="not both"):
        BumpRoad(full, width=0.2, length=5.0)
    with pytest.raises(RoadError, match="length must be > 0"):
        BumpRoad(full, length=-1.0)
    pot = PotholeRoad(full, depth=0.05, length=0.5, start=2.0, side="left")
    t = np.linspace(0, 4, 4001)
    w = pot.displacement(t)
    assert np.all(w[:, 1] == 0)  # right track untouched
    assert pot.displacement(np.array([2.0125]))[0, 0] == pytest.approx(-0.05, rel=1e-12)
    np.testing.assert_allclose(w[:, 0], -eq18_len(t, 0.05, 2.0, 0.5 / 20), atol=1e-15)
    assert PotholeRoad(cars["quarter"]).displacement(np.array([1.0125]))[0, 0] < 0
    with pytest.raises(RoadError, match="depth must be > 0"):
        PotholeRoad(full, depth=-0.05)
    with pytest.raises(RoadError, match="side"):
        PotholeRoad(full, side="middle")


def eq18_len(t, h, onset, width):
    tau = t - onset
    return np.where((tau >= 0) & (tau <= width), h / 2 * (1 - np.cos(2 * np.pi * tau / width)), 0)


# --------------------------------------------------------------------------------------
# Bad input
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(road_class="Z"), "unknown ISO 8608 road class 'Z'; use one of A, B"),
        (dict(G0=-1e-4), "G0 .* must be a finite value > 0, got -0.0001"),
        (dict(G0=float("nan")), "G0 .* finite value > 0"),
        (dict(G0=1e-4, road_class="C"), "not both"),
        (dict(method="pink"), "unknown random-road method 'pink'; use one of white-velocity"),
        (dict(coherence="full"), "unknown coherence 'full'"),
        (dict(t_end=0.0), "t_end must be a finite time > 0 s, got 0.0"),
        (dict(t_end=-5.0), "t_end must be a finite time > 0"),
        (dict(t_end=None), "give t_end"),
        (dict(dt=0.0), "dt must be a finite step > 0"),
        (dict(t_end=1e6, dt=1e-6), "exceeds the limit"),
        (dict(seed=None), "seed must be a non-negative int or a numpy.random.Generator"),
        (dict(seed=1.5), "seed must be"),
        (dict(seed=-1), "seed must be"),
        (dict(seed=True), "seed must be"),
        (dict(cutoff=0.0), "cutoff"),
        (dict(track_width=-1.0), "track_width"),
        (dict(band=(2.0, 1.0)), "0 < n_lo < n_hi"),
        (dict(band=(30.0, 40.0), method="harmonic"), "above the grid's Nyquist"),
    ],
)
def test_random_road_rejects_bad_input(full, kw, match):
    kw = {"t_end": 1.0, **kw}
    with pytest.raises(RoadError, match=match):
        RandomRoad(full, **kw)


def test_negative_speed_is_refused_by_the_config():
    with pytest.raises(ConfigError):
        load_config("sun2013", overrides={"vehicle.V": -1})


def test_reading_outside_the_built_run_is_an_error(full):
    road = RandomRoad(full, t_end=2.0, seed=1)
    road.displacement(np.array([0.0, 2.0, 2.0005]))  # up to one step beyond t_end is fine
    with pytest.raises(RoadError, match=r"built for 0 <= t <= 2 s .* t_end that covers"):
        road.displacement(np.array([0.0, 3.0]))
    with pytest.raises(RoadError, match="built for"):
        road.displacement(np.array([-0.1]))


# --------------------------------------------------------------------------------------
# File roads
# --------------------------------------------------------------------------------------


def write(tmp_path, name: str, text: str):
    path = tmp_path / name
    path.write_text(text)
    return path


def distance_csv(tmp_path, length=200.0, dx=0.1, cols=2, name="profile.csv"):
    x = np.arange(0.0, length + dx / 2, dx)
    left = 0.01 * np.sin(2 * np.pi * x / 7.3)
    right = 0.02 * np.cos(2 * np.pi * x / 3.1)
    data = [x, left, right][: cols + 1]
    header = ["x [m]", "left", "right"][: cols + 1]
    path = tmp_path / name
    np.savetxt(path, np.column_stack(data), delimiter=",", header=",".join(header), comments="")
    return path, x, left, right


def test_distance_file_road_reads_each_track_at_the_wheel_positions(tmp_path, full):
    path, x, left, right = distance_csv(tmp_path)
    dt, t_end = 1e-3, 5.0
    road = FileRoad(full, path, t_end=t_end, dt=dt)
    t = grid(t_end, dt)
    w = road.displacement(t)
    start = 0.0 + 20.0 * 0.13  # rear axle on the file's first sample at t = 0
    assert road.offset == pytest.approx(start)
    for i, (track, delay) in enumerate([(left, 0), (right, 0), (left, 0.13), (right, 0.13)]):
        pos = start + 20.0 * (t - delay)
        # Same linear interpolation, positions computed in a different order: 1e-12.
        np.testing.assert_allclose(w[:, i], np.interp(pos, x, track), rtol=0, atol=1e-12)
    half = FileRoad(build_vehicle(load_config("sun2013-half")), path, t_end=t_end, dt=dt)
    np.testing.assert_array_equal(half.displacement(t), w[:, [0, 2]])  # half car: left track


def test_single_column_file_is_both_tracks(tmp_path, full):
    path, *_ = distance_csv(tmp_path, cols=1)
    w = FileRoad(full, path, t_end=2.0).displacement(grid(2.0, 1e-3))
    np.testing.assert_array_equal(w[:, 0], w[:, 1])
    np.testing.assert_array_equal(w[:, 2], w[:, 3])


def test_write_road_then_read_it_back_bit_for_bit(tmp_path, full):
    road = RandomRoad(full, t_end=10.0, method="harmonic", road_class="D", seed=1)
    paths = write_road(road, tmp_path / "out", t_end=10.0, dt=1e-3)
    assert [p.name for p in paths] == ["road.csv", "road_psd.png"]
    lines = paths[0].read_text().splitlines()
    assert lines[0] == "t,road1,road2,road3,road4" and len(lines) == 10001 + 1
    assert float(lines[-1].split(",")[0]) == 10.0
    assert paths[1].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    back = FileRoad(full, paths[0], t_end=10.0, dt=1e-3)
    t = grid(10.0, 1e-3)
    np.testing.assert_array_equal(back.displacement(t), road.displacement(t))
    assert sorted(os.listdir(tmp_path / "out")) == ["road.csv", "road_psd.png"]  # no temps
    umask = os.umask(0o022)
    os.umask(umask)
    for p in paths:  # ordinary permissions, not the 0600 of the temporary files
        assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~umask


@pytest.mark.parametrize(
    "text, match",
    [
        ("x,z\n0,0\n1,nan\n2,0\n", r"line 3, column 'z': value nan is not finite"),
        ("x,z\n0,0\n1,inf\n2,0\n", r"line 3, column 'z'.*not finite"),
        ("x,z\n0,0\n2,0\n1,0\n", r"line 4: distance must increase strictly.*x = 1 follows 2"),
        ("x,z\n0,0\n0,0\n", r"line 3: distance must increase strictly"),
        ("t,a\n0,0\n1,0\n", r"time-based file needs one elevation column per wheel \(4: FL"),
        ("x,z\n0,0\n1,abc\n", r"line 3, column 'z': 'abc' is not a number"),
        ("x,z\n0,0\n1,\n", r"line 3, column 'z': '' is not a number"),
        ("x,z\n0,0\n1,0,3\n", r"line 3: 3 values, but the header names 2 columns"),
        ("0,0\n1,0\n2,0\n", r"first row must be a header"),
        ("pos,z\n0,0\n1,0\n", r"first column must be distance"),
        ("x,a,b,c\n0,0,0,0\n1,0,0,0\n", r"1 elevation column \(both tracks\) or 2"),
        ("x,z\n0,0\n", r"at least 2 data rows"),
        ("# only a comment\n", r"is empty"),
        ("x\n0\n1\n", r"no elevation column"),
    ],
)
def test_bad_csv_files(tmp_path, full, text, match):
    path = write(tmp_path, "bad.csv", text)
    with pytest.raises(RoadError, match=match):
        FileRoad(full, path, t_end=0.01)


def test_file_too_short_names_what_is_needed(tmp_path, full):
    path, *_ = distance_csv(tmp_path, length=50.0)
    FileRoad(full, path, t_end=2.0)  # 2.6 m wheelbase + 40 m fits in 50 m
    with pytest.raises(RoadError, match=r"covers x = 0 … 50 m.*needs x up to 62.6 m"):
        FileRoad(full, path, t_end=3.0)
    with pytest.raises(RoadError, match=r"rear axle starts at x = -1.6 m; use an offset >= 2.6"):
        FileRoad(full, path, t_end=1.0, offset=1.0)
    tpath = write(tmp_path, "t.csv", "t,a,b,c,d\n0,0,0,0,0\n1,0,0,0,0\n")
    with pytest.raises(RoadError, match=r"covers t = 0 … 1 s, but the run needs 0 … 2 s"):
        FileRoad(full, tpath, t_end=2.0)
    with pytest.raises(RoadError, match="cannot read road file"):
        FileRoad(full, tmp_path / "missing.csv", t_end=1.0)


# --------------------------------------------------------------------------------------
# write_road: atomic, validated
# --------------------------------------------------------------------------------------


def test_write_road_writes_nothing_on_bad_input(tmp_path, full):
    road = RandomRoad(full, t_end=5.0, seed=1)
    out = tmp_path / "new"
    for kw, match in [
        (dict(t_end=0.0, dt=1e-3), "t_end must be"),
        (dict(t_end=5.0, dt=-1.0), "dt must be"),
        (dict(t_end=0.005, dt=1e-3), "at least 16"),
        (dict(t_end=10.0, dt=1e-3), "built for 0 <= t <= 5 s"),  # road shorter than asked
    ]:
        with pytest.raises(RoadError, match=match):
            write_road(road, out, **kw)
        assert not out.exists()
    afile = write(tmp_path, "afile", "x")
    with pytest.raises(RoadError, match="not a folder"):
        write_road(road, afile, t_end=5.0, dt=1e-3)


def test_write_road_failure_keeps_the_old_files(tmp_path, full, monkeypatch):
    out = tmp_path / "out"
    road = RandomRoad(full, t_end=2.0, seed=1)
    write_road(road, out, t_end=2.0, dt=1e-3)
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def broken(*args, **kwargs):
        raise RuntimeError("renderer failed")

    import ridelab.reporting.road_psd as road_psd

    monkeypatch.setattr(road_psd, "plot_road_psd", broken)
    other = RandomRoad(full, t_end=2.0, seed=2)
    with pytest.raises(RuntimeError, match="renderer failed"):
        write_road(other, out, t_end=2.0, dt=1e-3)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # no temps, no new CSV


# --------------------------------------------------------------------------------------
# CLI entry point
# --------------------------------------------------------------------------------------


def test_road_from_options(tmp_path, full):
    base = dict(t_end=5.0, dt=1e-3, road_class=None, road_method=None, seed=None, road_file=None)
    bump = road_from_options(full, road="bump", **base)
    assert isinstance(bump, BumpRoad) and bump.height_left == 0.04
    assert isinstance(road_from_options(full, road="pothole", **base), PotholeRoad)
    rnd = road_from_options(full, road="random", **base)
    assert (rnd.method, rnd.G0, rnd.seed) == ("white-velocity", PAPER_G0, 0)  # paper default
    rnd = road_from_options(
        full, road="random", **{**base, "road_class": "d", "road_method": "harmonic", "seed": 7}
    )
    assert (rnd.method, rnd.G0, rnd.seed) == ("harmonic", 1024e-6, 7)
    t = grid(5.0, 1e-3)
    np.testing.assert_array_equal(
        rnd.displacement(t),
        RandomRoad(full, t_end=5.0, method="harmonic", road_class="D", seed=7).displacement(t),
    )
    assert road_from_options(full, road="random", **{**base, "G0": 5e-4}).G0 == 5e-4
    path, *_ = distance_csv(tmp_path)
    assert isinstance(
        road_from_options(full, road="file", **{**base, "road_file": str(path)}), FileRoad
    )
    with pytest.raises(RoadError, match="unknown road 'gravel'; known roads: bump, file"):
        road_from_options(full, road="gravel", **base)
    with pytest.raises(RoadError, match=r"--road-class .*not apply to --road bump"):
        road_from_options(full, road="bump", **{**base, "road_class": "C"})
    with pytest.raises(RoadError, match=r"--road-file .*not apply to --road random"):
        road_from_options(full, road="random", **{**base, "road_file": "x.csv"})
    with pytest.raises(RoadError, match="needs --road-file"):
        road_from_options(full, road="file", **base)
    with pytest.raises(RoadError, match="--seed must be a non-negative integer"):
        road_from_options(full, road="random", **{**base, "seed": -3})


# --------------------------------------------------------------------------------------
# Conformance over the registry
# --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def road_options(tmp_path_factory):
    path, *_ = distance_csv(tmp_path_factory.mktemp("roads"), length=100.0)
    # Roads that need options get them here; a new road without an entry gets {} and fails
    # below if it cannot be built from defaults.
    return {"random": {"seed": 3}, "file": {"path": str(path)}}


@pytest.mark.parametrize("name", sorted(ROADS))
@pytest.mark.parametrize("car_name", ["full", "half", "quarter"])
def test_registry_conformance(cars, road_options, name, car_name):
    car = cars[car_name]
    t_end, dt = 3.0, 1e-3
    opts = road_options.get(name, {})
    road = make_road(name, car, t_end=t_end, dt=dt, **opts)
    assert road.name == name and road.n_wheels == car.n_corners
    rng = np.random.default_rng(0)
    t = np.concatenate([grid(t_end, dt), np.sort(rng.uniform(0, t_end, 200))])
    w = road.displacement(t)
    assert w.shape == (t.size, car.n_corners) and w.dtype == np.float64
    assert np.all(np.isfinite(w))
    for tk in (0.0, 1.2345, t_end):
        np.testing.assert_array_equal(road(tk), road.displacement(np.array([tk]))[0])
    again = make_road(name, car, t_end=t_end, dt=dt, **opts)
    np.testing.assert_array_equal(again.displacement(t), w)
    v = road.velocity(t)
    assert v is None or (v.shape == w.shape and np.all(np.isfinite(v)))
    assert all(isinstance(b, float) for b in road.breakpoints)
    json.dumps(road.describe())  # plain data for run metadata
    assert road.describe()["name"] == name


def test_road_file_reference_states_the_readers_thresholds():
    """The road-file reference is the reader's module docstring: the thresholds it states
    in words must be the constants the reader warns at."""
    import ridelab.roads._file as road_file

    doc = " ".join((road_file.__doc__ or "").split())
    assert road_file.MAX_PLAUSIBLE_ELEVATION == 1e4 and "more than 10 km" in doc
    assert road_file.MAX_PLAUSIBLE_SLOPE == 1.0 and "steeper than 1, i.e. 45 degrees" in doc
    for name in (*road_file.DISTANCE_COLUMNS, *road_file.TIME_COLUMNS):
        assert f"``{name}``" in doc, name
