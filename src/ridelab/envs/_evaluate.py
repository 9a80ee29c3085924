"""``evaluate``: a policy on an environment's scenarios, with ``simulate``'s metrics."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, cast

import numpy as np

if TYPE_CHECKING:
    import pandas as pd

    from ridelab.envs._env import SuspensionEnv

__all__ = ["evaluate"]


def _as_policy(policy: Any, env: Any) -> Callable[[np.ndarray], np.ndarray]:
    """A callable ``obs -> action``: a function, an object with ``predict`` (SB3 style) or
    ``act``, or a ridelab SampledController / controller name run on the env's sensors."""
    from ridelab.controllers import SampledController, make_controller

    if isinstance(policy, str):
        policy = make_controller(policy, env.unwrapped.spec_.config)
    if isinstance(policy, SampledController) or hasattr(policy, "linear_law"):
        return _ControllerPolicy(policy, env)
    if hasattr(policy, "predict"):
        return lambda obs: np.asarray(policy.predict(obs, deterministic=True)[0])
    if hasattr(policy, "act"):
        return lambda obs: np.asarray(policy.act(obs))
    if callable(policy):
        return policy
    raise TypeError(f"policy must be callable, have predict()/act(), or be a controller; got "
                    f"{type(policy).__name__}")  # fmt: skip


class _ControllerPolicy:
    """A ridelab controller as a policy: a static LinearController (D on its sensors) or a
    SampledController, fed the env's observation when the sensors are the env's."""

    def __init__(self, ctrl: Any, env: Any) -> None:
        # ctrl: a static LinearController or a SampledController (told apart by hasattr)
        spec = env.unwrapped.spec_
        if tuple(ctrl.sensors) != tuple(spec.sensors) and ctrl.sensors != ():
            raise ValueError(
                f"the controller reads {ctrl.sensors}, the environment observes "
                f"{spec.sensors}: make the env with sensors={list(ctrl.sensors)}"
            )
        if hasattr(ctrl, "linear_law") and ctrl.linear_law().n_states:
            raise ValueError("a dynamic LinearController is continuous-time; wrap it in a "
                             "SampledController to run it at the env's control rate")  # fmt: skip
        from ridelab.sensors import sensor_set
        from ridelab.vehicles import build_vehicle

        self.ctrl, self.limit = ctrl, spec.force_limit
        self.p = sensor_set(build_vehicle(spec.config), spec.sensors).size if ctrl.sensors else 0
        self.state: np.ndarray | None = None
        self.t = 0.0
        self.dt = 1.0 / spec.control_rate

    def reset(self, rng: np.random.Generator) -> None:
        self.state = self.ctrl.reset(rng) if hasattr(self.ctrl, "reset") else None
        self.t = 0.0

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        y = np.asarray(obs[: self.p], dtype=float)
        if hasattr(self.ctrl, "step"):
            u, self.state = self.ctrl.step(self.t, y, self.state)
        else:
            u = self.ctrl.linear_law().D @ y if self.p else np.zeros(self.ctrl.n_corners)
        self.t += self.dt
        return np.asarray(u, dtype=float) / self.limit


def evaluate(
    policy: Any,
    env_id: str = "ridelab/FullCar-v0",
    episodes: int = 5,
    seed: int = 0,
    **env_kwargs: Any,
) -> pd.DataFrame:
    """Run ``policy`` for ``episodes`` on ``env_id`` (seeds ``seed, seed + 1, ...``) and
    return one row per episode with the metrics ``simulate`` reports: each episode is
    replayed through :func:`ridelab.simulate` on the same road with the forces the policy
    applied, so a trained policy and the built-in controllers are compared on the same
    scenarios and the same numbers (RMS/peak body motion, ISO 2631-1 a_w, road holding,
    suspension use, validity).

    ``policy``: a callable ``obs -> action`` in [-1, 1], an object with ``predict`` (e.g. a
    Stable-Baselines3 model) or ``act``, a :class:`~ridelab.controllers.SampledController`,
    or a controller name whose law reads the env's sensors (``"passive"``, ``"skyhook"``
    with ``sensors=["zc1_dot", ...]``, ``"lqr"`` with ``sensors="x"``).

    Returns a pandas DataFrame (columns ``episode, seed, return, length, a_w_env`` and the
    flattened metrics).

    Parameters
    ----------
    policy
        The policy (see above).
    env_id
        A registered ridelab environment id.
    episodes
        Number of episodes.
    seed
        Seed of the first episode; episode k uses ``seed + k``.
    **env_kwargs
        Keywords of the environment (:class:`~ridelab.envs.EnvSpec`; ``actuation`` must be
        ``"force"``).

    Examples
    --------
    >>> df = evaluate("passive", "ridelab/QuarterCar-v0", episodes=2, episode_s=1.0)
    >>> df[["episode", "seed", "length"]].values.tolist()     # length in control steps
    [[0, 0, 100], [1, 1, 100]]
    >>> df["sim.valid"].tolist(), "rms.z" in df                # the simulate metrics
    ([True, True], True)
    """
    import gymnasium as gym
    import pandas as pd

    import ridelab.envs  # noqa: F401  (registers the ids)
    from ridelab.controllers import SampledController
    from ridelab.simulation import simulate
    from ridelab.studies._table import flatten_metrics

    env = gym.make(env_id, **env_kwargs)
    unwrapped = cast("SuspensionEnv", env.unwrapped)  # every ridelab id is a SuspensionEnv
    spec = unwrapped.spec_
    if spec.actuation != "force":
        raise ValueError("evaluate replays the applied forces on ideal actuators: use "
                         "actuation='force'")  # fmt: skip
    act = _as_policy(policy, env)
    rows = []
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed + ep)
        if hasattr(act, "reset"):
            act.reset(np.random.default_rng(seed + ep))
        forces, ret, n = [], 0.0, 0
        while True:
            a = np.clip(np.asarray(act(obs), dtype=float), -1.0, 1.0)
            forces.append(a * spec.force_limit)
            obs, r, term, trunc, info = env.step(a.astype(np.float32))
            ret += float(r)
            n += 1
            if term or trunc:
                break
        held = np.array(forces)

        class _Replay(SampledController):
            def step(
                self, t: float, y: np.ndarray, state: np.ndarray, held: np.ndarray = held
            ) -> tuple[np.ndarray, np.ndarray]:
                k = min(round(t * spec.control_rate), len(held) - 1)
                return held[k], state

        replay = _Replay(spec.control_rate, [], unwrapped._car.m, name="policy")
        t_end = n / spec.control_rate
        res = simulate(unwrapped.episode_config, replay, unwrapped.road, t_end=t_end,
                       output_dt=1.0 / spec.physics_rate)  # fmt: skip
        row = {
            "episode": ep, "seed": seed + ep, "return": ret, "length": n,
            "a_w_env": info.get("episode_a_w", float("nan")), "terminated": bool(term),
        }  # fmt: skip
        row.update(flatten_metrics(res.metrics))
        rows.append(row)
    env.close()
    return pd.DataFrame(rows)
