"""``hinf-of``: the car's generalised plant, the certified controller, and its disk cache."""

from __future__ import annotations

import numpy as np
import pytest

from ridelab.config import load_config
from ridelab.controllers import _hinf_of, make_controller
from ridelab.sensors import sensor_set
from ridelab.simulation import simulate
from ridelab.vehicles import build_vehicle

QUARTER = "sun2013-quarter"


@pytest.fixture
def fresh(monkeypatch, tmp_path):
    """An empty design cache and no in-process memo."""
    monkeypatch.setenv("RIDELAB_CACHE_DIR", str(tmp_path))
    _hinf_of._design_arrays.cache_clear()
    yield tmp_path
    _hinf_of._design_arrays.cache_clear()


def _hand_loop(cfg, ctrl):
    """Car + controller written out here for the quarter car: y = [s; body acc], with the
    body acceleration (ks s + bs s' + u) / M depending on u: solve u = Ck xk + Dk y."""
    car = build_vehicle(cfg)
    p = car.params
    M, ks, bs = p.M, p.k_s[0], p.b_s[0]
    # x = [z, y1, z', y1'];  s = z - y1;  body acc = (-ks s - bs s' + u) / M
    Cs = np.array([[1.0, -1.0, 0.0, 0.0]])
    Ca = np.array([[-ks, ks, -bs, bs]]) / M
    Cy = np.vstack([Cs, Ca])
    Dyu = np.array([[0.0], [1.0 / M]])
    Ak, Bk, Ck, Dk = ctrl.A, ctrl.B, ctrl.C, ctrl.D
    Minv = np.linalg.inv(np.eye(1) - Dk @ Dyu)
    Ux, Uk = Minv @ Dk @ Cy, Minv @ Ck  # u = Ux x + Uk xk
    A = np.block([[car.Ap + car.Bp @ Ux, car.Bp @ Uk],
                  [Bk @ (Cy + Dyu @ Ux), Ak + Bk @ Dyu @ Uk]])  # fmt: skip
    return A, Cy, Dyu


def test_hinf_of_is_certified_on_realistic_sensors_and_stable_by_hand(fresh):
    cfg = load_config(QUARTER)
    ctrl = make_controller("hinf-of", cfg)
    car = build_vehicle(cfg)
    assert ctrl.sensors == ("s1", "zc1_acc")
    assert not any(sensor_set(car, ctrl.sensors).privileged)
    assert ctrl.info["closed_loop_hinf"] <= ctrl.info["gamma"] * (1 + 1e-6)
    A, Cy, Dyu = _hand_loop(cfg, ctrl)
    s = sensor_set(car, ctrl.sensors)
    np.testing.assert_allclose(s.Cx, Cy, rtol=1e-12)  # the sensor layer's maps, by hand
    np.testing.assert_allclose(s.DF, Dyu, rtol=1e-12)
    assert np.max(np.linalg.eigvals(A).real) < 0


def test_hinf_of_norm_by_a_frequency_sweep_is_below_gamma(fresh):
    """The closed loop w -> z of the generalised plant, evaluated on a dense grid here."""
    from ridelab.synthesis import output_feedback_closed_loop

    cfg = load_config(QUARTER)
    car = build_vehicle(cfg)
    d = _hinf_of.hinf_of_design(cfg)
    P = _hinf_of.car_generalised_plant(car, cfg.hinf_of)
    A, B, C, D = output_feedback_closed_loop(P, d["Ak"], d["Bk"], d["Ck"], d["Dk"])
    w = np.logspace(-2, 5, 4000)
    peak = max(
        np.linalg.svd(C @ np.linalg.solve(1j * wi * np.eye(len(A)) - A, B) + D, compute_uv=False)[0]
        for wi in w
    )
    assert peak <= float(d["gamma"]) * (1 + 1e-6)
    assert peak > 0.9 * float(d["closed_loop_hinf"])  # the grid finds the peak region


def test_hinf_of_fast_equals_scipy_and_beats_passive_comfort(fresh):
    cfg = load_config(QUARTER)
    fast = simulate(cfg, "hinf-of", "bump", t_end=3.0)
    ref = simulate(cfg, "hinf-of", "bump", t_end=3.0, method="scipy", rtol=1e-10)
    for name in ("z", "y1", "z_acc", "f1"):
        peak = np.max(np.abs(ref.columns[name]))
        assert np.max(np.abs(fast.columns[name] - ref.columns[name])) < 1e-6 * peak, name
    passive = simulate(cfg, "passive", "bump", t_end=3.0)
    assert fast.metrics["rms"]["z_acc"] < passive.metrics["rms"]["z_acc"]


def test_hinf_of_cache_is_checked_on_load(fresh, monkeypatch):
    cfg = load_config(QUARTER)
    first = _hinf_of.hinf_of_design(cfg)
    files = list((fresh / "hinf_of").glob("*.npz"))
    assert len(files) == 1
    calls = []
    real = _hinf_of._certify
    monkeypatch.setattr(_hinf_of, "_certify", lambda *a: calls.append(1) or real(*a))
    _hinf_of._design_arrays.cache_clear()
    again = _hinf_of.hinf_of_design(cfg)
    assert calls == [1]  # loaded and re-certified, not solved
    np.testing.assert_array_equal(again["Dk"], first["Dk"])
    # an entry edited on disk fails its checksum and is solved again
    with np.load(files[0]) as data:
        arrays = {k: np.array(data[k]) for k in data.files}
    arrays["Dk"] = arrays["Dk"] * 1.5
    np.savez(files[0], **arrays)
    plant = _hinf_of.car_generalised_plant(build_vehicle(cfg), cfg.hinf_of)
    assert _hinf_of._load(files[0], plant) is None
    # re-checksummed but no longer meeting its gamma: refused by the certificate
    del arrays["checksum"]
    arrays["Dk"] = first["Dk"] * 50.0
    np.savez(files[0], checksum=np.array(_hinf_of._checksum(arrays)), **arrays)
    assert _hinf_of._load(files[0], plant) is None
    _hinf_of._design_arrays.cache_clear()
    solved = _hinf_of.hinf_of_design(cfg)
    np.testing.assert_allclose(solved["Dk"], first["Dk"], rtol=1e-6)
