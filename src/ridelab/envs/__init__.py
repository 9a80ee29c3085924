"""Gymnasium environments: the full, half and quarter car (extra ``[rl]``).

Importing this module registers ``ridelab/FullCar-v0``, ``ridelab/HalfCar-v0`` and
``ridelab/QuarterCar-v0`` with Gymnasium, each with a native batched vector environment::

    import gymnasium as gym
    import ridelab.envs  # registers the ids (or: gym.make("ridelab.envs:ridelab/FullCar-v0"))

    env = gym.make("ridelab/FullCar-v0", actuation="arc", sensors=["s1", "s2", "s3", "s4"])
    envs = gym.make_vec("ridelab/FullCar-v0", num_envs=256,
                        vectorization_mode="vector_entry_point")

See :class:`SuspensionEnv` for the observation, action, reward and termination, and
``docs/rl.md``.
"""

from __future__ import annotations

try:
    import gymnasium  # noqa: F401
except ImportError as exc:  # pragma: no cover - depends on the environment
    from ridelab.errors import RidelabError

    raise RidelabError("ridelab.envs needs gymnasium: pip install 'ridelab[rl]'") from exc

from ridelab.envs._batch import ACTUATIONS, EnvSpec, RewardWeights
from ridelab.envs._env import SuspensionEnv, SuspensionVectorEnv
from ridelab.envs._evaluate import evaluate

__all__ = [
    "ACTUATIONS",
    "ENV_IDS",
    "EnvSpec",
    "RewardWeights",
    "SuspensionEnv",
    "SuspensionVectorEnv",
    "evaluate",
    "register_envs",
]

ENV_IDS = {
    "ridelab/FullCar-v0": "sun2013",
    "ridelab/HalfCar-v0": "sun2013-half",
    "ridelab/QuarterCar-v0": "sun2013-quarter",
}
"""Registered environment ids and the preset each one drives."""


def register_envs() -> None:
    """Register :data:`ENV_IDS` with Gymnasium (idempotent).

    Examples
    --------
    >>> import gymnasium as gym
    >>> register_envs()                       # again: importing ridelab.envs already did
    >>> env = gym.make("ridelab/QuarterCar-v0", episode_s=1.0)
    >>> type(env.unwrapped).__name__, env.action_space.shape
    ('SuspensionEnv', (1,))
    """
    from gymnasium.envs.registration import register, registry

    for env_id, preset in ENV_IDS.items():
        if env_id in registry:
            continue
        register(
            id=env_id,
            entry_point="ridelab.envs._env:SuspensionEnv",
            vector_entry_point="ridelab.envs._env:SuspensionVectorEnv",
            kwargs={"config": preset},
        )


register_envs()
