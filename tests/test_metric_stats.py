"""The metrics' compiled sufficient statistics (``metrics._stats``) against the numpy
expressions of their definitions, and the metrics built on them against the same
expressions applied to a run's arrays.

Extremes, counts, first crossings and MTVV's window sums are compared exactly (the kernels
visit the same numbers and compare them as numpy does). Sums of squares and time integrals
are compared to 1e-13 relative: the kernels add in time order where numpy adds pairwise,
which differs by rounding only, a few units in the last place times sqrt(N) at most
(N <= 10^4 here: about 1e-14).
"""

from __future__ import annotations

import numpy as np
import pytest

import ridelab
from ridelab.metrics import run_metrics
from ridelab.metrics._iso2631 import a_w, crest_factor, mtvv, vdv, vibration_summaries
from ridelab.metrics._road_holding import dynamic_tyre_load
from ridelab.metrics._stats import (
    HIGH,
    LOW,
    PEAK,
    SUMSQ,
    crossing_stats,
    effort_stats,
    row_stats,
    vibration_stats,
)

SUM_RTOL = 1e-13  # time-order against pairwise summation (module docstring)


def _signals(k: int = 5, n: int = 3001, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x = rng.standard_normal((k, n)) * rng.uniform(0.1, 10.0, (k, 1))
    x[min(1, k - 1)] -= 50.0  # a row whose largest magnitude is its least value
    x[min(2, k - 1), n // 3] = 80.0  # one spike, not at the start
    return x


def test_row_stats_are_the_sums_and_extremes_numpy_gives() -> None:
    x = _signals()
    s = row_stats(x)
    np.testing.assert_allclose(s[:, SUMSQ], np.sum(x * x, axis=1), rtol=SUM_RTOL, atol=0)
    np.testing.assert_array_equal(s[:, PEAK], np.max(np.abs(x), axis=1))
    np.testing.assert_array_equal(s[:, LOW], np.min(x, axis=1))
    np.testing.assert_array_equal(s[:, HIGH], np.max(x, axis=1))
    # a strided view (a C array's transpose) is read as the same rows
    np.testing.assert_array_equal(row_stats(np.ascontiguousarray(x.T).T), s)


def test_row_stats_mark_a_row_with_a_nan_and_read_an_empty_row_as_zero() -> None:
    x = _signals(k=2)
    x[0, 10] = np.nan
    s = row_stats(x)
    assert np.isnan(s[0]).all()  # as np.max / np.min / np.sum of a row with a NaN
    assert np.isfinite(s[1]).all()
    empty = row_stats(np.zeros((3, 0)))
    np.testing.assert_array_equal(empty[:, SUMSQ], 0.0)
    np.testing.assert_array_equal(empty[:, PEAK], 0.0)


@pytest.mark.parametrize("first", [0, 7, 2999])
def test_crossing_stats_count_the_samples_with_any_row_set_and_find_the_first(first) -> None:
    rng = np.random.default_rng(first)
    mask = np.zeros((4, 3000), dtype=bool)
    mask[rng.integers(0, 4, 40), rng.integers(first, 3000, 40)] = True
    mask[2, first] = True
    mask[0, first] = True  # two rows at one sample count once
    count, at = crossing_stats(mask)
    any_col = np.any(mask, axis=0)
    assert count == int(np.count_nonzero(any_col))
    assert at == int(np.argmax(any_col)) == first
    assert crossing_stats(np.zeros((4, 10), dtype=bool)) == (0, -1)


@pytest.mark.parametrize("window", [1, 250, 1000, 3001])
def test_vibration_stats_are_the_sums_extremes_and_running_window_of_numpy(window) -> None:
    x = _signals()
    v = vibration_stats(x, window)
    a2 = x * x
    np.testing.assert_allclose(v[:, 0], np.sum(a2, axis=1), rtol=SUM_RTOL, atol=0)
    np.testing.assert_allclose(v[:, 1], np.sum(a2 * a2, axis=1), rtol=SUM_RTOL, atol=0)
    np.testing.assert_array_equal(v[:, 2], np.max(np.abs(x), axis=1))
    cs = np.cumsum(a2, axis=1)  # the windows as mtvv forms them: C[j+k] - C[j]
    k = window
    best = (
        cs[:, k - 1]
        if k == x.shape[1]
        else np.maximum(cs[:, k - 1], np.max(cs[:, k:] - cs[:, :-k], axis=1))
    )
    np.testing.assert_array_equal(v[:, 3], best)


def test_vibration_summaries_are_the_iso_2631_definitions_of_each_row() -> None:
    fs = 500.0
    x = _signals(k=3, n=4001)
    x[2] = 0.0  # an all-zero signal: crest factor and ratios 0
    for row, s in zip(x, vibration_summaries(x, fs), strict=True):
        np.testing.assert_allclose(s["a_w"], a_w(row), rtol=SUM_RTOL, atol=0)
        np.testing.assert_allclose(s["vdv"], vdv(row, fs), rtol=SUM_RTOL, atol=0)
        assert s["mtvv"] == float(mtvv(row, fs))  # the same window sums: exact
        np.testing.assert_allclose(s["crest_factor"], crest_factor(row), rtol=SUM_RTOL, atol=0)
    # a record shorter than the 1 s window gives its overall RMS as its MTVV
    short = _signals(k=1, n=300)
    (s,) = vibration_summaries(short, fs)
    np.testing.assert_allclose(s["mtvv"], s["a_w"], rtol=SUM_RTOL)


def test_effort_stats_are_the_trapezoid_integrals_and_peaks_of_the_summed_powers() -> None:
    rng = np.random.default_rng(3)
    m, n = 4, 2001
    f = rng.standard_normal((m, n)) * 500.0
    rate = rng.standard_normal((m, n)) * 0.2
    q = rng.standard_normal((m, n)) * 1e-3
    t = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, n))  # a non-uniform grid: each step's own h
    ps = 5e6
    energy, peaks = effort_stats(f, rate, q, t, ps)
    p = f * rate
    total = np.sum(p, axis=0)
    supply = ps * np.sum(np.abs(q), axis=0)
    want = [
        np.trapezoid(total, t),
        np.trapezoid(np.sum(np.maximum(p, 0.0), axis=0), t),
        np.trapezoid(np.sum(np.maximum(-p, 0.0), axis=0), t),
        np.trapezoid(supply, t),
    ]
    # the net integral cancels: compare it on the scale of the absorbed and delivered parts
    scale = max(abs(w) for w in want)
    np.testing.assert_allclose(energy, want, rtol=0, atol=SUM_RTOL * scale)
    assert peaks[0] == np.max(np.abs(total))  # the same per-sample sums: exact
    assert peaks[1] == np.max(supply)


@pytest.fixture(scope="module", params=[0.135, 0.2])
def strained_run(request):
    """A run past its limits: ARC on a bump of 0.135 m (travel 1.03 y_max at worst: the
    statistics' shortcut, no pass where the worst is within the limit, is right at its edge)
    or 0.2 m (1.6 y_max, 8 % of the run), 0.8 of it on the right; wheels are pulled down in
    both (6 % and 9 %)."""
    h = request.param
    opts = {"start": 0.2, "height_left": h, "height_right": 0.8 * h}
    return ridelab.simulate("sun2013", "arc", "bump", t_end=2.0, road_options=opts)


def test_the_limits_read_from_the_statistics_are_the_masks_numpy_gives(strained_run) -> None:
    res = strained_run
    m = run_metrics(res)
    lim = m["sim"]["limits"]
    t = res.t
    defl = np.abs(res.deflection)
    over = np.any(defl > res.vehicle.params.y_max, axis=1)
    assert over.any(), "the test needs a run past its travel"
    assert lim["travel"]["exceeded"]
    assert lim["travel"]["first_time"] == t[np.argmax(over)]
    assert lim["travel"]["time_fraction"] == np.mean(over)
    assert lim["travel"]["worst_ratio"] == np.max(defl) / res.vehicle.params.y_max
    assert m["suspension"]["peak"] == np.max(defl, axis=0).tolist()
    np.testing.assert_allclose(m["suspension"]["rms"], np.sqrt(np.mean(defl**2, axis=0)),
                               rtol=SUM_RTOL)  # fmt: skip
    dF = dynamic_tyre_load(res)
    W = res.vehicle.static_wheel_loads()
    lifted = (W + dF) < 0.0
    assert lifted.any(), "the test needs a wheel pulled down"
    rh = m["road_holding"]
    assert rh["min_load"] == np.min(W + dF, axis=0).tolist()
    assert rh["lift_off"] == np.any(lifted, axis=0).tolist()
    assert rh["lift_off_time"] == (np.count_nonzero(lifted, axis=0) * (t[1] - t[0])).tolist()
    assert rh["lift_off_fraction"] == np.mean(np.any(lifted, axis=1))
    assert lim["lift_off"]["time_fraction"] == np.mean(np.any(lifted, axis=1))
    assert lim["lift_off"]["first_time"] == t[np.argmax(np.any(lifted, axis=1))]
    e = m["effort"]
    assert e["force_peak"] == np.max(np.abs(res.f), axis=0).tolist()
    assert e["valve_peak"] == np.max(np.abs(res.u), axis=0).tolist()
    np.testing.assert_allclose(e["force_rms"], np.sqrt(np.mean(res.f**2, axis=0)),
                               rtol=SUM_RTOL)  # fmt: skip


def test_a_run_within_its_limits_reports_no_crossing() -> None:
    res = ridelab.simulate("sun2013", "arc", "bump", t_end=1.0, road_options={"start": 0.2})
    lim = run_metrics(res)["sim"]["limits"]
    for name in ("travel", "force", "lift_off", "valve_saturation"):
        assert not lim[name]["exceeded"] and lim[name]["first_time"] is None
        assert lim[name]["time_fraction"] == 0.0


@pytest.mark.parametrize(
    "plant", [{"actuator.Ps": 2e5}, {"actuator.xv_max": 2e-5}, {}], ids=["ps", "spool", "none"]
)
def test_the_valve_masks_are_their_definitions_with_or_without_a_saturation(plant) -> None:
    """Where the largest force or opening is within what saturates a valve the masks are
    not formed (all False); where it is not they are: either way they equal the numpy
    definitions (a supply of 0.2 MPa leaves no pressure drop 2.4 % of the run; a 20 µm
    spool limit holds the opening at its limit; the paper's valve saturates in neither)."""
    from ridelab.metrics._limits import valve_masks

    res = ridelab.simulate("sun2013", "arc", "bump", t_end=1.0, road_options={"start": 0.2},
                           plant=plant)  # fmt: skip
    act = res.config.actuator
    u, f = res.u, res.f
    no_drop = ((act.Ps - np.sign(u) * f / act.A) <= 0.0) & (u != 0.0)
    at = (np.abs(u) >= act.xv_max * (1 - 1e-12) if act.xv_max is not None
          else np.zeros(u.shape, dtype=bool))  # fmt: skip
    got = valve_masks(res)
    np.testing.assert_array_equal(got[0], no_drop)
    np.testing.assert_array_equal(got[1], at)
    union = np.any(no_drop | at, axis=1)
    assert bool(union.any()) == bool(plant)
    lim = run_metrics(res)["sim"]["limits"]["valve_saturation"]
    assert lim["time_fraction"] == np.mean(np.any(no_drop, axis=1))


def test_warm_up_compiles_each_kernel_for_its_one_signature() -> None:
    """Every kernel is compiled once, whatever layout it is called with after (a C array,
    a transposed view, a read-only one), so a warm-up leaves nothing to compile."""
    from ridelab.metrics import _stats

    assert _stats.warm_up() >= 0.0
    kernels = (_stats.row_stats, _stats.crossing_stats, _stats.vibration_stats,
               _stats.effort_stats)  # fmt: skip
    x = _signals(k=4, n=50)
    frozen = x.copy()
    frozen.flags.writeable = False
    for rows in (x, np.ascontiguousarray(x.T).T, frozen):
        row_stats(rows)
        crossing_stats(rows > 0)
    assert all(len(k._jit.signatures) == 1 for k in kernels)


def test_a_backend_made_while_the_kernels_compile_compiles_the_metrics_meanwhile(
    monkeypatch,
) -> None:
    """make_backend waits for a background compilation; while it would, the metrics'
    kernels are compiled in this process (the workers then load them all from the cache)."""
    import ridelab.metrics._stats as stats
    import ridelab.simulation as simulation
    from ridelab.studies._backends import make_backend

    calls = []
    monkeypatch.setattr(stats, "warm_up", lambda: calls.append("metrics") or 0.0)
    monkeypatch.setattr(simulation, "wait_for_kernels", lambda batch=False: calls.append(
        "wait") or 0.0)  # fmt: skip
    for compiling, want in ((True, ["metrics", "wait"]), (False, ["wait"])):
        calls.clear()
        monkeypatch.setattr(simulation, "compiling_in_background", lambda c=compiling: c)
        make_backend("embedded", 1, None).close()
        assert calls == want
