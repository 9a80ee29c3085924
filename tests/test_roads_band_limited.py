"""The band-limited random road (issue 22): ISO 8608's line inside its band, nothing below it,
only linear interpolation's images above it, and the same road at any simulation step.

Every figure is checked against a reference computed here, not by the generator: the ISO
8608 line ``G0 (n/n0)^-2`` and its integrals, Welch's PSD (scipy.signal.welch), the images of
linear interpolation summed term by term, the isotropic coherence ``z K1(z)`` (scipy.special),
the frequency-domain prediction of :mod:`ridelab.analysis` (another path through the linear
model) and the harmonic road (the same spectrum, made another way). The ``filtered`` road
fails the checks that matter, so they are not vacuous.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy.signal import csd, welch
from scipy.special import k1

import ridelab
from ridelab.analysis import random_road_rms
from ridelab.config import load_config
from ridelab.errors import RoadError
from ridelab.roads import RandomRoad, generate_tracks
from ridelab.vehicles import build_vehicle

G0 = 256e-6  # m³: ISO 8608 class C's geometric mean (the paper's road)
N0 = 0.1  # 1/m, ISO 8608's reference spatial frequency
BAND = (0.011, 2.83)  # 1/m, ISO 8608's band
V = 20.0  # m/s, the sun2013 car's speed
STEPS = (2.5e-4, 5e-4, 1e-3)  # s


def iso(n):
    """ISO 8608's displacement PSD (m³, one-sided) at n (1/m)."""
    return G0 * (np.asarray(n) / N0) ** -2.0


ISO_VAR_Z = G0 * N0**2 * (1 / BAND[0] - 1 / BAND[1])  # m², ∫ Gd dn over the band
ISO_VAR_SLOPE = (2 * math.pi) ** 2 * G0 * N0**2 * (BAND[1] - BAND[0])  # ∫ (2 pi n)² Gd dn


@pytest.fixture(scope="module")
def cars():
    return {
        "full": build_vehicle(load_config("sun2013")),
        "quarter": build_vehicle(load_config("sun2013-quarter")),
    }


def grid(t_end: float, dt: float) -> np.ndarray:
    return np.arange(math.floor(t_end / dt + 1e-9) + 1) * dt


def image_fractions(u: np.ndarray, m_max: int = 2000) -> tuple[np.ndarray, np.ndarray]:
    """Power of linear interpolation's images relative to the in-band line, for lines at
    ``u = n dx``: ``(sum_{m != 0} (u/(u+m))^4, sum_{m != 0} (u/(u+m))^2)`` (displacement,
    slope), summed term by term (the slope's tail beyond m_max, ``2 u² / m_max``, added).

    Derivation: the linear interpolant is the samples convolved with a triangle, whose
    transform is ``dx sinc²(n dx)``; a sampled line at n repeats at ``n + m/dx`` and
    ``|sinc(u + m)| = |sin(pi u)| / (pi |u + m|)``, so image m over the line (whose amplitude
    was divided by ``sinc²(u)``) is ``(u/(u+m))²`` in amplitude, times ``(u+m)/u`` more in
    slope.
    """
    m = np.concatenate([np.arange(-m_max, 0), np.arange(1, m_max + 1)]).astype(float)
    r = u[:, None] / (u[:, None] + m[None, :])
    return np.sum(r**4, axis=1), np.sum(r**2, axis=1) + 2 * u**2 / m_max


def engine_view(car, method: str, dt: float, t_end: float = 100.0) -> tuple[np.ndarray, ...]:
    """RMS displacement (m) and velocity (m/s) per wheel of the road as the fast engine reads
    it at step dt: ``road.displacement`` at its integration nodes ``k dt`` (what
    simulation/_engine.py's ``_road_nodes`` samples), linear between them, so the velocity
    is the difference quotient on each step."""
    road = RandomRoad(car, t_end=t_end, dt=dt, method=method, seed=1)
    w = road.displacement(grid(t_end, dt))
    v = np.diff(w, axis=0) / dt
    return np.sqrt(np.mean(w**2, axis=0)), np.sqrt(np.mean(v**2, axis=0))


def spread(values: list[np.ndarray]) -> float:
    """Largest (max - min) / min over the steps, of any wheel."""
    a = np.array(values)
    return float(np.max(np.ptp(a, axis=0) / np.min(a, axis=0)))


# --------------------------------------------------------------------------------------
# The same road at any step
# --------------------------------------------------------------------------------------


def test_the_road_the_engine_reads_has_the_same_rms_at_any_step(cars):
    views = [engine_view(cars["full"], "band-limited", dt) for dt in STEPS]
    z_spread = spread([z for z, _ in views])
    v_spread = spread([v for _, v in views])
    print(f"band-limited: RMS spread over {STEPS} s: displacement {z_spread:.2e}, "
          f"velocity {v_spread:.2e}")  # fmt: skip
    # The tolerance. Measured 1e-5 and 0.3 %: what remains is the engine's own
    # linear reading between its nodes, sinc²(f dt) of the velocity power (-0.35 % over the
    # band at 1 ms) and the images it keeps (+0.36 % at 0.25 ms).
    assert z_spread <= 0.01
    assert v_spread <= 0.01
    # ... and the velocity is ISO 8608's: V 2 pi sqrt(G0 n0² (n_hi - n_lo)) = 0.3376 m/s,
    # within 1 % (the images, +0.2 %, the engine's reading, <= 0.2 %, and 2 km of
    # deterministic-amplitude lines: measured <= 0.2 %).
    for _, v in views:
        np.testing.assert_allclose(v, V * math.sqrt(ISO_VAR_SLOPE), rtol=0.01)


def test_the_step_check_catches_the_filtered_road(cars):
    """The same check on the ``filtered`` road, which is the ISO line up to the grid's
    Nyquist frequency: its velocity variance is proportional to 1/dt, so its RMS doubles
    from 1 ms to 0.25 ms, and the check above would fail by a factor of 100."""
    v = [engine_view(cars["full"], "filtered", dt)[1] for dt in STEPS]
    assert spread(v) > 0.5
    # white slope up to Nyquist 1/(2 V dt): v_rms² = 4 pi² n0² G0 V / (2 dt); chi-square
    # scatter of 4e5 steps is < 0.5 %, the low-cut filter removes 0.1 %.
    for dt, v_dt in zip(STEPS, v, strict=True):
        np.testing.assert_allclose(v_dt, math.sqrt(4 * math.pi**2 * N0**2 * G0 * V / (2 * dt)),
                                   rtol=0.02)  # fmt: skip


def test_same_seed_same_road_function_whatever_the_step(cars):
    car = cars["full"]
    roads = [RandomRoad(car, t_end=20.0, dt=dt, method="band-limited", seed=4) for dt in STEPS]
    t = np.sort(np.random.default_rng(0).uniform(0.0, 20.0, 2000))
    ref = roads[-1].displacement(t)
    for road in roads[:-1]:
        # The grid is the band's, not dt's: the same samples, read at the same times.
        np.testing.assert_array_equal(road.profiles, roads[-1].profiles)
        assert road.dt == roads[-1].dt
        np.testing.assert_array_equal(road.displacement(t), ref)
    road = roads[-1]
    dx = 1 / (16 * BAND[1])  # m: OVERSAMPLE = 16 nodes on the band's shortest wavelength
    assert road.dx == pytest.approx(dx, rel=1e-12) and road.dt == pytest.approx(dx / V)
    d = road.describe()
    assert d["method"] == "band-limited" and d["band"] == list(BAND)
    assert d["band_hz"] == pytest.approx([V * BAND[0], V * BAND[1]])  # 0.22 .. 56.6 Hz
    assert d["grid_dx"] == pytest.approx(dx) and d["dt"] == pytest.approx(dx / V)
    assert tuple(road.valid_band) == BAND


# --------------------------------------------------------------------------------------
# Spectrum
# --------------------------------------------------------------------------------------


def test_psd_is_iso8608_inside_the_band_and_nothing_below(cars):
    # 50 km of both tracks, read every 5 ms (0.1 m: Nyquist 5 1/m; the images, 42..48 1/m,
    # fold into the band at 1e-5 of it). Welch: 1.6 km segments, dn = 6.1e-4 1/m.
    T, dt = 2500.0, 0.005
    road = RandomRoad(cars["full"], t_end=T, method="band-limited", seed=1, zero_start=False)
    z = road.displacement(grid(T, dt))[:, :2].T
    n, G = welch(z, fs=1 / (V * dt), nperseg=2**14, detrend="constant", axis=-1)
    G, dn = G.mean(axis=0), n[1]
    # Third-octave bands, 4 bins (Hann's main lobe is +-2) inside the hard band edges.
    edges = np.geomspace(*BAND, round(10 * math.log10(BAND[1] / BAND[0])) + 1)
    centre, dev = [], []
    for lo, hi in itertools.pairwise(edges):
        sel = (n >= max(lo, BAND[0] + 4 * dn)) & (n < min(hi, BAND[1] - 4 * dn))
        if np.any(sel):
            centre.append(math.sqrt(lo * hi))
            dev.append(10 * math.log10(np.mean(G[sel]) / np.mean(iso(n[sel]))))
    centre, dev = np.array(centre), np.array(dev)
    print("third-octave deviation (dB):", np.round(dev, 3))
    # The 0.5 dB. Over 30 seeds the worst band was 0.20 dB and each band's scatter
    # <= 0.06 dB (the lowest, 1 Welch bin x 60 segments x 2 tracks), so 0.5 dB is > 8 sigma.
    assert np.max(np.abs(dev)) <= 0.5, dev
    # Above 1.4 1/m each band scatters <= 0.006 dB: 0.05 dB resolves the sinc²(n dx)
    # pre-compensation, without which the road would be -0.035 .. -0.09 dB low there.
    assert np.max(np.abs(dev[centre > 1.4])) <= 0.05, dev[centre > 1.4]
    # Below the band: nothing but Hann leakage (measured 1e-6 of the band's lowest level);
    # the filtered road is flat there at ~0.8 of it.
    below = (n > 0) & (n < BAND[0] - 4 * dn)
    assert np.mean(G[below]) <= 1e-3 * iso(BAND[0])


@pytest.mark.parametrize("method", ["band-limited", "filtered"])
def test_power_above_the_band_is_only_the_interpolation_images(cars, method):
    # 1.2 km of one track read 32 times per road grid step (dx/32: the sampling's aliases
    # add coherently to the images it folds, +0.7 % of their power; at dx/8 it is +10 %).
    T = 60.0
    road = RandomRoad(cars["quarter"], t_end=T, method=method, seed=2)
    step = road.dt / 32
    z = road.displacement(grid(T, step))[:, 0]
    dxs = V * step
    slope = np.diff(z) / dxs  # exact: every sub-step lies inside one grid interval
    kw = dict(fs=1 / dxs, nperseg=2**17, detrend="linear")
    n, Gz = welch(z, **kw)
    _, Gs = welch(slope, **kw)
    above = n > BAND[1] + 4 * n[1]
    out_z = np.sum(Gz[above]) * n[1]
    out_s = np.sum(Gs[above]) * n[1]
    # The stated bound (roads._random's docstring): with u = n dx <= 1/16 the images carry
    # E_d(u) <= c_d u⁴ of a line's displacement power and E_v(u) <= c_v u² of its slope
    # power (E/u^k grows with u), c = E(1/16) 16^k; integrated over the ISO line,
    #   var_out(z)     <= c_d dx⁴ G0 n0² (n_hi³ - n_lo³) / 3      = (3.2 µm)² for class C
    #   var_out(slope) <= c_v dx² (2 pi)² G0 n0² (n_hi³ - n_lo³) / 3 = 0.43 % of the band's
    dx = 1 / (16 * BAND[1])
    u_max = np.array([BAND[1] * dx])
    e_d, e_v = image_fractions(u_max)
    cube = G0 * N0**2 * (BAND[1] ** 3 - BAND[0] ** 3) / 3
    bound_z = e_d[0] / u_max[0] ** 4 * dx**4 * cube
    bound_s = e_v[0] / u_max[0] ** 2 * dx**2 * (2 * math.pi) ** 2 * cube
    print(f"{method}: above the band {math.sqrt(out_z) * 1e6:.3f} µm RMS (bound "
          f"{math.sqrt(bound_z) * 1e6:.3f}), slope {out_s / ISO_VAR_SLOPE:.5f} of the band's "
          f"(bound {bound_s / ISO_VAR_SLOPE:.5f})")  # fmt: skip
    if method == "filtered":
        # the ISO line up to Nyquist: 0.86 mm RMS above the band, 8x the band's slope power
        assert out_z > 1e4 * bound_z and out_s > 100 * bound_s
        return
    # Upper: the bound, plus 2 % for the sampling's coherent aliases (+0.7 %) and Welch.
    # Lower: the exact image power is 0.986 (z) and 0.997 (slope) of the bound, so the
    # measurement sees the images (measured 0.997 and 0.997 of the bound).
    assert 0.95 * bound_z <= out_z <= 1.02 * bound_z
    assert 0.95 * bound_s <= out_s <= 1.02 * bound_s


def test_slope_variance_is_the_iso_line_plus_its_images(cars):
    """Precise: the road's slope is piecewise constant, so its mean square over the profile
    is exact from the node values; with deterministic amplitudes and a record of about one
    period it scatters by only <= 4.5e-4 (measured over 3 seeds). The ISO line's slope variance
    times (1 + the images' share) must come out within 0.15 %; without the sinc² amplitude
    compensation it would be 0.86 % lower."""
    road = RandomRoad(cars["quarter"], t_end=1000.0, method="band-limited", seed=3)
    z = road.displacement(road.grid_times[road.grid_times >= 0.0])[:, 0]
    slope = np.diff(z) / road.dx
    dx = 1 / (16 * BAND[1])
    n = np.linspace(*BAND, 401)
    _, e_v = image_fractions(n * dx)
    # the slope PSD (2 pi n)² Gd is flat, 4 pi² G0 n0²: the images' share is E_v's mean
    expected = ISO_VAR_SLOPE * (1 + np.trapezoid(e_v, n) / (BAND[1] - BAND[0]))
    ratio = np.mean(slope**2) / expected
    print(f"slope variance / (ISO line + images) = {ratio:.5f}")
    assert abs(ratio - 1) <= 1.5e-3


# --------------------------------------------------------------------------------------
# Tracks, seeds, bad input
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("coherence", ["independent", "isotropic"])
def test_left_right_coherence(cars, coherence):
    T, dt = 1000.0, 0.0025  # 20 km read every 5 cm
    road = RandomRoad(cars["full"], t_end=T, method="band-limited", seed=5, coherence=coherence)
    L, R = road.displacement(grid(T, dt))[:, :2].T
    nperseg = 2**13
    kw = dict(fs=1 / (V * dt), nperseg=nperseg, detrend="linear")
    n, Pxy = csd(L, R, **kw)
    _, Pxx = welch(L, **kw)
    _, Pyy = welch(R, **kw)
    B = road.track_width  # c + d = 1.5 m
    z = 2 * np.pi * n * B
    rho = np.ones_like(n)
    rho[1:] = z[1:] * k1(z[1:])  # isotropic surface, waviness 2 (Dodds & Robson 1973)
    if coherence == "independent":
        rho = np.zeros_like(n)
    edges = np.geomspace(0.02, 1.0, 18)  # rho from 0.97 to 0.02 for B = 1.5 m
    K = L.size // nperseg  # non-overlapping segments (conservative)
    for lo, hi in itertools.pairwise(edges):
        sel = (n >= lo) & (n < hi)
        est = np.sum(Pxy.real[sel]) / math.sqrt(np.sum(Pxx[sel]) * np.sum(Pyy[sel]))
        model = np.sum(rho[sel] * np.sqrt(Pxx[sel] * Pyy[sel])) / math.sqrt(
            np.sum(Pxx[sel]) * np.sum(Pyy[sel])
        )
        # Std of a coherence estimate from K segments and M bins ~ (1 - rho²)/sqrt(2 K M)
        # (Carter, Knapp & Nuttall 1973); 4 sigma, plus 0.005 for its O(1/K) bias.
        tol = 4 * (1 - model**2) / math.sqrt(2 * K * np.count_nonzero(sel)) + 0.005
        assert abs(est - model) <= tol, (lo, est, model, tol)
    # the left track does not depend on the coherence
    ind = RandomRoad(cars["full"], t_end=5.0, method="band-limited", seed=5)
    other = RandomRoad(cars["full"], t_end=5.0, method="band-limited", seed=5,
                       coherence=coherence)  # fmt: skip
    np.testing.assert_array_equal(ind.profiles[0], other.profiles[0])


def test_seed_reproducibility(cars):
    car = cars["full"]
    t = grid(10.0, 1e-3)
    kw = dict(t_end=10.0, method="band-limited", road_class="D", coherence="isotropic")
    state = np.random.get_state()  # noqa: NPY002 - the legacy global RNG must play no part
    a = RandomRoad(car, seed=7, **kw).displacement(t)
    np.random.seed(123)  # noqa: NPY002
    b = RandomRoad(car, seed=7, **kw).displacement(t)
    c = RandomRoad(car, seed=np.random.default_rng(7), **kw).displacement(t)
    d = RandomRoad(car, seed=8, **kw).displacement(t)
    np.random.set_state(state)  # noqa: NPY002
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, c)  # an int seed is default_rng(seed)
    # only the level start coincides: front at t = 0, rear up to 0.13 s (131 samples)
    assert np.count_nonzero(a == d) == 2 * 1 + 2 * 131
    # the spelling is normalised like the other methods'
    e = RandomRoad(car, seed=7, **{**kw, "method": "Band_Limited"}).displacement(t)
    np.testing.assert_array_equal(a, e)


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(band=(2.0, 1.0)), "0 < n_lo < n_hi"),
        (dict(band=(0.011, math.inf)), "0 < n_lo < n_hi"),
        (dict(band=(0.0, 2.83)), "0 < n_lo < n_hi"),
        (dict(band=2.83), "band must be"),
        # 10/n_lo = 1e8 m of period at dx = 0.022 m: 4.5e9 samples, refused before any
        # allocation (the cap of every sampled road, 1e8 per track)
        (dict(band=(1e-7, 2.83)), r"needs 4.53e\+09 samples per track .* limit 1e\+08"),
        # a 1 cm wave on 100 s at 20 m/s: 3.2e9 samples
        (dict(band=(0.011, 1e5), t_end=100.0), r"needs 3.22e\+09 samples .* shorten the run"),
        (dict(method="band-limted"), "unknown random-road method .* band-limited"),
    ],
)
def test_bad_input(cars, kw, match):
    with pytest.raises(RoadError, match=match):
        RandomRoad(cars["full"], **{"t_end": 1.0, "method": "band-limited", "seed": 0, **kw})


def test_generate_tracks_refuses_a_grid_too_coarse_for_the_band():
    rng = np.random.default_rng(0)
    with pytest.raises(RoadError, match=r"coarser than 1/\(OVERSAMPLE n_hi\) = 0\.02208 m"):
        generate_tracks("band-limited", 1000, 0.05, G0=G0, rng=rng)  # V dt at 2.5 ms
    z = generate_tracks("band-limited", 1000, 0.02, G0=G0, rng=rng)  # finer: V dt at 1 ms
    assert z.shape == (2, 1000) and np.all(np.isfinite(z))


# --------------------------------------------------------------------------------------
# The car on it
# --------------------------------------------------------------------------------------

SEEDS = range(1, 7)


def _passive_rms(method: str) -> tuple[np.ndarray, float]:
    """Per seed (200 s runs, first 5 s dropped: the car starts at rest): the heave's
    standard deviation (m; the level start leaves the body a random offset, which no
    stationary prediction has) and the heave acceleration's RMS (m/s²); and the step."""
    out = []
    for seed in SEEDS:
        r = ridelab.simulate("sun2013", "passive", "random", t_end=200.0,
                             road_options={"method": method, "seed": seed})  # fmt: skip
        keep = r.t >= 5.0
        out.append((np.std(r.body[keep, 0]), math.sqrt(np.mean(r.body_acc[keep, 0] ** 2))))
    return np.array(out), r.info["dt"]


@pytest.fixture(scope="module")
def passive_runs():
    return {m: _passive_rms(m) for m in ("band-limited", "harmonic", "filtered")}


def test_passive_heave_agrees_with_harmonic_and_the_prediction(passive_runs):
    (bl, dt), (hm, _) = passive_runs["band-limited"], passive_runs["harmonic"]
    pred = random_road_rms("sun2013", "passive", outputs=["heave", "heave_acc"],
                           method="band-limited", dt=dt)  # fmt: skip
    pred = np.array([pred["heave"], pred["heave_acc"]])
    mean_bl, mean_hm = bl.mean(axis=0), hm.mean(axis=0)
    print(f"heave {mean_bl[0] * 1e3:.3f} mm (harmonic {mean_hm[0] * 1e3:.3f}, predicted "
          f"{pred[0] * 1e3:.3f}); heave acc {mean_bl[1]:.4f} m/s² (harmonic {mean_hm[1]:.4f}, "
          f"predicted {pred[1]:.4f})")  # fmt: skip
    # Tolerances from the scatter of a 195 s run (8 seeds each, both roads): the heave,
    # ruled by 0.2-1 Hz (a few hundred lines, left/right phases random), 2.2-2.9 % per run,
    # so 1.2 % for a mean of 6, 1.7 % for the difference of two: 6 % is 3.5 sigma. The
    # heave acceleration (1-15 Hz, thousands of lines) 0.6 % per run: 2 % is > 5 sigma.
    for i, (same, model) in enumerate([(0.06, 0.05), (0.02, 0.015)]):  # heave, heave acc
        assert mean_bl[i] == pytest.approx(mean_hm[i], rel=same)
        assert mean_bl[i] == pytest.approx(pred[i], rel=model)
        assert mean_hm[i] == pytest.approx(pred[i], rel=model)


def test_the_heave_check_tells_the_filtered_road_apart(passive_runs):
    """Not vacuous: the filtered road's flat PSD below n_c (its low end) moves the car 19 %
    more in heave (measured over 8 seeds), three times the tolerance above."""
    (bl, _), (fl, _) = passive_runs["band-limited"], passive_runs["filtered"]
    assert fl[:, 0].mean() > 1.12 * bl[:, 0].mean()


def test_fast_and_scipy_engines_read_the_band_limited_road_alike():
    """The road's grid (1.1 ms at 20 m/s) is not the engine's (1 ms). The scipy reference
    reads road(t) and restarts at every node a wheel passes (the road's breakpoints, on its
    own grid): it integrates the road exactly. The fast engine reads the road at its own
    nodes and integrates the linear interpolant between them, an O(dt²) approximation of the
    road: measured 0.09 % of the heave acceleration's RMS at 1 ms (0.33 % at worst), 16
    times less at 0.25 ms. On roads built on the engine's grid the two agree to 1e-7."""
    opts = {"method": "band-limited", "seed": 3}
    fast = ridelab.simulate("sun2013", "passive", "random", t_end=0.5, road_options=opts)
    ref = ridelab.simulate("sun2013", "passive", "random", t_end=0.5, road_options=opts,
                           method="scipy")  # fmt: skip
    np.testing.assert_allclose(fast.road, ref.road, rtol=0, atol=1e-12)  # both: road(t_out)
    a, b = fast.body_acc[:, 0], ref.body_acc[:, 0]
    rms = math.sqrt(np.mean(b**2))
    assert math.sqrt(np.mean((a - b) ** 2)) <= 3e-3 * rms
    assert np.max(np.abs(a - b)) <= 1e-2 * rms
