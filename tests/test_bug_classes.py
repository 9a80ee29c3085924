"""Tests for classes of bugs (issue "guard rails"): each certification failure branch, the
full car's left/right and front/rear geometry, seat comfort from rigid-body kinematics, the
adaptation's projection on both paths. Every reference is computed here."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.signal

from ridelab.config import load_config
from ridelab.metrics._iso2631 import SEAT_ROTATION_FACTORS, weighting_sos
from ridelab.roads import BumpRoad
from ridelab.simulation import simulate
from ridelab.synthesis._certify import certify
from ridelab.synthesis._lmi import solve_lmi
from ridelab.synthesis._request import make_request
from ridelab.synthesis._scaling import make_scaling
from ridelab.vehicles import build_vehicle


# -- certification: one test per failure branch --------------------------------------------
@pytest.fixture(scope="module")
def solved():
    cfg = load_config("sun2013-quarter")
    request = make_request(cfg)
    scaling = make_scaling(request)
    sol = solve_lmi(request, scaling)
    args = {"X": sol.X, "Y": sol.Y, "H": sol.H, "P": sol.P, "X_scaled": sol.X_scaled,
            "gamma": sol.gamma, "status": "optimal"}  # fmt: skip
    return request, scaling, args


def _failures(solved, **changes):
    request, scaling, args = solved
    request = changes.pop("request", request)
    return certify(request, scaling, **{**args, **changes}).failures


def test_a_sound_design_is_certified(solved):
    assert _failures(solved) == ()


def test_certification_refuses_a_non_hurwitz_gain(solved):
    H = solved[2]["H"]
    assert any("not Hurwitz" in f for f in _failures(solved, H=-H))


def test_certification_refuses_gamma_below_the_true_norm(solved):
    # a gamma of half the closed loop's true norm: the independent norm exceeds it, and the
    # LMI blocks are no longer negative definite at that gamma
    request, scaling, args = solved
    norm = certify(request, scaling, **args).closed_loop_hinf
    fails = _failures(solved, gamma=0.5 * norm)
    assert any("exceeds the LMI bound" in f for f in fails)
    assert any("LMI block" in f for f in fails)


def test_certification_refuses_a_violated_force_margin(solved):
    # 1 N: far below |H x|
    request = dataclasses.replace(solved[0], options=solved[0].options.replace(force_limit=1.0))
    assert any("force constraint" in f for f in _failures(solved, request=request))


def test_certification_refuses_a_bad_solver_status_and_non_finite_numbers(solved):
    assert any("solver status" in f for f in _failures(solved, status="optimal_inaccurate"))
    H = solved[2]["H"].copy()
    H[0, 0] = np.nan
    assert any("non-finite" in f for f in _failures(solved, H=H))


# -- geometry of the full car: left from right, front from rear -------------------------------
@pytest.mark.parametrize("side", ["left", "right"])
def test_a_one_side_bump_moves_the_body_as_derived_by_hand(sun2013, side):
    """A bump under one side only; 4 ms after the front wheel meets it (before the rear
    does, 130 ms later) the only suspension force is at that front corner, so the body's
    accelerations stand in the ratio of the force's moments:
    z'' : theta'' : phi'' = 1/M : a/Iy : -(+-c or d)/Ix, with a corner at y = +c (left)
    or -d (right) and roll positive for -y up (ridelab's convention, docs/decisions.md)."""
    p = sun2013.vehicle
    heights = {"height_left": 0.04, "height_right": 0.0}
    if side == "right":
        heights = {"height_left": 0.0, "height_right": 0.04}
    res = simulate(sun2013, "passive", "bump", t_end=1.1, road_options=heights)
    k = round(1.004 / 1e-3)
    zdd, tdd, pdd = res.body_acc[k]
    y = p.c if side == "left" else -p.d
    expect_t = (p.a / p.Iy) / (1.0 / p.M)
    expect_p = (-y / p.Ix) / (1.0 / p.M)
    # the corner's own deflection is the only one yet: the ratios hold to ~1 % (the body's
    # motion starts to load the other corners by the square of the elapsed time)
    assert tdd / zdd == pytest.approx(expect_t, rel=0.02)
    assert pdd / zdd == pytest.approx(expect_p, rel=0.02)
    assert np.sign(pdd) == (-1.0 if side == "left" else 1.0)
    # and the wheel that moved first is that side's front wheel
    moved = np.abs(res.q[k, 3:])
    assert int(np.argmax(moved)) == (0 if side == "left" else 1)


def test_rear_wheels_follow_the_front_by_the_wheelbase_delay(sun2013):
    car = build_vehicle(sun2013)
    road = BumpRoad(car)
    delay = (sun2013.vehicle.a + sun2013.vehicle.b) / sun2013.vehicle.V
    np.testing.assert_allclose(road.onsets[2:] - road.onsets[:2], delay)
    t = np.array([1.0 + 0.1])
    w = road.displacement(t)[0]
    assert w[0] > 0 and w[1] > 0 and w[2] == 0 and w[3] == 0


# -- seat comfort from rigid-body kinematics ---------------------------------------------------
def test_seat_comfort_from_a_hand_computed_rigid_body_acceleration(sun2013):
    from ridelab.metrics import comfort_metrics

    res = simulate(sun2013, "passive", "bump", t_end=3.0)
    seat = (0.3, 0.35)  # 0.3 m ahead of the CG, 0.35 m to the left
    out = comfort_metrics(res, seats={"driver": seat})
    zdd, tdd, pdd = res.body_acc.T
    # vertical acceleration of a point (x, y) of the rigid body: z'' + x theta'' - y phi''
    # (the corner rows of the model are [1, a, -c] for the front left at y = +c)
    acc = zdd + seat[0] * tdd - seat[1] * pdd
    sos = weighting_sos("Wk", 1000.0)
    a_w = float(np.sqrt(np.mean(scipy.signal.sosfilt(sos, acc) ** 2)))
    assert out["seats"]["driver"]["a_w"] == pytest.approx(a_w, rel=1e-12)
    # point vibration total value: ISO 2631-1 8.2.2, roll 0.63 and pitch 0.40 (not swapped)
    assert SEAT_ROTATION_FACTORS == {"roll": 0.63, "pitch": 0.40}
    cg = out["seats"]["cg"]["a_w"] if "cg" in out["seats"] else None
    rot = out["rotation"]
    aw_cg = comfort_metrics(res)["seats"]["cg"]["a_w"]
    a_v = np.sqrt(aw_cg**2 + (0.63 * rot["roll"]["a_w"]) ** 2 + (0.40 * rot["pitch"]["a_w"]) ** 2)
    assert out["a_v"] == pytest.approx(a_v, rel=1e-12)
    assert cg is None or cg > 0


# -- the adaptation's projection on both paths ------------------------------------------------
def test_projection_holds_theta_hat_at_its_bound_on_both_paths(design):
    """A normalised adaptation fast enough to reach theta_max during the bump: both paths
    stop theta_hat at the bound (never beyond) and agree while it sits there."""
    cfg = load_config("sun2013", overrides={
        "controller.adaptation": "normalised", "controller.r_norm": 500.0,
        "controller.theta0": 2.66e12})  # fmt: skip
    fast = simulate(cfg, "arc", "bump", t_end=2.0, design=design, dt=1e-4)
    ref = simulate(cfg, "arc", "bump", t_end=2.0, design=design, method="scipy", rtol=1e-9)
    th_max = cfg.controller.theta_max
    # the compiled path clips exactly; LSODA may step past the bound by its tolerance
    assert np.max(fast.theta_hat) <= th_max
    assert np.max(ref.theta_hat) <= th_max * (1 + 1e-8)
    for res in (fast, ref):
        assert np.any(res.theta_hat >= th_max * (1 - 1e-9)), "the bound was never reached"
    at = (fast.theta_hat >= th_max * (1 - 1e-9)) & (ref.theta_hat >= th_max * (1 - 1e-9))
    assert np.count_nonzero(at) > 10
    peak = np.max(np.abs(ref.f))
    assert np.max(np.abs(fast.f - ref.f)) < 1e-5 * peak  # measured 4e-7
