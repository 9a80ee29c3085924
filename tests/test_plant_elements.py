"""Plant elements beyond the linear model: unilateral tyres and bump/rebound stops.

Each is checked against something the engine does not compute: a closed-form flight and
landing written out here from the quarter car's equations, energy bookkeeping written from
the physics, the stop's force curve evaluated by hand, and the scipy reference with every
switch located as an event.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from scipy.optimize import brentq

import ridelab
from ridelab.config import load_config
from ridelab.errors import ConfigError, SimulationError
from ridelab.vehicles import plant_elements

G = 9.80665
FLAT = {"height_left": 0.0, "height_right": 0.0}


def quarter(**over):
    return load_config("sun2013-quarter", {f"vehicle.{k}": v for k, v in over.items()})


# -- unilateral tyre ------------------------------------------------------------------------


def _flight_then_landing(cfg, D, t):
    """Closed form of a quarter car released at rest with body and wheel D above their
    equilibrium on a flat road (suspension at its static length): the wheel flies (no tyre
    force, so the wheel's static load N0 = (M + m) g is no longer carried) until the tyre
    is compressed again (y = N0 / k_t), then the linear car in contact. Written from
    ``M z'' = -k (z - y) - c (z' - y')``, ``m y'' = k (z - y) + c (z' - y') - k_t y + N``
    with ``N = -N0 + k_t y`` in flight (the contact force is zero), ``0`` in contact."""
    p = cfg.vehicle
    M, m, k, c, kt = p.M, p.m_u[0], p.k_s[0], p.b_s[0], p.k_t[0]
    N0 = (M + m) * G
    # state [z, y, z', y', 1]: flight is affine, so one augmented exponential
    A_fl = np.array(
        [
            [0, 0, 1, 0, 0],
            [0, 0, 0, 1, 0],
            [-k / M, k / M, -c / M, c / M, 0],
            [k / m, -k / m, c / m, -c / m, -N0 / m],
            [0, 0, 0, 0, 0],
        ]
    )
    A_ct = np.array(
        [
            [0, 0, 1, 0],
            [0, 0, 0, 1],
            [-k / M, k / M, -c / M, c / M],
            [k / m, -(k + kt) / m, c / m, -c / m],
        ]
    )
    s0 = np.array([D, D, 0.0, 0.0, 1.0])

    def fly(tt):
        return scipy.linalg.expm(A_fl * tt) @ s0

    t_land = brentq(lambda tt: fly(tt)[1] - N0 / kt, 1e-6, 0.5, xtol=1e-14)
    s_land = fly(t_land)[:4]
    out = np.array(
        [
            fly(tt)[:4] if tt <= t_land else scipy.linalg.expm(A_ct * (tt - t_land)) @ s_land
            for tt in t
        ]
    )
    return out, t_land


@pytest.mark.parametrize("method", ["fast", "scipy"])
def test_wheel_dropped_from_rest_flies_then_lands_as_the_closed_form(method, record_check):
    cfg = quarter(tyre="unilateral")
    D = 0.03  # > N0 / k_t = 12.8 mm: the wheel starts in the air
    kw = {"dt": 1e-5} if method == "fast" else {"rtol": 1e-11}
    res = ridelab.simulate(
        cfg, "passive", "bump", road_options=FLAT, t_end=0.3, output_dt=1e-3, method=method,
        x0=np.array([D, D, 0.0, 0.0]), **kw,
    )  # fmt: skip
    ref, t_land = _flight_then_landing(cfg, D, res.t)
    # the car stays in contact after landing over this window (the closed form assumes it)
    assert np.all(ref[res.t > t_land, 1] < (cfg.vehicle.M + cfg.vehicle.m_u[0]) * G / 250e3)
    err = np.max(np.abs(res.x - ref), axis=0) / np.max(np.abs(ref), axis=0)
    record_check(
        float(err.max()), 1e-6,
        quantity=f"unilateral tyre: free flight and landing, error / peak ({method})",
        reference="matrix exponentials of the flight and contact phases, landing by brentq",
    )  # fmt: skip
    assert err.max() < 1e-6, err  # both paths are exact up to their step / rtol (1e-5 s, 1e-11)
    # in flight the contact force is zero, never negative; after landing it is positive
    load = plant_elements(res.vehicle).contact_force(res.x, res.road)[:, 0]
    assert np.all(load >= 0.0)
    assert np.all(load[res.t < t_land - 2e-3] == 0.0)
    assert np.all(load[res.t > t_land + 2e-3][:20] > 0.0)


def test_linear_tyre_pulls_where_the_unilateral_one_lets_go():
    """The same drop with the paper's bilateral tyre is a different motion (the tyre pulls
    the wheel down at once), and its flag says the model left its validity."""
    x0 = np.array([0.03, 0.03, 0.0, 0.0])
    lin = ridelab.simulate(quarter(), "passive", "bump", road_options=FLAT, t_end=0.1, x0=x0)
    uni = ridelab.simulate(
        quarter(tyre="unilateral"), "passive", "bump", road_options=FLAT, t_end=0.1, x0=x0
    )
    assert np.max(np.abs(lin.x[:, 1] - uni.x[:, 1])) > 5e-3
    assert lin.metrics["sim"]["limits"]["lift_off"]["exceeded"]
    assert not lin.metrics["sim"]["valid"]
    flight = uni.metrics["sim"]["limits"]["lift_off"]
    assert not flight["exceeded"] and flight["tyre"] == "unilateral"
    assert flight["time_fraction"] > 0.1
    assert uni.metrics["road_holding"]["min_load"][0] == 0.0


ROUGH = {"vehicle.tyre": "unilateral", "vehicle.bump_stop": 0.03, "vehicle.rebound_stop": 0.03}


def _rough(t_end):
    """The car with unilateral tyres and 30 mm stops, and a class D road object for both
    paths (1 ms nodes: LSODA restarts at each)."""
    cfg = load_config("sun2013", ROUGH)
    road = ridelab.make_road(
        "random", ridelab.build_vehicle(cfg), t_end=t_end, dt=1e-3, road_class="D",
        method="harmonic", seed=3, coherence="isotropic",
    )  # fmt: skip
    return cfg, road


@pytest.fixture(scope="module")
def rough_pair():
    cfg, road = _rough(0.6)
    out = {}
    for ctrl in ("passive", "arc"):
        fast = ridelab.simulate(cfg, ctrl, road, t_end=0.6)
        ref = ridelab.simulate(cfg, ctrl, road, t_end=0.6, method="scipy")
        out[ctrl] = (fast, ref)
    return out


@pytest.mark.parametrize("ctrl", ["passive", "arc"])
def test_rough_road_fast_equals_scipy_with_events(rough_pair, ctrl, record_check):
    fast, ref = rough_pair[ctrl]
    pe = plant_elements(fast.vehicle)
    # the run exercises every element: flight, and both stops
    lifted = pe.contact_force(ref.x, ref.road) == 0.0
    assert 0.02 < np.mean(np.any(lifted, axis=1)) < 0.9
    assert np.any(ref.deflection < -0.03) and np.any(ref.deflection > 0.03)
    assert fast.info["n_switch_steps"] > 10
    err = np.max(np.abs(fast.x - ref.x), axis=0) / np.max(np.abs(ref.x), axis=0)
    record_check(
        float(err.max()), 1e-5,
        quantity=f"unilateral tyres and stops, class D road: fast vs scipy ({ctrl})",
        reference="LSODA restarted at every located switch (events), rtol 1e-9",
    )  # fmt: skip
    assert err.max() < 1e-5, err  # the bound (measured 5-6e-6)
    acc = np.max(np.abs(fast.x_dot - ref.x_dot), axis=0) / np.max(np.abs(ref.x_dot), axis=0)
    # accelerations are the states through k_t / m_u = 1e4 1/s^2 at the wheels, which
    # magnifies the switch error (measured 1.2-1.4e-5)
    assert acc.max() < 3e-5, acc
    if ctrl == "arc":
        ferr = np.max(np.abs(fast.f - ref.f)) / np.max(np.abs(ref.f))
        assert ferr < 1e-5  # the hydraulic forces are states: the same bound
    load = pe.contact_force(fast.x, fast.road)
    assert load.min() >= 0.0


# -- stops ------------------------------------------------------------------------------------


def _stop_energy(res, k, k3):
    """Kinetic + spring + tyre + stop potential of a quarter car (linear tyre), written out."""
    p = res.config.vehicle
    z, y, zd, yd = res.x.T
    s = z - y
    kin = 0.5 * p.M * zd**2 + 0.5 * p.m_u[0] * yd**2
    pot = 0.5 * p.k_s[0] * s**2 + 0.5 * p.k_t[0] * (y - res.road[:, 0]) ** 2
    for pen in (-s - p.bump_stop, s - p.rebound_stop):
        q = np.maximum(pen, 0.0)
        pot = pot + 0.5 * k * q**2 + 0.25 * k3 * q**4
    return kin + pot


@pytest.mark.parametrize("method", ["fast", "scipy"])
def test_undamped_stop_conserves_energy(method, record_check):
    k, k3 = 5e4, 5e8
    cfg = quarter(b_s=[1e-12], bump_stop=0.01, rebound_stop=0.01, stop_k=k, stop_k3=k3,
                  stop_c=0.0)  # fmt: skip
    x0 = np.array([-0.04, 0.0, 0.0, 0.0])  # body 30 mm into the bump stop
    kw = {"dt": 2e-5} if method == "fast" else {"rtol": 1e-11}
    res = ridelab.simulate(cfg, "passive", "bump", road_options=FLAT, t_end=2.0, x0=x0,
                           method=method, **kw)  # fmt: skip
    assert np.min(res.deflection) < -0.01 and np.max(res.deflection) > 0.01  # both stops hit
    e = _stop_energy(res, k, k3)
    drift = float(np.max(np.abs(e - e[0])) / e[0])
    record_check(
        drift,
        1e-5,
        quantity=f"undamped bump/rebound stops: energy drift over 2 s ({method})",
        reference="kinetic + spring + tyre + stop potential written from the physics",
    )
    assert drift < 1e-5, drift  # the stop is an explicit residual on the fast path, dt 20 us
    # and a damped stop dissipates
    damped = ridelab.simulate(
        quarter(b_s=[1e-12], bump_stop=0.01, rebound_stop=0.01, stop_c=2000.0), "passive",
        "bump", road_options=FLAT, t_end=2.0, x0=x0, method=method, **kw,
    )  # fmt: skip
    assert _stop_energy(damped, k, k3)[-1] < 0.9 * e[0]


def test_a_hit_beyond_the_stop_gives_the_force_of_its_curve():
    """The stop force the engine applied, read from the body's acceleration, equals the
    curve k p + k3 p^3 + c min(p / ramp, 1) p' evaluated by hand at every sample."""
    k, k3, c, ramp = 4e4, 6e8, 1500.0, 0.004
    cfg = quarter(bump_stop=0.02, rebound_stop=0.02, stop_k=k, stop_k3=k3, stop_c=c,
                  stop_ramp=ramp)  # fmt: skip
    p = cfg.vehicle
    res = ridelab.simulate(cfg, "passive", "bump", road_options={"height_left": 0.12},
                           t_end=2.0, dt=1e-5)  # fmt: skip
    z, y, zd, yd = res.x.T
    s, sd = z - y, zd - yd
    # M z'' = -k_s s - b_s s' + F_stop, F_stop in the actuator direction (up on the body)
    f_applied = p.M * res.x_dot[:, 2] + p.k_s[0] * s + p.b_s[0] * sd
    f_curve = np.zeros_like(s)
    for pen, pen_d, sign in ((-s - 0.02, -sd, 1.0), (s - 0.02, sd, -1.0)):
        on = pen > 0
        f = k * pen + k3 * pen**3 + c * np.minimum(pen / ramp, 1.0) * pen_d
        f_curve += sign * np.where(on, np.maximum(f, 0.0), 0.0)
    assert np.max(np.abs(f_curve)) > 500.0  # the bump drives the suspension into a stop
    # the same formula in the engine's kernel and here: only rounding differs
    assert np.max(np.abs(f_applied - f_curve)) < 1e-6 * np.max(np.abs(f_curve))
    # at 10 mm into the bump stop, at rest, the curve is k p + k3 p^3 (no damping)
    x_in = np.array([-0.03, 0.0, 0.0, 0.0])
    assert plant_elements(res.vehicle).stop_force(x_in)[0] == pytest.approx(
        k * 0.01 + k3 * 0.01**3, rel=1e-12
    )


# -- guard rails --------------------------------------------------------------------------------


def test_bad_stop_travel_and_tyre_are_one_line_errors():
    with pytest.raises(ConfigError, match=r"vehicle\.bump_stop must be > 0"):
        quarter(bump_stop=-0.01)
    with pytest.raises(ConfigError, match=r"vehicle\.tyre must be one of linear, unilateral"):
        quarter(tyre="rigid")


def test_elements_off_is_the_linear_model():
    pe = plant_elements(ridelab.build_vehicle(load_config("sun2013")))
    assert not pe.active
    x = np.random.default_rng(0).normal(size=(5, 14)) * 0.05
    assert not np.any(pe.residual(x, np.zeros((5, 4))))


def test_force_loop_on_accelerometers_is_refused_fast_not_approximated():
    from ridelab.controllers import LinearController

    cfg = load_config("sun2013-quarter", {"vehicle.tyre": "unilateral"})
    car = ridelab.build_vehicle(cfg)
    e = np.zeros((0, 0))
    virtual = LinearController(e, np.zeros((0, 1)), np.zeros((1, 0)), [[-100.0]], ["z_acc"])
    arc = ridelab.make_controller("arc", cfg)
    fl = type(arc)(car, arc.actuator, arc.gains, virtual)  # ARC tracking an accelerometer law
    with pytest.raises(SimulationError, match="accelerometers on a plant with tyre contact"):
        ridelab.simulate(cfg, fl, "bump", t_end=0.1)


def test_compiled_residual_equals_the_numpy_reference():
    """The kernel's residual (also used for the outputs) against the readable numpy one the
    scipy path integrates, on states that put every element in every regime."""
    from ridelab.simulation._engine import element_forces

    cfg = load_config("sun2013", ROUGH)
    car = ridelab.build_vehicle(cfg)
    rng = np.random.default_rng(1)
    x = rng.normal(size=(4000, car.n_states)) * np.r_[np.full(7, 0.03), np.full(7, 0.5)]
    w = rng.normal(size=(4000, 4)) * 0.02
    ref = plant_elements(car).residual(x, w)
    assert np.mean(ref[:, :4] > 0) > 0.1 and np.mean(ref[:, 4:] != 0) > 0.1
    np.testing.assert_allclose(element_forces(car, x, w), ref, rtol=1e-12, atol=1e-9)


def test_a_seed_gives_one_road_whatever_the_step():
    """A random road is built on the output grid, so the paper's car (1 ms step) and a car
    whose controller needs 0.1 ms steps meet the same road for the same seed."""
    opts = {"road_class": "D", "method": "harmonic", "seed": 5, "coherence": "isotropic"}
    a = ridelab.simulate("sun2013", "passive", "random", road_options=opts, t_end=1.0)
    b = ridelab.simulate("sun2013", "passive", "random", road_options=opts, t_end=1.0, dt=1e-4)
    assert a.info["dt"] == 1e-3 and b.info["dt"] == 1e-4
    np.testing.assert_array_equal(a.road, b.road)
    # the linear car on a road linear between its 1 ms nodes is exact on both grids: only
    # rounding and the sub-millisecond nodes' interpolation differ
    assert np.max(np.abs(a.x - b.x)) < 1e-6 * np.max(np.abs(a.x))


class _WheelAccFeedback(ridelab.SampledController):
    """A sampled law on the wheel accelerometers, which feel the landing and stop forces."""

    def step(self, t, y, state):
        return -20.0 * np.asarray(y), state


@pytest.mark.parametrize("ctrl", ["lqg", "accel"])
def test_laws_on_accelerometers_feel_the_elements_on_both_paths(ctrl, record_check):
    """lqg (a linear law whose Kalman filter reads corner accelerometers) and a sampled law on
    the wheel accelerometers: the sensors' Dq p enters the law on the fast path (through the
    closed loop's residual columns and the sampled read-out) as on the scipy path. Without it
    the fast path would differ by far more than this (the accelerometers would miss the
    tyre's and stops' forces)."""
    cfg, road = _rough(0.4)
    law = (
        "lqg"
        if ctrl == "lqg"
        else _WheelAccFeedback(rate=1000.0, sensors=["y1_acc", "y2_acc", "y3_acc", "y4_acc"],
                               n_corners=4)
    )  # fmt: skip
    fast = ridelab.simulate(cfg, law, road, t_end=0.4)
    ref = ridelab.simulate(cfg, law, road, t_end=0.4, method="scipy")
    assert fast.info["n_element_steps"] > 10
    err = np.max(np.abs(fast.x - ref.x), axis=0) / np.max(np.abs(ref.x), axis=0)
    record_check(
        float(err.max()), 5e-5,
        quantity=f"tyres and stops, class D: fast vs scipy, a law on accelerometers ({ctrl})",
        reference="LSODA restarted at every located switch (events), rtol 1e-9",
    )  # fmt: skip
    # the law acts on the accelerations, where each switch's error is largest (above):
    # measured 2.1e-5 (lqg) and 1.7e-5, and second order in the step (1.4e-6 at a quarter)
    assert err.max() < 5e-5, err
    ferr = np.max(np.abs(fast.f - ref.f)) / np.max(np.abs(ref.f))
    assert ferr < 2e-4, ferr  # the force is those accelerations times gains (measured 7.7e-5)


def test_sub_step_road_is_the_same_cubic():
    """A sub-step reads the step's road polynomial re-parametrised on its own interval:
    evaluated by hand at points of the sub-interval, the two cubics agree (smooth roads
    barely exercise the cubic terms in a run, so this is checked directly)."""
    from ridelab.simulation import _kernel as K

    rng = np.random.default_rng(2)
    C = rng.normal(size=(4, 4))
    D, wab = np.zeros((4, 4)), np.zeros((2, 4))
    r0, dr = 0.3, 0.0625
    K._road_sub(C, r0, dr, D, wab)
    for rho in (0.0, 0.25, 0.7, 1.0):
        r = r0 + dr * rho
        step = C[:, 0] + C[:, 1] * r + C[:, 2] * r**2 + C[:, 3] * r**3
        sub = D[:, 0] + D[:, 1] * rho + D[:, 2] * rho**2 + D[:, 3] * rho**3
        np.testing.assert_allclose(sub, step, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(wab[1], D.sum(axis=1), rtol=1e-15)
    np.testing.assert_array_equal(wab[0], D[:, 0])


# -- flight patterns formed when first needed -------------------------------------------


@pytest.mark.parametrize("ctrl", ["passive", "arc", "lqr"])
def test_flight_patterns_formed_on_demand_give_the_full_tables_run(ctrl, monkeypatch):
    """The fast engine forms a flight pattern's matrices when a run first needs it, stopping
    before that step and going on from it. The run must be the one every pattern formed
    beforehand gives, bit for bit (both computed here, in one process), and the laziness
    must be real: the class D road makes wheels fly (patterns beyond 0 formed, element
    sub-steps taken) without forming all 16."""
    from ridelab.simulation import _fast_force_loop, _fast_linear
    from ridelab.simulation import _plant_elements as elements

    cfg = load_config("sun2013-real")
    road = {"method": "band-limited", "road_class": "D", "seed": 3}

    def run():
        elements._ELEMENT_ARGS.clear()
        res = ridelab.simulate(cfg, ctrl, "random", t_end=4.0, road_options=road)
        return res, [e.have.copy() for e in elements._ELEMENT_ARGS.values()]

    lazy, have = run()
    formed = max(int(h[0].sum()) for h in have)
    assert 1 < formed < 16, formed
    assert lazy.info["n_element_steps"] > 0 and lazy.info["n_switch_steps"] > 0
    assert lazy.metrics["sim"]["limits"]["lift_off"]["time_fraction"] > 0  # wheels flew

    full_args = elements._element_args

    def every_pattern(plant, loop, h, lazy=True):
        return full_args(plant, loop, h, lazy=False)

    for module in (_fast_linear, _fast_force_loop):
        monkeypatch.setattr(module, "_element_args", every_pattern)
    full, have_full = run()
    assert all(int(h[0].sum()) == 16 for h in have_full)
    for name in ("x", "x_dot", "f", "u", "theta_hat"):
        assert np.array_equal(getattr(lazy, name), getattr(full, name)), name
    for key in ("n_element_steps", "n_switch_steps", "n_saturated"):
        assert lazy.info[key] == full.info[key], key


def test_runs_of_one_loop_in_threads_share_the_flight_tables_safely():
    """The flight-pattern tables of a loop are shared by its runs (the kernels release the
    GIL, so threads run at once): each run's stop flag is its own, and a pattern formed by
    one run while another waits is used as is. Runs in four threads equal the same runs one
    after another, bit for bit."""
    from concurrent.futures import ThreadPoolExecutor

    from ridelab.simulation import _plant_elements as elements

    cfg = load_config("sun2013-real")

    def run(seed):
        road = {"method": "band-limited", "road_class": "D", "seed": seed}
        return ridelab.simulate(cfg, "passive", "random", t_end=3.0, road_options=road)

    seeds = [1, 2, 3, 4, 5, 6, 7, 8]
    elements._ELEMENT_ARGS.clear()
    with ThreadPoolExecutor(4) as pool:
        threaded = list(pool.map(run, seeds))
    elements._ELEMENT_ARGS.clear()
    for seed, res in zip(seeds, threaded, strict=True):
        alone = run(seed)
        assert np.array_equal(res.x, alone.x), seed
        assert res.info["n_switch_steps"] == alone.info["n_switch_steps"] > 0, seed


def test_a_divergence_is_not_called_an_instability_when_the_linearisation_is_stable():
    """LQG on the real car over a class D road: wheels fly, the ideal force has no bound, and
    the state goes non-finite, while the loop linearised on this plant (wheels on the road)
    is stable. The refusal says so and names what the linearisation leaves out, instead of
    the old 'the closed loop is unstable for this plant'; an unstable linearisation, or none,
    is named as such."""
    from ridelab.controllers import make_controller
    from ridelab.simulation._bounds import nonfinite_message
    from ridelab.simulation._stability import Stability

    cfg = load_config("sun2013-real")
    road = {"method": "band-limited", "road_class": "D", "seed": 1}
    with pytest.raises(SimulationError) as err:
        ridelab.simulate(cfg, "lqg", "random", t_end=3.0, road_options=road)
    text = str(err.value)
    assert "although its loop linearised on this plant is stable" in text
    assert "tyre lift-off" in text and "unstable for this plant" not in text

    lqg, car = make_controller("lqg", cfg), ridelab.build_vehicle(cfg)
    unstable = nonfinite_message(lqg, car, Stability(True, False, max_real=2.5))
    assert "unstable for this plant (max Re eig +2.5 1/s)" in unstable
    none = nonfinite_message(lqg, car, Stability(False, None, reason="sampled law"))
    assert "no continuous linear loop to assess (sampled law)" in none
