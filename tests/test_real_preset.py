"""The ``sun2013-real`` preset: its actuator follows from the requirements written in
docs/actuator-sizing.md (recomputed here, so doc and preset cannot drift), the requirements
hold on the paper's car (re-measured), and on the bump and on ISO 8608 class C and D roads
its ARC stays within spool travel, rated flow, the required force and Ps A — asserted from
the run's columns, the flow recomputed from the valve law written out here."""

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
    """The doc's ```toml blocks, merged: [requirements], [derived], [measured]."""
    blocks = re.findall(r"```toml\n(.*?)```", DOC.read_text(encoding="utf-8"), flags=re.S)
    merged: dict = {}
    for block in blocks:
        merged.update(tomllib.loads(block))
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
    """The doc's roads: ISO 8608 class C and D, band-limited, isotropic coherence, 1 ms."""
    car = build_vehicle(load_config("sun2013"))
    return {
        (cls, seed): make_road("random", car, t_end=T_ROAD, dt=1e-3, method="filtered",
                               road_class=cls, seed=seed, coherence="isotropic")
        for cls in ("C", "D") for seed in SEEDS
    }  # fmt: skip


def test_requirements_cover_the_paper_car_on_class_c_and_d(record_check):
    """v_req and F_req hold what the paper's car (passive and its ARC) asks for on class C
    and D at 20 m/s, and the doc states the measured peaks."""
    tables = doc_tables()
    req, measured = tables["requirements"], tables["measured"]
    cfg = load_config("sun2013")
    ctrl = {name: make_controller(name, cfg) for name in ("passive", "arc")}
    v_peak = f_peak = 0.0
    for road in stationary_roads().values():
        for name, c in ctrl.items():
            res = simulate(cfg, c, road, t_end=T_ROAD)
            v_peak = max(v_peak, float(np.max(np.abs(res.deflection_rate))))
            if name == "arc":
                f_peak = max(f_peak, float(np.max(np.abs(res.f))))
    # the doc prints 4 digits of what ridelab measures on the (bit-for-bit) paper's car
    assert v_peak == pytest.approx(measured["v_peak_paper"], rel=5e-4)
    assert f_peak == pytest.approx(measured["f_peak_paper_arc"], rel=5e-4)
    # the requirement is the measured peak with its margin, rounded up to 0.1 m/s
    assert req["v_req"] == math.ceil(10 * req["v_margin"] * v_peak) / 10
    assert f_peak * req["f_margin_min"] <= req["F_req"]
    assert v_peak < req["v_req"]
    record_check(v_peak / req["v_req"], 1.0, quantity="peak suspension velocity / v_req",
                 reference="paper's car on ISO 8608 C and D, 5 seeds x 10 s")  # fmt: skip


def _valve_flow(u: np.ndarray, f: np.ndarray, A: float, kv: float, Ps: float) -> np.ndarray:
    """Q = kv u sqrt(Ps - sgn(u) f/A), 0 where no pressure drop is left (paper eq. 2 / A)."""
    drop = Ps - np.sign(u) * f / A
    return kv * u * np.sqrt(np.clip(drop, 0.0, None))


ROADS = ("bump", "C", "D")


@cache
def real_arc_runs(road: str) -> list:
    cfg = load_config("sun2013-real")
    arc = make_controller("arc", cfg)
    if road == "bump":
        return [simulate(cfg, arc, "bump", t_end=5.0)]
    return [simulate(cfg, arc, stationary_roads()[(road, s)], t_end=T_ROAD) for s in SEEDS]


@pytest.mark.parametrize("road", ROADS)
def test_arc_stays_within_the_actuator(road, record_check):
    """On the bump and on class C and D (5 seeds x 10 s) the sun2013-real ARC never reaches
    its spool travel, passes at most the valve's rated flow, and asks for at most F_req
    (< Ps A); the valve law is evaluated here on the run's u and f columns."""
    from ridelab.metrics import valve_flow

    req = doc_tables()["requirements"]
    cfg = load_config("sun2013-real")
    a = cfg.actuator
    worst = {"spool": 0.0, "flow": 0.0, "force": 0.0}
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
    # strictly inside: a spool held at its stop would read exactly 1
    assert worst["spool"] < 1.0
    assert worst["flow"] < 1.0
    assert worst["force"] < 1.0 and worst["force"] * req["F_req"] < a.Ps * a.A
    measured = doc_tables()["measured"]
    for key, value in worst.items():
        # the doc's table of what the ARC uses, to its 3 printed digits
        assert value == pytest.approx(measured[f"arc_{key}_{road}"], abs=2e-3), key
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
        res = simulate(cfg, make_controller(name, cfg, design=design), "bump", t_end=2.0)
        assert res.metrics["sim"]["stable"], name
        assert np.all(np.isfinite(res.x)), name
