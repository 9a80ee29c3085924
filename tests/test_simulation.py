"""The simulation engine against independent references, and the controllers' defining
properties (spec Sec. 3; paper eqs. 8-14)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from ridelab.config import load_config
from ridelab.controllers import CONTROLLERS, make_controller
from ridelab.errors import ConfigError, RidelabError, SimulationError
from ridelab.roads import BumpRoad
from ridelab.simulation import CSV_COLUMNS, simulate
from ridelab.vehicles import build_vehicle

FLAT = {"height_left": 0.0, "height_right": 0.0}


def _worst_column_error(a, b) -> tuple[float, str]:
    """Largest |a - b| of any contract column relative to that column's peak in b."""
    worst = (0.0, "")
    for name in CSV_COLUMNS:
        peak = np.max(np.abs(b.columns[name]))
        if peak > 0:
            worst = max(worst, (np.max(np.abs(a.columns[name] - b.columns[name])) / peak, name))
    return worst


# -- passive car against references that share no code with the engine ---------------------
def test_passive_bump_against_solve_ivp_of_the_linear_system(sun2013, record_check):
    res = simulate(sun2013, "passive", "bump", t_end=5.0)
    car = build_vehicle(sun2013)
    road = BumpRoad(car)
    A, Bw = car.Ap, car.Bw

    def rhs(t, x):
        return A @ x + Bw @ road(t)

    # split at the bump's kinks so LSODA never steps across one
    edges = [0.0, *road.breakpoints, 5.0]
    ref, x = np.empty_like(res.x), np.zeros(14)
    for ta, tb in itertools.pairwise(edges):
        sel = np.nonzero((res.t >= ta) & (res.t <= tb))[0]
        t_eval = np.unique(np.r_[res.t[sel], tb])
        sol = scipy.integrate.solve_ivp(
            rhs, (ta, tb), x, method="LSODA", t_eval=t_eval, rtol=1e-9, atol=1e-13
        )
        ref[sel] = sol.y.T[np.searchsorted(t_eval, res.t[sel])]
        x = sol.y[:, -1]
    scale = np.max(np.abs(ref), axis=0)
    # 1e-6 relative (the bound); the engine is exact up to the road's cubic
    # interpolation, so what is left is LSODA's own error at rtol 1e-9
    record_check(np.max(np.abs(res.x - ref) / scale), 1e-6,
                 quantity="passive car on the bump: max |x - x_ref| / peak |x_ref|, 14 states",
                 reference="scipy solve_ivp (LSODA, rtol 1e-9) of x' = Ap x + Bw w, split at "
                 "the bump's kinks")  # fmt: skip
    assert np.max(np.abs(res.x - ref) / scale) < 1e-6


def test_free_response_equals_matrix_exponential(sun2013, record_check):
    car = build_vehicle(sun2013)
    rng = np.random.default_rng(11)
    x0 = rng.normal(scale=[0.02] * 7 + [0.2] * 7)
    res = simulate(sun2013, "passive", "bump", t_end=2.0, x0=x0, road_options=FLAT)
    ref = np.array([scipy.linalg.expm(car.Ap * t) @ x0 for t in res.t[::50]])
    # exact discretisation: only round-off of 2000 products with Phi remains
    record_check(np.max(np.abs(res.x[::50] - ref)), 1e-12 * np.max(np.abs(x0)) * 1e3,
                 quantity="free response from a random x0: max |x - x_ref| (m, m/s)",
                 reference="scipy.linalg.expm(Ap t) x0")  # fmt: skip
    np.testing.assert_allclose(res.x[::50], ref, atol=1e-12 * np.max(np.abs(x0)) * 1e3)


def test_zero_order_hold_input_equals_exact_discretisation(sun2013):
    """A piecewise-linear road is reproduced exactly: compare with the textbook
    first-order-hold discretisation built here from one matrix exponential."""
    car = build_vehicle(sun2013)
    h = 1e-3
    t = np.arange(0, 1.0 + h / 2, h)

    class Ramp(BumpRoad):
        def displacement(self, tt):
            tt = np.asarray(tt)[:, None]
            return np.clip(tt - 0.2, 0, 0.05) * np.array([1.0, 0.5, 0.2, 0.1])

        def velocity(self, tt):
            return None

        @property
        def breakpoints(self):
            return (0.2, 0.25)

    road = Ramp(car)
    res = simulate(sun2013, "passive", road, t_end=1.0)
    n, m = 14, 4
    M = np.zeros((n + 2 * m, n + 2 * m))
    M[:n, :n], M[:n, n : n + m], M[n : n + m, n + m :] = car.Ap * h, car.Bw * h, np.eye(m)
    E = scipy.linalg.expm(M)
    Phi, G0, G1 = E[:n, :n], E[:n, n : n + m], E[:n, n + m :]
    W = road.displacement(t)
    x, ref = np.zeros(n), [np.zeros(n)]
    for k in range(len(t) - 1):
        x = Phi @ x + G0 @ W[k] + G1 @ (W[k + 1] - W[k])
        ref.append(x)
    np.testing.assert_allclose(res.x, np.array(ref), rtol=0, atol=1e-15 + 1e-10 * np.abs(ref).max())


# -- all controllers: compiled engine against the scipy path ----------------------------
@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_fast_path_matches_scipy_reference(sun2013, design, name, record_check):
    fast = simulate(sun2013, name, "bump", t_end=5.0, design=design)
    ref = simulate(sun2013, name, "bump", t_end=5.0, design=design, method="scipy", rtol=1e-10)
    err, col = _worst_column_error(fast, ref)
    record_check(
        err,
        1e-6,
        quantity=f"{name} on the bump: worst column's max error / its peak",
        reference="the scipy LSODA path (rtol 1e-10), restarted at kinks and samples",
    )
    assert err < 1e-6, f"{name}: column {col} off by {err:.2e} of its peak"
    assert fast.info["method"] == "fast" and ref.info["method"] == "scipy"


def test_spool_lag_and_travel_limit_agree_with_scipy(design):
    cfg = load_config("sun2013", overrides={"actuator.spool_tau": 2e-3, "actuator.xv_max": 0.012})
    # a 2 ms spool lag the design ignores leaves a slowly growing 7 Hz mode (+0.04 1/s): the
    # run is allowed here to compare the paths, and flagged
    opts = {"design": design, "allow_unstable": True}
    fast = simulate(cfg, "arc", "bump", t_end=3.0, dt=1e-4, **opts)
    ref = simulate(cfg, "arc", "bump", t_end=3.0, method="scipy", rtol=1e-10, **opts)
    assert fast.metrics["sim"]["stable"] is False and fast.metrics["sim"]["valid"] is False
    assert fast.metrics["sim"]["limits"]["spool"]["exceeded"]
    err, col = _worst_column_error(fast, ref)
    # the travel limit is hit (a kink in the residual the explicit corrector sees), so the
    # bound is looser than the smooth case's 1e-6 and the step is 0.1 ms
    # the spool follows the clipped command through its lag, so it reaches the limit and
    # exceeds it only by the explicit corrector's overshoot (1e-5 relative allowed)
    assert 0.99 * 0.012 < np.max(np.abs(fast.u)) < 0.012 * (1 + 1e-5)
    assert err < 1e-4, f"column {col} off by {err:.2e}"


# -- ARC properties (spec Sec. 3) -----------------------------------------------------
@pytest.fixture(scope="module")
def exact_theta():
    """theta_hat(0) = true theta1 and no disturbance d."""
    return load_config("sun2013", overrides={"controller.theta0": 2.3e12, "actuator.d_amp": 0.0})


def test_arc_force_error_decays(exact_theta, design):
    f0 = np.array([500.0, -300.0, 200.0, 100.0])
    res = simulate(exact_theta, "arc", "bump", t_end=0.2, design=design, f0=f0, road_options=FLAT)
    e = np.max(np.abs(res.e1), axis=1)
    # e1' = -(eps1 + theta1 h / (4 theta_min)) e1 - 2 Bp' P x: a rate of ~958 1/s, so after
    # 10 ms e1 is below e^-9.6 ~ 7e-5 of its start, up to what the cross term keeps alive
    assert e[10] < 1e-3 * e[0]
    assert np.all(e[50:] < 1e-6 * e[0])


def test_arc_close_to_ideal_when_model_is_exact(exact_theta, design):
    ideal = simulate(exact_theta, "ideal", "bump", t_end=5.0, design=design)
    arc = simulate(exact_theta, "arc", "bump", t_end=5.0, design=design)
    # Not exactly ideal: e1 obeys e1' = -kappa e1 - 2 Bp' P x - H Bw w with kappa ~ 958 1/s,
    # so e1 ~ |2 Bp' P x + H Bw w| / kappa stays nonzero while the car moves (here ~3 % of the
    # force). Displacements integrate that error twice: 2 % of their peak (seen: < 1 %).
    # Accelerations see e1 directly through Bp, so they get the force bound: 5 % (seen: 2 %).
    for name, tol in (("z", 0.02), ("theta", 0.02), ("phi", 0.02), ("z_acc", 0.05),
                      ("theta_acc", 0.05), ("phi_acc", 0.05)):  # fmt: skip
        a, b = arc.columns[name], ideal.columns[name]
        assert np.max(np.abs(a - b)) < tol * np.max(np.abs(b)), name
    assert np.max(np.abs(arc.e1)) < 0.05 * np.max(np.abs(arc.f))


def test_lyapunov_function_decreases(exact_theta, design):
    x0 = np.zeros(14)
    x0[[0, 1, 2, 10]] = [0.02, 0.01, -0.01, 0.1]
    res = simulate(exact_theta, "arc", "bump", t_end=3.0, design=design, x0=x0, road_options=FLAT)
    V = np.einsum("ni,ij,nj->n", res.x, design.P, res.x) + 0.5 * np.sum(res.e1**2, axis=1)
    # paper eqs. (13)-(14): with w = 0, d = 0 and theta_hat = theta1, V' < 0 while x != 0;
    # round-off allowance 1e-12 of V(0)
    assert np.all(np.diff(V) <= 1e-12 * V[0])
    assert V[-1] < 1e-6 * V[0]


@pytest.mark.parametrize("adaptation", ["paper", "normalised"])
def test_projection_keeps_estimate_in_bounds(design, adaptation):
    key = "controller.r" if adaptation == "paper" else "controller.r_norm"
    cfg = load_config("sun2013", overrides={"controller.adaptation": adaptation, key: 1e30})
    res = simulate(cfg, "arc", "bump", t_end=3.0, design=design)
    lo, hi = cfg.controller.theta_min, cfg.controller.theta_max
    assert np.all(res.theta_hat >= lo) and np.all(res.theta_hat <= hi)
    assert res.theta_hat.max() == hi or res.theta_hat.min() == lo  # a bound was reached


def test_paper_adaptation_barely_moves_normalised_does(design):
    paper = simulate("sun2013", "arc", "bump", t_end=5.0, design=design)
    th0 = paper.theta_hat[0]
    assert abs(paper.theta_hat[-1] - th0) < 1e-9 * th0  # spec Sec. 3 finding
    cfg = load_config("sun2013", overrides={"controller.adaptation": "normalised"})
    norm = simulate(cfg, "arc", "bump", t_end=5.0, design=design)
    # true theta1 = 2.3e12 > theta0 = 1.675e12: the estimate must move towards it
    assert norm.theta_hat[-1] > th0 + 0.3 * (2.3e12 - th0)


def test_backstepping_keeps_theta_frozen(design):
    res = simulate("sun2013", "backstepping", "bump", t_end=2.0, design=design)
    assert np.all(res.theta_hat == load_config("sun2013").controller.theta0)


@pytest.mark.parametrize("M", [1100.0, 1300.0])
def test_arc_robust_to_body_mass(design, M):
    res = simulate("sun2013", "arc", "bump", t_end=5.0, design=design, plant={"vehicle.M": M})
    assert res.config.vehicle.M == M
    passive = simulate("sun2013", "passive", "bump", t_end=5.0, plant={"vehicle.M": M})
    assert res.metrics["peak"]["z"] < passive.metrics["peak"]["z"]
    # bounded: settles back to rest within the run after the bump
    assert np.max(np.abs(res.x[-1])) < 1e-5 * np.max(np.abs(res.x))


def test_saturation_is_flagged_without_nan(design):
    # Ps A = 60 N of force authority against ~470 N the design asks for on the bump
    cfg = load_config("sun2013", overrides={"actuator.Ps": 1e4, "actuator.xv_max": 0.05})
    with np.errstate(all="raise"):
        res = simulate(cfg, "arc", "bump", t_end=3.0, design=design)
    assert res.metrics["actuator"]["flow_saturated"] is True
    assert res.info["n_saturated"] > 0
    assert all(np.all(np.isfinite(v)) for v in res.columns.values())
    ref = simulate(cfg, "arc", "bump", t_end=3.0, design=design, method="scipy")
    assert ref.info["n_saturated"] > 0


# -- conformance over the registries ----------------------------------------------------
@pytest.mark.parametrize("preset", ["sun2013", "sun2013-half", "sun2013-quarter"])
@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_every_controller_runs_on_every_vehicle(preset, name):
    cfg = load_config(preset)
    ctrl = make_controller(name, cfg)
    assert ctrl.init_state().ndim == 1
    res = simulate(cfg, ctrl, "bump", t_end=2.0)
    again = simulate(cfg, ctrl, "bump", t_end=2.0)
    assert np.array_equal(res.x, again.x)  # deterministic
    assert tuple(res.columns) == CSV_COLUMNS and len(res.t) == 2001
    assert all(np.all(np.isfinite(v)) for v in res.columns.values())
    assert res.metrics["peak"]["z"] > 0
    n = res.vehicle.n_corners
    assert len(res.metrics["suspension"]["peak"]) == n
    for i in range(n, 4):  # columns that do not apply are zero
        assert not np.any(res.columns[f"s{i + 1}"])


def test_output_grid_and_substeps(sun2013, design):
    res = simulate(sun2013, "arc", "bump", t_end=1.0, output_dt=2e-3, dt=5e-4, design=design)
    np.testing.assert_allclose(res.t, np.linspace(0, 1.0, 501), atol=1e-15)
    fine = simulate(sun2013, "arc", "bump", t_end=1.0, output_dt=1e-3, dt=5e-4, design=design)
    np.testing.assert_allclose(res.x, fine.x[::2], rtol=0, atol=1e-12)


# -- bad input ------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kwargs", "error", "fragment"),
    [
        ({"controller": "nosuch"}, ConfigError, "unknown controller 'nosuch'"),
        ({"t_end": -1.0}, SimulationError, "t_end must be a finite number > 0"),
        ({"t_end": float("nan")}, SimulationError, "t_end must be a finite number > 0"),
        ({"t_end": 1.0005}, SimulationError, "whole number of output intervals"),
        ({"output_dt": 1e-3, "dt": 3e-4}, SimulationError, "whole multiple of dt"),
        ({"method": "rk45"}, SimulationError, "unknown method 'rk45'"),
        ({"road": "cobbles"}, RidelabError, "unknown road 'cobbles'"),
        ({"plant": {"vehicle.M": float("nan")}}, ConfigError, "vehicle.M must be finite"),
    ],
)
def test_bad_simulation_input(design, kwargs, error, fragment):
    args = {"controller": "arc", "road": "bump", "t_end": 1.0, "design": design, **kwargs}
    with pytest.raises(error) as info:
        simulate("sun2013", **args)
    assert fragment in str(info.value)


def test_step_too_large_is_refused_with_the_limit(design):
    with pytest.raises(SimulationError, match=r"needs dt <= 0\.00\d+ s"):
        simulate("sun2013", "arc", "bump", t_end=1.0, output_dt=5e-3, design=design)
    # the same step is fine for a loop without hydraulics (exact integration)
    simulate("sun2013", "ideal", "bump", t_end=1.0, output_dt=5e-3, design=design)


def test_ideal_actuator_plant_needs_ideal_controller(design):
    with pytest.raises(SimulationError, match=r"actuator\.kind is 'ideal'"):
        simulate("sun2013", "arc", "bump", t_end=1.0, design=design,
                 plant={"actuator.kind": "ideal"})  # fmt: skip
    with pytest.raises(ConfigError, match=r"needs actuator\.kind = electrohydraulic"):
        make_controller("arc", load_config("sun2013", overrides={"actuator.kind": "ideal"}),
                        design=design)  # fmt: skip


def test_mismatched_valve_substeps_and_agrees_with_scipy(design):
    # plant supply pressure 20 % below the design's: the valve inversion no longer cancels,
    # so the engine takes 10 steps per output by default (INEXACT_VALVE_SUBSTEPS)
    plant = {"actuator.Ps": 4e6}
    fast = simulate("sun2013", "arc", "bump", t_end=5.0, design=design, plant=plant)
    assert fast.info["dt"] == pytest.approx(1e-4)
    ref = simulate("sun2013", "arc", "bump", t_end=5.0, design=design, plant=plant,
                   method="scipy", rtol=1e-10)  # fmt: skip
    err, col = _worst_column_error(fast, ref)
    # second order in the step: 1.5e-3 at 1 ms, 1.3e-5 at 0.1 ms (measured); 1e-4 bound
    assert err < 1e-4, f"column {col} off by {err:.2e}"
    matched = simulate("sun2013", "arc", "bump", t_end=1.0, design=design)
    assert matched.info["dt"] == pytest.approx(1e-3)  # exact cancellation: no substeps


def test_unstable_plant_is_reported_not_returned(design):
    # 20 % more supply pressure than designed for: ARC over-cancels, the linearised loop has
    # an eigenvalue of about +121 1/s and the (unbounded) force model runs away
    with pytest.raises(
        SimulationError, match=r"diverged: actuator force reached .*unstable for this plant"
    ):
        simulate("sun2013", "arc", "bump", t_end=5.0, design=design, plant={"actuator.Ps": 6e6},
                 allow_unstable=True)  # fmt: skip
    # without allow_unstable it is refused before it runs, naming the mode and the culprit
    with pytest.raises(SimulationError, match=r"unstable on this plant.*actuator\.Ps"):
        simulate("sun2013", "arc", "bump", t_end=5.0, design=design, plant={"actuator.Ps": 6e6})


def test_scipy_path_gives_up_past_its_evaluation_budget(monkeypatch):
    """The budget itself (the test below stops at whichever comes first, and patches a
    re-exported copy of the constant that the budget does not read): a stable, smooth run
    allowed 200 evaluations cannot finish a bump that needs about 1500 (measured: 1463),
    and says so instead of running on."""
    import ridelab.simulation._scipy_reference as ref

    monkeypatch.setattr(ref, "_budget", lambda t_end, n_segments: 200)
    with pytest.raises(SimulationError, match=r"gave up at t = .* after 200 "):
        simulate("sun2013-quarter", "passive", "bump", t_end=1.0, method="scipy",
                 road_options={"start": 0.1})  # fmt: skip


def test_scipy_path_stops_on_divergence_or_budget(design, monkeypatch):
    import ridelab.simulation._engine as engine

    monkeypatch.setattr(engine, "SCIPY_EVALUATIONS_PER_S", 100)  # budget floor: 1e5 evals
    with pytest.raises(SimulationError, match=r"diverged|gave up"):
        simulate("sun2013", "arc", "bump", t_end=1.5, design=design,
                 plant={"actuator.Ps": 6e6}, method="scipy", allow_unstable=True)  # fmt: skip
