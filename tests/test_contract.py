"""The controller contract: every kind on both paths, against references that share no code
with the engine (hand-built closed loops, matrix exponentials, LSODA written here)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
from numba import njit

from ridelab.config import load_config
from ridelab.controllers import (
    ARC,
    Backstepping,
    Controller,
    Ideal,
    LinearController,
    SampledController,
    fast_refusal,
    make_controller,
)
from ridelab.errors import ConfigError, SimulationError
from ridelab.roads import BumpRoad
from ridelab.sensors import SensorNoise, sensor_set
from ridelab.simulation import CSV_COLUMNS, check_controller, simulate
from ridelab.vehicles import build_vehicle

FLAT = {"height_left": 0.0, "height_right": 0.0}
ZC_DOT = ["zc1_dot", "zc2_dot", "zc3_dot", "zc4_dot"]


def _worst(a, b, columns=CSV_COLUMNS) -> tuple[float, str]:
    """Largest |a - b| of any column relative to that column's peak in b."""
    worst = (0.0, "")
    for name in columns:
        peak = np.max(np.abs(b.columns[name]))
        if peak > 0:
            worst = max(worst, (np.max(np.abs(a.columns[name] - b.columns[name])) / peak, name))
    return worst


def _lsoda(A, B, road, t, x0, extra_cuts=()):
    """x' = A x + B w(t) by LSODA, split at the road's kinks; a reference with no engine code."""
    edges = sorted({0.0, float(t[-1]), *road.breakpoints, *extra_cuts})
    edges = [e for e in edges if 0.0 <= e <= t[-1]]
    out, x = np.empty((len(t), len(x0))), np.asarray(x0, dtype=float)
    for ta, tb in itertools.pairwise(edges):
        sel = np.nonzero((t >= ta) & (t <= tb))[0]
        t_eval = np.unique(np.r_[t[sel], tb])
        sol = scipy.integrate.solve_ivp(
            lambda tt, xx: A @ xx + B @ road(tt), (ta, tb), x, method="LSODA", t_eval=t_eval,
            rtol=1e-10, atol=1e-14,
        )  # fmt: skip
        out[sel] = sol.y.T[np.searchsorted(t_eval, t[sel])]
        x = sol.y[:, -1]
    return out


def _skyhook_filtered(c=2000.0, fc=20.0):
    """Skyhook on a first-order filtered corner velocity: xc' = a (zc' - xc), u = -c xc."""
    a = 2 * np.pi * fc
    return LinearController(-a * np.eye(4), a * np.eye(4), -c * np.eye(4), np.zeros((4, 4)),
                            ZC_DOT, name="sky-filtered")  # fmt: skip


class SampledSkyFiltered(SampledController):
    """The same law as _skyhook_filtered, discretised exactly (ZOH on the input)."""

    def __init__(self, rate, c=2000.0, fc=20.0, **kw):
        super().__init__(rate, ZC_DOT, 4, **kw)
        a = 2 * np.pi * fc
        self.Ad = np.exp(-a / rate)
        self.c = c

    def reset(self, rng):
        return np.zeros(4)

    def step(self, t, y, state):
        # filter state at t_k is what the controller holds; output uses it, then advances
        u = -self.c * state
        return u, self.Ad * state + (1.0 - self.Ad) * y


# -- LinearController --------------------------------------------------------------------
def test_linear_controller_equal_to_ideal_reproduces_ideal_and_an_independent_solve(
    sun2013, design
):
    car = build_vehicle(sun2013)
    H = np.asarray(design.H)
    lin = LinearController(np.zeros((0, 0)), np.zeros((0, 14)), np.zeros((4, 0)), H, ["x"])
    ideal = simulate(sun2013, "ideal", "bump", t_end=5.0, design=design)
    res = simulate(sun2013, lin, "bump", t_end=5.0)
    err, col = _worst(res, ideal)
    assert err < 1e-12, f"column {col} off by {err:.2e}"  # the same static law: round-off
    # independent: x' = (Ap + Bp H) x + Bw w by LSODA
    ref = _lsoda(car.Ap + car.Bp @ H, car.Bw, BumpRoad(car), res.t, np.zeros(14))
    assert np.max(np.abs(res.x - ref) / np.max(np.abs(ref), axis=0)) < 1e-6  # LSODA's error
    np.testing.assert_allclose(res.f, res.x @ H.T, rtol=0, atol=1e-9 * np.abs(res.f).max())


def test_dynamic_linear_controller_against_a_hand_built_loop_and_scipy(sun2013):
    car = build_vehicle(sun2013)
    lin = _skyhook_filtered()
    res = simulate(sun2013, lin, "bump", t_end=3.0)
    ref = simulate(sun2013, lin, "bump", t_end=3.0, method="scipy", rtol=1e-10)
    err, col = _worst(res, ref)
    assert err < 1e-6, f"fast vs scipy: {col} off by {err:.2e}"
    # the closed loop written out here: s = [x; xc], u = -c xc, xc' = a (L v_body - xc)
    a = 2 * np.pi * 20.0
    Czd = sensor_set(car, ZC_DOT).Cx  # corner velocities: L q_body_dot (checked below)
    n = car.n_dof
    np.testing.assert_array_equal(Czd[:, n : n + 3], car.L)
    A = np.block([[car.Ap, -2000.0 * car.Bp], [a * Czd, -a * np.eye(4)]])
    B = np.vstack([car.Bw, np.zeros((4, 4))])
    s = _lsoda(A, B, BumpRoad(car), res.t, np.zeros(18))
    assert np.max(np.abs(res.x - s[:, :14]) / np.max(np.abs(s[:, :14]), axis=0)) < 1e-6
    np.testing.assert_allclose(res.f, -2000.0 * s[:, 14:], atol=1e-6 * np.abs(res.f).max())
    # accelerations follow from the applied force: q'' = Ap x + Bp F + Bw w
    acc = res.x @ car.Ap.T + res.f @ car.Bp.T + res.road @ car.Bw.T
    np.testing.assert_allclose(res.x_dot, acc, atol=1e-9 * np.abs(acc).max())


def test_accelerometer_feedback_solves_the_algebraic_loop(sun2013):
    """u = -k zc_acc with zc_acc depending on u: u = -k (a0 + DF u) => (I + k DF) u = -k a0."""
    car = build_vehicle(sun2013)
    names = ["zc1_acc", "zc2_acc", "zc3_acc", "zc4_acc"]
    k = 80.0
    lin = LinearController(np.zeros((0, 0)), np.zeros((0, 4)), np.zeros((4, 0)), -k * np.eye(4),
                           names)  # fmt: skip
    res = simulate(sun2013, lin, "bump", t_end=2.0)
    s = sensor_set(car, names)
    measured = res.x @ s.Cx.T + res.f @ s.DF.T + res.road @ s.Dw.T
    np.testing.assert_allclose(res.f, -k * measured, atol=1e-9 * np.abs(res.f).max())
    # and the measured body acceleration above each corner is L times the body accelerations
    body_acc = res.x_dot[:, car.n_dof : car.n_dof + 3]
    np.testing.assert_allclose(measured, body_acc @ car.L.T, atol=1e-9 * np.abs(measured).max())
    ref = simulate(sun2013, lin, "bump", t_end=2.0, method="scipy", rtol=1e-10)
    assert _worst(res, ref)[0] < 1e-6


@pytest.mark.parametrize("k", [2, 4, 10])
@pytest.mark.parametrize("which", ["passive", "ideal", "linear"])
def test_substep_output_grids_agree_with_scipy(sun2013, design, which, k):
    """Outputs every k steps must sit at the output times (an off-by-one in where the kernel
    stores sub-step states shifts them by dt and fails this by ~1e-2 of peak)."""
    ctrl = {"passive": "passive", "ideal": "ideal", "linear": _skyhook_filtered()}[which]
    fast = simulate(sun2013, ctrl, "bump", t_end=2.0, dt=1e-3 / k, design=design)
    ref = simulate(sun2013, ctrl, "bump", t_end=2.0, method="scipy", rtol=1e-10, design=design)
    err, col = _worst(fast, ref)
    assert fast.info["n_steps"] == 2000 * k
    assert err < 1e-6, f"{which}, k = {k}: {col} off by {err:.2e}"


# -- SampledController ---------------------------------------------------------------------
def test_sampled_zoh_equals_exact_discrete_time_solution(sun2013):
    """A 100 Hz state feedback u_k = -K x_k held over each period, zero road, x0 != 0:
    x_{k+1} = Ad x_k + Bd u_k with Ad, Bd from one matrix exponential computed here."""
    car = build_vehicle(sun2013)
    rng = np.random.default_rng(3)
    K = rng.normal(scale=[300.0] * 7 + [100.0] * 7, size=(4, 14))

    class StateFeedback(SampledController):
        def step(self, t, y, state):
            return -K @ y, state

    ctrl = StateFeedback(100.0, ["x"], 4)
    x0 = rng.normal(scale=[0.02] * 7 + [0.1] * 7)
    res = simulate(sun2013, ctrl, "bump", t_end=1.0, x0=x0, road_options=FLAT)
    T = 0.01
    M = np.zeros((18, 18))
    M[:14, :14], M[:14, 14:] = car.Ap * T, car.Bp * T
    E = scipy.linalg.expm(M)
    Ad, Bd = E[:14, :14], E[:14, 14:]
    x, ref = x0.copy(), [x0.copy()]
    for _ in range(100):
        x = Ad @ x + Bd @ (-K @ x)
        ref.append(x)
    ref = np.array(ref)
    scale = np.max(np.abs(ref), axis=0)
    # 100 exact steps composed of 10 output steps each: round-off only
    assert np.max(np.abs(res.x[::10] - ref) / scale) < 1e-10
    # the applied force is the held command: constant within each period
    np.testing.assert_allclose(res.f[::10][:-1], -(ref[:-1] @ K.T), rtol=1e-9, atol=1e-9)
    assert np.all(res.f[1:10] == res.f[0])


def test_sampled_law_converges_to_the_continuous_linear_law(sun2013):
    """The same filtered skyhook sampled at 1, 2, 4, 8 kHz approaches the continuous law;
    the error halves with the period (first order, as a zero-order hold must)."""
    cont = simulate(sun2013, _skyhook_filtered(), "bump", t_end=2.0, output_dt=1e-3,
                    dt=1.25e-4)  # fmt: skip
    errs = []
    for rate in (1000.0, 2000.0, 4000.0, 8000.0):
        res = simulate(sun2013, SampledSkyFiltered(rate), "bump", t_end=2.0, output_dt=1e-3)
        errs.append(np.max(np.abs(res.x[:, 0] - cont.x[:, 0])) / np.max(np.abs(cont.x[:, 0])))
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    assert np.all((ratios > 1.7) & (ratios < 2.3)), f"errors {errs}, ratios {ratios}"
    assert errs[-1] < 2e-3


def test_sampled_fast_equals_scipy_with_delay_noise_and_lag(sun2013):
    noise = SensorNoise(std={"zc1_dot": 0.01}, bias={"zc2_dot": 0.002}, tau={"zc3_dot": 2e-3})
    ctrl = SampledSkyFiltered(500.0, delay=1e-3, noise=noise)
    fast = simulate(sun2013, ctrl, "bump", t_end=2.0, seed=5)
    ref = simulate(sun2013, ctrl, "bump", t_end=2.0, seed=5, method="scipy", rtol=1e-11)
    err, col = _worst(fast, ref)
    assert err < 1e-6, f"{col} off by {err:.2e}"
    # the delay: the command computed at t_k is applied from t_k + 1 ms, so the force
    # changes at 1, 3, 5 ... ms after each 2 ms sample
    change = np.nonzero(np.any(np.diff(fast.f, axis=0) != 0, axis=1))[0] + 1
    assert np.all(np.round(fast.t[change] * 1e3) % 2 == 1)
    # same seed: same run; another seed: other noise
    again = simulate(sun2013, ctrl, "bump", t_end=2.0, seed=5)
    other = simulate(sun2013, ctrl, "bump", t_end=2.0, seed=6)
    assert np.array_equal(again.f, fast.f) and not np.array_equal(other.f, fast.f)


def test_sensor_noise_has_the_requested_statistics(sun2013):
    """With the car at rest, the measured signal is bias + noise: check mean and std."""
    seen = []

    class Recorder(SampledController):
        def step(self, t, y, state):
            seen.append(y.copy())
            return np.zeros(4), state

    ctrl = Recorder(1000.0, ["s1", "z_acc"], 4, noise=SensorNoise(std={"z_acc": 0.2}, bias=0.5))
    simulate(sun2013, ctrl, "bump", t_end=0.9, road_options=FLAT, seed=1)
    y = np.array(seen)
    assert y.shape == (900, 2)
    assert np.all(y[:, 0] == 0.5)  # s1: bias only
    assert abs(y[:, 1].mean() - 0.5) < 4 * 0.2 / np.sqrt(900)  # 4 sigma of the mean
    assert abs(y[:, 1].std() / 0.2 - 1) < 0.1  # std within 10 % (900 samples: ~2.4 % s.e.)


@njit(cache=True)
def _sky_step(t, y, state, u):
    for i in range(4):
        u[i] = -2000.0 * state[i]
        state[i] = 0.8 * state[i] + 0.2 * y[i]


class CompiledSky(SampledController):
    compiled_step = _sky_step

    def reset(self, rng):
        return np.zeros(4)


class PythonSky(SampledController):
    def reset(self, rng):
        return np.zeros(4)

    def step(self, t, y, state):
        return -2000.0 * state, 0.8 * state + 0.2 * y


def test_numba_step_runs_in_the_compiled_loop_and_equals_the_python_step(sun2013):
    comp = simulate(sun2013, CompiledSky(1000.0, ZC_DOT, 4), "bump", t_end=2.0)
    py = simulate(sun2013, PythonSky(1000.0, ZC_DOT, 4), "bump", t_end=2.0)
    assert comp.info["compiled_step"] and not py.info["compiled_step"]
    assert _worst(comp, py)[0] < 1e-13  # the same arithmetic, one compiled, one numpy
    # step() of a compiled law calls the compiled function: both paths run one law
    u, st = CompiledSky(1000.0, ZC_DOT, 4).step(0.0, np.ones(4), np.ones(4))
    np.testing.assert_array_equal(u, -2000.0 * np.ones(4))
    np.testing.assert_allclose(st, np.ones(4))


def test_sampled_step_bad_output_is_refused(sun2013):
    class Bad(SampledController):
        def step(self, t, y, state):
            return np.full(3, np.nan), state

    with pytest.raises(SimulationError, match=r"finite real array of shape \(4,\)"):
        simulate(sun2013, Bad(100.0, ["s1"], 4), "bump", t_end=0.1)


# -- force loops tracking a user's virtual force ------------------------------------------
def test_arc_tracking_a_dynamic_linear_controller_matches_scipy(sun2013, design):
    arc = make_controller("arc", sun2013, design=design)
    loop = ARC(arc.vehicle, arc.actuator, arc.gains, _skyhook_filtered(), None)
    assert loop.H is None and loop.name == "arc[sky-filtered]"
    fast = simulate(sun2013, loop, "bump", t_end=2.0)
    ref = simulate(sun2013, loop, "bump", t_end=2.0, method="scipy", rtol=1e-10)
    err, col = _worst(fast, ref)
    assert err < 1e-6, f"{col} off by {err:.2e}"
    # it tracks the virtual force: e1 = f - fa is small against fa
    assert np.max(np.abs(fast.e1)) < 0.05 * np.max(np.abs(fast.fa))


def test_static_hx_path_is_the_papers_law_exactly(sun2013, design):
    """The paper's ARC keeps its own law matrices (eqs. 8-12 written out here), and the
    general path given the same law as explicit state sensors agrees to round-off."""
    arc = make_controller("arc", sun2013, design=design)
    car, p, g = arc.vehicle, arc.actuator.params, arc.gains
    H, P = np.asarray(design.H), np.asarray(design.P)
    K2 = 2.0 * car.Bp.T @ P
    c = g.h / (4 * g.theta_min)
    law = arc.law_matrices()
    np.testing.assert_array_equal(
        law.K1, np.hstack([H @ car.Ap - K2 + g.eps1 * H, H @ car.Bp - g.eps1 * np.eye(4)])
    )
    K0 = np.hstack([p.A**2 * car.C2dot, p.Ctp * np.eye(4)]) + np.hstack([c * H, -c * np.eye(4)])
    np.testing.assert_array_equal(law.K0, K0)
    assert law.n_e == 0
    # the same law through the general path: sensors spelled out, so no H shortcut
    explicit = LinearController(np.zeros((0, 0)), np.zeros((0, 14)), np.zeros((4, 0)), H,
                                list(car.state_labels))  # fmt: skip
    general = ARC(car, arc.actuator, g, explicit, P)
    assert general.H is None
    stock = simulate(sun2013, arc, "bump", t_end=5.0)
    other = simulate(sun2013, general, "bump", t_end=5.0)
    err, col = _worst(other, stock)
    assert err < 1e-10, f"{col} off by {err:.2e}"


def test_arc_tracking_a_sampled_controller_matches_scipy(sun2013, design):
    arc = make_controller("arc", sun2013, design=design)
    loop = Backstepping(arc.vehicle, arc.actuator, arc.gains, SampledSkyFiltered(200.0), None)
    fast = simulate(sun2013, loop, "bump", t_end=1.6)
    ref = simulate(sun2013, loop, "bump", t_end=1.6, method="scipy", rtol=1e-12)
    err, col = _worst(fast, ref)
    assert err < 1e-5, f"{col} off by {err:.2e}"  # LSODA restarted every 5 ms at 1e-12
    # the tracked force is the held command: piecewise constant over 5 ms
    assert np.all(fast.fa[1001:1005] == fast.fa[1000])


# -- what the fast path must refuse ---------------------------------------------------------
class ClippedIdeal(Ideal):
    def command(self, t, x, f, state):
        u, rate = super().command(t, x, f, state)
        return np.clip(u, -100.0, 100.0), rate


class HalfEtaARC(ARC):
    def eta(self, x, f, theta_hat):
        eta, e1, phi = super().eta(x, f, theta_hat)
        return 0.5 * eta, e1, phi


def test_clipped_ideal_subclass_is_refused_fast_and_runs_its_own_law_on_scipy(sun2013, design):
    ctrl = ClippedIdeal(build_vehicle(sun2013), np.asarray(design.H))
    assert "overrides command()" in fast_refusal(ctrl)
    with pytest.raises(SimulationError, match="overrides command"):
        simulate(sun2013, ctrl, "bump", t_end=2.0)
    res = simulate(sun2013, ctrl, "bump", t_end=2.0, method="scipy")
    ideal = simulate(sun2013, "ideal", "bump", t_end=2.0, design=design)
    assert np.max(np.abs(res.f)) <= 100.0 + 1e-9 < np.max(np.abs(ideal.f))


def test_modified_arc_subclass_is_refused_fast_and_runs_its_own_law_on_scipy(sun2013, design):
    arc = make_controller("arc", sun2013, design=design)
    ctrl = HalfEtaARC.from_design(arc.vehicle, arc.actuator, arc.gains, design.H, design.P)
    with pytest.raises(SimulationError, match="overrides eta"):
        simulate(sun2013, ctrl, "bump", t_end=2.0)
    res = simulate(sun2013, ctrl, "bump", t_end=2.0, method="scipy")
    stock = simulate(sun2013, arc, "bump", t_end=2.0, method="scipy")
    assert np.max(np.abs(res.f - stock.f)) > 0.01 * np.max(np.abs(stock.f))


class BareSkyhook(Controller):
    """A user controller with only command(): u = -c zc' from the full state."""

    name = "bare-sky"
    actuation = "force"

    def __init__(self, car):
        self.car = car

    @property
    def n_corners(self):
        return 4

    def command(self, t, x, f, state):
        v = x[..., self.car.n_dof : self.car.n_dof + 3] @ self.car.L.T
        return -2000.0 * v, np.zeros(np.shape(state))


def test_bare_command_controller_runs_on_scipy_and_is_refused_fast(sun2013):
    car = build_vehicle(sun2013)
    bare = BareSkyhook(car)
    with pytest.raises(SimulationError, match="offers none of linear_law"):
        simulate(sun2013, bare, "bump", t_end=2.0)
    res = simulate(sun2013, bare, "bump", t_end=2.0, method="scipy", rtol=1e-10)
    lin = LinearController(np.zeros((0, 0)), np.zeros((0, 4)), np.zeros((4, 0)),
                           -2000.0 * np.eye(4), ZC_DOT)  # fmt: skip
    assert _worst(simulate(sun2013, lin, "bump", t_end=2.0), res)[0] < 1e-6


def test_bad_linear_controllers_are_refused_with_a_message(sun2013):
    with pytest.raises(ConfigError, match="A must be square"):
        LinearController(np.zeros((2, 3)), np.zeros((2, 1)), np.zeros((4, 2)), np.zeros((4, 1)),
                         ["s1"])  # fmt: skip
    with pytest.raises(ConfigError, match="non-finite"):
        LinearController([], np.zeros((0, 1)), np.zeros((4, 0)), np.full((4, 1), np.nan), ["s1"])
    wide = LinearController([], np.zeros((0, 2)), np.zeros((4, 0)), np.zeros((4, 2)), ["s1"])
    with pytest.raises(SimulationError, match="B and D have 2 columns"):
        simulate(sun2013, wide, "bump", t_end=0.1)
    jerk = LinearController([], np.zeros((0, 1)), np.zeros((4, 0)), np.zeros((4, 1)), ["z_jerk"])
    with pytest.raises(ConfigError, match="unknown sensor 'z_jerk'"):
        simulate(sun2013, jerk, "bump", t_end=0.1)
    quarter = LinearController([], np.zeros((0, 1)), np.zeros((1, 0)), [[1.0]], ["s1"])
    with pytest.raises(SimulationError, match="1 corners, the plant has 4"):
        simulate(sun2013, quarter, "bump", t_end=0.1)


# -- sensors ----------------------------------------------------------------------------------
def test_sensor_signals_match_their_definitions_on_a_run(sun2013, design):
    car = build_vehicle(sun2013)
    res = simulate(sun2013, "arc", "bump", t_end=2.0, design=design)
    names = ["s2", "s3_dot", "zc4", "zc1_dot", "zc2_acc", "y3_acc", "tyre1", "f4", "theta"]
    s = sensor_set(car, names)
    y = res.x @ s.Cx.T + res.f @ s.DF.T + res.road @ s.Dw.T
    n = car.n_dof
    expect = np.column_stack([
        res.deflection[:, 1], res.deflection_rate[:, 2],
        res.x[:, :3] @ car.L[3], res.x[:, n : n + 3] @ car.L[0],
        res.x_dot[:, n : n + 3] @ car.L[1], res.x_dot[:, n + 3 + 2],
        res.x[:, 3] - res.road[:, 0], res.f[:, 3], res.x[:, 1],
    ])  # fmt: skip
    np.testing.assert_allclose(y, expect, atol=1e-10 * np.abs(expect).max())
    assert s.privileged == (False, False, True, True, False, False, True, False, True)
    assert s.units[4] == "m/s^2" and s.units[7] == "N"


@pytest.mark.parametrize("preset", ["sun2013-half", "sun2013-quarter"])
def test_every_kind_runs_on_half_and_quarter_cars(preset):
    cfg = load_config(preset)
    m = build_vehicle(cfg).n_corners
    names = [f"zc{i + 1}_dot" for i in range(m)]
    lin = LinearController([], np.zeros((0, m)), np.zeros((m, 0)), -1500.0 * np.eye(m), names)

    class Sky(SampledController):
        def step(self, t, y, state):
            return -1500.0 * y, state

    for ctrl in (lin, Sky(1000.0, names, m)):
        fast = simulate(cfg, ctrl, "bump", t_end=2.0)
        ref = simulate(cfg, ctrl, "bump", t_end=2.0, method="scipy", rtol=1e-10)
        assert _worst(fast, ref)[0] < 1e-6


# -- check_controller ----------------------------------------------------------------------
def test_check_controller_passes_good_and_names_what_is_wrong(sun2013, design):
    report = check_controller(_skyhook_filtered(), sun2013, t_end=2.0)
    assert report.passed and report.kind == "linear" and report.fast_vs_reference < 1e-6
    with pytest.raises(SimulationError, match="not deterministic"):

        class Random(SampledController):
            def step(self, t, y, state):
                return np.random.default_rng().normal(size=4), state  # unseeded: a bug

        check_controller(Random(100.0, ["s1"], 4), sun2013, t_end=1.2)
    bad = check_controller(ClippedIdeal(build_vehicle(sun2013), np.asarray(design.H)), sun2013,
                           t_end=1.2, raise_on_failure=False)  # fmt: skip
    assert not bad.fast and bad.passed and "fast path refused" in bad.notes[0]


def test_controllers_declare_extra_output_columns(sun2013, tmp_path):
    from ridelab.reporting import write_run

    lin = LinearController(
        -10.0 * np.eye(4), 10.0 * np.eye(4), -2000.0 * np.eye(4), np.zeros((4, 4)), ZC_DOT,
        extra_outputs={"v_filt_fl": [1.0, 0, 0, 0], "v_filt_mean": [0.25] * 4},
    )  # fmt: skip
    fast = simulate(sun2013, lin, "bump", t_end=2.0)
    ref = simulate(sun2013, lin, "bump", t_end=2.0, method="scipy", rtol=1e-10)
    # u = -2000 xc, so the filter state is -u / 2000: the column is what the law held
    np.testing.assert_allclose(fast.extra["v_filt_fl"], -fast.f[:, 0] / 2000.0, rtol=1e-12)
    np.testing.assert_allclose(fast.extra["v_filt_mean"], -fast.f.mean(axis=1) / 2000.0,
                               rtol=1e-12, atol=1e-18)  # fmt: skip
    peak = np.max(np.abs(ref.extra["v_filt_fl"]))
    assert np.max(np.abs(fast.extra["v_filt_fl"] - ref.extra["v_filt_fl"])) < 1e-6 * peak

    class Tracker(SampledController):
        state_names = ("count", "last_y1")

        def reset(self, rng):
            return np.zeros(2)

        def step(self, t, y, state):
            return np.zeros(4), np.array([state[0] + 1.0, y[0]])

    run = simulate(sun2013, Tracker(100.0, ZC_DOT, 4), "bump", t_end=1.0)
    # 100 samples at 0, 10, ..., 990 ms (none at t_end); after the sample at t the count is
    # floor(t / 10 ms) + 1
    expect = np.minimum(np.floor(run.t * 100 + 1e-9) + 1, 100)
    np.testing.assert_array_equal(run.extra["count"], expect)
    paths = write_run(fast, tmp_path)
    header = paths[0].read_text().splitlines()[0].split(",")
    assert header[: len(CSV_COLUMNS)] == list(CSV_COLUMNS)
    assert header[len(CSV_COLUMNS) :] == ["v_filt_fl", "v_filt_mean"]
    with pytest.raises(ConfigError, match="contract column"):
        LinearController([], np.zeros((0, 1)), np.zeros((4, 0)), np.zeros((4, 1)), ["s1"],
                         extra_outputs={"z": []})  # fmt: skip
