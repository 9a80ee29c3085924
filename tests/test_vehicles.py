"""Vehicle matrices against the spec's sanity facts and hand-written equations of motion."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from ridelab.config import PRESETS, load_config
from ridelab.vehicles import build_vehicle


@pytest.fixture(scope="module")
def car():
    return build_vehicle(load_config("sun2013"))


def test_dimensions(car):
    assert car.Ap.shape == (14, 14)
    assert car.Bw.shape == car.Bp.shape == (14, 4)
    assert car.C1.shape == (3, 14) and car.C2.shape == (4, 14) and car.T.shape == (4, 7)
    assert car.state_labels[:7] == ("z", "theta", "phi", "y1", "y2", "y3", "y4")


@pytest.mark.parametrize("name", PRESETS)
def test_deflection_output_has_no_direct_input(name):
    car = build_vehicle(load_config(name))
    # exact zeros: C2 only reads positions, the inputs only enter accelerations
    assert np.all(car.C2 @ car.Bp == 0.0)
    assert np.all(car.C2 @ car.Bw == 0.0)
    np.testing.assert_allclose(car.C2 @ car.Ap, car.C2dot, atol=1e-12)


@pytest.mark.parametrize("name", PRESETS)
def test_rigid_lift_is_an_equilibrium(name):
    car = build_vehicle(load_config(name))
    c = 0.05
    q = np.zeros(car.n_dof)
    q[0] = c  # body heave c
    q[car.n_body :] = c  # every wheel up by c
    x = np.concatenate([q, np.zeros(car.n_dof)])
    w = np.full(car.n_corners, c)
    np.testing.assert_allclose(car.Ap @ x + car.Bw @ w, 0.0, atol=1e-9)
    np.testing.assert_allclose(car.T @ q, 0.0, atol=1e-15)
    # and the static response to a constant road lift is that rigid lift
    x_static = -np.linalg.solve(car.Ap, car.Bw @ w)
    np.testing.assert_allclose(x_static, x, atol=1e-12)


def test_passive_modes_match_spec(car):
    assert np.max(np.linalg.eigvals(car.Ap).real) < 0  # Hurwitz
    f = car.modal_frequencies()
    assert len(f) == 7
    body, hop = f[:3], f[3:]
    assert np.all((body > 1.0) & (body < 1.25))  # spec: three body modes near 1.0-1.2 Hz
    np.testing.assert_allclose(hop[:2], 11.8, atol=0.1)  # rear wheel hop (45 kg)
    np.testing.assert_allclose(hop[2:], 15.5, atol=0.1)  # front wheel hop (25 kg)
    # the single-wheel estimate sqrt((k_s + k_t)/m_u) sqrt(1 - zeta^2) / (2 pi) is within 2 %
    # of the modal value (what it leaves out: the body's motion, a few per cent of the wheel's)
    for m_u, k_s, fh in ((45.0, 17000.0, hop[0]), (25.0, 15000.0, hop[2])):
        k = k_s + 250000.0
        zeta = 1500.0 / (2 * np.sqrt(k * m_u))
        f_est = np.sqrt(k / m_u) * np.sqrt(1 - zeta**2) / (2 * np.pi)
        assert f_est == pytest.approx(fh, rel=0.02)


def _mechanical_energy(car, x):
    q, qd = x[..., : car.n_dof], x[..., car.n_dof :]
    kinetic = 0.5 * np.einsum("...i,ij,...j->...", qd, car.E, qd)
    dy = q @ car.T.T
    tyre = q[..., car.n_body :]
    p = car.params
    return kinetic + 0.5 * (dy**2 @ np.asarray(p.k_s) + tyre**2 @ np.asarray(p.k_t))


def test_energy_never_increases_without_road(car):
    rng = np.random.default_rng(3)
    x0 = rng.normal(scale=[0.02] * 7 + [0.2] * 7)
    ts = np.linspace(0.0, 3.0, 601)
    xs = np.array([scipy.linalg.expm(car.Ap * t) @ x0 for t in ts])
    energy = _mechanical_energy(car, xs)
    # dE/dt = -dy' B dy' <= 0; allow round-off of the exponentials (1e-12 of E0)
    assert np.all(np.diff(energy) <= 1e-12 * energy[0])
    assert energy[-1] < 0.5 * energy[0]
    # and the energy rate equals minus the damper power, computed independently
    x = x0
    rate = 2 * 0.5 * (x @ (car.Ap.T @ _energy_hessian(car)) @ x)  # d/dt of x'Qx/2 = x'Q A x
    dyd = car.T @ x[car.n_dof :]
    assert rate == pytest.approx(-(dyd**2) @ np.asarray(car.params.b_s), rel=1e-9)


def _energy_hessian(car):
    K = car.T.T @ np.diag(car.params.k_s) @ car.T
    K[car.n_body :, car.n_body :] += np.diag(car.params.k_t)
    return scipy.linalg.block_diag(K, car.E)


def test_quarter_car_against_textbook_equations():
    cfg = load_config("sun2013-quarter")
    car = build_vehicle(cfg)
    ms, mu = cfg.vehicle.M, cfg.vehicle.m_u[0]
    ks, bs, kt = cfg.vehicle.k_s[0], cfg.vehicle.b_s[0], cfg.vehicle.k_t[0]
    # ms z'' = -ks (z - y) - bs (z' - y') + f
    # mu y'' = ks (z - y) + bs (z' - y') - kt (y - yo) - f
    A = np.array(
        [
            [0, 0, 1, 0],
            [0, 0, 0, 1],
            [-ks / ms, ks / ms, -bs / ms, bs / ms],
            [ks / mu, -(ks + kt) / mu, bs / mu, -bs / mu],
        ]
    )
    Bw = np.array([[0], [0], [0], [kt / mu]])
    Bp = np.array([[0], [0], [1 / ms], [-1 / mu]])
    np.testing.assert_allclose(car.Ap, A, rtol=1e-14)
    np.testing.assert_allclose(car.Bw, Bw, rtol=1e-14)
    np.testing.assert_allclose(car.Bp, Bp, rtol=1e-14)


def test_half_car_pitch_plane():
    cfg = load_config("sun2013-half")
    car = build_vehicle(cfg)
    a, b = cfg.vehicle.a, cfg.vehicle.b
    np.testing.assert_array_equal(car.L, [[1, a], [1, -b]])
    assert car.Ap.shape == (8, 8) and np.max(np.linalg.eigvals(car.Ap).real) < 0
    np.testing.assert_allclose(car.corner_delay, [0.0, (a + b) / cfg.vehicle.V])


@pytest.mark.parametrize("name", PRESETS)
def test_static_wheel_loads_sum_to_weight(name):
    cfg = load_config(name)
    car = build_vehicle(cfg)
    loads = car.static_wheel_loads(g=9.81)
    total = 9.81 * (cfg.vehicle.M + sum(cfg.vehicle.m_u))
    assert loads.sum() == pytest.approx(total, rel=1e-12)
    assert np.all(loads > 0)


def test_vehicles_are_shared_per_parameter_set():
    a = build_vehicle(load_config("sun2013"))
    b = build_vehicle(load_config("sun2013"))
    assert a is b
    assert build_vehicle(load_config("sun2013", overrides={"vehicle.M": 1300})) is not a
