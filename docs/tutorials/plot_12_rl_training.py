"""
Train a policy on the RL environment, and judge it like any controller
======================================================================

A small, complete training loop on ``ridelab/QuarterCar-v0``: a linear policy
``action = clip(w · obs)`` on the env's normalised observation, trained by the
cross-entropy method (sample weights, keep the best, refit) in plain numpy, so it runs here
in seconds without a deep-learning library. Then the trained policy is judged as the bench
judges a controller: :func:`ridelab.envs.evaluate` replays its episodes through
:func:`ridelab.simulate` and reports the same ISO 2631-1 metrics and verdict as for
passive and skyhook, on seeds the training never saw.

For a neural policy, ``examples/rl_ppo_reference.py`` trains PPO with stable-baselines3
on the same env (and on the real car with its tyres and stops); :doc:`../../rl` explains
the reward and why it cannot be gamed by flying the wheels or hitting the stops.
"""

# %%
# The env: 2 s episodes on the quarter car over an ISO 8608 class C road, ideal force
# actuator, ``normalize=True`` (each observation divided by a fixed scale, so the weights
# are comparable). Passive, the zero action, scores about -1 per second by construction.
# Training uses the native vector env, which steps every car in one compiled call: each
# generation's candidates drive their episodes side by side.
import gymnasium as gym
import matplotlib.pyplot as plt
import numpy as np

from ridelab.envs import evaluate  # importing ridelab.envs registers the ids

ENV = "ridelab/QuarterCar-v0"
KW = {"episode_s": 2.0, "normalize": True}
POPULATION, ROADS = 32, 4  # candidates per generation, training roads per candidate


def returns(weights, seeds):
    """Mean return of each linear policy of ``weights`` (k, 4) over the roads ``seeds``."""
    k, n = len(weights), len(seeds)
    envs = gym.make_vec(ENV, num_envs=k * n, vectorization_mode="vector_entry_point", **KW)
    obs, _ = envs.reset(seed=[int(s) for s in np.tile(seeds, k)])
    w = np.repeat(weights, n, axis=0)  # sub-env j runs candidate j // n on road j % n
    total, running = np.zeros(k * n), np.ones(k * n, bool)
    while running.any():
        actions = np.clip(np.sum(w * obs, axis=1, keepdims=True), -1.0, 1.0)
        obs, reward, terminated, truncated, _ = envs.step(actions.astype(np.float32))
        total += np.where(running, reward, 0.0)
        running &= ~(terminated | truncated)
    envs.close()
    return total.reshape(k, n).mean(axis=1)


# %%
# The cross-entropy method: 12 generations of 32 weight vectors, each scored on the same
# four training roads, drawn anew each generation (common random numbers make the
# comparison within a generation fair); the best 6 set the next generation's mean and
# spread. The mean policy is also scored on eight fixed validation roads, to see the
# progress apart from the luck of each generation's roads.
rng = np.random.default_rng(0)
mean, std = np.zeros(4), np.full(4, 1.0)
validation = np.arange(900, 908)
passive_val = returns(np.zeros((1, 4)), validation)[0]
history = []
for generation in range(12):
    population = mean + std * rng.standard_normal((POPULATION, 4))
    scores = returns(population, rng.integers(0, 800, size=ROADS))
    elite = population[np.argsort(scores)[-6:]]
    mean, std = elite.mean(axis=0), elite.std(axis=0) + 0.02
    history.append(returns(mean[None], validation)[0])
    print(f"generation {generation:2d}: mean policy on the validation roads {history[-1]:7.3f}")
print(f"passive on the validation roads {passive_val:7.3f}")
print("trained weights on [z, z_u, z', z_u'] (normalised):", np.round(mean, 2))

# %%
# Read the weights: a negative weight on the body's velocity z' pushes against it (the
# skyhook law); on its heave z, against its displacement (a spring to the sky); the
# weights on the wheel's z_u and z_u' trade comfort against the tyre and travel terms of
# the reward.
fig, ax = plt.subplots(figsize=(6, 3))
ax.plot(history, "o-", label="mean policy")
ax.axhline(passive_val, color="0.5", lw=0.8, label="passive")
ax.set_xlabel("generation")
ax.set_ylabel("return on the validation roads")
ax.legend()
fig.tight_layout()

# %%
# Judged on held-out roads (seeds 500-502) against passive and skyhook, through
# ``simulate``: the same metrics.json numbers, and each run's verdict. ``replay_rel_err``
# is how far the env's episode is from ``simulate``'s run of the same actions (round-off).
policy = lambda obs: np.clip([mean @ obs], -1.0, 1.0)  # noqa: E731
held_out = {"env_id": ENV, "episodes": 3, "seed": 500, **KW}
rows = {
    "trained": evaluate(policy, **held_out),
    "passive": evaluate("passive", **held_out),
    "skyhook": evaluate("skyhook", sensors=["zc1_dot"], **held_out),
}
for name, r in rows.items():
    print(
        f"{name:8s} a_w {r['comfort.seats.cg.a_w'].mean():.3f} m/s^2, "
        f"travel {r['suspension.max_ratio'].mean():.2f} of y_max, "
        f"return {r['return'].mean():6.2f}, verdicts {sorted(set(r['sim.verdict']))}, "
        f"replay error {r['replay_rel_err'].max():.0e}"
    )

# %%
# The reward charges comfort, suspension travel and tyre load together (each against
# passive's), so the policy that maximises it need not win on a_w alone: read each number.
# Against passive, on the held-out roads:
for key, label in (("comfort.seats.cg.a_w", "a_w"), ("suspension.max_ratio", "peak travel")):
    change = rows["trained"][key].mean() / rows["passive"][key].mean() - 1
    print(f"{label:12s} {100 * change:+.1f} %")
# %%
# To put a trained policy on the bench and ask whether it beats ARC on cars that could
# exist, see "A trained policy in the engine, and on the bench" in :doc:`../../rl`.
