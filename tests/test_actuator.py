"""Electrohydraulic actuator: valve law, saturation, disturbance, natural frequency."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ridelab.actuators import (
    ElectroHydraulic,
    disturbance,
    disturbance_mean_scalar,
    disturbance_scalar,
    hydraulic_natural_frequency,
    valve_command_scalar,
    valve_flow_scalar,
)
from ridelab.config import load_config


@pytest.fixture(scope="module")
def act():
    return ElectroHydraulic(load_config("sun2013").actuator)


def test_flow_sign_symmetry(act):
    u = np.array([1e-3, 2e-4, 5e-3])
    f = np.array([500.0, -2000.0, 10000.0])
    eta_pos, _ = act.flow(u, f)
    eta_neg, _ = act.flow(-u, -f)
    np.testing.assert_allclose(eta_neg, -eta_pos, rtol=1e-15)
    p = act.params
    expected = p.A * act.kv * u * np.sqrt(p.Ps - f / p.A)
    np.testing.assert_allclose(eta_pos, expected, rtol=1e-15)


def test_shut_valve_gives_no_flow(act):
    eta, no_flow = act.flow(np.zeros(3), np.array([0.0, 1e5, -1e5]))
    assert np.all(eta == 0.0) and not np.any(no_flow)
    p = act.params
    # with the valve shut the force only leaks and follows the suspension motion
    rate = act.force_rate(np.array([100.0]), np.zeros(1), np.array([0.1]), d=0.0)
    assert rate[0] == pytest.approx(p.alpha * (-p.Ctp * 100.0 - p.A**2 * 0.1), rel=1e-14)


def test_saturation_gives_zero_flow_no_nan(act):
    p = act.params
    f_lim = p.Ps * p.A  # the load pressure reaches the supply pressure here
    f = np.array([f_lim, 2 * f_lim, -3 * f_lim])
    u = np.array([1e-3, 1e-3, -1e-3])  # opening in the direction that cannot flow
    with np.errstate(all="raise"):
        eta, no_flow = act.flow(u, f)
        cmd, sat = act.valve_command(np.array([1e-6, 1e-6, -1e-6]), f)
    assert np.all(eta == 0.0) and np.all(no_flow)
    assert np.all(np.isfinite(cmd)) and np.all(sat)
    # the other direction still flows
    eta_back, nf = act.flow(-u, f)
    assert np.all(np.abs(eta_back) > 0) and not np.any(nf)


def test_compiled_scalars_match_numpy(act):
    p = act.params
    rng = np.random.default_rng(0)
    for _ in range(200):
        u = rng.normal(scale=1e-3)
        f = rng.normal(scale=p.Ps * p.A)
        eta_np, nf_np = act.flow(np.array([u]), np.array([f]))
        eta_nb, nf_nb = valve_flow_scalar(u, f, p.A, act.kv, p.Ps)
        assert eta_nb == pytest.approx(eta_np[0], rel=1e-14, abs=0.0) and nf_nb == nf_np[0]
        e = rng.normal(scale=1e-4)
        u_np, s_np = act.valve_command(np.array([e]), np.array([f]))
        u_nb, s_nb = valve_command_scalar(e, f, p.A, act.kv, p.Ps, math.inf)
        assert u_nb == pytest.approx(u_np[0], rel=1e-14) and s_nb == s_np[0]


def test_command_inverts_flow(act):
    f = np.array([300.0, -800.0])
    eta = np.array([2e-6, -5e-6])
    u, sat = act.valve_command(eta, f)
    back, _ = act.flow(u, f)
    np.testing.assert_allclose(back, eta, rtol=1e-14)
    assert not np.any(sat)


def test_spool_limit_clips_command():
    cfg = load_config("sun2013", overrides={"actuator.xv_max": 1e-3})
    act = ElectroHydraulic(cfg.actuator)
    u, _ = act.valve_command(np.array([1.0, -1.0]), np.zeros(2))
    np.testing.assert_array_equal(u, [1e-3, -1e-3])


def test_disturbance_is_paper_square_wave():
    t = np.array([0.0, 0.49, 0.51, 1.2, 1.6, 2.4, 2.6])
    np.testing.assert_array_equal(disturbance(t, 1.0), [1, 1, -1, -1, 1, 1, -1])
    assert all(
        disturbance_scalar(ti, 2.0) == di for ti, di in zip(t, disturbance(t, 2.0), strict=True)
    )
    # the step mean is exact across a switch: 0.4 s of +1 then 0.1 s of -1
    assert disturbance_mean_scalar(0.1, 0.6, 1.0) == pytest.approx((0.4 - 0.1) / 0.5)
    assert disturbance_mean_scalar(0.0, 2.0, 1.0) == pytest.approx(0.0, abs=1e-15)


def test_hydraulic_natural_frequency_of_spec():
    # spec: beta_e = 700 MPa, Vt = 1.2e-3 m^3, A = 0.006 m^2, M = 1200 kg -> 42.1 Hz
    assert round(hydraulic_natural_frequency(0.006, 1200.0, 700e6, 1.2e-3), 1) == 42.1
    alpha = 4 * 700e6 / 1.2e-3
    assert math.sqrt(alpha * 0.006**2 / 1200) / (2 * math.pi) == pytest.approx(42.1, abs=0.05)
