"""``evaluate`` replays the episode the policy ran (issue 22): its ``simulate`` metrics are
those of the env's own episode, with the actuation delay, sensor noise and sensor lag on.

The env keeps its own account of the episode in its compiled kernel (the ISO 2631-1 Wk
filter at the CG run step by step, the travel and tyre-load terms of every physics sample);
``simulate`` computes the replay's metrics from its output arrays with scipy. The two are
compared here on the same episode, run in the test through the env's own ``step``.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("gymnasium")

from ridelab.envs import SuspensionEnv, evaluate
from ridelab.errors import ConfigError, SimulationError
from ridelab.sensors import SensorNoise

pytestmark = pytest.mark.filterwarnings("ignore:.*Box observation space.*:UserWarning")

SENSORS = ["zc1_dot", "zc2_dot", "zc3_dot", "zc4_dot"]  # m/s, the corners' body velocities
C_SKY = 2500.0  # N s/m, skyhook gain: a policy that reacts to what it observes
SEED = 3
# m/s noise and bias on the velocities, 3 ms first-order lag: the policy's forces then
# depend on the env's noise draws and lag states, which the replay must not re-draw
NOISE = SensorNoise(std=0.02, bias=0.005, tau=3e-3)
BASE = {"sensors": SENSORS, "episode_s": 2.0, "road_class": "D"}


def _skyhook(limit: float):
    def policy(obs: np.ndarray) -> np.ndarray:  # float64: the env rounds it to float32
        return np.clip(-C_SKY * np.asarray(obs, dtype=float) / limit, -1.0, 1.0)

    return policy


def _env_episode(kw: dict) -> dict[str, float]:
    """The env's own account of one skyhook episode: its a_w, the largest travel ratio, and
    the tyre-load term averaged over the same physics samples the kernel averaged."""
    env = SuspensionEnv("sun2013", **kw)
    policy = _skyhook(env.spec_.force_limit)
    obs, _ = env.reset(seed=SEED)
    travel_max, tyre2_sum, samples, n_sub = 0.0, 0.0, 0, env.spec_.n_sub
    while True:
        # as evaluate (and a Gymnasium agent) hands it over: in the float32 action space
        obs, _, terminated, truncated, info = env.step(policy(obs).astype(np.float32))
        done = terminated or truncated
        n = n_sub + (1 if done else 0)  # the last period also samples the final state
        tyre2_sum += info["tyre2"] * n
        samples += n
        travel_max = max(travel_max, info["travel_max"])
        if done:
            break
    assert not terminated, "the scenario must run its whole length"
    return {"a_w": info["episode_a_w"], "travel_max": travel_max, "tyre2": tyre2_sum / samples}


@pytest.mark.parametrize("noise", [None, NOISE], ids=["clean", "noisy-lagged"])
@pytest.mark.parametrize("delay", [0.0, 5e-3, 10e-3], ids=["0ms", "5ms", "10ms"])
def test_replay_metrics_are_the_envs_episode(delay, noise):
    kw = {**BASE, "delay": delay, **({"noise": noise} if noise else {})}
    env = _env_episode(kw)
    limit = SuspensionEnv("sun2013", **kw).spec_.force_limit
    row = evaluate(_skyhook(limit), "ridelab/FullCar-v0", episodes=1, seed=SEED, **kw).iloc[0]
    # the same env, seed and policy in the same process: evaluate ran this very episode
    assert row["a_w_env"] == env["a_w"]
    # rtol 1e-12: the replay integrates the same discretised car under the same held forces,
    # so its states agree with the env's to round-off; what differs is only how the sums
    # are taken (the kernel's running Wk filter vs scipy's sosfilt and mean over ~2000
    # samples), measured at ~1e-14. Before issue 22's fix the replay missed the delay
    # (a_w off by 2e-2 at 5 ms, 3e-2 at 10 ms) and replayed the policy's float64 actions
    # where the env had applied them rounded to float32 (1e-10 at 0 ms); and at 10 ms, a
    # whole control period, the env's last sample took the force that only starts at the
    # episode's end (3e-7).
    np.testing.assert_allclose(row["comfort.seats.cg.a_w"], env["a_w"], rtol=1e-12)
    # evaluate's own check, the replay's car state against the env's at every control
    # instant: round-off of the same arithmetic (measured ~1e-15)
    assert row["replay_rel_err"] < 1e-12
    # travel and tyre load come from the states alone: the same check through another path
    np.testing.assert_allclose(row["suspension.max_ratio"], env["travel_max"], rtol=1e-12)
    tyre2 = np.mean([row[f"road_holding.rms_ratio.{i}"] ** 2 for i in range(1, 5)])
    np.testing.assert_allclose(tyre2, env["tyre2"], rtol=1e-12)


def test_a_terminated_episode_is_replayed_to_its_end():
    """Full force on a class H road: the travel limit ends the episode after a few steps.
    The replay follows the env's states to the end; its a_w includes the final state,
    which the env's running account (``a_w_env``) leaves out when an episode terminates."""
    kw = {"road_class": "H", "delay": 4e-3, "episode_s": 3.0}
    row = evaluate(lambda obs: np.ones(1), "ridelab/QuarterCar-v0", episodes=1, **kw).iloc[0]
    assert row["terminated"] and row["length"] < 300
    assert row["replay_rel_err"] < 1e-12  # round-off, as above
    assert row["comfort.seats.cg.a_w"] != row["a_w_env"]  # one sample more in the replay


@pytest.mark.parametrize("actuation", ["arc", "backstepping"])
@pytest.mark.parametrize("delay", [0.0, 0.005])
def test_force_loop_episodes_replay_through_simulate(actuation, delay):
    """evaluate on a force-loop env (issue 26, item 6): the episode's force commands, tracked
    by the env's own loop through the valves, replayed by simulate -- the car's state at
    every control instant and a_w equal to the env's (measured: 0 and 1e-13)."""
    rng = np.random.default_rng(0)
    df = evaluate(lambda obs: rng.uniform(-0.5, 0.5, 1), "ridelab/QuarterCar-v0", episodes=2,
                  episode_s=0.5, actuation=actuation, delay=delay)  # fmt: skip
    assert (df["replay_rel_err"] < 1e-12).all()
    np.testing.assert_allclose(df["comfort.seats.cg.a_w"], df["a_w_env"], rtol=1e-9)
    # not the ideal actuator's run: the valves lag the commands
    ideal = evaluate(lambda obs: np.full(1, 0.3), "ridelab/QuarterCar-v0", episodes=1,
                     episode_s=0.5)  # fmt: skip
    tracked = evaluate(lambda obs: np.full(1, 0.3), "ridelab/QuarterCar-v0", episodes=1,
                       episode_s=0.5, actuation=actuation)  # fmt: skip
    assert tracked["comfort.seats.cg.a_w"][0] != pytest.approx(ideal["comfort.seats.cg.a_w"][0],
                                                               rel=1e-6)  # fmt: skip


def test_obs_transform_is_what_the_policy_sees():
    seen = []

    def policy(obs):
        seen.append(obs.copy())
        return np.zeros(1)

    evaluate(policy, "ridelab/QuarterCar-v0", episodes=1, episode_s=0.05,
             obs_transform=lambda o: 2.0 * o + 1.0)  # fmt: skip
    raw = []
    evaluate(lambda o: raw.append(o.copy()) or np.zeros(1), "ridelab/QuarterCar-v0", episodes=1,
             episode_s=0.05)  # fmt: skip
    np.testing.assert_allclose(np.array(seen), 2.0 * np.array(raw) + 1.0, rtol=1e-6)
    with pytest.raises(ConfigError, match="obs_transform must be a callable"):
        evaluate(policy, "ridelab/QuarterCar-v0", episodes=1, obs_transform=3)


@pytest.mark.parametrize("actuation", ["force", "arc"])
@pytest.mark.parametrize("speed_profile", [None, [[0.0, 5.0], [2.0, 30.0]]])
def test_event_roads_replay_exactly_at_any_speed(actuation, speed_profile):
    """A bump has a closed-form slope, which simulate interpolates by cubic Hermite: the env
    reads the same slopes, so its episode replays to round-off (before it did, the env
    interpolated linearly and the replay was 1.1e-4 off); and at a speed that varies
    (issue 26, item 5: 5 -> 30 m/s over 2 s) the bump is met later than at the car's 20 m/s."""
    opts = {"start": 0.5}
    if speed_profile is not None:
        opts["speed_profile"] = speed_profile
    rng = np.random.default_rng(0)
    df = evaluate(lambda obs: rng.uniform(-0.3, 0.3, 1), "ridelab/QuarterCar-v0", episodes=1,
                  episode_s=3.0, road="bump", road_options=opts, actuation=actuation)  # fmt: skip
    assert df["replay_rel_err"][0] < 1e-12
    assert df["a_w_env"][0] == pytest.approx(df["comfort.seats.cg.a_w"][0], rel=1e-9)


def test_a_speed_profile_reaches_the_env_and_its_passive_scales():
    from ridelab.envs import SuspensionEnv
    from ridelab.envs._make import passive_scales
    from ridelab.roads import VaryingSpeedRoad

    slow = SuspensionEnv("sun2013-quarter", episode_s=2.0,
                         road_options={"speed_profile": [[0.0, 5.0]]})  # fmt: skip
    fast = SuspensionEnv("sun2013-quarter", episode_s=2.0)
    slow.reset(seed=0)
    assert isinstance(slow.road, VaryingSpeedRoad)
    assert slow.road.describe()["speed_profile"] == [[0.0, 5.0]]
    # a quarter of the speed on the same class: far less road velocity, a calmer passive car
    s, f = passive_scales(slow.spec_), passive_scales(fast.spec_)
    assert s[0] < 0.5 * f[0]


class _LinearModel:
    """A Stable-Baselines3-like model: ``predict`` on one observation or a batch."""

    def __init__(self, gain: np.ndarray) -> None:
        self.gain = gain
        self.calls: list[tuple[int, ...]] = []

    def predict(self, obs, deterministic=True):
        self.calls.append(np.shape(obs))
        return np.clip(np.asarray(obs) @ self.gain, -1.0, 1.0), None


def _same_rows(a, b):
    """Every column equal but the wall time (the replay of the same episode, to the bit)."""
    assert list(a.columns) == list(b.columns)
    for col in a.columns:
        if col != "sim.wall_s":
            assert a[col].equals(b[col]), col


@pytest.mark.parametrize("actuation", ["force", "arc"])
def test_evaluate_on_the_vector_env_is_the_single_envs_episodes(actuation):
    """num_envs=2 over 5 episodes (three rounds, the last one sub-env short): each row is
    the single env's row of the same seed, bit for bit, for a per-row callable, a
    controller and a batched predict() model (called once per step on the (2, n_obs)
    batch); the road class drawn per episode (D or F), so some episodes end early on the
    travel limit and others run their 100 steps."""
    kw = {"episode_s": 1.0, "actuation": actuation,
          "randomize": {"road_class": {"choice": ["D", "F"]}}}  # fmt: skip
    gain = np.array([[0.0], [0.0], [-2.0], [0.0]])  # a damper on the body's velocity
    for policy in (lambda obs: np.clip(obs @ gain, -1, 1).ravel(), "passive"):
        one = evaluate(policy, "ridelab/QuarterCar-v0", episodes=5, **kw)
        vec = evaluate(policy, "ridelab/QuarterCar-v0", episodes=5, num_envs=2, **kw)
        _same_rows(one, vec)
    model = _LinearModel(gain)
    one = evaluate(model, "ridelab/QuarterCar-v0", episodes=5, **kw)
    model.calls.clear()
    vec = evaluate(model, "ridelab/QuarterCar-v0", episodes=5, num_envs=2, **kw)
    _same_rows(one, vec)
    assert set(model.calls) == {(2, 4)}
    assert (vec["replay_rel_err"] < 1e-12).all()
    assert vec["terminated"].any() and not vec["terminated"].all()


def test_vector_episodes_end_at_different_steps_and_are_all_counted():
    """A slam on class H: the travel limit ends each episode at its own step; every episode
    is a row, its length its own."""
    df = evaluate(lambda obs: np.ones(1), "ridelab/QuarterCar-v0", episodes=3, num_envs=3,
                  road_class="H", episode_s=2.0, delay=4e-3)  # fmt: skip
    one = evaluate(lambda obs: np.ones(1), "ridelab/QuarterCar-v0", episodes=3,
                   road_class="H", episode_s=2.0, delay=4e-3)  # fmt: skip
    assert df["terminated"].all() and len(df) == 3
    _same_rows(one, df)


def test_vector_evaluate_refuses_what_it_cannot_run():
    with pytest.raises(ConfigError, match="num_envs must be a whole number >= 1"):
        evaluate("passive", "ridelab/QuarterCar-v0", episodes=1, num_envs=0)

    class Wrong:
        def predict(self, obs, deterministic=True):
            return np.zeros(1), None

    with pytest.raises(SimulationError, match=r"predict on a batch of 2 observations returned "
                                              r"shape \(1,\)"):  # fmt: skip
        evaluate(Wrong(), "ridelab/QuarterCar-v0", episodes=2, num_envs=2, episode_s=0.1)


@pytest.mark.parametrize("num_envs", [None, 3])
def test_re_linearised_arc_episodes_replay_through_simulate(num_envs):
    """ARC with the normalised adaptation on plants of another supply pressure: theta_hat
    drifts far past the re-linearisation band, so the compiled batch stops each car for its
    loop to be re-formed and the car goes on from that step; and the valve inversion is
    not exact on these plants, so the env integrates each physics step in 10 steps as
    simulate does. simulate replays the episodes to round-off on the single env and on the
    vector env (before both: 8e-4 to 3e-3 off, a step taken with the stale loop and 1 ms
    steps where simulate takes 0.1 ms)."""
    rng = np.random.default_rng(4)
    kw = {"episode_s": 0.5, "actuation": "arc",
          "overrides": {"controller.adaptation": "normalised"},
          "randomize": {"actuator.Ps": {"uniform": [4.5e6, 5.5e6]}}}  # fmt: skip
    df = evaluate(lambda obs: rng.uniform(-0.5, 0.5, 1), "ridelab/QuarterCar-v0", episodes=3,
                  num_envs=num_envs, **kw)  # fmt: skip
    assert (df["replay_rel_err"] < 1e-12).all()
    np.testing.assert_allclose(df["comfort.seats.cg.a_w"], df["a_w_env"], rtol=1e-9)
    # theta_hat ended far outside the 1 % re-linearisation band (measured: at 40 % of theta0)
    assert (abs(df["theta_hat.final"] / df["theta_hat.initial"] - 1.0) > 0.1).all()
