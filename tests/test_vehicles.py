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


@pytest.mark.parametrize("name", PRESETS)
def test_static_wheel_loads_balance_pitch_and_roll_moments(name):
    # Moments about the CG of the whole car at rest: tyre loads up at the contact points,
    # the wheels' weights down at the same points, the body's weight through the CG (no
    # moment). Pitch arm: x_i (+a front, -b rear); roll arm: L[:, 2] (-c left, +d right).
    car = build_vehicle(load_config(name))
    g = 9.81
    net = car.static_wheel_loads(g) - g * np.asarray(car.params.m_u)  # what the body gets
    scale = g * car.params.M * (car.params.a + car.params.b)  # N m, round-off scale
    if car.n_body >= 2:
        assert abs(net @ car.corner_x) < 1e-12 * scale
    if car.n_body == 3:
        assert abs(net @ car.L[:, 2]) < 1e-12 * scale


def test_static_wheel_loads_half_car_is_the_lever_rule():
    # Two supports, two equations (heave, pitch): the axle loads are the lever rule exactly,
    # whatever the springs: front carries M g b / (a + b) plus its wheels' weight.
    cfg = load_config("sun2013-half", overrides={"vehicle.k_s": [21000.0, 47000.0]})
    p, g = cfg.vehicle, 9.81
    W = build_vehicle(cfg).static_wheel_loads(g)
    expected = [
        p.M * g * p.b / (p.a + p.b) + p.m_u[0] * g,
        p.M * g * p.a / (p.a + p.b) + p.m_u[1] * g,
    ]
    np.testing.assert_allclose(W, expected, rtol=1e-12)


def test_static_wheel_loads_full_car_by_hand():
    # Four supports, three equations: the fourth is the rigid body's compatibility. Body
    # reaction R_i = W_i - m_i g at corner i; with the wheel's weight, the body's corner
    # sinks u_i = -R_i / k_s - (R_i + m_i g) / k_t. A rigid body's corner heights are affine
    # over the rectangle of corners, so u_FL - u_FR = u_RL - u_RR (no warp). With the same
    # corner on the left and right of an axle (compliance s = 1/k_s + 1/k_t), the wheel
    # weights cancel and s_f (R_FL - R_FR) = s_r (R_RL - R_RR). Heave and pitch give the axle
    # sums R_f = M g b / (a + b), R_r = M g a / (a + b); roll about the CG, c (R_FL + R_RL) =
    # d (R_FR + R_RR), gives D = (R_FL - R_FR) + (R_RL - R_RR) = M g (d - c) / (c + d); the
    # no-warp condition shares D between the axles as s_r : s_f.
    cfg = load_config("sun2013")
    p, g = cfg.vehicle, 9.81
    s_f = 1 / p.k_s[0] + 1 / p.k_t[0]
    s_r = 1 / p.k_s[2] + 1 / p.k_t[2]
    R_f, R_r = p.M * g * p.b / (p.a + p.b), p.M * g * p.a / (p.a + p.b)
    D = p.M * g * (p.d - p.c) / (p.c + p.d)
    d_f, d_r = D * s_r / (s_f + s_r), D * s_f / (s_f + s_r)
    R = np.array([(R_f + d_f) / 2, (R_f - d_f) / 2, (R_r + d_r) / 2, (R_r - d_r) / 2])
    W = build_vehicle(cfg).static_wheel_loads(g)
    np.testing.assert_allclose(W, R + g * np.asarray(p.m_u), rtol=1e-12)
    # the left (c = 0.7 m) side is nearer the CG and carries more: FL > FR, RL > RR
    assert W[0] > W[1] and W[2] > W[3]
    # and the lever rule (front share b/(a+b) times left share d/(c+d)) is not the model's
    # equilibrium: it is off by 0.7-0.9 % per corner on sun2013
    lever = p.M * g * np.outer([p.b, p.a], [p.d, p.c]).ravel() / ((p.a + p.b) * (p.c + p.d))
    lever = lever + g * np.asarray(p.m_u)
    np.testing.assert_allclose(build_vehicle(cfg).lever_rule_wheel_loads(g), lever, rtol=1e-12)
    off = np.abs(lever / W - 1)
    assert np.all((off > 0.005) & (off < 0.01))


def test_vehicles_are_shared_per_parameter_set():
    a = build_vehicle(load_config("sun2013"))
    b = build_vehicle(load_config("sun2013"))
    assert a is b
    assert build_vehicle(load_config("sun2013", overrides={"vehicle.M": 1300})) is not a
