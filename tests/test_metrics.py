"""ISO 2631-1 weighting and evaluation, road holding, actuator effort, comparison tables,
and the metrics.json extension keys."""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.signal import sosfreqz

import ridelab
from ridelab.config import load_config
from ridelab.errors import RidelabError
from ridelab.metrics import (
    a_w,
    comfort_metrics,
    comfort_reaction,
    contract_metrics,
    crest_factor,
    default_seats,
    effort_metrics,
    improvement_table,
    metric_value,
    mtvv,
    point_acceleration,
    road_holding_metrics,
    run_metrics,
    vdv,
    weight,
    weighting_error_db,
    weighting_response,
    weighting_sos,
    weighting_valid_to_hz,
)
from ridelab.vehicles import build_vehicle

# One-third-octave band centres (nominal) 0.5 ... 80 Hz, ISO 2631-1 Table 3.
THIRD_OCTAVES = np.array(
    [0.5, 0.63, 0.8, 1.0, 1.25, 1.6, 2.0, 2.5, 3.15, 4.0, 5.0, 6.3, 8.0, 10.0, 12.5, 16.0,
     20.0, 25.0, 31.5, 40.0, 50.0, 63.0, 80.0]
)  # fmt: skip

# ISO 2631-1:1997 Table 3, Wk weighting factors x 1000 at THIRD_OCTAVES. Not read from the
# standard itself (not available here) but from two independent public transcriptions that
# agree digit for digit: the C# `wk` array of a vibration-analysis project and the Python
# `wk` list of an `overall_aw_value` helper found with the code search (GitHub), both quoting
# Table 3. The standard's tabulated We column could not be found; We is checked against the
# Annex A closed form below instead.
TABLE3_WK = np.array(
    [418, 459, 477, 482, 484, 494, 531, 631, 804, 967, 1039, 1054, 1036, 988, 902, 768, 636,
     513, 405, 314, 246, 186, 132]
) / 1000.0  # fmt: skip

# The tolerance ISO 8041 (the instrument standard ISO 2631-1 refers to) allows a weighting
# realisation inside its frequency range: +/-1 dB.
ISO_TOL_DB = 1.0

ANNEX_A = {  # Table A.2 parameters (Hz), as printed: f1 f2 f3 f4 Q4 f5 Q5 f6 Q6
    "Wk": (0.4, 100.0, 12.5, 12.5, 0.63, 2.37, 0.91, 3.35, 0.91),
    "We": (0.4, 100.0, 1.0, 1.0, 0.63, None, None, None, None),
}


def annex_a_closed_form(name: str, f: np.ndarray) -> np.ndarray:
    """|H| of the Annex A transfer functions written as the standard prints them (the
    1 + p/w... form with p = j 2 pi f), evaluated with complex arithmetic: a code path that
    shares nothing with ridelab's polynomial sections."""
    f1, f2, f3, f4, Q4, f5, Q5, f6, Q6 = ANNEX_A[name]
    p = 2j * np.pi * f
    w = {k: 2 * np.pi * v for k, v in dict(f1=f1, f2=f2, f3=f3, f4=f4).items()}
    hh = 1.0 / (1.0 + math.sqrt(2.0) * w["f1"] / p + (w["f1"] / p) ** 2)
    hl = 1.0 / (1.0 + math.sqrt(2.0) * p / w["f2"] + (p / w["f2"]) ** 2)
    ht = (1.0 + p / w["f3"]) / (1.0 + p / (Q4 * w["f4"]) + (p / w["f4"]) ** 2)
    h = hh * hl * ht
    if f5 is not None:
        w5, w6 = 2 * np.pi * f5, 2 * np.pi * f6
        hs = (1.0 + p / (Q5 * w5) + (p / w5) ** 2) / (1.0 + p / (Q6 * w6) + (p / w6) ** 2)
        h = h * hs * (w5 / w6) ** 2
    return np.abs(h)


def db(x: np.ndarray) -> np.ndarray:
    return 20.0 * np.log10(x)


# -- weighting filters -------------------------------------------------------------------


def test_wk_analogue_matches_table3(record_check):
    err = db(np.abs(weighting_response("Wk", THIRD_OCTAVES)) / TABLE3_WK)
    assert np.max(np.abs(err)) < ISO_TOL_DB
    # Sharper: the table is rounded to 3 significant figures (<= 0.38 % = 0.033 dB at 132);
    # measured max 0.024 dB. 0.05 dB catches any wrong parameter (a 1 % change in f4 alone
    # moves the 16 Hz value by 0.1 dB).
    record_check(
        np.max(np.abs(err)),
        0.05,
        quantity="Wk weighting: max |error| (dB) over the third-octave bands",
        reference="ISO 2631-1 Table 3",
    )
    assert np.max(np.abs(err)) < 0.05


@pytest.mark.parametrize("name", ["Wk", "We"])
def test_analogue_matches_annex_a_closed_form(name):
    f = np.concatenate([THIRD_OCTAVES, [0.1, 0.2, 100.0, 250.0]])
    ours = np.abs(weighting_response(name, f))
    ref = annex_a_closed_form(name, f)
    # Same mathematics written two ways: agreement to rounding error.
    np.testing.assert_allclose(ours, ref, rtol=1e-12)


def test_we_landmarks():
    # We is a band-pass around its a-v transition at 1 Hz: ~0.88 at 1 Hz, falling as 1/f
    # above (velocity-proportional). Checks the f3 = f4 = 1 Hz, Q4 = 0.63 reading.
    h = np.abs(weighting_response("We", np.array([1.0, 10.0, 20.0])))
    assert h[0] == pytest.approx(0.8798, abs=5e-4)
    assert h[1] / h[2] == pytest.approx(2.0, rel=0.02)  # 1/f; the 100 Hz low-pass adds ~1 %


@pytest.mark.parametrize("name", ["Wk", "We"])
def test_digital_filter_within_tolerance_up_to_80hz(name, record_check):
    fs = 1000.0
    f = np.concatenate([np.geomspace(0.1, 80.0, 300), [80.0]])
    _, hd = sosfreqz(weighting_sos(name, fs), worN=f, fs=fs)
    err = db(np.abs(hd) / np.abs(weighting_response(name, f)))
    assert np.max(np.abs(err)) < ISO_TOL_DB
    # Prewarped bilinear: measured 0.122 dB (Wk) / 0.125 dB (We), the largest at 80 Hz.
    # Plain bilinear is 0.30 dB there; 0.15 dB would catch losing the prewarp.
    record_check(
        np.max(np.abs(err)),
        0.15,
        quantity=f"digital {name} at 1 kHz, 0.1-80 Hz: max |error| (dB)",
        reference="ISO 2631-1 Annex A analogue weighting",
    )
    assert np.max(np.abs(err)) < 0.15
    assert abs(err[-1]) == pytest.approx(np.max(np.abs(err)), rel=1e-6)  # worst at 80 Hz
    assert weighting_error_db(name, fs) == pytest.approx(np.max(np.abs(err[:-1])), rel=0.02)


def test_digital_error_shrinks_with_rate():
    # The remaining error is second order in f/fs: doubling fs divides it by ~4.
    e1, e2 = weighting_error_db("Wk", 1000.0), weighting_error_db("Wk", 2000.0)
    assert 3.0 < e1 / e2 < 5.0
    # Full 80 Hz validity down to 500 Hz; at 200 Hz the 100 Hz band limit is at Nyquist and
    # the realisation is within 1 dB only to ~38 Hz, which the metrics report.
    assert weighting_valid_to_hz("Wk", 500.0) == 80.0
    assert 30.0 < weighting_valid_to_hz("Wk", 200.0) < 45.0


# -- a_w, VDV, MTVV, crest factor -------------------------------------------------------


@pytest.mark.parametrize(("name", "f0"), [("Wk", 1.0), ("Wk", 6.3), ("Wk", 16.0), ("We", 1.0),
                                          ("We", 8.0)])  # fmt: skip
def test_a_w_of_sinusoid_is_rms_times_weighting_factor(name, f0):
    fs, A = 1000.0, 1.7
    t = np.arange(0.0, 40.0, 1.0 / fs)
    aw = weight(A * np.sin(2 * np.pi * f0 * t), fs, name)
    # Discard the first 20 s (the 0.4 Hz high-pass transient decays as e^{-1.8 t}) and keep
    # whole periods, so the RMS of the steady sinusoid is exact.
    n_per = round(fs / f0) if float(fs / f0).is_integer() else None
    tail = aw[t >= 20.0]
    if n_per:
        tail = tail[: (tail.size // n_per) * n_per]
    expected = A / math.sqrt(2.0) * abs(weighting_response(name, np.array([f0]))[0])
    # The digital filter's own error below 16 Hz is < 0.01 dB (0.12 %); 0.3 % covers it and
    # the partial last period where fs/f0 is not an integer (6.3 Hz).
    assert float(a_w(tail)) == pytest.approx(expected, rel=3e-3)


def test_vdv_of_sinusoid_closed_form(record_check):
    fs, A, f0, T = 1000.0, 2.5, 5.0, 12.0
    t = np.arange(0.0, T, 1.0 / fs)
    a = A * np.sin(2 * np.pi * f0 * t)
    # (∫ A^4 sin^4 dt)^(1/4) = A (3T/8)^(1/4) over whole periods; the rectangle sum of sin^4
    # is exact for >= 5 samples per period, so only rounding remains.
    exact = A * (3.0 * T / 8.0) ** 0.25
    record_check(
        abs(float(vdv(a, fs)) / exact - 1),
        1e-12,
        bound="<=",
        quantity="VDV of a 5 Hz sinusoid: relative error",
        reference="closed form A (3T/8)^(1/4)",
    )
    assert float(vdv(a, fs)) == pytest.approx(A * (3.0 * T / 8.0) ** 0.25, rel=1e-12)
    assert float(crest_factor(a)) == pytest.approx(math.sqrt(2.0), rel=1e-9)
    # 1 s windows hold whole periods: every running RMS equals A / sqrt 2.
    assert float(mtvv(a, fs)) == pytest.approx(A / math.sqrt(2.0), rel=1e-9)


def test_vdv_of_a_pulse():
    # A single rectangular pulse of height h and length d: VDV = h d^(1/4).
    fs = 1000.0
    a = np.zeros(5000)
    a[1000:1250] = 3.0
    assert float(vdv(a, fs)) == pytest.approx(3.0 * 0.25**0.25, rel=1e-12)


@pytest.mark.parametrize(
    ("value", "label"),
    [
        (0.0, "not uncomfortable"),
        (0.31, "not uncomfortable"),
        (0.4, "a little uncomfortable"),
        (0.55, "a little uncomfortable / fairly uncomfortable"),
        (0.7, "fairly uncomfortable"),
        (0.9, "fairly uncomfortable / uncomfortable"),
        (1.3, "uncomfortable / very uncomfortable"),
        (2.2, "very uncomfortable / extremely uncomfortable"),
        (5.0, "extremely uncomfortable"),
    ],
)
def test_comfort_reaction_annex_c(value, label):
    assert comfort_reaction(value) == label


def test_comfort_reaction_rejects_negative():
    with pytest.raises(RidelabError, match="finite number >= 0"):
        comfort_reaction(-0.1)


# -- seats -----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def bump_runs():
    return {
        c: ridelab.simulate("sun2013", c, "bump", t_end=3.0)
        for c in ("passive", "ideal", "backstepping", "arc")
    }


def test_seats_above_corners_follow_the_model_geometry(bump_runs):
    r = bump_runs["passive"]
    car = r.vehicle
    seats = default_seats(car)
    assert list(seats) == ["cg", "FL", "FR", "RL", "RR"]
    assert seats["FL"] == (car.params.a, car.params.c)  # x forward, y left
    assert seats["RR"] == (-car.params.b, -car.params.d)
    acc = point_acceleration(r)
    # Independent path: the body's vertical motion above corner i is deflection_i + y_i
    # (deflection = L q_body - y), so its acceleration is (T q'')_i + y_i''.
    corner = r.q_acc @ car.T.T + r.q_acc[:, car.n_body :]
    np.testing.assert_allclose(acc[:, 1:], corner, rtol=1e-10, atol=1e-12)
    np.testing.assert_array_equal(acc[:, 0], r.body_acc[:, 0])
    # Sign convention: a point 1 m to the left moves by -phi (L's third column is -c left).
    left = point_acceleration(r, {"p": (0.0, 1.0)})[:, 0]
    np.testing.assert_allclose(left, r.body_acc[:, 0] - r.body_acc[:, 2], rtol=1e-12)


def test_custom_seats_and_bad_seat(bump_runs):
    r = bump_runs["passive"]
    m = run_metrics(r, seats={"driver": (0.3, 0.35)})
    assert list(m["comfort"]["seats"]) == ["driver"]
    with pytest.raises(RidelabError, match="seat 'x'"):
        run_metrics(r, seats={"x": (0.3,)})


# -- road holding ------------------------------------------------------------------------


@pytest.mark.parametrize("preset", ["sun2013", "sun2013-half", "sun2013-quarter"])
def test_static_wheel_loads_sum_to_total_weight(preset):
    car = build_vehicle(load_config(preset))
    p = car.params
    g = 9.81
    W = car.static_wheel_loads(g)
    assert W.sum() == pytest.approx((p.M + sum(p.m_u)) * g, rel=1e-12)
    if car.n_corners == 4:
        # Lever rule: the front axle carries M b / (a + b) of the body weight.
        front_body = W[0] + W[1] - (p.m_u[0] + p.m_u[1]) * g
        assert front_body == pytest.approx(p.M * g * p.b / (p.a + p.b), rel=1e-12)


def _fake_result(tyre_deflection):
    car = build_vehicle(load_config("sun2013"))
    td = np.asarray(tyre_deflection, dtype=float)
    return SimpleNamespace(t=np.arange(td.shape[0]) * 1e-3, tyre_deflection=td, vehicle=car)


def test_lift_off_flag():
    car = build_vehicle(load_config("sun2013"))
    W = car.static_wheel_loads(9.80665)
    k_t = np.asarray(car.params.k_t)
    td = np.zeros((5, 4))
    td[2, 0] = 1.1 * W[0] / k_t[0]  # wheel 1: tyre extends past its static compression
    td[2, 1] = 0.9 * W[1] / k_t[1]  # wheel 2: unloaded to 10 % but still in contact
    td[2, 2] = -1.5 * W[2] / k_t[2]  # wheel 3: pressed hard, no lift-off
    m = road_holding_metrics(_fake_result(td))
    assert m["lift_off"] == [True, False, False, False]
    assert m["lift_off_any"] is True
    assert m["lift_off_time"][0] == pytest.approx(1e-3)
    assert m["min_load"][0] == pytest.approx(-0.1 * W[0])
    assert m["peak_ratio"][:3] == pytest.approx([1.1, 0.9, 1.5])
    assert m["max_peak_ratio"] == pytest.approx(1.5)


# -- effort ----------------------------------------------------------------------------


def test_effort_valve_flow_and_power(bump_runs):
    r = bump_runs["arc"]
    e = effort_metrics(r)
    act = r.config.actuator
    # Valve flow by the paper's formula, written out here (not via ElectroHydraulic.flow).
    g = act.Ps - np.sign(r.u) * r.f / act.A
    Q = act.kv * r.u * np.sqrt(np.maximum(g, 0.0))
    assert e["hydraulic"] is True
    np.testing.assert_allclose(e["flow_peak"], np.max(np.abs(Q), axis=0), rtol=1e-12)
    p_supply = act.Ps * np.abs(Q).sum(axis=1)
    assert e["supply_energy"] == pytest.approx(np.trapezoid(p_supply, r.t), rel=1e-12)
    p_mech = (r.f * r.deflection_rate).sum(axis=1)
    assert e["mech_energy"] == pytest.approx(np.trapezoid(p_mech, r.t), rel=1e-12)
    assert e["mech_energy_positive"] >= max(e["mech_energy"], 0.0)
    np.testing.assert_allclose(e["pressure_peak"], np.max(np.abs(r.f), axis=0) / act.A)
    assert max(e["pressure_ratio_peak"]) < 1.0  # the valve kept a pressure drop


def test_effort_without_valves(bump_runs):
    e = effort_metrics(bump_runs["passive"])
    assert e["hydraulic"] is False
    assert e["supply_energy"] == 0.0 and e["mech_energy"] == 0.0
    ideal = effort_metrics(bump_runs["ideal"])
    assert ideal["hydraulic"] is False and ideal["supply_energy"] == 0.0
    assert max(ideal["force_peak"]) > 0.0 and ideal["mech_energy_positive"] > 0.0


# -- metrics.json ----------------------------------------------------------------------


def _all_finite(node) -> bool:
    if isinstance(node, dict):
        return all(_all_finite(v) for v in node.values())
    if isinstance(node, list | tuple):
        return all(_all_finite(v) for v in node)
    if isinstance(node, bool | str):
        return True
    return math.isfinite(float(node))


@pytest.mark.parametrize("controller", ["passive", "ideal", "backstepping", "arc"])
def test_metrics_json_keys(bump_runs, controller):
    r = bump_runs[controller]
    m = run_metrics(r)
    contract = contract_metrics(r)
    # The contract keys come first, with exactly the values contract_metrics gives.
    assert list(m)[: len(contract)] == list(contract)
    for key in contract:
        assert m[key] == contract[key]
    assert set(m) - set(contract) == {"comfort", "road_holding", "effort"}
    # run_metrics reads column-major copies of the per-corner arrays (metrics._run._Columns):
    # the same numbers as each function computes from the result itself, exactly
    assert m["comfort"] == comfort_metrics(r)
    assert m["road_holding"] == road_holding_metrics(r)
    assert m["effort"] == effort_metrics(r)
    for key in ("comfort", "road_holding", "effort"):
        assert _all_finite(m[key]), key
    json.dumps(m, allow_nan=False)  # strictly valid JSON
    c = m["comfort"]
    assert set(c["seats"]) == {"cg", "FL", "FR", "RL", "RR"}
    assert set(c["rotation"]) == {"pitch", "roll"}
    assert c["seats"]["cg"]["a_w"] > 0 and c["a_v"] >= c["seats"]["cg"]["a_w"]
    assert c["filter_error_db"]["Wk"] < 0.15
    assert len(m["road_holding"]["dynamic_rms"]) == 4
    assert r.metrics["comfort"] == m["comfort"]  # SimResult.metrics goes through run_metrics


def test_half_car_metrics():
    r = ridelab.simulate("sun2013-half", "passive", "bump", t_end=2.0)
    m = run_metrics(r)
    assert set(m["comfort"]["seats"]) == {"cg", "F", "R"}
    assert set(m["comfort"]["rotation"]) == {"pitch"}
    assert _all_finite(m["comfort"])


def test_comfort_a_w_equals_weighted_body_acceleration(bump_runs):
    r = bump_runs["ideal"]
    m = run_metrics(r)
    aw = weight(r.body_acc[:, 0], 1000.0, "Wk")
    assert m["comfort"]["seats"]["cg"]["a_w"] == pytest.approx(float(a_w(aw)), rel=1e-9)
    pitch = weight(r.body_acc[:, 1], 1000.0, "We")
    assert m["comfort"]["rotation"]["pitch"]["vdv"] == pytest.approx(float(vdv(pitch, 1e3)))


# -- comparison --------------------------------------------------------------------------


def test_improvement_table(bump_runs):
    t = improvement_table(bump_runs)
    assert list(t.columns[:5]) == ["unit", "passive", "ideal", "backstepping", "arc"]
    p, a = t.loc["rms.z", "passive"], t.loc["rms.z", "arc"]
    assert t.loc["rms.z", "arc vs passive (%)"] == pytest.approx(100 * (p - a) / p)
    assert t.loc["rms.z", "passive"] == bump_runs["passive"].metrics["rms"]["z"]
    worst = max(s["a_w"] for s in bump_runs["arc"].metrics["comfort"]["seats"].values())
    assert t.loc["comfort.seats.*.a_w", "arc"] == worst
    assert math.isnan(t.loc["effort.supply_energy", "arc vs passive (%)"])  # baseline 0
    assert math.isnan(metric_value({"a": 1.0}, "b.c"))
    with pytest.raises(RidelabError, match="baseline run 'x'"):
        improvement_table(bump_runs, baseline="x")


def test_comfort_table_markdown(bump_runs):
    from ridelab.reporting.comfort_table import comfort_table

    text = comfort_table(bump_runs)
    lines = text.strip().splitlines()
    assert lines[0].startswith("| metric | unit | passive | ideal | backstepping | arc |")
    assert all(line.count("|") == lines[0].count("|") for line in lines)
    assert "ISO 2631-1 reaction" in lines[-1]


# -- the weighting filters without scipy.signal -----------------------------------------
# Scoring a run does not import scipy.signal (a third of a second in each process): the
# bilinear map, the filter and the response are ridelab's. Here they are compared with
# scipy's on this machine. The coefficients and the filtered signals must agree to 1e-12
# relative (the same operations in the same order: on this machine they are equal bit for
# bit, but a compiler that fuses multiply-adds differently could move the last bits).


@pytest.mark.parametrize("name", ["Wk", "We"])
@pytest.mark.parametrize("fs", [200.0, 1000.0, 10000.0])
def test_weighting_design_and_filter_match_scipy(name, fs):
    import scipy.signal as sig

    from ridelab._weightings import weighting_sections
    from ridelab.metrics._iso2631 import _bilinear, _sos_response, sos_filter, weighting_sos

    for b, a, _ in weighting_sections(name):
        for k in (1.0, 523.7, 2.0 * fs):
            mine, ref = _bilinear(b, a, k), sig.bilinear(b, a, fs=k)
            for x, y in zip(mine, ref, strict=True):
                np.testing.assert_allclose(x, y, rtol=1e-12, atol=0.0)
    sos = weighting_sos(name, fs)
    rng = np.random.default_rng(7)
    x = rng.standard_normal((3000, 3))
    for axis in (0, 1):
        mine = sos_filter(sos, x, axis=axis)
        # atol: the output is O(1) (unit-variance input, unit-gain weighting), so 1e-14 is
        # rounding where an output crosses zero and rtol alone would ask for exact bits
        np.testing.assert_allclose(mine, sig.sosfilt(sos, x, axis=axis), rtol=1e-12, atol=1e-14)
    f = np.geomspace(0.1, 0.45 * fs, 50)
    _, h = sig.sosfreqz(sos, worN=f, fs=fs)
    np.testing.assert_allclose(_sos_response(sos, f, fs), h, rtol=1e-12)


def test_scoring_a_run_does_not_import_scipy_signal():
    import subprocess
    import sys

    code = (
        "import sys, ridelab\n"
        "r = ridelab.simulate('sun2013-quarter', 'arc', 'bump', t_end=0.5)\n"
        "m = r.metrics\n"
        "assert m['comfort']['seats']['cg']['a_w'] > 0\n"
        "print('scipy.signal' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300, check=True)  # fmt: skip
    assert out.stdout.strip() == "False", out.stdout
