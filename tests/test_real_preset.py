"""The ``sun2013-real`` preset: its actuator follows from the requirements written in
docs/actuator-sizing.md (recomputed here, so doc and preset cannot drift), the requirements
hold on the paper's car (re-measured), and on the bump and on ISO 8608 class C and D roads
its ARC stays within spool travel, rated flow, the required force and Ps A — asserted from
the run's columns, the flow recomputed from the valve law written out here. The validity
verdicts the doc states for the runs it rests on are those ridelab gives them."""

from __future__ import annotations

import math
import re
import tomllib
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from ridelab import simulate
from ridelab.config import PRESETS, load_config
from ridelab.controllers import make_controller
from ridelab.roads import make_road
from ridelab.vehicles import build_vehicle

DOC = Path(__file__).parent.parent / "docs" / "actuator-sizing.md"
SEEDS = (1, 2, 3, 4, 5)
T_ROAD = 10.0  # s, as the doc's measurements


@cache
def doc_tables() -> dict:
    """The doc's ```toml blocks, merged table by table: [requirements], [derived],
    [measured], [verdicts] (a table may be continued in a later block)."""
    blocks = re.findall(r"```toml\n(.*?)```", DOC.read_text(encoding="utf-8"), flags=re.S)
    merged: dict = {}
    for block in blocks:
        for name, table in tomllib.loads(block).items():
            assert not set(table) & set(merged.get(name, {})), f"[{name}] repeats a key"
            merged.setdefault(name, {}).update(table)
    return merged


def derive(req: dict) -> dict[str, float]:
    """The sizing chain of docs/actuator-sizing.md, step by step (SI)."""
    ps_a = req["F_req"] / req["load_pressure_ratio"]  # (2) Ps A from the force at P_L
    A = ps_a / req["Ps"]  # (3)
    q_req = A * req["v_req"]  # (4) flow at the corner point
    drop = req["Ps"] * (1.0 - req["load_pressure_ratio"])  # valve drop left at P_L
    q_n_min = q_req * math.sqrt(req["dP_N"] / drop)  # (5) the rating that delivers q_req
    kv = req["Q_N"] / (req["xv_max"] * math.sqrt(req["dP_N"]))  # (6)
    V_t = A * req["stroke"] + req["V_dead"]  # (7)
    alpha = 4.0 * req["beta_e"] / V_t
    return {
        "Ps_A": ps_a,
        "A": A,
        "Q_req": q_req,
        "Q_N_min": q_n_min,
        "kv": kv,
        "V_t": V_t,
        "alpha": alpha,
        "mu": alpha * kv,
        "spool_tau": 1.0 / (2.0 * math.pi * req["f_spool"]),
        "theta_min": 4.0 * req["beta_min"] / V_t,
        "theta_max": 4.0 * req["beta_max"] / V_t,
        "theta0": 2.0 * (req["beta_min"] + req["beta_max"]) / V_t,
    }


def test_preset_is_registered():
    assert "sun2013-real" in PRESETS
    assert load_config("sun2013-real").name == "sun2013-real"


def test_preset_follows_from_the_documented_requirements(record_check):
    """The preset's actuator and force-loop bounds are the doc's derivation of its
    requirements, and the doc's printed results are that derivation."""
    tables = doc_tables()
    req, printed = tables["requirements"], tables["derived"]
    d = derive(req)
    cfg = load_config("sun2013-real")
    a, g = cfg.actuator, cfg.controller
    preset = {
        "A": a.A, "kv": a.kv, "alpha": a.alpha, "mu": a.mu, "spool_tau": a.spool_tau,
        "theta_min": g.theta_min, "theta_max": g.theta_max, "theta0": g.theta0,
    }  # fmt: skip
    worst = 0.0
    for key, value in preset.items():
        # 1e-12: the preset writes 16-17 significant digits, the doc's chain is exact
        assert value == pytest.approx(d[key], rel=1e-12), key
        worst = max(worst, abs(value / d[key] - 1.0))
    record_check(worst, 1e-12, bound="<=", quantity="preset actuator vs the doc's derivation",
                 reference="docs/actuator-sizing.md requirements, recomputed")  # fmt: skip
    assert (a.Ps, a.xv_max, a.Ctp) == (req["Ps"], req["xv_max"], req["Ctp"])
    assert cfg.design.force_limit == req["F_req"]  # the H-infinity design asks for <= F_req
    # the numbers the doc prints are the derivation's, to their printed precision (4 digits)
    for key, value in printed.items():
        assert value == pytest.approx(d[key], rel=5e-4), key
    # the chosen valve rating covers the flow needed at the corner point, by < 5 %
    assert d["Q_N_min"] <= req["Q_N"] <= 1.05 * d["Q_N_min"]
    # the paper's car otherwise: body, springs, dampers, tyres and the controller's gains
    paper = load_config("sun2013")
    for key in ("M", "Ix", "Iy", "m_u", "k_s", "b_s", "k_t", "a", "b", "c", "d", "y_max", "V"):
        assert getattr(cfg.vehicle, key) == getattr(paper.vehicle, key), key
    for key in ("r", "sigma", "eps1", "h", "adaptation"):
        assert getattr(g, key) == getattr(paper.controller, key), key


def test_plant_elements_are_on():
    v = load_config("sun2013-real").vehicle
    assert v.tyre == "unilateral"
    assert v.bump_stop == v.rebound_stop == 0.08 and v.bump_stop < v.y_max
    assert load_config("sun2013").vehicle.nonlinear is False  # the paper's car stays linear


@cache
def stationary_roads() -> dict[tuple[str, int], object]:
    """The doc's roads: ISO 8608 class C and D from the band-limited generator (the ISO line
    inside its band, whatever the step), isotropic coherence, 1 ms."""
    car = build_vehicle(load_config("sun2013"))
    return {
        (cls, seed): make_road("random", car, t_end=T_ROAD, dt=1e-3, method="band-limited",
                               road_class=cls, seed=seed, coherence="isotropic")
        for cls in ("C", "D") for seed in SEEDS
    }  # fmt: skip


@cache
def car_runs(preset: str, name: str, cls: str) -> list:
    """``preset``'s car with controller ``name`` on the doc's class ``cls`` roads, 5 seeds."""
    cfg = load_config(preset)
    ctrl = make_controller(name, cfg)
    return [simulate(cfg, ctrl, stationary_roads()[(cls, s)], t_end=T_ROAD) for s in SEEDS]


def _peak(runs: list, column: str) -> float:
    return max(float(np.max(np.abs(getattr(res, column)))) for res in runs)


def test_requirements_cover_the_paper_car_on_class_c_and_d(record_check):
    """v_req and F_req hold what the paper's car (passive and its ARC) asks for on class C
    and D at 20 m/s, and the doc states the measured peaks."""
    tables = doc_tables()
    req, measured = tables["requirements"], tables["measured"]
    v_cls = {cls: max(_peak(car_runs("sun2013", name, cls), "deflection_rate")
                      for name in ("passive", "arc")) for cls in ("C", "D")}  # fmt: skip
    f_cls = {cls: _peak(car_runs("sun2013", "arc", cls), "f") for cls in ("C", "D")}
    v_peak, f_peak = max(v_cls.values()), max(f_cls.values())
    # the doc prints 4 digits of what ridelab measures on the (bit-for-bit) paper's car
    assert v_peak == pytest.approx(measured["v_peak_paper"], rel=5e-4)
    assert f_peak == pytest.approx(measured["f_peak_paper_arc"], rel=5e-4)
    assert v_cls["C"] == pytest.approx(measured["v_peak_paper_C"], rel=5e-4)
    assert f_cls["C"] == pytest.approx(measured["f_peak_paper_arc_C"], rel=5e-4)
    # class D is the upper end of the envelope, as the doc says
    assert v_cls["D"] == v_peak and f_cls["D"] == f_peak
    # the requirement is the measured peak with its margin, rounded up to 0.1 m/s
    assert req["v_req"] == math.ceil(10 * req["v_margin"] * v_peak) / 10
    assert f_peak * req["f_margin_min"] <= req["F_req"]
    assert v_peak < req["v_req"]
    record_check(v_peak / req["v_req"], 1.0, quantity="peak suspension velocity / v_req",
                 reference="paper's car on ISO 8608 C and D, 5 seeds x 10 s")  # fmt: skip
    # where the wheels may leave the ground (sun2013-real's tyres and stops, same roads) the
    # peak is lower: the doc's reason to call the linear tyre's class D figure an upper bound
    v_real = max(_peak(car_runs("sun2013-real", name, cls), "deflection_rate")
                 for name in ("passive", "arc") for cls in ("C", "D"))  # fmt: skip
    assert v_real == pytest.approx(measured["v_peak_real"], rel=5e-4)
    assert v_real < v_peak


# 2e-4 of the run, two of its 10 001 samples: a sample at the threshold (a tyre load or a
# wheel's lift crossing zero) may fall the other way on another machine
SHARE_ATOL = 2e-4


def _assert_verdicts(runs: list, stated: dict, row: str) -> None:
    """Every run of ``runs`` has the verdict level ``stated`` gives, the union of their
    reason codes is its ``reasons``, and their figures (shares of the run) span ``share``."""
    assert {res.metrics["sim"]["verdict"] for res in runs} == {stated["level"]}, row
    reasons = [r for res in runs for r in res.metrics["sim"]["reasons"]]
    assert {r["code"] for r in reasons} == set(stated["reasons"]), row
    if reasons:
        share = sorted(r["figure"] for r in reasons)
        assert share[0] == pytest.approx(stated["share"][0], abs=SHARE_ATOL), row
        assert share[-1] == pytest.approx(stated["share"][1], abs=SHARE_ATOL), row


@pytest.mark.parametrize("cls", ("C", "D"))
def test_the_requirements_rest_on_runs_with_the_stated_verdicts(cls):
    """The verdicts the doc gives the paper car's runs (passive and ARC, 5 seeds each) are
    ridelab's, and the doc's argument holds: class C strained but meaningful (not invalid),
    class D invalid because the tyre pulls the wheel down, i.e. a wheel off the ground."""
    stated = doc_tables()["verdicts"][f"paper_{cls}"]
    if cls == "C":
        assert stated["level"] != "invalid"
    else:
        assert stated["level"] == "invalid" and stated["reasons"] == ["tyre_pull"]
    runs = [res for name in ("passive", "arc") for res in car_runs("sun2013", name, cls)]
    assert len(runs) == 2 * len(SEEDS)
    _assert_verdicts(runs, stated, f"paper's car, class {cls}")


def _valve_flow(u: np.ndarray, f: np.ndarray, A: float, kv: float, Ps: float) -> np.ndarray:
    """Q = kv u sqrt(Ps - sgn(u) f/A), 0 where no pressure drop is left (paper eq. 2 / A)."""
    drop = Ps - np.sign(u) * f / A
    return kv * u * np.sqrt(np.clip(drop, 0.0, None))


ROADS = ("bump", "C", "D")


@cache
def real_arc_runs(road: str) -> list:
    if road == "bump":
        cfg = load_config("sun2013-real")
        return [simulate(cfg, make_controller("arc", cfg), "bump", t_end=5.0)]
    return car_runs("sun2013-real", "arc", road)


@pytest.mark.parametrize("road", ROADS)
def test_arc_stays_within_the_actuator(road, record_check):
    """On the bump and on class C and D (5 seeds x 10 s) the sun2013-real ARC never reaches
    its spool travel, passes at most the valve's rated flow, and asks for at most F_req
    (< Ps A); the valve law is evaluated here on the run's u and f columns. The runs have
    the verdicts the doc's table gives them."""
    from ridelab.metrics import valve_flow

    req = doc_tables()["requirements"]
    cfg = load_config("sun2013-real")
    a = cfg.actuator
    worst = {"spool": 0.0, "flow": 0.0, "force": 0.0, "power": 0.0}
    for res in real_arc_runs(road):
        assert res.metrics["sim"]["stable"] and not res.info.get("flow_saturated", False)
        u, f = np.asarray(res.u), np.asarray(res.f)
        q = _valve_flow(u, f, a.A, a.kv, a.Ps)
        # the flow ridelab reports is this valve law: to round-off
        np.testing.assert_allclose(valve_flow(res), q, rtol=0, atol=1e-12 * req["Q_N"])
        assert np.max(np.abs(u)) > 0.0  # the valve is driven (a run of zeros proves nothing)
        worst["spool"] = max(worst["spool"], float(np.max(np.abs(u))) / a.xv_max)
        worst["flow"] = max(worst["flow"], float(np.max(np.abs(q))) / req["Q_N"])
        worst["force"] = max(worst["force"], float(np.max(np.abs(f))) / req["F_req"])
        # supply power of the four valves, Ps sum|Q| (kW, as the doc's table); the one
        # ridelab reports is this, to round-off
        power = a.Ps * float(np.max(np.sum(np.abs(q), axis=1))) / 1e3
        worst["power"] = max(worst["power"], power)
        np.testing.assert_allclose(power, res.metrics["effort"]["supply_power_peak"] / 1e3,
                                   rtol=1e-9)  # fmt: skip
    # strictly inside: a spool held at its stop would read exactly 1
    assert worst["spool"] < 1.0
    assert worst["flow"] < 1.0
    assert worst["force"] < 1.0 and worst["force"] * req["F_req"] < a.Ps * a.A
    measured = doc_tables()["measured"]
    for key, value in worst.items():
        # the doc's table of what the ARC uses, to its 3 printed digits (power: 0.01 kW)
        tol = 2e-2 if key == "power" else 2e-3
        assert value == pytest.approx(measured[f"arc_{key}_{road}"], abs=tol), key
    _assert_verdicts(real_arc_runs(road), doc_tables()["verdicts"][f"arc_{road}"], road)
    record_check(worst["spool"], 1.0, quantity=f"ARC peak spool / x_v,max on {road}",
                 reference="sun2013-real runs, u column")  # fmt: skip
    record_check(worst["flow"], 1.0, quantity=f"ARC peak valve flow / Q_N on {road}",
                 reference="valve law on the u and f columns")  # fmt: skip


def test_every_paper_controller_and_baseline_builds_for_it():
    """The designs come from the config: the H-infinity gain is certified, and every
    controller of the reproduction (and arc-robust, certified over its box) builds and runs.
    hinf-of is left out: it drives an ideal force, so its design is the paper car's (tested
    in test_baselines), and solving it takes most of a minute without the cache."""
    from ridelab.experiments import BASELINES
    from ridelab.synthesis import load_or_design

    cfg = load_config("sun2013-real")
    design = load_or_design(cfg)
    assert design.certified and design.force_limit == cfg.design.force_limit
    for name in (*(b for b in BASELINES if b != "hinf-of"), "arc-robust"):
        ctrl = make_controller(name, cfg, design=design)
        res = simulate(cfg, ctrl, "bump", t_end=2.0)
        if getattr(ctrl, "rate", None) is not None and getattr(ctrl, "gain", None) is None:
            # a sampled law that is not a static gain (the MPCs): no linear loop to assess
            assert res.metrics["sim"]["stable"] is None, name
            assert res.metrics["sim"]["verdict"] == "valid", name
        else:
            assert res.metrics["sim"]["stable"], name
        assert np.all(np.isfinite(res.x)), name
