"""
The reinforcement-learning environment
======================================

``ridelab.envs`` registers Gymnasium environments of the three cars on the same plant,
roads and ISO 2631 metrics as :func:`ridelab.simulate` (install with
``pip install "ridelab[rl]"``). :func:`ridelab.envs.evaluate` replays a policy's episodes
through ``simulate``, so a policy and the built-in controllers are compared on the same
numbers.
"""

# %%
# A short episode on the quarter car with ideal force actuators. The action is the force
# divided by ``force_limit``, in [-1, 1].
import gymnasium as gym
import matplotlib.pyplot as plt
import numpy as np

from ridelab.envs import evaluate  # importing ridelab.envs registers the ids


def body_damper(obs):
    """Observation = the state [z, z_u, z', z_u'] (m, m/s): push against the body's velocity."""
    return np.clip(-5.0 * obs[2:3], -1.0, 1.0).astype(np.float32)


env = gym.make("ridelab/QuarterCar-v0", actuation="force", episode_s=1.0)
obs, info = env.reset(seed=0)
rewards = []
done = False
while not done:
    obs, reward, terminated, truncated, info = env.step(body_damper(obs))
    rewards.append(reward)
    done = terminated or truncated
print(f"{len(rewards)} steps, return {sum(rewards):.3f}, a_w {info['episode_a_w']:.3f} m/s^2")


# %%
# Compare the policy with the built-in passive suspension on the same seeded episodes.
kw = {"env_id": "ridelab/QuarterCar-v0", "episodes": 2, "episode_s": 1.0}
for name, policy in [("body damper", body_damper), ("passive", "passive")]:
    rows = evaluate(policy, **kw)
    print(f"{name:12s} mean a_w at the CG {rows['comfort.seats.cg.a_w'].mean():.3f} m/s^2")

fig, ax = plt.subplots(figsize=(6, 3))
ax.plot(np.arange(len(rewards)) / 100.0, rewards)
ax.set_xlabel("time (s)")
ax.set_ylabel("reward per control period")
fig.tight_layout()
