"""Gymnasium environments: Gymnasium's own checker, determinism, agreement with
``simulate``, the batched vector env against independent single envs, the reward terms."""

from __future__ import annotations

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

from env_probes import skyhook_episode  # noqa: E402
from ridelab.controllers import SampledController  # noqa: E402
from ridelab.envs import ENV_IDS, SuspensionEnv, evaluate  # noqa: E402
from ridelab.errors import ConfigError  # noqa: E402
from ridelab.sensors import SensorNoise  # noqa: E402
from ridelab.simulation import simulate  # noqa: E402

pytestmark = pytest.mark.filterwarnings("ignore:.*Box observation space.*:UserWarning")


@pytest.mark.parametrize("actuation", ["force", "arc", "backstepping"])
@pytest.mark.parametrize("env_id", list(ENV_IDS))
def test_gymnasium_check_env_passes(env_id, actuation):
    env = gym.make(env_id, actuation=actuation, episode_s=0.5)
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs) and obs.dtype == np.float32
    obs, r, _, _, info = env.step(env.action_space.sample())
    assert env.observation_space.contains(obs) and np.isfinite(r)
    assert {"aw2", "travel2", "tyre2", "power", "action_rate2"} <= set(info)


def _rollout(env, seed, n=60):
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = [obs]
    rewards = []
    for _ in range(n):
        obs, r, term, trunc, _ = env.step(rng.uniform(-0.3, 0.3, env.action_space.shape))
        out.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(out), np.array(rewards)


@pytest.mark.parametrize("actuation", ["force", "arc"])
def test_same_seed_same_episode_and_other_seeds_differ(actuation):
    kw = {"actuation": actuation, "episode_s": 1.0, "randomize": {
        "road_class": ["B", "C", "D"], "vehicle.V": {"uniform": [15.0, 25.0]}}}  # fmt: skip
    a = _rollout(gym.make("ridelab/HalfCar-v0", **kw), 3)
    b = _rollout(gym.make("ridelab/HalfCar-v0", **kw), 3)
    c = _rollout(gym.make("ridelab/HalfCar-v0", **kw), 4)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert not np.array_equal(a[0], c[0])


def test_skyhook_policy_in_the_env_equals_simulate():
    """The sampled skyhook run through the env as a policy, and the same law given to
    simulate on the env's road: the same discretisation and arithmetic, so the trajectories
    agree to round-off (1e-12 of peak) and the carried Wk filter's episode a_w equals the
    comfort a_w of simulate's metrics (1e-9: the same filter on the same samples). The env
    observes in float32, so simulate's law rounds its measurement the same way."""
    sensors = ["zc1_dot", "zc2_dot", "zc3_dot", "zc4_dot"]
    env = SuspensionEnv("sun2013", sensors=sensors, episode_s=3.0, road_class="D")
    xs, info, sky = skyhook_episode(env, seed=11)
    res = simulate("sun2013", sky, env.road, t_end=3.0)
    ref = res.x[::10]
    assert len(ref) == len(xs)
    err = np.max(np.abs(xs - ref)) / np.max(np.abs(ref))
    assert err < 1e-12, err
    a_w = res.metrics["comfort"]["seats"]["cg"]["a_w"]
    assert info["episode_a_w"] == pytest.approx(a_w, rel=1e-9)
    # and the env's force is the held command the law computed from the same measurement
    np.testing.assert_allclose(env._car.hv[0], res.f[-1], rtol=1e-12)


def test_vector_env_equals_independent_single_envs_with_autoreset():
    n, kw = 3, {"episode_s": 0.2, "randomize": {"vehicle.M": {"uniform": [1100.0, 1300.0]}}}
    vec = gym.make_vec("ridelab/FullCar-v0", num_envs=n, vectorization_mode="vector_entry_point",
                       **kw)  # fmt: skip
    sync = gym.make_vec("ridelab/FullCar-v0", num_envs=n, vectorization_mode="sync", **kw)
    o1, _ = vec.reset(seed=7)
    o2, _ = sync.reset(seed=7)
    np.testing.assert_array_equal(o1, o2)
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(50):  # 20 steps an episode: two autoresets per sub-env
        a = rng.uniform(-1, 1, (n, 4)).astype(np.float32)
        s1, s2 = vec.step(a), sync.step(a)
        for x, y in zip(s1[:4], s2[:4], strict=True):
            np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-12)
        ends += int(np.sum(s1[2] | s1[3]))
    assert ends == 2 * n


def test_vector_env_compiles_first_in_a_fresh_process_and_apart_from_the_single(tmp_path):
    """In a fresh numba cache, the threaded kernels compiled before anything else (no single
    env before them): numba's parfor lowering once typed the bare prange index as float64
    there and refused to index with it, so a user whose first env was a SuspensionVectorEnv
    got a TypingError, while the suite, which builds single envs first, passed. And numba
    files a cached function under its qualified name and line, not its flags: the threaded
    kernel and the serial single-env one, compiled from one function, shared one cache
    entry, so a process that loaded it got whichever was written last and the vector env
    ran its cars one after the other (measured: as slow threaded as serial). Each variant
    must have its own entry."""
    import os
    import subprocess
    import sys

    code = ("import numpy as np; from ridelab.envs import SuspensionEnv, SuspensionVectorEnv\n"
            "v = SuspensionVectorEnv(2, 'sun2013-quarter', episode_s=0.1)\n"
            "v.reset(seed=0); print(v.step(np.zeros((2, 1), np.float32))[1].shape)\n"
            "e = SuspensionEnv('sun2013-quarter', episode_s=0.1); e.reset(seed=0)\n"
            "e.step(np.zeros(1, np.float32))\n")  # fmt: skip
    cache = tmp_path / "numba"
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                          text=True, timeout=900)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.split() == ["(2,)"]
    names = {p.name.split("-")[0] for p in cache.rglob("*.nbi")}
    for kernel in ("_kernel.step_car", "_kernel.step_cars"):
        assert kernel in names, sorted(n for n in names if "step" in n)
    # the force-loop kernels' variants are told apart the same way (the cache file's name
    # is the compiled function's qualified name; compiling them fresh here would double
    # the test's minute)
    from ridelab.envs import _engine_kernel as EG

    assert EG.step_engine_car.py_func.__qualname__ == "step_engine_car"
    assert EG.step_engine_cars.py_func.__qualname__ == "step_engine_cars"


@pytest.mark.parametrize("actuation", ["arc", "backstepping"])
def test_vector_env_drives_force_loops_as_independent_single_envs(actuation):
    """The vector env with the paper's force loop on every car: each sub-env equals a
    single env of the same seed, step for step (the same kernel and arithmetic per car),
    through autoresets and with the plant's supply pressure randomised per episode."""
    n = 3
    # the normalised adaptation moves theta_hat (the paper's r = 10 m^-10 leaves it still)
    kw = {"actuation": actuation, "episode_s": 0.2,
          "randomize": {"actuator.Ps": {"uniform": [4.5e6, 5.5e6]}},
          "overrides": {"controller.adaptation": "normalised"}}  # fmt: skip
    vec = gym.make_vec("ridelab/QuarterCar-v0", num_envs=n,
                       vectorization_mode="vector_entry_point", **kw)  # fmt: skip
    sync = gym.make_vec("ridelab/QuarterCar-v0", num_envs=n, vectorization_mode="sync", **kw)
    np.testing.assert_array_equal(vec.reset(seed=5)[0], sync.reset(seed=5)[0])
    from ridelab.simulation._engine import RELIN_TOL

    rng = np.random.default_rng(1)
    batch = vec.unwrapped._batch
    ends, drift = 0, 0.0
    theta0 = batch.controller.gains.theta0
    for _ in range(50):  # 20 steps an episode: two autoresets per sub-env
        a = rng.uniform(-0.3, 0.3, (n, 1)).astype(np.float32)
        s1, s2 = vec.step(a), sync.step(a)
        for x, y in zip(s1[:4], s2[:4], strict=True):
            np.testing.assert_array_equal(x, y)
        assert s1[4].keys() == s2[4].keys()
        for key in s1[4]:
            np.testing.assert_array_equal(s1[4][key], s2[4][key])
        ends += int(np.sum(s1[2] | s1[3]))
        drift = max(drift, float(np.max(np.abs(batch.cars.TH[:, 0] / theta0 - 1.0))))
    assert ends >= 2 * n  # every sub-env restarted (an episode may also end early)
    assert len({float(hyd.params.Ps) for _, hyd in batch.plants}) == n  # randomised plants
    # ARC's theta_hat left the re-linearisation band (measured: 60 %): the compiled batch
    # stopped those cars for their loops to be re-formed and went on, and still equals the
    # single envs; backstepping (the exact model) does not adapt
    if actuation == "arc":
        assert drift > 3 * RELIN_TOL
    else:
        assert drift == 0.0


def test_raw_reward_is_the_documented_combination_of_the_info_terms():
    w = {"comfort": 1.0, "travel": 2.0, "tyre": 3.0, "power": 0.5, "rate": 0.25, "lift": 0.0,
         "normalize": False}  # fmt: skip
    env = gym.make("ridelab/QuarterCar-v0", reward=w, episode_s=1.0)
    env.reset(seed=2)
    for a in (0.2, -0.4, 0.1):
        _, r, _, _, i = env.step(np.array([a], dtype=np.float32))
        expect = -(w["comfort"] * i["aw2"] + w["travel"] * i["travel2"] + w["tyre"] * i["tyre2"]
                   + w["power"] * i["power"] / 1e3 + w["rate"] * i["action_rate2"])  # fmt: skip
        assert r == pytest.approx(expect, rel=1e-12)
    # the last action moved from -0.4 to 0.1 (one corner): the squared change of the scaled
    # action, derived here rather than read back from the env
    assert i["action_rate2"] == pytest.approx((0.1 - (-0.4)) ** 2)


def test_normalised_reward_divides_by_the_passive_cars_means():
    """The default reward: each term over the passive car's mean of it, measured here
    through the env's public info (zero force, 20 s on seeds 0-2, as the env does), per
    second of the period; passive then scores about -1 per second."""
    from ridelab.envs._make import passive_scales

    w = {"comfort": 1.0, "travel": 2.0, "tyre": 3.0, "rate": 0.25}
    env = gym.make("ridelab/QuarterCar-v0", reward=w, episode_s=1.0)
    probe = gym.make("ridelab/QuarterCar-v0", episode_s=20.0, terminate_on_travel=False)
    sums, n = np.zeros(3), 0
    for seed in (0, 1, 2):
        probe.reset(seed=seed)
        done = False
        while not done:
            _, _, term, trunc, i = probe.step(np.zeros(1, np.float32))
            sums += (i["aw2"], i["travel2"], i["tyre2"])
            n, done = n + 1, term or trunc
    scales = sums / n
    np.testing.assert_allclose(passive_scales(env.unwrapped.spec_), scales, rtol=1e-12)
    env.reset(seed=2)
    dt, total = 0.01, 1.0 + 2.0 + 3.0
    for a in (0.2, -0.4, 0.1):
        _, r, _, _, i = env.step(np.array([a], dtype=np.float32))
        expect = -dt * ((i["aw2"] / scales[0] + 2 * i["travel2"] / scales[1]
                         + 3 * i["tyre2"] / scales[2]) / total
                        + 0.25 * i["action_rate2"] + 10.0 * i["lift_off"])  # fmt: skip
        assert r == pytest.approx(expect, rel=1e-12)


def test_sensor_noise_and_preview_in_the_observation():
    env = gym.make("ridelab/QuarterCar-v0", sensors=["s1", "zc1_acc"], preview=3,
                   noise=SensorNoise(std={"zc1_acc": 0.3}), episode_s=1.0)  # fmt: skip
    obs, _ = env.reset(seed=1)
    assert obs.shape == (2 + 3,)
    road = env.unwrapped._car.W[0]
    np.testing.assert_allclose(obs[2:], road[[10, 20, 30], 0].astype(np.float32))  # 10 ms ahead
    clean = gym.make("ridelab/QuarterCar-v0", sensors=["s1", "zc1_acc"], preview=3,
                     episode_s=1.0)  # fmt: skip
    clean.reset(seed=1)  # the same road: its seed is drawn before any noise
    zero = np.zeros(1, np.float32)
    diff = np.array([env.step(zero)[0] - clean.step(zero)[0] for _ in range(100)])
    assert np.all(diff[:, 0] == 0) and np.all(diff[:, 2:] == 0)  # s1 and the preview: clean
    assert abs(np.std(diff[:, 1]) / 0.3 - 1) < 0.2  # 100 draws: std within 20 %


def test_bad_env_options_are_one_line_errors():
    with pytest.raises(ConfigError, match="actuation must be one of"):
        SuspensionEnv(actuation="valve")
    with pytest.raises(ConfigError, match="whole multiple of control_rate"):
        SuspensionEnv(control_rate=300.0)
    with pytest.raises(ConfigError, match="unknown sensor"):
        SuspensionEnv(sensors=["z_jerk"])
    with pytest.raises(Exception, match=r"vehicle\.Q"):
        SuspensionEnv(randomize={"vehicle.Q": {"uniform": [0, 1]}})


def test_evaluate_compares_policies_on_the_same_metrics():
    sensors = ["zc1_dot", "zc2_dot", "zc3_dot", "zc4_dot"]
    table = evaluate("skyhook", "ridelab/FullCar-v0", episodes=2, seed=0, sensors=sensors,
                     episode_s=2.0)  # fmt: skip
    passive = evaluate(lambda obs: np.zeros(4), "ridelab/FullCar-v0", episodes=2, seed=0,
                       sensors=sensors, episode_s=2.0)  # fmt: skip
    assert list(table["seed"]) == [0, 1]
    # the replay through simulate gives the env's own a_w: the same scenario, the same numbers
    np.testing.assert_allclose(table["a_w_env"], table["comfort.seats.cg.a_w"], rtol=1e-9)
    assert np.all(table["rms.z_acc"] < passive["rms.z_acc"])


@pytest.mark.parametrize("delay", [0.0, 3e-3])
def test_actuation_delay_equals_simulate_with_the_same_delay(delay):
    """A delayed policy in the env and a SampledController with the same delay in
    simulate: the same held-force sequence, so the same trajectory (round-off)."""
    sensors = ["zc1_dot", "zc2_dot", "zc3_dot", "zc4_dot"]
    env = SuspensionEnv("sun2013", sensors=sensors, episode_s=2.0, road_class="D", delay=delay)
    c, limit = 2500.0, env.spec_.force_limit

    class Sky(SampledController):
        def step(self, t, y, state):
            return -c * y.astype(np.float32).astype(float), state

    obs, _ = env.reset(seed=5)
    xs = [env._car.S[0, :14].copy()]
    while True:
        obs, _, term, trunc, _ = env.step(-c * obs.astype(float) / limit)
        xs.append(env._car.S[0, :14].copy())
        if term or trunc:
            break
    res = simulate("sun2013", Sky(100.0, sensors, 4, delay=delay), env.road, t_end=2.0)
    ref = res.x[::10]
    assert np.max(np.abs(np.array(xs) - ref)) / np.max(np.abs(ref)) < 1e-12
    with pytest.raises(ConfigError, match="delay must be"):
        SuspensionEnv(delay=0.02)  # more than one 10 ms control period
