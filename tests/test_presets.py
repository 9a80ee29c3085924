"""The half and quarter presets against the full car they are cut from.

``sun2013-half`` is the pitch-plane projection of ``sun2013``: an axle's two corners lumped,
its two cylinders one actuator (the derivation is in the preset's comments and in
docs/decisions.md). On a symmetric road the half car must move as the full car does.
"""

from __future__ import annotations

import numpy as np
import pytest

import ridelab
from ridelab.actuators import build_actuator
from ridelab.actuators._hydraulic import disturbance
from ridelab.config import load_config
from ridelab.errors import ConfigError
from ridelab.synthesis import load_or_design, project_to_half_car

SYMMETRIC = {"height_left": 0.04, "height_right": 0.04}  # the paper's bump on both tracks


def test_half_car_lumps_each_axle():
    full, half = load_config("sun2013").vehicle, load_config("sun2013-half").vehicle
    for name in ("m_u", "k_s", "b_s", "k_t"):
        per_corner = getattr(full, name)
        expected = (per_corner[0] + per_corner[1], per_corner[2] + per_corner[3])
        assert getattr(half, name) == pytest.approx(expected, rel=1e-15), name
    for name in ("M", "Iy", "Ix", "a", "b", "c", "d", "y_max", "V"):
        assert getattr(half, name) == getattr(full, name), name


def test_half_car_actuator_is_two_cylinders_in_parallel():
    # Two cylinders with the same opening u and load pressure f/A, and the same deflection
    # rate: the axle force 2f must obey the lumped actuator's eq. (1) with the lumped
    # parameters, f' of the axle = 2 f' of one cylinder, for every (f, u, dy', t).
    full = build_actuator(load_config("sun2013"))
    half = build_actuator(load_config("sun2013-half"))
    rng = np.random.default_rng(7)
    f = rng.uniform(-20e3, 20e3, 200)  # N, up to 2/3 of Ps A: both valve directions flow
    u = rng.uniform(-3e-3, 3e-3, 200)  # m
    v = rng.uniform(-1.0, 1.0, 200)  # m/s
    t = rng.uniform(0.0, 3.0, 200)  # s, both signs of d(t)
    one = full.force_rate(f, u, v, disturbance(t, full.params.d_amp))
    axle = half.force_rate(2 * f, u, v, disturbance(t, half.params.d_amp))
    np.testing.assert_allclose(axle, 2 * one, rtol=1e-12, atol=1e-9)
    assert half.params.max_force == pytest.approx(2 * full.params.max_force, rel=1e-15)
    # the controller's view of theta1 (bounds, initial estimate) halves, the force limit doubles
    c_full, c_half = load_config("sun2013"), load_config("sun2013-half")
    for name in ("theta_min", "theta_max", "theta0"):
        got = getattr(c_half.controller, name)
        assert got == pytest.approx(getattr(c_full.controller, name) / 2, rel=1e-15), name
    assert c_half.controller.r == pytest.approx(c_full.controller.r / 8, rel=1e-15)
    assert c_half.design.force_limit == 2 * c_full.design.force_limit


def _peak_error(full: ridelab.SimResult, half: ridelab.SimResult) -> tuple[float, float]:
    """max |half - full| / max |full| of heave z and pitch theta."""
    return tuple(
        float(np.max(np.abs(half.x[:, j] - full.x[:, j])) / np.max(np.abs(full.x[:, j])))
        for j in (0, 1)
    )


@pytest.mark.parametrize("controller", ["passive", "ideal", "arc"])
def test_half_car_follows_the_full_car_on_a_symmetric_bump(controller):
    full = ridelab.simulate("sun2013", controller, "bump", road_options=SYMMETRIC, t_end=3.0)
    half = ridelab.simulate("sun2013-half", controller, "bump", road_options=SYMMETRIC, t_end=3.0)
    assert np.max(np.abs(full.x[:, 1])) > 5e-3  # the bump pitches the car (rad)
    # 1 % of peak: what is left is the full car's roll, which the CG's lateral offset
    # (c = 0.7 m, d = 0.8 m) couples into heave: 0.3-0.6 % measured
    err_z, err_theta = _peak_error(full, half)
    assert err_z < 0.01 and err_theta < 0.01, (err_z, err_theta)


@pytest.mark.parametrize("controller", ["passive", "ideal", "arc"])
def test_projection_is_exact_with_the_cg_on_the_centre_line(controller):
    # c = d: the symmetric motions are invariant for the full car, and the half car is
    # exactly its restriction (the lumped actuator and the projected design included).
    centred = {"vehicle.c": 0.75, "vehicle.d": 0.75}
    full_cfg = load_config("sun2013", overrides=centred)
    half_cfg = load_config("sun2013-half", overrides=centred)
    full = ridelab.simulate(full_cfg, controller, "bump", road_options=SYMMETRIC, t_end=3.0)
    half = ridelab.simulate(half_cfg, controller, "bump", road_options=SYMMETRIC, t_end=3.0)
    # no roll, but for the LMI solution's left/right asymmetry at the solver's tolerance
    # (measured 7e-6 of peak pitch for ideal and ARC, exactly 0 for passive)
    assert np.max(np.abs(full.x[:, 2])) < 1e-4 * np.max(np.abs(full.x[:, 1]))
    err_z, err_theta = _peak_error(full, half)
    # 1e-6: round-off of the two integrations (measured 2e-8 for ARC, 1e-11 for ideal)
    assert err_z < 1e-6 and err_theta < 1e-6, (err_z, err_theta)


def test_half_car_own_design_is_not_the_full_cars():
    # Why the preset projects the full car's design (design.source = "full-car"): the half
    # car's own H-infinity LMIs give another gain, about 20 % off in peak heave.
    own = load_config("sun2013-half", overrides={"design.source": "own"})
    full = ridelab.simulate("sun2013", "ideal", "bump", road_options=SYMMETRIC, t_end=3.0)
    half = ridelab.simulate(own, "ideal", "bump", road_options=SYMMETRIC, t_end=3.0)
    assert _peak_error(full, half)[0] > 0.05


def test_projected_design_by_hand():
    # H_half = Sigma H_full S written out: the front axle's gain on z is the sum of the
    # front corners' gains on z; on y_F it is the sum over both front wheels' columns.
    half_cfg = load_config("sun2013-half")
    d_full = load_or_design(load_config("sun2013"))
    d_half = load_or_design(half_cfg)
    H = d_full.H
    assert d_half.H[0, 0] == pytest.approx(H[0, 0] + H[1, 0], rel=1e-12)  # front, z
    assert d_half.H[1, 1] == pytest.approx(H[2, 1] + H[3, 1], rel=1e-12)  # rear, theta
    y_F = H[0, 3] + H[0, 4] + H[1, 3] + H[1, 4]
    assert d_half.H[0, 2] == pytest.approx(y_F, rel=1e-12)  # front force on front wheels
    y_R_dot = H[2, 12] + H[2, 13] + H[3, 12] + H[3, 13]
    assert d_half.H[1, 7] == pytest.approx(y_R_dot, rel=1e-12)  # rear force on rear rates
    P = d_full.P
    assert d_half.P[2, 3] == pytest.approx(P[3:5, 5:7].sum(), rel=1e-12)  # y_F, y_R
    assert d_half.certified and d_half.max_real_eig < 0 and d_half.model == "half"
    assert d_half.force_limit == half_cfg.design.force_limit


def test_full_car_source_needs_a_half_car():
    cfg = load_config("sun2013", overrides={"design.source": "full-car"})
    with pytest.raises(ConfigError, match="applies to a half car"):
        load_or_design(cfg)
    with pytest.raises(ConfigError, match="half car"):
        project_to_half_car(load_or_design(load_config("sun2013")), load_config("sun2013"))


def test_quarter_car_is_a_quarter_of_the_body_on_the_front_left_corner():
    full, quarter = load_config("sun2013"), load_config("sun2013-quarter")
    assert quarter.vehicle.M == full.vehicle.M / 4
    for name in ("m_u", "k_s", "b_s", "k_t"):
        assert getattr(quarter.vehicle, name) == (getattr(full.vehicle, name)[0],), name
    assert quarter.actuator == full.actuator
    assert quarter.controller == full.controller
    assert quarter.design == full.design


def test_a_projected_half_car_design_has_its_own_key():
    """The half car's projected design is not its own LMI design: their keys differ (and the
    own design's key is what it was before projections existed)."""
    from ridelab.synthesis import load_or_design

    half = load_config("sun2013-half")
    own = load_config("sun2013-half", {"design.source": "own"})
    projected, solved = load_or_design(half), load_or_design(own)
    assert projected.key != solved.key
    assert projected.request.projected_from == load_or_design(load_config("sun2013")).key
    assert solved.request.projected_from is None
    assert "projected_from" not in solved.request.inputs()
