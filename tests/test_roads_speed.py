"""Speed profiles (issue 26, item 5): a road driven at a speed that varies with time is the
same road in space. The references are closed forms and roads built at a constant speed."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

import ridelab
from ridelab.config import load_config
from ridelab.errors import RoadError
from ridelab.roads import SpeedProfile, VaryingSpeedRoad, make_road
from ridelab.vehicles import build_vehicle

CAR = build_vehicle(load_config("sun2013"))  # V = 20 m/s, wheelbase a + b
PROFILE = [[0.0, 5.0], [2.0, 30.0], [3.0, 30.0], [4.0, 0.0], [5.0, 0.0], [6.0, 10.0]]


def test_distance_is_the_integral_of_the_speed_and_time_at_its_inverse():
    sp = SpeedProfile(PROFILE)
    t = np.linspace(0.0, 8.0, 81)
    ref = [quad(lambda s: float(sp.speed(np.array([s]))[0]), 0.0, ti,
                points=[p[0] for p in PROFILE if p[0] < ti] or None, epsabs=1e-12)[0]
           for ti in t]  # fmt: skip
    np.testing.assert_allclose(sp.distance(t), ref, rtol=1e-12, atol=1e-10)
    moving = sp.speed(t) > 0
    np.testing.assert_allclose(sp.time_at(sp.distance(t))[moving], t[moving], atol=1e-9)
    # standing between 4 and 5 s: the first time the distance is reached is 4 s
    assert sp.time_at(sp.distance(np.array([4.5])))[0] == pytest.approx(4.0)
    # after the last point the speed is held: 10 m/s from 6 s on
    assert sp.distance(np.array([7.0]))[0] - sp.distance(np.array([6.0]))[0] == pytest.approx(10)


def test_a_constant_speed_is_the_road_built_at_that_speed():
    """At 10 m/s the bump (1 s = 20 m after the start, 0.25 s = 5 m long at the car's 20 m/s)
    is met at 2 s and lasts 0.5 s, the rear wheels 0.26 s behind: the bump of a car built
    at 10 m/s with start 2 s and length 5 m, to the bit, slopes included."""
    car10 = build_vehicle(load_config("sun2013", {"vehicle.V": 10.0}))
    t = np.linspace(0.0, 5.0, 5001)
    warped = make_road("bump", CAR, speed_profile=[[0.0, 10.0]])
    ref = make_road("bump", car10, start=2.0, length=5.0)
    np.testing.assert_array_equal(warped.displacement(t), ref.displacement(t))
    np.testing.assert_allclose(warped.velocity(t), ref.velocity(t), rtol=1e-14, atol=1e-15)
    assert warped.start == pytest.approx(2.0)
    np.testing.assert_allclose(sorted(warped.breakpoints)[1:], sorted(ref.breakpoints), atol=1e-12)


def test_the_rear_wheels_meet_the_road_a_wheelbase_later_in_metres():
    """Accelerating, the rear wheel at t sees what the front wheel saw when the car was a
    wheelbase back: rear(t) = front(t_b) with x(t_b) = x(t) - (a + b), whatever the speed."""
    road = make_road("random", CAR, t_end=6.0, dt=1e-3, road_class="D", seed=3,
                     speed_profile=PROFILE[:3])  # fmt: skip
    sp = road.profile
    L = CAR.params.a + CAR.params.b
    t = np.linspace(1.0, 3.0, 400)
    tb = sp.time_at(sp.distance(t) - L)
    front, rear = road.displacement(tb), road.displacement(t)
    # corner order: front left, front right, rear left, rear right (same tracks: 0/2, 1/3)
    np.testing.assert_allclose(rear[:, 2:], front[:, :2], atol=1e-12)


def test_the_same_speed_is_the_same_road():
    base = make_road("random", CAR, t_end=3.0, dt=1e-3, road_class="C", seed=1)
    same = make_road("random", CAR, t_end=3.0, dt=1e-3, road_class="C", seed=1,
                     speed_profile=[[0.0, 20.0]])  # fmt: skip
    t = np.linspace(0.0, 3.0, 3001)
    np.testing.assert_array_equal(same.displacement(t), base.displacement(t))
    assert same.describe() == {**base.describe(), "speed_profile": [[0.0, 20.0]]}


def test_the_velocity_is_the_chain_rule_of_the_displacement():
    road = make_road("bump", CAR, speed_profile=PROFILE[:3], start=0.5)
    t = np.linspace(0.0, 3.0, 300001)
    fd = np.gradient(road.displacement(t), t, axis=0)
    smooth = np.ones(len(t), dtype=bool)  # away from the kinks
    for b in road.breakpoints:
        smooth &= np.abs(t - b) > 1e-3
    # central differences at 10 us: their own error is ~1e-8 m/s away from the kinks (2e-6
    # measured with them); a missing chain-rule factor v/V is off by ~0.1 m/s here
    np.testing.assert_allclose(road.velocity(t)[smooth], fd[smooth], atol=2e-4)


def test_simulate_runs_a_speed_profile_on_both_engines():
    """The fast engine and the scipy reference (which restarts at the warped road's
    breakpoints) agree on a bump met while braking, to the engines' stated 1e-6 of peak.
    Braking puts the bump's edges between the steps' nodes (at 0.6947 s ...), where the
    fast engine's step across a curvature kink costs it 1.7e-6 at 1 ms -- as much as a
    plain bump started at 0.8003 s (1.6e-6, measured): so 0.25 ms here (4e-8)."""
    road = make_road("bump", CAR, speed_profile=[[0.0, 25.0], [3.0, 8.0]], start=0.8)
    fast = ridelab.simulate("sun2013", "passive", road, t_end=3.0, dt=2.5e-4, output_dt=1e-3)
    ref = ridelab.simulate("sun2013", "passive", road, t_end=3.0, method="scipy")
    peak = np.max(np.abs(ref.x), axis=0)
    assert np.all(np.abs(fast.x - ref.x) <= 1e-6 * np.maximum(peak, 1e-9) + 1e-12)


@pytest.mark.parametrize(
    ("points", "match"),
    [
        ([[1.0, 10.0]], "must start at t = 0 s"),
        ([[0.0, 10.0], [0.0, 12.0]], "times must increase"),
        ([[0.0, -1.0]], "speeds must be finite and >= 0"),
        ([[0.0, float("nan")]], "speeds must be finite"),
        ([], "got no points"),
        ("fast", "list of \\[t, v\\] points"),
        ([[0.0, 10.0, 3.0]], "got the point"),
        ([[0.0, "ten"]], "got the point"),
        ([[True, 10.0]], "got the point"),
    ],
)
def test_bad_profiles_are_one_line_road_errors(points, match):
    with pytest.raises(RoadError, match=match):
        make_road("bump", CAR, speed_profile=points)


def test_a_varying_speed_road_needs_a_positive_own_speed():
    with pytest.raises(RoadError, match="own speed V must be > 0"):
        VaryingSpeedRoad(make_road("bump", CAR), 0.0, [[0.0, 10.0]])
