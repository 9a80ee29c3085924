"""Road preview, lq-preview and the MPC baselines (issue 25), each against something
independent: the road itself, a Riccati recursion iterated by hand, the same problems
solved as one large QP by cvxpy + Clarabel, and the closed-loop runs' own limits."""

from __future__ import annotations

import numpy as np
import pytest

import ridelab
from ridelab.config import apply_overrides, load_config
from ridelab.controllers import SampledController, make_controller
from ridelab.controllers._mpc import MPC, mpc_controller
from ridelab.controllers._preview import (
    SampledLinear,
    lq_preview_gain,
    preview_gains,
    preview_model,
)
from ridelab.errors import ConfigError, RidelabError
from ridelab.roads import make_road
from ridelab.sensors import RoadPreview
from ridelab.vehicles import build_vehicle

cp = pytest.importorskip("cvxpy")


class Recorder(SampledController):
    """Records its whole measurement (sensors, then preview) as output columns."""

    def __init__(self, n: int, **kw):
        super().__init__(state_names=[f"m{i}" for i in range(n)], **kw)

    def step(self, t, y, state):
        return np.zeros(self.n_corners), np.asarray(y, dtype=float).copy()


# -- the sensor ---------------------------------------------------------------------------
def test_preview_names_order_and_window():
    car = build_vehicle(load_config("sun2013"))
    pv = RoadPreview.window(0.02, 0.01, slope=True)
    assert pv.times == (0.0, 0.01, 0.02)
    names = pv.names(car)
    assert names[:6] == ("w1_ahead0", "w1_ahead1", "w1_ahead2", "w1_slope0", "w1_slope1",
                         "w1_slope2")  # fmt: skip
    assert len(names) == pv.size(car) == 4 * 6 and names[6] == "w2_ahead0"
    with pytest.raises(ConfigError, match="whole number of dt"):
        RoadPreview.window(0.025, 0.01)
    with pytest.raises(ConfigError, match="must increase"):
        RoadPreview((0.1, 0.05))
    with pytest.raises(ConfigError, match="std"):
        RoadPreview((0.1,), std=-1.0)


def test_range_is_from_the_front_axle_and_the_rear_reads_the_front_track():
    car = build_vehicle(load_config("sun2013"))  # V = 20 m/s, a + b = 2.6 m
    RoadPreview((0.25,), range=5.0).check(car)  # front 5 m ahead: just visible
    with pytest.raises(ConfigError, match=r"corner 1 .* beyond the sensor's range 5 m"):
        RoadPreview((0.26,), range=5.0).check(car)
    # a rear wheel 0.3 s ahead is 6 m - 2.6 m = 3.4 m ahead of the front axle
    quarter = build_vehicle(load_config("sun2013-quarter"))
    with pytest.raises(ConfigError, match="corner 1"):
        RoadPreview((0.3,), range=5.0).check(quarter)
    delays = np.asarray(car.corner_delay)
    assert delays[2] == pytest.approx(2.6 / 20.0) and delays[0] == 0.0


def test_measure_reads_the_road_ahead_of_each_wheel():
    car = build_vehicle(load_config("sun2013"))
    road = make_road("bump", car, start=0.3)
    pv = RoadPreview((0.0, 0.05, 0.1), slope=True, resolution=0.02)
    t = np.array([0.2, 0.25, 0.31])
    got = pv.measure(car, road, t, None).reshape(3, 4, 6)
    for k, tk in enumerate(t):
        for j, tau in enumerate(pv.times):
            np.testing.assert_allclose(got[k, :, j], road(tk + tau), rtol=0, atol=1e-15)
            # slope (m/m) = road velocity / V, to the centred difference's O(res^2) error
            v = road.velocity(np.array([tk + tau]))[0] / 20.0
            np.testing.assert_allclose(got[k, :, 3 + j], v, atol=2e-3 * 0.16)
    # the rear wheels see, 2.6 m later, what the front ones saw: the front track's record
    t_rear = t + 2.6 / 20.0
    rear = pv.measure(car, road, t_rear, None).reshape(3, 4, 6)
    np.testing.assert_allclose(rear[:, 2:, :3], got[:, :2, :3], atol=1e-12)


def test_noise_and_bias():
    car = build_vehicle(load_config("sun2013-quarter"))
    road = make_road("bump", car)
    pv = RoadPreview((0.0,), std=0.002, bias=0.01)
    t = np.linspace(0.0, 0.1, 20000)  # the road is 0 before the bump
    y = pv.measure(car, road, t, np.random.default_rng(0))[:, 0]
    assert abs(np.mean(y) - 0.01) < 5 * 0.002 / np.sqrt(len(y))
    assert np.std(y) == pytest.approx(0.002, rel=0.03)


# -- the engine ---------------------------------------------------------------------------
@pytest.mark.parametrize("method", ["fast", "scipy"])
def test_a_sampled_law_reads_its_preview_on_both_paths(method):
    cfg = load_config("sun2013")
    pv = RoadPreview((0.0, 0.05, 0.1))
    law = Recorder(1 + 12, rate=100.0, sensors=["s1"], n_corners=4, preview=pv)
    res = ridelab.simulate(cfg, law, "bump", t_end=1.0, road_options={"start": 0.4},
                           method=method)  # fmt: skip
    road = make_road("bump", build_vehicle(cfg), start=0.4)
    t = res.t
    k = np.flatnonzero(np.isclose(t, 0.37))[0]  # a sample instant: 0.37 s
    held = np.array([res.extra[f"m{i}"][k] for i in range(1, 13)]).reshape(4, 3)
    for j, tau in enumerate(pv.times):
        np.testing.assert_allclose(held[:, j], road(0.37 + tau), atol=1e-15)
    assert res.info["preview"]["times"] == [0.0, 0.05, 0.1]
    assert res.info["preview_beyond_road_s"] == 0.0  # the bump is defined everywhere


def test_preview_noise_leaves_the_sensor_noise_alone():
    from ridelab.sensors import SensorNoise

    cfg = load_config("sun2013-quarter")
    noise = SensorNoise(std={"s1": 1e-3})
    a = Recorder(1, rate=100.0, sensors=["s1"], n_corners=1, noise=noise)
    b = Recorder(2, rate=100.0, sensors=["s1"], n_corners=1, noise=noise,
                 preview=RoadPreview((0.1,), std=0.01))  # fmt: skip
    ra = ridelab.simulate(cfg, a, "bump", t_end=1.0, seed=3)
    rb = ridelab.simulate(cfg, b, "bump", t_end=1.0, seed=3)
    np.testing.assert_array_equal(ra.extra["m0"], rb.extra["m0"])
    assert np.std(rb.extra["m1"][:200]) > 0.005  # the preview's own noise (road 0 there)


def test_preview_past_the_road_is_reported_and_beyond_range_refused():
    cfg = load_config("sun2013-quarter")
    law = Recorder(2, rate=100.0, sensors=["s1"], n_corners=1, preview=RoadPreview((0.3,)))
    res = ridelab.simulate(cfg, law, "random", t_end=1.0, road_options={"seed": 1})
    assert res.info["preview_beyond_road_s"] == pytest.approx(0.3, abs=2e-3)
    far = Recorder(2, rate=100.0, sensors=["s1"], n_corners=1,
                   preview=RoadPreview((0.3,), range=5.0))  # fmt: skip
    with pytest.raises(RidelabError, match="beyond the sensor's range"):
        ridelab.simulate(cfg, far, "bump", t_end=1.0)


# -- lq-preview ---------------------------------------------------------------------------
def _dare_by_iteration(A, B, Q, R, N, n_iter=20000):
    """The discrete Riccati solution by the value recursion (no scipy solver)."""
    P = Q.copy()
    for _ in range(n_iter):
        M = R + B.T @ P @ B
        K = np.linalg.solve(M, B.T @ P @ A + N.T)
        P_new = Q + A.T @ P @ A - (A.T @ P @ B + N) @ K
        if np.max(np.abs(P_new - P)) <= 1e-13 * np.max(np.abs(P)):
            return P_new, K
        P = P_new
    raise AssertionError("the recursion did not converge")


def test_zero_preview_is_the_sampled_lqr_and_tends_to_lqr():
    cfg = load_config("sun2013-quarter")
    car = build_vehicle(cfg)
    mdl = preview_model(car, cfg.lqr, 200.0)
    _, K_it = _dare_by_iteration(mdl.Ad, mdl.Bd, mdl.Qd, mdl.Rd, mdl.Nd)
    np.testing.assert_allclose(mdl.K, K_it, rtol=1e-8, atol=1e-8 * np.max(np.abs(K_it)))
    law = make_controller("lq-preview", apply_overrides(cfg, {"preview.horizon": 0.0}))
    assert law.preview is None
    np.testing.assert_array_equal(law.D, -mdl.K)
    # the sampled-data LQR tends to the continuous one: the gap shrinks with the period
    K_c = make_controller("lqr", cfg).D
    # (to first order: its closed loop's wheel-hop pole is at 100 rad/s, so at 200 Hz the
    # sampled optimum is far from the continuous one, at 20 kHz close)
    gaps = [np.max(np.abs(preview_model(car, cfg.lqr, r).K + K_c)) / np.max(np.abs(K_c))
            for r in (2000.0, 20000.0)]  # fmt: skip
    assert 7 < gaps[0] / gaps[1] < 13 and gaps[1] < 0.05


def _qp_first_force(mdl, x0, d, horizon):
    """u_0 of the finite-horizon problem with terminal cost P, as one QP (cvxpy +
    Clarabel): the states are variables, the dynamics constraints."""
    n, m = mdl.Bd.shape
    W = np.block([[mdl.Qd, mdl.Nd], [mdl.Nd.T, mdl.Rd]])
    lam, V = np.linalg.eigh(0.5 * (W + W.T))
    F = (V * np.sqrt(np.clip(lam, 0, None))).T  # W = F'F
    lamP, VP = np.linalg.eigh(mdl.P)
    FP = (VP * np.sqrt(lamP)).T
    x = cp.Variable((horizon + 1, n))
    u = cp.Variable((horizon, m))
    cost = 0
    cons = [x[0] == x0]
    for k in range(horizon):
        dk = d[k] if k < len(d) else np.zeros(m)
        cost += cp.sum_squares(F @ cp.hstack([x[k], u[k]]))
        cons.append(x[k + 1] == mdl.Ad @ x[k] + mdl.Bd @ u[k] + mdl.Ed @ dk)
    cost += cp.sum_squares(FP @ x[horizon])
    cp.Problem(cp.Minimize(cost), cons).solve(solver=cp.CLARABEL, tol_gap_abs=1e-12,
                                             tol_gap_rel=1e-12, tol_feas=1e-12)  # fmt: skip
    return u.value[0]


@pytest.mark.parametrize("preset", ["sun2013-quarter", "sun2013-half"])
def test_the_preview_feedforward_solves_the_previewed_problem(preset):
    cfg = load_config(preset)
    car = build_vehicle(cfg)
    mdl = preview_model(car, cfg.lqr, 100.0)
    rng = np.random.default_rng(1)
    n, m = mdl.Bd.shape
    N = 12
    x0 = rng.normal(scale=0.01, size=n)
    d = rng.normal(scale=0.005, size=(N, m))
    Kd = preview_gains(mdl, N)
    u_law = -mdl.K @ x0 - sum(Kd[j] @ d[j] for j in range(N))
    u_qp = _qp_first_force(mdl, x0, d, N + 8)
    np.testing.assert_allclose(u_law, u_qp, rtol=1e-6, atol=1e-6 * np.max(np.abs(u_qp)))
    # the same law on what the car measures: [x; heights], x~ = x + G w_0
    w = np.vstack([rng.normal(scale=0.02, size=m), np.zeros((N, m))])
    w[1:] = w[0] + np.cumsum(d, axis=0)
    x = x0 - mdl.G @ w[0]
    D = lq_preview_gain(mdl, N)
    y = np.concatenate([x, w.T.reshape(-1)])  # corner by corner, as RoadPreview orders
    np.testing.assert_allclose(D @ y, u_law, rtol=1e-10, atol=1e-9)


def test_lq_preview_runs_as_its_gain_and_improves_comfort():
    cfg = load_config("sun2013")
    law = make_controller("lq-preview", cfg)
    assert isinstance(law, SampledLinear) and law.preview is not None
    blind = make_controller("lq-preview", apply_overrides(cfg, {"preview.horizon": 0.0}))
    bump = {"start": 0.5}
    res = {c.name if c is law else "blind": ridelab.simulate(cfg, c, "bump", t_end=3.0,
                                                             road_options=bump)
           for c in (law, blind)}  # fmt: skip
    aw = {k: r.metrics["comfort"]["seats"]["cg"]["a_w"] for k, r in res.items()}
    assert aw["lq-preview"] < 0.8 * aw["blind"]
    # fast and scipy paths agree: the compiled gain is the defined law
    ref = ridelab.simulate(cfg, law, "bump", t_end=1.0, road_options=bump, method="scipy")
    fast = ridelab.simulate(cfg, law, "bump", t_end=1.0, road_options=bump)
    peak = np.max(np.abs(ref.fa))
    assert np.max(np.abs(fast.fa - ref.fa)) <= 1e-5 * peak


# -- MPC ----------------------------------------------------------------------------------
@pytest.mark.filterwarnings("ignore:physically implausible")  # y_max = 1 km: no bound
def test_unconstrained_mpc_is_the_discrete_lqr():
    over = {"design.force_limit": 1e9, "vehicle.y_max": 1e3, "mpc.horizon": 0.5,
            "mpc.eps": 1e-10, "mpc.max_iter": 100000}  # fmt: skip
    cfg = apply_overrides(load_config("sun2013-half"), over)
    law = make_controller("mpc", cfg)
    mdl = law.problem.model
    rng = np.random.default_rng(2)
    for _ in range(3):
        x = rng.normal(scale=0.01, size=mdl.Ad.shape[0])
        tyre = rng.normal(scale=1e-3, size=law.n_corners)
        u, st = law.step(0.0, np.concatenate([x, tyre]), law.reset(None))
        w0 = x[2 : 2 + law.n_corners] - tyre  # half car: z, theta, then the wheels
        want = -mdl.K @ (x + mdl.G @ w0)
        assert st[0] == 0.0
        np.testing.assert_allclose(u, want, rtol=1e-6, atol=1e-6 * np.max(np.abs(want)))


@pytest.mark.filterwarnings("ignore:physically implausible")
def test_unconstrained_mpc_preview_is_lq_preview():
    over = {"design.force_limit": 1e9, "vehicle.y_max": 1e3, "mpc.eps": 1e-10,
            "mpc.max_iter": 100000, "mpc.horizon": 0.1, "preview.horizon": 0.2,
            "preview.rate": 100.0}  # fmt: skip
    cfg = apply_overrides(load_config("sun2013-quarter"), over)
    mpc = make_controller("mpc-preview", cfg)
    lq = make_controller("lq-preview", cfg)  # at the MPC's rate: the same problem
    rng = np.random.default_rng(3)
    y = np.concatenate([rng.normal(scale=0.01, size=4),
                        np.cumsum(rng.normal(scale=0.003, size=21))])  # fmt: skip
    u, _ = mpc.step(0.0, y, mpc.reset(None))  # preview longer than the horizon: terminal s_H
    np.testing.assert_allclose(u, lq.D @ y, rtol=1e-6)


def test_osqp_solves_the_qp_cvxpy_solves():
    cfg = load_config("sun2013-quarter")
    law = make_controller("mpc-preview", cfg)
    prob = law.problem
    # a big bump coming: the travel and force bounds bind
    x = np.zeros(4)
    heights = np.concatenate([np.zeros(3), np.linspace(0, 0.08, 6), np.full(12, 0.08)])
    y = np.concatenate([x, heights])
    plan, status, _ = law.solve(y, law.reset(None))
    assert status == "solved"
    Hq, q, lo, hi = prob.qp(*law.split(y))
    U = cp.Variable(prob.H * prob.m)
    cons = [prob.A @ U >= lo, prob.A @ U <= hi]
    cp.Problem(cp.Minimize(0.5 * cp.quad_form(U, cp.psd_wrap(Hq)) + q @ U), cons).solve(
        solver=cp.CLARABEL, tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12
    )
    active = np.sum(np.isclose(prob.A @ U.value, hi, atol=1e-6 * np.abs(hi).max())
                    | np.isclose(prob.A @ U.value, lo, atol=1e-6 * np.abs(lo).max()))  # fmt: skip
    assert active > 0  # the test is of a constrained solve
    scale = np.max(np.abs(U.value))
    np.testing.assert_allclose(plan.reshape(-1), U.value, atol=1e-5 * scale)


def test_mpc_keeps_the_travel_lqr_exceeds():
    cfg = load_config("sun2013")
    bump = {"start": 0.5, "height_left": 0.11, "height_right": 0.11}
    ratio = {}
    for name in ("lqr", "mpc", "mpc-preview"):
        m = ridelab.simulate(cfg, name, "bump", t_end=3.0, road_options=bump).metrics
        ratio[name] = m["sim"]["limits"]["travel"]["worst_ratio"]
    assert ratio["lqr"] > 1.05
    assert ratio["mpc"] <= 1.0 + 1e-3  # y_max, up to the solver's tolerance
    assert ratio["mpc-preview"] <= 0.9 + 0.01  # travel_margin y_max: it saw the bump coming


def test_a_failed_solve_falls_back_and_is_counted():
    cfg = apply_overrides(load_config("sun2013-quarter"), {"mpc.max_iter": 1})
    law = make_controller("mpc", cfg)
    res = ridelab.simulate(cfg, law, "bump", t_end=1.0, road_options={"start": 0.1})
    m = res.metrics
    levels = set(np.unique(res.extra["law_fallback"]))
    assert levels - {0.0} and levels <= {0.0, 1.0, 2.0, 3.0}
    assert m["sim"]["law_fallback_fraction"] > 0.05
    assert "law_fallback" in [r["code"] for r in m["sim"]["reasons"]]
    assert m["sim"]["verdict"] == "invalid"


def test_mpc_config_is_validated():
    with pytest.raises(ConfigError, match="whole number"):
        apply_overrides(load_config("sun2013"), {"mpc.horizon": 0.015})
    with pytest.raises(ConfigError, match="travel_margin"):
        apply_overrides(load_config("sun2013"), {"mpc.travel_margin": 1.5})
    cfg = apply_overrides(load_config("sun2013"), {"preview.horizon": 0.0})
    with pytest.raises(ConfigError, match="mpc-preview needs a road preview"):
        mpc_controller(cfg, preview=True)
    assert isinstance(mpc_controller(load_config("sun2013"), preview=False), MPC)


def test_registered_and_listed():
    from ridelab.controllers import available_controllers

    names = available_controllers()
    assert {"lq-preview", "mpc", "mpc-preview"} <= set(names)


# -- the envs: one definition of the preview ----------------------------------------------
def test_the_env_preview_is_the_sensor_and_a_policy_replays_in_simulate():
    """A policy on the env's previewed road, run through the env and, with the env's
    ``road_preview`` as its sensor, through simulate on the env's road: the same
    trajectory (round-off), so a policy trained with preview is benched on what it read."""
    pytest.importorskip("gymnasium")
    from ridelab.envs import SuspensionEnv

    env = SuspensionEnv("sun2013", sensors=["s1", "s2", "s3", "s4"], preview=3,
                        preview_dt=0.02, episode_s=2.0, road_class="D")  # fmt: skip
    spec = env.spec_
    pv = spec.road_preview
    assert pv.times == pytest.approx((0.02, 0.04, 0.06))
    names = spec.observation_names()
    assert names[:5] == ("s1", "s2", "s3", "s4", "w1_ahead0") and names[7] == "w2_ahead0"
    gain = np.zeros((4, 4 + 12))
    for c in range(4):  # push each corner against the road coming at it
        gain[c, 4 + 3 * c : 4 + 3 * c + 3] = [3e4, -2e4, -1e4]  # on the rise ahead
    limit = spec.force_limit

    class Ahead(SampledController):
        def step(self, t, y, state):
            return gain @ y.astype(np.float32).astype(float), state

    obs, _ = env.reset(seed=5)
    road = env.road
    car = build_vehicle(spec.config)
    np.testing.assert_allclose(obs[4:], pv.measure(car, road, np.array([0.0]), None)[0],
                               rtol=1e-6, atol=1e-9)  # float32 obs  # fmt: skip
    xs = [env._car.S[0, :14].copy()]
    while True:
        obs, _, term, trunc, _ = env.step(np.clip(gain @ obs.astype(float) / limit, -1, 1))
        xs.append(env._car.S[0, :14].copy())
        if term or trunc:
            break
    law = Ahead(100.0, ["s1", "s2", "s3", "s4"], 4, preview=pv)
    res = ridelab.simulate("sun2013", law, road, t_end=2.0)
    ref = res.x[::10][: len(xs)]
    assert np.max(np.abs(res.fa)) < limit  # no clipping in the env either
    err = np.max(np.abs(np.array(xs) - ref)) / np.max(np.abs(ref))
    assert err < 1e-9, err


def test_mpc_and_lq_preview_as_the_virtual_force_of_arc():
    """On the realistically sized actuator, ARC tracks the held force of a sampled MPC (or
    lq-preview) through the valves: the run is valid and the comfort is the ideal-force
    law's within 10 % (the force loop lags a held step by a few ms)."""
    from ridelab.actuators import build_actuator
    from ridelab.controllers import ARC

    cfg = load_config("sun2013-real")
    car = build_vehicle(cfg)
    for name in ("mpc-preview", "lq-preview"):
        law = make_controller(name, cfg)
        loop = ARC(car, build_actuator(cfg), cfg.controller, law)
        assert loop.name == f"arc[{name}]"
        tracked = ridelab.simulate(cfg, loop, "bump", t_end=3.0).metrics
        ideal = ridelab.simulate(cfg, law, "bump", t_end=3.0).metrics
        assert tracked["sim"]["verdict"] == "valid"
        a, b = (m["comfort"]["seats"]["cg"]["a_w"] for m in (tracked, ideal))
        assert abs(a / b - 1) < 0.1, (name, a, b)


def test_the_tyre_load_bound_holds_the_dynamic_tyre_load():
    """With mpc.tyre_load_max the dynamic tyre load |k_t (y - w)| / W, measured on the run
    (not the prediction), stays within the bound up to the road between samples (10 %),
    where without it it reaches 0.28 on an 8 cm bump."""
    cfg = load_config("sun2013-quarter")
    bump = {"height_left": 0.08, "height_right": 0.08}
    peaks = {}
    for bound in ("none", 0.15):
        c = apply_overrides(cfg, {"mpc.tyre_load_max": bound})
        res = ridelab.simulate(c, make_controller("mpc-preview", c), "bump", t_end=3.0,
                               road_options=bump)  # fmt: skip
        car = res.vehicle
        load = (res.x[:, 1] - res.road[:, 0]) * car.params.k_t[0] / car.lever_rule_wheel_loads()[0]
        peaks[bound] = np.max(np.abs(load))
        assert res.metrics["sim"]["law_fallback_fraction"] == 0.0
    assert peaks["none"] > 0.25
    assert peaks[0.15] <= 0.15 * 1.1  # 0.159 measured: the road moves 0.2 m a sample


@pytest.mark.parametrize(("c", "delay"), [(8e4, 0.0), (1.2e5, 0.0), (6e4, 0.005), (1.2e5, 0.005)])
def test_a_sampled_gain_s_stability_is_its_discrete_loop(c, delay):
    """A skyhook gain sampled at 100 Hz: stable for any c as a continuous law, unstable by
    sampling beyond about 2 M / T (sooner with a delay). The verdict's growth rate
    ln|lambda| / T is the one the run shows: the peak |z'| from one half second to the
    next, on the car left to itself after a bump (within 5 %: the other modes have died
    out)."""
    cfg = load_config("sun2013-quarter")
    law = SampledLinear([[-c]], rate=100.0, sensors=["zc1_dot"], delay=delay, name="sky")
    with pytest.raises(RidelabError, match="unstable on this plant"):
        ridelab.simulate(cfg, law, "bump", t_end=1.0)
    res = ridelab.simulate(cfg, law, "bump", t_end=1.5, allow_unstable=True,
                           road_options={"start": 0.1})  # fmt: skip
    st = res.metrics["sim"]["stability"]["start"]
    assert st["assessed"] and st["stable"] is False and res.metrics["sim"]["stable"] is False
    z_dot, t = np.abs(res.x[:, 2]), res.t
    late, early = z_dot[t > 1.0].max(), z_dot[(t > 0.5) & (t <= 1.0)].max()
    growth = np.log(late / early) / 0.5  # 1/s
    assert growth == pytest.approx(st["max_real"], rel=0.05)


def test_lq_preview_is_assessed_stable_and_a_gentle_gain_too():
    cfg = load_config("sun2013")
    m = ridelab.simulate(cfg, "lq-preview", "bump", t_end=1.0).metrics["sim"]
    assert m["stable"] is True and m["stability"]["start"]["max_real"] < 0
    sky = SampledLinear(-3e4 * np.eye(1), rate=100.0, sensors=["zc1_dot"], name="sky")
    quarter = load_config("sun2013-quarter")
    assert ridelab.simulate(quarter, sky, "bump", t_end=1.0).metrics["sim"]["stable"] is True


def test_an_mpc_refuses_a_preview_that_is_not_its_window():
    from ridelab.controllers._mpc import MPC

    law = make_controller("mpc-preview", load_config("sun2013-quarter"))
    with pytest.raises(ConfigError, match="a window from 0 s at its own spacing"):
        MPC(law.problem, rate=law.rate, preview=RoadPreview((0.01, 0.02, 0.03)))
