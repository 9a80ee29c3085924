"""What an env id and its keywords build (issue 26, item 5 in part): the id pins its car,
``overrides=`` reaches the car's parameters, ``render_mode`` is Gymnasium's keyword, and
``spec.max_episode_steps`` says how long an episode is."""

from __future__ import annotations

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

import ridelab.envs  # noqa: E402, F401  (registers the ids)
from ridelab.errors import ConfigError  # noqa: E402


@pytest.mark.parametrize(
    ("env_id", "config", "fragment"),
    [
        ("ridelab/QuarterCar-v0", "sun2013", "drives a quarter car; config 'sun2013' is a full"),
        ("ridelab/FullCar-v0", "sun2013-half", "drives a full car; config 'sun2013-half'"),
        ("ridelab/HalfCar-v0", "sun2013-quarter", "drives a half car"),
    ],
)
def test_an_id_refuses_a_config_of_another_car(env_id, config, fragment):
    with pytest.raises(ConfigError, match=fragment):
        gym.make(env_id, config=config)
    with pytest.raises(ConfigError, match=fragment):
        gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point", config=config)


def test_an_id_takes_a_config_of_its_own_car():
    from ridelab.config import load_config

    heavy = load_config("sun2013", {"vehicle.M": 1400.0})
    env = gym.make("ridelab/FullCar-v0", config=heavy, episode_s=0.2)
    assert env.unwrapped.spec_.config.vehicle.M == 1400.0
    assert env.reset(seed=0)[0].shape == (14,)


def test_overrides_reach_the_car_and_are_checked():
    env = gym.make("ridelab/QuarterCar-v0", overrides={"vehicle.M": 400.0}, episode_s=0.5)
    assert env.unwrapped.spec_.config.vehicle.M == 400.0
    light = gym.make("ridelab/QuarterCar-v0", episode_s=0.5)
    # the heavier body on the same road and the same zero force moves differently
    a = [env.reset(seed=3)[0]] + [env.step(np.zeros(1, np.float32))[0] for _ in range(30)]
    b = [light.reset(seed=3)[0]] + [light.step(np.zeros(1, np.float32))[0] for _ in range(30)]
    assert not np.allclose(np.array(a), np.array(b))
    with pytest.raises(ConfigError, match=r"vehicle\.MM"):
        gym.make("ridelab/QuarterCar-v0", overrides={"vehicle.MM": 400.0})
    with pytest.raises(ConfigError, match="overrides must be a mapping"):
        gym.make("ridelab/QuarterCar-v0", overrides=["vehicle.M=400"])


@pytest.mark.filterwarnings("ignore:.*not in the possible render_modes")  # gymnasium's, first
def test_render_mode_is_gymnasiums_keyword():
    env = gym.make("ridelab/QuarterCar-v0", render_mode=None, episode_s=0.2)
    assert env.unwrapped.render_mode is None
    with pytest.raises(ConfigError, match=r"render_mode .rgb_array.: .* do not draw yet"):
        gym.make("ridelab/QuarterCar-v0", render_mode="rgb_array")


def test_spec_says_how_long_an_episode_is():
    env = gym.make("ridelab/QuarterCar-v0", episode_s=2.0, control_rate=50.0)
    env.reset(seed=0)
    assert env.spec.max_episode_steps == 100
    steps = 0
    while True:
        _, _, term, trunc, _ = env.step(np.zeros(1, np.float32))
        steps += 1
        if term or trunc:
            break
    assert steps == 100 and trunc
