"""Stability margins against independent references: closed-form boundaries of simple
loops, eigenvalues recomputed here with ``closed_loop``, and time-domain runs."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
import scipy.optimize

from ridelab.actuators import build_actuator
from ridelab.analysis import stability_map, stability_margins
from ridelab.cli import main
from ridelab.config import apply_overrides, load_config
from ridelab.controllers import LinearController, SampledController, make_controller
from ridelab.errors import ConfigError, RidelabError
from ridelab.simulation._linear import closed_loop
from ridelab.vehicles import build_vehicle

QUARTER = load_config("sun2013-quarter")
FULL = load_config("sun2013")
THETAS = (FULL.controller.theta_min, FULL.controller.theta0, FULL.controller.theta_max)
DEFAULT_BOX = {
    "actuator.Ps": (0.8, 1.2),
    "actuator.kv": (0.9, 1.1),
    "actuator.A": (0.95, 1.05),
    "theta1": (THETAS[0] / FULL.actuator.alpha, THETAS[2] / FULL.actuator.alpha),
}


def _static(D, sensors, name):
    m = len(sensors)
    return LinearController(np.zeros((0, 0)), np.zeros((0, m)), np.zeros((m, 0)), D, sensors,
                            name=name)  # fmt: skip


def _max_re(ctrl, overrides, thetas=(None,)):
    """Largest max Re eig of ``ctrl`` on the sun2013 plant with dotted ``overrides``, over
    the estimates (recomputed here, not by the module under test)."""
    cfg = apply_overrides(FULL, overrides)
    car = build_vehicle(cfg)
    hyd = build_actuator(cfg) if ctrl.actuation == "valve" else None
    return max(
        float(np.max(np.linalg.eigvals(closed_loop(car, hyd, ctrl, th or 0.0).L).real))
        for th in thetas
    )


def _plant(point):
    """Dotted overrides of a box point: theta1 and kv as alpha and mu (kv = mu / alpha)."""
    a = FULL.actuator
    out = {k: getattr(a, k.split(".")[1]) * r for k, r in point.items() if k in
           ("actuator.Ps", "actuator.A")}  # fmt: skip
    alpha = a.alpha * point.get("theta1", 1.0)
    out["actuator.alpha"] = alpha
    out["actuator.mu"] = alpha * a.kv * point.get("actuator.kv", 1.0)
    return out


# -- closed-form boundaries -------------------------------------------------------------
def test_quarter_car_negative_stiffness_boundary_is_k_over_ks():
    # Quarter car, q = [z, y], deflection s1 = z - y; u = +k s1 pushes the body up as it rises
    # above the wheel (a negative spring). With k_s scaled by r:
    #   M z'' = -(ks r - k) s - bs s' + ...,  mu y'' = (ks r - k) s + bs s' - kt y
    # so M q'' + C q' + K q = 0 with C = bs [[1, -1], [-1, 1]] >= 0 and
    #   K = [[ks r - k, -(ks r - k)], [-(ks r - k), ks r - k + kt]],  det K = (ks r - k) kt.
    # r > k/ks: K > 0, and no undamped mode (s' = 0 would need K (a, a) = (0, kt a) to be
    # proportional to M (a, a)): asymptotically stable. r < k/ks: det(M l^2 + C l + K) has
    # constant term det K < 0 and leading term M mu > 0, so a real root l > 0. The boundary
    # is r* = k / ks exactly and the crossing mode is static (real, 0 Hz).
    ks = QUARTER.vehicle.k_s[0]
    k = 0.8 * ks
    ctrl = _static([[k]], ["s1"], "neg-stiffness")
    res = stability_margins(QUARTER, ctrl, ["vehicle.k_s"], tol=1e-5)
    p = res.param("vehicle.k_s")
    assert p.lower_bound == "instability" and p.upper_bound == "range"
    assert abs(p.lower - k / ks) <= 1e-4
    assert p.lower >= k / ks  # the reported bound is the stable end
    assert p.lower_crossing.frequency_hz == 0.0
    assert p.upper == 1.5


def test_quarter_car_negative_damping_boundary_and_crossing_frequency():
    # u = +c s1' (negative damping), b_s scaled by r: C = (bs r - c) [[1, -1], [-1, 1]], K the
    # passive one. With beta = bs r - c the characteristic polynomial is
    #   M mu l^4 + beta (M + mu) l^3 + (ks (M + mu) + M kt) l^2 + beta kt l + ks kt.
    # Routh-Hurwitz: a3 a2 a1 - a4 a1^2 - a3^2 a0 = beta^2 kt M (M + mu) kt > 0, so the loop is
    # stable iff beta > 0, i.e. r > c / bs; at beta = 0 the roots are +-j w of the undamped car,
    # M mu w^4 - (ks (M + mu) + M kt) w^2 + ks kt = 0: the crossing mode oscillates at one of them.
    v = QUARTER.vehicle
    M, mu, ks, bs, kt = v.M, v.m_u[0], v.k_s[0], v.b_s[0], v.k_t[0]
    c = 0.6 * bs
    ctrl = _static([[c]], ["s1_dot"], "neg-damping")
    p = stability_margins(QUARTER, ctrl, ["vehicle.b_s"], ratio_range=(0.3, 2.0)).param(
        "vehicle.b_s"
    )
    assert p.lower_bound == "instability" and abs(p.lower - c / bs) <= 1e-4
    w2 = np.roots([M * mu, -(ks * (M + mu) + M * kt), ks * kt])
    f = np.sqrt(w2) / (2 * np.pi)
    assert np.min(np.abs(p.lower_crossing.frequency_hz / f - 1.0)) < 1e-2


def test_full_car_negative_stiffness_scales_every_corner():
    # The same law at all four corners: the static stiffness is
    #   K(r) = T' diag(ks_i r - k) T + diag(0, 0, 0, kt_i)
    # and (damping >= 0, as above) the loop loses stability where K(r) stops being positive
    # definite. A per-corner list must scale every entry: scaling one would move r*.
    car = build_vehicle(FULL)
    ks, kt = np.array(FULL.vehicle.k_s), np.array(FULL.vehicle.k_t)
    k = 12000.0

    def lam_min(r):
        K = car.T.T @ np.diag(ks * r - k) @ car.T
        K[3:, 3:] += np.diag(kt)
        return np.linalg.eigvalsh(K)[0]

    r_star = scipy.optimize.brentq(lam_min, 0.5, 1.0, xtol=1e-12)
    ctrl = _static(k * np.eye(4), ["s1", "s2", "s3", "s4"], "neg-stiffness-4")
    p = stability_margins(FULL, ctrl, ["vehicle.k_s"]).param("vehicle.k_s")
    assert p.nominal == tuple(ks)
    assert abs(p.lower - r_star) <= 1e-4


def test_nominal_unstable_is_flagged_and_interval_empty():
    ks = QUARTER.vehicle.k_s[0]
    res = stability_margins(QUARTER, _static([[1.2 * ks]], ["s1"], "unstable"), ["vehicle.M"])
    p = res.param("vehicle.M")
    assert not res.nominal_stable and res.nominal_max_real > 0
    assert not p.nominal_stable and np.isnan(p.lower) and np.isnan(p.upper) and p.width == 0.0
    assert json.loads(json.dumps(res.to_dict()))["params"][0]["lower"] is None


# -- the paper's force loops ------------------------------------------------------------
@pytest.fixture(scope="module")
def arc_bs(design):
    keys = ["actuator.Ps", "actuator.A", "actuator.kv"]
    arc = stability_margins(FULL, "arc", keys, box=DEFAULT_BOX, design=design)
    bs = stability_margins(FULL, "backstepping", keys, design=design)
    return arc, bs


def test_arc_area_and_supply_pressure_boundaries(arc_bs, design):
    arc, _ = arc_bs
    ctrl = make_controller("arc", FULL, design=design)
    A, Ps = arc.param("actuator.A"), arc.param("actuator.Ps")
    assert A.lower_bound == "instability" and 0.92 < A.lower < 1.0
    assert Ps.upper_bound == "instability" and Ps.upper < 1.2
    assert _max_re(ctrl, {"actuator.A": 0.00552}, THETAS) > 0  # A -8 %: unstable
    assert arc.theta_hats == THETAS
    # just inside: stable at every estimate; just outside: unstable at one of them (ARC's
    # theta_hat wanders over [theta_min, theta_max], so theta0 alone is not enough)
    eps = 2 * arc.tol
    for key, b, out in (("actuator.A", A.lower, -1), ("actuator.Ps", Ps.upper, 1)):
        nominal = getattr(FULL.actuator, key.split(".")[1])
        assert _max_re(ctrl, {key: nominal * (b - out * eps)}, THETAS) < 0
        assert _max_re(ctrl, {key: nominal * (b + out * eps)}, THETAS) > 0
    # the closest boundary is the nearest of those found
    sides = [s for p in arc.params for s in ((p.lower, p.lower_bound), (p.upper, p.upper_bound))]
    found = [abs(b - 1) for b, how in sides if how == "instability"]
    assert arc.closest["distance"] == pytest.approx(min(found))


def test_backstepping_is_more_fragile_than_arc(arc_bs):
    # measured: ARC A >= 0.9825, Ps <= 1.036; backstepping A >= 0.997, Ps <= 1.0065
    arc, bs = arc_bs
    assert bs.theta_hats == (FULL.controller.theta0,)  # its estimate is frozen
    assert bs.param("actuator.A").lower >= arc.param("actuator.A").lower
    assert bs.param("actuator.Ps").upper <= arc.param("actuator.Ps").upper
    assert bs.param("actuator.kv").upper <= arc.param("actuator.kv").upper


def test_theta1_alone_never_destabilises_arc(design):
    a, c = FULL.actuator, FULL.controller
    lo = min(c.theta_min / a.alpha, c.theta_min / c.theta0)
    hi = max(c.theta_max / a.alpha, c.theta_max / c.theta0)
    p = stability_margins(FULL, "arc", ["theta1"], ratio_range=(lo, hi), design=design).param(
        "theta1"
    )
    assert (p.lower_bound, p.upper_bound) == ("range", "range")
    assert (p.lower, p.upper) == (lo, hi)
    assert max(p.max_real) < 0
    # the derived key keeps kv: varying alpha alone (kv = mu / alpha with it) is not theta1
    q = stability_margins(FULL, "arc", ["actuator.alpha"], ratio_range=(lo, hi), design=design)
    assert q.param("actuator.alpha").lower_bound == "instability"


def test_box_worst_case_dominates_every_vertex(arc_bs, design):
    arc, _ = arc_bs
    ctrl = make_controller("arc", FULL, design=design)
    box = arc.box
    keys = list(DEFAULT_BOX)
    vertex_values = []
    for corner in itertools.product(*(DEFAULT_BOX[k] for k in keys)):
        point = dict(zip(keys, corner, strict=True))
        vertex_values.append(_max_re(ctrl, _plant(point), THETAS))
    assert len(box.vertices) == 16
    np.testing.assert_allclose(sorted(v for _, v in box.vertices), sorted(vertex_values),
                               rtol=1e-9)  # fmt: skip
    assert box.worst_max_real >= max(vertex_values) - 1e-12
    assert not box.stable  # Ps +20 % alone is unstable
    for k, (lo, hi) in DEFAULT_BOX.items():
        assert lo <= box.worst_point[k] <= hi
    assert box.worst_max_real == pytest.approx(_max_re(ctrl, _plant(box.worst_point), THETAS))


def test_all_stable_box_is_reported_stable(design):
    box = {"theta1": DEFAULT_BOX["theta1"], "vehicle.M": (0.8, 1.2)}
    res = stability_margins(FULL, "arc", [], box=box, design=design, box_samples=32)
    assert res.box.stable and res.box.worst_max_real < 0
    ctrl = make_controller("arc", FULL, design=design)
    for th1, m in itertools.product(*box.values()):
        o = {**_plant({"theta1": th1}), "vehicle.M": FULL.vehicle.M * m}
        assert _max_re(ctrl, o, THETAS) <= res.box.worst_max_real + 1e-12


def test_confirm_one_boundary_in_the_time_domain(design):
    res = stability_margins(
        FULL, "arc", ["actuator.A"], ratio_range=(0.9, 1.1), confirm=True, design=design
    )
    (c,) = res.param("actuator.A").confirmations
    assert c.side == "lower" and c.inside_ratio > res.param("actuator.A").lower > c.outside_ratio
    assert c.inside_accepted and c.inside_stable is True
    assert c.outside_refused and (c.outside_diverged or c.outside_stable is False)
    assert c.agrees


def test_ideal_actuator_loop_ignores_actuator_keys_and_maps():
    res = stability_margins(FULL, "lqr", ["actuator.Ps", "vehicle.M"])
    p = res.param("actuator.Ps")
    assert (p.lower, p.upper, p.lower_bound, p.upper_bound) == (0.5, 1.5, "range", "range")
    assert "does not enter" in p.note
    X, Y, Z = stability_map(FULL, "lqr", "vehicle.M", "vehicle.k_s", ratios_x=[0.8, 1.0, 1.2],
                            ratios_y=[0.9, 1.1])  # fmt: skip
    assert X.shape == Y.shape == Z.shape == (2, 3) and np.all(Z < 0)
    assert Z[0, 1] == pytest.approx(
        _max_re(make_controller("lqr", FULL), {"vehicle.k_s": [0.9 * k for k in FULL.vehicle.k_s]})
    )


# -- refusals ---------------------------------------------------------------------------
def test_sampled_controller_and_bad_keys_refused():
    class Sky(SampledController):
        def step(self, t, y, state):
            return -1000.0 * y, state

    with pytest.raises(RidelabError, match=r"no continuous linear loop.*simulate it over the box"):
        stability_margins(QUARTER, Sky(1000.0, ["zc1_dot"], 1), ["vehicle.M"])
    lqr = make_controller("lqr", FULL)
    with pytest.raises(ConfigError, match=r"unknown stability-margin parameter 'nosuch\.key'.*"
                       r"theta1, actuator\.kv"):  # fmt: skip
        stability_margins(FULL, lqr, ["nosuch.key"])
    with pytest.raises(ConfigError, match="design key"):
        stability_margins(FULL, lqr, ["controller.h"])
    with pytest.raises(ConfigError, match="cannot vary it"):
        stability_margins(FULL, lqr, ["actuator.spool_tau"])
    with pytest.raises(RidelabError, match="0 < lo < 1 < hi"):
        stability_margins(FULL, lqr, ["vehicle.M"], ratio_range=(1.2, 1.5))


# -- CLI --------------------------------------------------------------------------------
def _exit_code(argv) -> int:
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code)


def test_cli_robustness_writes_files_and_json(tmp_path, capsys, design):
    import matplotlib.image

    out = tmp_path / "rob"
    argv = ["robustness", "--controller", "arc", "--param", "actuator.Ps", "--param",
            "actuator.A", "--box", "actuator.Ps=0.9:1.1", "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "actuator.A" in text and "closest boundary" in text and "wrote" in text
    names = {"margins.csv", "margins.json", "margin_curves.png", "stability_map.png",
             "robustness.md"}  # fmt: skip
    assert {p.name for p in (out / "arc").iterdir()} == names
    for png in ("margin_curves.png", "stability_map.png"):
        path = out / "arc" / png
        assert path.stat().st_size > 5000
        img = matplotlib.image.imread(path)
        assert len(np.unique(img.reshape(-1, img.shape[-1]), axis=0)) > 1
    data = json.loads((out / "arc" / "margins.json").read_text())
    assert [p["key"] for p in data["params"]] == ["actuator.Ps", "actuator.A"]
    assert data["map"]["param_x"] == "actuator.Ps"
    assert len((out / "arc" / "margins.csv").read_text().splitlines()) == 3
    assert main([*argv, "--json"]) == 0
    parsed = json.loads(capsys.readouterr().out)
    assert parsed[0]["controller"] == "arc" and parsed[0]["box"]["stable"] is False


@pytest.mark.parametrize(
    ("extra", "fragment"),
    [
        (["--param", "actuator.Ps", "--range", "2:1"], "argument --range"),
        (["--param", "actuator.Ps", "--range", "0.8:0.9"], "LO < 1 < HI"),
        (["--param", "actuator.Ps", "--box", "actuator.A=oops"], "argument --box"),
        (["--param", "nosuch.key"], "unknown stability-margin parameter 'nosuch.key'"),
    ],
)
def test_cli_robustness_bad_input_exit_2_one_line(extra, fragment, tmp_path, capsys):
    argv = ["robustness", "--controller", "lqr", *extra, "--out", str(tmp_path / "x")]
    assert _exit_code(argv) == 2
    err = capsys.readouterr().err
    assert fragment in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x").exists()


_LOOP_ARRAYS = ("L", "Bw", "Bn", "Bh")


@pytest.mark.parametrize("preset", ["sun2013", "sun2013-real"])
def test_loops_at_several_estimates_are_each_the_loop_built_alone(preset):
    """A margin search builds a force loop once per plant point for its three estimates
    (``closed_loops``) and shares what the estimate does not enter. Each loop must be the
    one built alone at its estimate, to the bit, in any order of estimates (with the real
    preset: a spool lag, whose rows the estimate enters instead of the flow rows, and
    flying wheels); an estimate's rows written into a shared array would leak into the
    next loop."""
    from ridelab.controllers import ARC, SampledController
    from ridelab.simulation._linear import closed_loops

    cfg = load_config(preset)
    car, hyd = build_vehicle(cfg), build_actuator(cfg)

    class Sky(SampledController):
        def step(self, t, y, state):
            return -2000.0 * y, state

    sky = Sky(rate=500.0, sensors=["zc1_dot", "zc2_dot", "zc3_dot", "zc4_dot"], n_corners=4)
    laws = [make_controller(n, cfg) for n in ("arc", "backstepping")]
    laws.append(ARC(car, hyd, cfg.controller, sky))  # a sampled virtual law: a held input
    # a virtual force on the tyre deflections reads the road: the estimate enters Bw too
    tyres = _static(-1e4 * np.eye(4), ["tyre1", "tyre2", "tyre3", "tyre4"], "tyres")
    laws.append(ARC(car, hyd, cfg.controller, tyres))
    for ctrl in laws:
        for thetas in (THETAS, THETAS[::-1]):
            together = closed_loops(car, hyd, ctrl, thetas)
            for th, loop in zip(thetas, together, strict=True):
                alone = closed_loop(car, hyd, ctrl, th)
                assert loop.theta_ref == th
                for name in _LOOP_ARRAYS:
                    a, b = getattr(loop, name), getattr(alone, name)
                    assert (a is None) == (b is None), name
                    if a is not None:
                        np.testing.assert_array_equal(a, b, err_msg=f"{ctrl.name} {name} {th}")
        first, last = closed_loops(car, hyd, laws[0], THETAS[::2])
        assert not np.array_equal(first.L, last.L)  # the estimate does enter the loop
