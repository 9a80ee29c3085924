"""Environments on a car with plant elements (issue 26, item 2): unilateral tyres and bump /
rebound stops, stepped by the engine's own kernel, so an episode is what ``simulate`` runs.

The references are independent of the env's bookkeeping: ``simulate`` replaying the
episode's forces (its own driver, output pass and metrics), the vehicles layer's
``plant_elements(car).residual`` and ``sensor_set(...).measure`` in numpy, and Gymnasium's
``SyncVectorEnv`` over single envs."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from ridelab.config import load_config
from ridelab.envs import SuspensionEnv, evaluate
from ridelab.sensors import sensor_set
from ridelab.vehicles import build_vehicle, plant_elements

# stops at 60 mm of either travel (y_max is 80 mm): on class F a random policy rides on them
# about half the time and flies a wheel most of it (measured 0.49 / 0.63 on seed 0)
ELEMENTS = {"vehicle.tyre": "unilateral", "vehicle.bump_stop": 0.06,
            "vehicle.rebound_stop": 0.06}  # fmt: skip
ROUGH = {"road_class": "F", "episode_s": 2.0}


def _cfg(model: str = "sun2013-quarter"):
    return load_config(model, ELEMENTS)


@pytest.mark.parametrize("actuation", ["force", "arc"])
def test_an_episode_on_tyres_and_stops_is_what_simulate_runs(actuation):
    """evaluate replays each episode through simulate on the nonlinear car: the car's state
    at every control instant equals the env's (the same kernel: measured 0), and the env's
    own running a_w -- its reward's comfort term, the stops' forces on the body included --
    equals simulate's ISO 2631-1 a_w (measured 5e-14); the elements really acted."""
    rng = np.random.default_rng(0)
    df = evaluate(lambda obs: rng.uniform(-1.0, 1.0, 1), "ridelab/QuarterCar-v0", episodes=2,
                  config=_cfg(), actuation=actuation, **ROUGH)  # fmt: skip
    assert (df["replay_rel_err"] < 1e-12).all()
    np.testing.assert_allclose(df["a_w_env"], df["comfort.seats.cg.a_w"], rtol=1e-9)
    assert (df["suspension.stop_contact_fraction"] > 0.2).all()
    assert (df["sim.limits.lift_off.time_fraction"] > 0.2).all()
    assert not df["terminated"].any()  # stops hold the travel: no termination by default
    # and the elements changed the ride: the linear car under the same actions differs
    rng = np.random.default_rng(0)
    lin = evaluate(lambda obs: rng.uniform(-1.0, 1.0, 1), "ridelab/QuarterCar-v0", episodes=1,
                   actuation=actuation, terminate_on_travel=False, **ROUGH)  # fmt: skip
    assert abs(lin["a_w_env"][0] / df["a_w_env"][0] - 1.0) > 0.01  # measured 0.04


def test_the_full_car_on_elements_replays_too():
    rng = np.random.default_rng(3)
    df = evaluate(lambda obs: rng.uniform(-1.0, 1.0, 4), "ridelab/FullCar-v0", episodes=1,
                  config=_cfg("sun2013"), road_class="F", episode_s=1.0)  # fmt: skip
    assert df["replay_rel_err"][0] < 1e-12
    assert df["a_w_env"][0] == pytest.approx(df["comfort.seats.cg.a_w"][0], rel=1e-9)
    assert df["suspension.stop_contact_fraction"][0] > 0.05


def test_accelerometers_feel_the_stops_as_the_sensor_model_says():
    """The observation of a body and a wheel accelerometer against the sensors layer's
    measure() with the plant elements' forces from the vehicles layer (numpy, not the
    kernel), at every control instant of an episode that rides on a stop."""
    cfg = _cfg()
    car = build_vehicle(cfg)
    pe = plant_elements(car)
    sens = sensor_set(car, ["z_acc", "y1_acc"])
    env = SuspensionEnv(cfg, sensors=["z_acc", "y1_acc"], **ROUGH)
    obs, _ = env.reset(seed=0)
    engaged = 0
    for k in range(150):
        cars = env._car.cars
        x, w, F = cars.S[0, : car.n_states], cars.W[0, cars.K[0]], cars.hv[0]
        p = pe.residual(x, w)
        expect = sens.measure(x, F, w, p)
        np.testing.assert_allclose(obs, expect, rtol=1e-5, atol=1e-4)  # float32 obs
        engaged += int(np.any(p[car.n_corners :] != 0.0))
        obs, *_ = env.step(np.array([np.sin(k / 3.0)], np.float32))
    assert engaged > 20  # the stop's force was in the measurement, not zero throughout


@pytest.mark.parametrize("actuation", ["force", "arc"])
def test_vector_env_on_elements_equals_sync_single_envs(actuation):
    n = 3
    kw = {"config": _cfg(), "actuation": actuation, "road_class": "F", "episode_s": 0.2}
    vec = gym.make_vec("ridelab/QuarterCar-v0", num_envs=n,
                       vectorization_mode="vector_entry_point", **kw)  # fmt: skip
    sync = gym.make_vec("ridelab/QuarterCar-v0", num_envs=n, vectorization_mode="sync", **kw)
    np.testing.assert_array_equal(vec.reset(seed=2)[0], sync.reset(seed=2)[0])
    rng = np.random.default_rng(1)
    lifted = 0
    for _ in range(50):  # 20 steps an episode: two autoresets per sub-env
        a = rng.uniform(-1.0, 1.0, (n, 1)).astype(np.float32)
        s1, s2 = vec.step(a), sync.step(a)
        for x, y in zip(s1[:4], s2[:4], strict=True):
            np.testing.assert_array_equal(x, y)
        assert s1[4].keys() == s2[4].keys()  # (none on a step where every sub-env resets)
        for key in s1[4]:
            np.testing.assert_array_equal(s1[4][key], s2[4][key])
        lifted += int(np.sum(s1[4].get("lift_off", 0)))
    assert lifted > 10


def test_a_flying_wheel_carries_no_load_in_the_tyre_term():
    """With a unilateral tyre the tyre term counts a wheel off the road as (-1)^2, not the
    linear tyre's pull k_t (y - w) / W0 (185 on the last period of this episode before
    the fix): a period spent wholly in the air scores exactly 1; the lift term charges
    the flight."""
    env = SuspensionEnv(_cfg(), **ROUGH)
    env.reset(seed=0)
    flights = []
    for k in range(200):
        *_, info = env.step(np.array([np.sin(k / 3.0)], np.float32))
        if info["lift_off"]:
            flights.append(info["tyre2"])
    assert len(flights) > 50
    assert sum(abs(t - 1.0) < 1e-12 for t in flights) >= 3


def test_domain_randomisation_that_can_draw_elements_uses_the_engine():
    tyres = {"vehicle.tyre": {"choice": ["linear", "unilateral"]}}
    env = SuspensionEnv("sun2013-quarter", episode_s=0.2, randomize=tyres)
    assert env.spec_.engine_stepped
    kinds = set()
    for seed in range(6):
        env.reset(seed=seed)
        kinds.add(env.episode_config.vehicle.tyre)
        env.step(np.zeros(1, np.float32))
    assert kinds == {"linear", "unilateral"}
    assert not SuspensionEnv("sun2013-quarter", episode_s=0.2).spec_.engine_stepped


def test_travel_termination_follows_the_stops_unless_asked():
    assert SuspensionEnv(_cfg(), episode_s=0.2).spec_.terminate_on_travel is False
    assert SuspensionEnv("sun2013-quarter", episode_s=0.2).spec_.terminate_on_travel is True
    env = SuspensionEnv(_cfg(), terminate_on_travel=True, episode_s=0.2)
    assert env.spec_.terminate_on_travel is True


def test_probes_keep_their_order_on_a_car_with_stops():
    """The reward on the car with tyres and stops (no termination on travel): passive about
    -1 per second, a mild skyhook better, slamming and bang-bang far worse."""
    env = SuspensionEnv(_cfg(), sensors=["zc1_dot"], episode_s=3.0)
    lim = env.spec_.force_limit

    def run(policy):
        out = []
        for seed in (1, 2, 3):
            obs, _ = env.reset(seed=seed)
            total = 0.0
            for k in range(300):
                obs, r, term, _, _ = env.step(policy(obs, k))
                total += r
                assert not term
            out.append(total)
        return np.array(out)

    zero = run(lambda o, k: np.zeros(1, np.float32))
    sky = run(lambda o, k: np.clip([-1000.0 * o[0] / lim], -1, 1).astype(np.float32))
    slam = run(lambda o, k: np.ones(1, np.float32))
    bang = run(lambda o, k: np.array([1.0 if (k // 5) % 2 else -1.0], np.float32))
    assert np.all(np.abs(zero / 3.0 + 1.0) < 0.25)
    assert np.all(sky > zero)
    assert np.all(slam < 5 * zero) and np.all(bang < 5 * zero)


def test_the_real_car_with_arc_replays_at_simulates_steps():
    """sun2013-real with ARC: tyres, stops and a spool lag, so the valve inversion is not
    exact and the env integrates each 1 ms physics step in 10 (as simulate does: its dt is
    0.1 ms); the episode replays to round-off and the env's a_w is simulate's."""
    rng = np.random.default_rng(0)
    df = evaluate(lambda obs: rng.uniform(-0.5, 0.5, 4), "ridelab/FullCar-v0", episodes=1,
                  config="sun2013-real", actuation="arc", episode_s=1.0)  # fmt: skip
    assert df["sim.dt"][0] == pytest.approx(1e-4)
    assert df["replay_rel_err"][0] < 1e-12
    assert df["a_w_env"][0] == pytest.approx(df["comfort.seats.cg.a_w"][0], rel=1e-9)
    assert SuspensionEnv("sun2013-real", actuation="arc", episode_s=0.1)._car.q == 10
    assert SuspensionEnv("sun2013", actuation="arc", episode_s=0.1)._car.q == 1
