"""``arc-robust``: the ARC force loop certified over a box of valve tolerances (issue
"Robustness...", part 3; :mod:`ridelab.controllers._robust`).

What these tests pin down, measured on sun2013 (default box Ps +-20 %, kv +-10 %, A +-5 %,
theta1 and theta_hat in [0.67e12, 2.68e12]; kappa chosen 0.963, ki = 1000 1/s):

- the paper's ARC is unstable on 24 of the 48 (vertex, theta_hat) points; its worst, Ps +20 %,
  kv +10 %, A -5 %, theta1 = theta_hat = theta_max, has max Re eig +484 1/s; arc-robust is
  stable at all 48 (worst max Re eig -5.1 1/s) and runs the bump there;
- the price at the nominal plant (5 s bump; Table I road, 10 s, seed 1)::

                   bump peak z  bump rms z''  rand rms z  theta    phi     z''    theta''  phi''
      passive      0.0221       0.307         0.0628      0.00259  0.0328  0.764  0.630    1.222
      arc          0.0154       0.294         0.0464      0.00273  0.0213  0.763  0.658    1.187
      arc-robust   0.0155       0.292         0.0470      0.00272  0.0215  0.769  0.655    1.186

  i.e. heave and roll displacement within 1-2 % of the ARC's, the bump as good; on the
  random road's RMS heave acceleration arc-robust does NOT beat passive: it is 0.6 % worse
  (the paper's ARC itself is only 0.1 % better than passive there). That is the honest cost,
  asserted below as "within 2 % of passive", not hidden behind a looser claim.
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest

from ridelab.actuators import build_actuator
from ridelab.config import apply_overrides, load_config
from ridelab.controllers import ARC, LinearController, fast_refusal, make_controller
from ridelab.controllers._robust import IntegralAugmented, RobustARC, certify_box
from ridelab.errors import ConfigError, DesignError, SimulationError
from ridelab.sensors import sensor_set
from ridelab.simulation import CSV_COLUMNS, simulate
from ridelab.simulation._linear import closed_loop
from ridelab.simulation._stability import loop_stability
from ridelab.vehicles import build_vehicle


def _plant(cfg, ps, kv, A, theta1):
    """The plant with Ps, kv = mu/alpha and A scaled, and the true theta1 (kv kept)."""
    a = cfg.actuator
    scaled = {"actuator.Ps": a.Ps * ps, "actuator.A": a.A * A, "actuator.alpha": theta1}
    return apply_overrides(cfg, {**scaled, "actuator.mu": theta1 * a.kv * kv})


def _vertices(cfg):
    """Every vertex of the default box x theta_hat in {theta_min, theta0, theta_max}."""
    b, g = cfg.arc_robust, cfg.controller
    for ps, kv, A, th in itertools.product(
        (1 - b.Ps_tol, 1 + b.Ps_tol),
        (1 - b.kv_tol, 1 + b.kv_tol),
        (1 - b.A_tol, 1 + b.A_tol),
        (g.theta_min, g.theta_max),
    ):
        for est in (g.theta_min, g.theta0, g.theta_max):
            yield (ps, kv, A, th, est)


def _max_real(cfg, ctrl, vertex) -> float:
    """Largest real part of the linearised loop (computed here, and checked against
    loop_stability's verdict)."""
    ps, kv, A, th, est = vertex
    plant = _plant(cfg, ps, kv, A, th)
    car, act = build_vehicle(plant), build_actuator(plant)
    re = float(np.max(np.linalg.eigvals(closed_loop(car, act, ctrl, est).L).real))
    st = loop_stability(car, act, ctrl, est)
    assert st.assessed and st.stable is (re < 0), (vertex, st.describe())
    return re


def _worst_column_error(a, b) -> tuple[float, str]:
    worst = (0.0, "")
    for name in CSV_COLUMNS:
        peak = np.max(np.abs(b.columns[name]))
        if peak > 0:
            worst = max(worst, (np.max(np.abs(a.columns[name] - b.columns[name])) / peak, name))
    return worst


@pytest.fixture(scope="module")
def robust(sun2013, design):
    return make_controller("arc-robust", sun2013, design=design)


@pytest.fixture(scope="module")
def arc(sun2013, design):
    return make_controller("arc", sun2013, design=design)


@pytest.fixture(scope="module")
def spectra(sun2013, robust, arc):
    """Max Re eig of both loops at every (vertex, theta_hat) of the default box."""
    verts = list(_vertices(sun2013))
    return (
        verts,
        [_max_real(sun2013, robust, v) for v in verts],
        [_max_real(sun2013, arc, v) for v in verts],
    )


# -- the law ---------------------------------------------------------------------------------
def test_factory_builds_a_certified_force_loop_on_the_fast_path(robust, sun2013):
    assert isinstance(robust, RobustARC) and isinstance(robust, ARC)
    assert robust.name == "arc-robust" and robust.actuation == "valve"
    assert fast_refusal(robust) is None
    assert 0.5 <= robust.kappa < 1.0 and robust.ki == sun2013.arc_robust.ki
    assert isinstance(robust.virtual, IntegralAugmented) and robust.tracked.name == "ideal"
    cert = robust.certificate
    assert cert is not None and cert.certified and len(cert.points) >= 48 + 3 + 16
    assert cert.min_damping[cert.worst] >= sun2013.arc_robust.zeta_min
    # the fast engine's default 1 ms step must hold at the nominal plant
    assert cert.nominal_max_rate < 2.0 / 1e-3
    assert robust.describe()["certificate"]["certified"] is True


@pytest.mark.parametrize("ki", [0.0, 1000.0])
def test_numpy_law_and_law_matrices_agree(arc, ki):
    """The readable law (scipy path) and the matrices the compiled engine runs give the same
    eta, e1 and regressor at random states (kappa in both, the integral state in both)."""
    robust = RobustARC(arc.vehicle, arc.actuator, arc.gains, arc.virtual, arc.P, kappa=0.9, ki=ki)
    assert (robust.H is None) is (ki > 0)
    car, v = robust.vehicle, robust.virtual
    law = robust.law_matrices()
    sens = sensor_set(car, v.sensors)
    rng = np.random.default_rng(3)
    for _ in range(5):
        x = rng.normal(size=car.n_states) * 0.01
        f = rng.normal(size=car.n_corners) * 300.0
        xc = rng.normal(size=v.n_states) * 0.1
        th = rng.uniform(robust.gains.theta_min, robust.gains.theta_max)
        y = sens.measure(x, f, np.zeros(car.n_corners))
        Fa, Fa_dot, _ = robust.virtual_rate(x, f, y, xc)
        eta, e1, phi = robust.eta_from(x, f, th, Fa, Fa_dot)
        if ki == 0.0:  # the paper's H x: the engine's other entry point says the same
            np.testing.assert_array_equal(robust.eta(x, f, th)[0], eta)
        s = np.concatenate([x, f, xc])
        eta_m = law.K0 @ s + law.K1 @ s / th
        scale = np.max(np.abs(eta))
        np.testing.assert_allclose(eta_m, eta, rtol=0, atol=1e-10 * scale)
        np.testing.assert_allclose(law.E1 @ s, e1, rtol=0, atol=1e-9 * np.max(np.abs(e1)))
        phi_m = law.K1 @ s / th + law.Ks @ s
        np.testing.assert_allclose(phi_m, phi, rtol=0, atol=1e-10 * scale)


def test_kappa_one_without_integral_is_the_paper_arc_bit_for_bit(sun2013, arc):
    same = RobustARC(arc.vehicle, arc.actuator, arc.gains, arc.virtual, arc.P, kappa=1.0, ki=0.0)
    a = simulate(sun2013, arc, "bump", t_end=2.0)
    b = simulate(sun2013, same, "bump", t_end=2.0)
    for name in CSV_COLUMNS:
        assert np.array_equal(a.columns[name], b.columns[name]), name


def test_fast_path_matches_scipy_at_nominal(sun2013, robust):
    fast = simulate(sun2013, robust, "bump", t_end=5.0)
    ref = simulate(sun2013, robust, "bump", t_end=5.0, method="scipy", rtol=1e-10)
    err, col = _worst_column_error(fast, ref)
    assert err < 1e-6, f"column {col} off by {err:.2e} of its peak"
    assert fast.info["method"] == "fast" and fast.metrics["sim"]["valid"]


def test_any_linear_virtual_law_can_be_tracked(sun2013, robust):
    wc = 2 * np.pi * 20.0
    sky = LinearController(-wc * np.eye(4), wc * np.eye(4), -2500.0 * np.eye(4),
                           np.zeros((4, 4)), [f"zc{i}_dot" for i in range(1, 5)],
                           name="my-sky")  # fmt: skip
    loop = RobustARC(robust.vehicle, robust.actuator, robust.gains, sky, None,
                     kappa=robust.kappa, ki=robust.ki)  # fmt: skip
    assert loop.name == "arc-robust[my-sky]" and loop.tracked is sky
    assert certify_box(loop, sun2013).certified
    fast = simulate(sun2013, loop, "bump", t_end=2.0)
    ref = simulate(sun2013, loop, "bump", t_end=2.0, method="scipy", rtol=1e-10)
    assert _worst_column_error(fast, ref)[0] < 1e-6
    # re-building (dataclasses.replace) re-augments the law given, never the augmented one
    again = dataclasses.replace(loop, ki=2.0 * robust.ki)
    assert again.tracked is sky and again.virtual.n_states == sky.n_states + 4


def test_integral_action_needs_a_continuous_virtual_law(robust):
    from ridelab.controllers import SampledController

    class Hold(SampledController):
        def step(self, t, y, state):
            return np.zeros(4), state

    held = Hold(1000.0, ["s1", "s2", "s3", "s4"], 4)
    with pytest.raises(ConfigError, match="integral action needs a continuous linear"):
        RobustARC(robust.vehicle, robust.actuator, robust.gains, held, None, ki=100.0)
    loop = RobustARC(robust.vehicle, robust.actuator, robust.gains, held, None, kappa=0.9)
    assert fast_refusal(loop) is None


# -- the box ---------------------------------------------------------------------------------
def test_robust_loop_is_stable_at_every_vertex_and_estimate(spectra):
    verts, robust_re, _ = spectra
    assert len(verts) == 48
    bad = [(v, r) for v, r in zip(verts, robust_re, strict=True) if r >= 0]
    assert not bad, bad
    assert max(robust_re) < -1.0  # a margin, not a marginal pass


def test_paper_arc_is_not_stable_over_the_same_box(spectra):
    verts, _, arc_re = spectra
    unstable = [v for v, r in zip(verts, arc_re, strict=True) if r > 0]
    assert unstable, "the paper's ARC was expected to fail somewhere in the default box"
    worst = verts[int(np.argmax(arc_re))]
    # the over-cancelling corner: more flow than the design valve, smaller ram
    assert worst[:3] == (1.2, 1.1, 0.95) and max(arc_re) > 100.0


@pytest.mark.parametrize("which", ["robust", "arc"])
def test_bounded_on_the_bump_at_the_worst_vertex(sun2013, robust, spectra, which):
    """Time domain at the worst vertex (the robust loop's own, and the paper ARC's): the
    plant is accepted by simulate without allow_unstable and nothing diverges."""
    verts, robust_re, arc_re = spectra
    res_list = robust_re if which == "robust" else arc_re
    ps, kv, A, th, est = verts[int(np.argmax(res_list))]
    plant = _plant(sun2013, ps, kv, A, th)
    ctrl = dataclasses.replace(robust, gains=dataclasses.replace(robust.gains, theta0=est))
    res = simulate(sun2013, ctrl, "bump", t_end=5.0, plant=plant)
    sim = res.metrics["sim"]
    assert sim["stable"] is True and sim["valid"] is True, sim
    assert all(np.all(np.isfinite(v)) for v in res.columns.values())
    assert np.max(np.abs(res.f)) < plant.actuator.Ps * plant.actuator.A
    assert res.metrics["peak"]["z"] < 0.03  # the 4 cm bump, not a runaway
    if which == "arc":
        with pytest.raises(SimulationError, match="unstable"):
            simulate(sun2013, "arc", "bump", t_end=1.0, plant=plant)


# -- the price -------------------------------------------------------------------------------
def test_performance_price_at_nominal(sun2013, robust, arc):
    keys = ("z", "theta", "phi", "z_acc", "theta_acc", "phi_acc")
    table = {}
    for name, ctrl in (("passive", "passive"), ("arc", arc), ("arc-robust", robust)):
        bump = simulate(sun2013, ctrl, "bump", t_end=5.0)
        rand = simulate(sun2013, ctrl, "random", t_end=10.0, road_options={"seed": 1})
        table[name] = {"bump_peak_z": bump.metrics["peak"]["z"],
                       "bump_rms_z_acc": bump.metrics["rms"]["z_acc"],
                       **{f"rand_{k}": rand.metrics["rms"][k] for k in keys}}  # fmt: skip
    for name, row in table.items():
        print(name, " ".join(f"{k}={v:.4g}" for k, v in row.items()))
        assert all(np.isfinite(v) and v > 0 for v in row.values()), name
    p, a, r = table["passive"], table["arc"], table["arc-robust"]
    # what it keeps: the active suspension's gain on the bump and in heave/roll
    assert r["bump_peak_z"] < 0.75 * p["bump_peak_z"] and r["bump_rms_z_acc"] < p["bump_rms_z_acc"]
    assert r["rand_z"] < 0.8 * p["rand_z"] and r["rand_phi"] < 0.7 * p["rand_phi"]
    assert r["bump_peak_z"] < 1.03 * a["bump_peak_z"] and r["rand_z"] < 1.03 * a["rand_z"]
    # what it costs: RMS heave acceleration on the random road is NOT better than passive
    # (0.6 % worse, measured; the paper's ARC is 0.1 % better) - bounded, not claimed
    assert r["rand_z_acc"] < 1.02 * p["rand_z_acc"] and r["rand_z_acc"] < 1.02 * a["rand_z_acc"]


# -- refusals --------------------------------------------------------------------------------
def test_too_large_a_box_is_a_design_error(sun2013, design):
    cfg = apply_overrides(sun2013, {"arc_robust.Ps_tol": 0.9})
    with pytest.raises(DesignError, match=r"no kappa in \[0.5, 1\].*Ps \+-0.9.*Narrow the box"):
        make_controller("arc-robust", cfg, design=design)


def test_exact_cancellation_is_refused_for_the_default_box(sun2013, design):
    """Integral action alone is not enough: kappa = 1 leaves the high-flow corner unstable."""
    cfg = apply_overrides(sun2013, {"arc_robust.kappa": 1.0})
    with pytest.raises(DesignError, match=r"arc_robust\.kappa = 1 does not make"):
        make_controller("arc-robust", cfg, design=design)


@pytest.mark.parametrize(
    ("overrides", "fragment"),
    [
        ({"arc_robust.Ps_tol": 1.0}, "arc_robust.Ps_tol must be < 1"),
        ({"arc_robust.kappa": 1.5}, "arc_robust.kappa must lie in"),
        ({"arc_robust.ki": -1.0}, "arc_robust.ki must be >= 0"),
        ({"arc_robust.n_random": 2.5}, "arc_robust.n_random must be a whole number"),
    ],
)
def test_arc_robust_section_is_validated(overrides, fragment):
    with pytest.raises(ConfigError, match=fragment):
        load_config("sun2013", overrides=overrides)
