"""The Gymnasium registration of ridelab's environment ids (done on import, idempotent).

Its own module, so that :mod:`ridelab.envs._evaluate` can make an env by id without
importing its package back (issue 28: no circles).
"""

from __future__ import annotations

__all__ = ["ENV_IDS", "preset_model", "register_envs"]

ENV_IDS = {
    "ridelab/FullCar-v0": "sun2013",
    "ridelab/HalfCar-v0": "sun2013-half",
    "ridelab/QuarterCar-v0": "sun2013-quarter",
}
"""Registered environment ids and the preset each one drives."""


def preset_model(preset: str) -> str:
    """The car kind (``vehicle.model``) an id's preset drives: the id pins it, so that
    ``gym.make("ridelab/QuarterCar-v0", config=...)`` refuses a config of another car."""
    return {"sun2013": "full", "sun2013-half": "half", "sun2013-quarter": "quarter"}[preset]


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
            kwargs={"config": preset, "car": preset_model(preset)},
        )


register_envs()
