"""``evaluate``: a policy on an environment's scenarios, with ``simulate``'s metrics."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from ridelab.controllers import SampledController
from ridelab.envs._checks import ACTION_LAYOUT, check_action, check_count, check_seed, one_line
from ridelab.errors import ConfigError, InvariantError, RidelabError, SimulationError

if TYPE_CHECKING:
    import pandas as pd

    from ridelab.envs._batch import EnvSpec

__all__ = ["evaluate"]


def _as_policy(policy: Any, env: Any) -> Callable[[np.ndarray], np.ndarray]:
    """A callable ``obs -> action``: a function, an object with ``predict`` (SB3 style) or
    ``act``, or a ridelab SampledController / controller name run on the env's sensors."""
    from ridelab.controllers import make_controller

    if isinstance(policy, str):
        policy = make_controller(policy, env.unwrapped.spec_.config)
    if isinstance(policy, SampledController) or hasattr(policy, "linear_law"):
        return _ControllerPolicy(policy, env)
    if hasattr(policy, "predict"):
        return lambda obs: np.asarray(policy.predict(obs, deterministic=True)[0])
    if hasattr(policy, "act"):
        return lambda obs: np.asarray(policy.act(obs))
    if callable(policy):
        return cast("Callable[[np.ndarray], np.ndarray]", policy)
    raise ConfigError(f"policy must be callable, have predict()/act(), or be a controller; "
                      f"got {type(policy).__name__}")  # fmt: skip


def _policy_name(policy: Any) -> str:
    """How an error message names the user's policy: a controller name, a function's
    qualified name, or the object's type (and its ``name``)."""
    if isinstance(policy, str):
        return repr(policy)
    qualname = getattr(policy, "__qualname__", None)
    if isinstance(qualname, str):
        return qualname
    label = getattr(policy, "name", None)
    kind = type(policy).__name__
    return f"{kind} {label!r}" if isinstance(label, str) else kind


class _ControllerPolicy:
    """A ridelab controller as a policy: a static LinearController (D on its sensors) or a
    SampledController, fed the env's observation when the sensors are the env's."""

    def __init__(self, ctrl: Any, env: Any) -> None:
        # ctrl: a static LinearController or a SampledController (told apart by hasattr)
        spec = env.unwrapped.spec_
        if tuple(ctrl.sensors) != tuple(spec.sensors) and ctrl.sensors != ():
            raise ConfigError(
                f"the controller reads {ctrl.sensors}, the environment observes "
                f"{spec.sensors}: make the env with sensors={list(ctrl.sensors)}"
            )
        if hasattr(ctrl, "linear_law") and ctrl.linear_law().n_states:
            raise ConfigError("a dynamic LinearController is continuous-time; wrap it in a "
                             "SampledController to run it at the env's control rate")  # fmt: skip
        from ridelab.sensors import sensor_set
        from ridelab.vehicles import build_vehicle

        self.ctrl, self.limit = ctrl, spec.force_limit
        self.p = sensor_set(build_vehicle(spec.config), spec.sensors).size if ctrl.sensors else 0
        self.state: np.ndarray | None = None
        self.t = 0.0
        self.dt = 1.0 / spec.control_rate

    def reset(self, rng: np.random.Generator) -> None:
        """Start an episode: the controller's initial state, the clock at 0."""
        self.state = self.ctrl.reset(rng) if hasattr(self.ctrl, "reset") else None
        self.t = 0.0

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """The scaled action of the controller's law on the observation's sensors."""
        y = np.asarray(obs[: self.p], dtype=float)
        if hasattr(self.ctrl, "step"):
            u, self.state = self.ctrl.step(self.t, y, self.state)
        else:
            u = self.ctrl.linear_law().D @ y if self.p else np.zeros(self.ctrl.n_corners)
        self.t += self.dt
        return np.asarray(u, dtype=float) / self.limit


class _Playback(SampledController):
    """The forces an env episode held, played back in ``simulate`` under the env's own
    actuation rule: sampled at ``control_rate``, the ``k``-th force ``held[k]`` (N, ``held``
    of shape ``(n, m)``) applied ``delay`` s after the ``k``-th control instant, the
    previous one held until then (zero before the first), as :class:`SuspensionEnv` does.
    It reads no sensors: the policy has already turned the env's noisy, lagged
    observations into ``held``, and ideal actuators make the plant a function of the
    forces and the road alone."""

    def __init__(self, held: np.ndarray, spec: EnvSpec, m: int) -> None:
        super().__init__(spec.control_rate, [], m, delay=spec.delay, name="policy")
        self.held = held

    def step(self, t: float, y: np.ndarray, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The force held from the control instant ``t`` (s) on (after the delay)."""
        k = min(round(t * self.rate), len(self.held) - 1)
        return self.held[k], state


def evaluate(
    policy: Any,
    env_id: str = "ridelab/FullCar-v0",
    episodes: int = 5,
    seed: int = 0,
    *,
    obs_transform: Callable[[np.ndarray], np.ndarray] | None = None,
    num_envs: int | None = None,
    **env_kwargs: Any,
) -> pd.DataFrame:
    """Run ``policy`` for ``episodes`` on ``env_id`` (seeds ``seed, seed + 1, ...``) and
    return one row per episode with the metrics ``simulate`` reports for the episode the
    policy ran, so a trained policy and the built-in controllers are compared on the same
    scenarios and the same numbers (RMS/peak body motion, ISO 2631-1 a_w, road holding,
    suspension use, validity).

    **What is replayed.** Each episode is run in the env, then replayed through
    :func:`ridelab.simulate` on the episode's road and (domain-randomised) config with the
    forces the env's ideal actuators held (N) -- with ``actuation="arc"`` or
    ``"backstepping"`` the env's force loop tracking the force commands it held, through
    the valves, as in the env: the actions as the env received them
    (float32, clipped to [-1, 1], times ``force_limit``), read back from the env, each
    applied ``delay`` s after its control instant with the previous force held until then,
    exactly as the env applies them. Sensor noise, bias and lag are not re-simulated and
    need not be: they act only on what the policy observed, and the forces it chose from
    those observations (one noise draw per step from the episode's seed) are what is
    replayed. The replay therefore integrates the env's trajectory to round-off; the
    column ``replay_rel_err`` shows it: the largest difference between the replay's car
    state and the env's at the control instants, relative to the state's largest
    magnitude, about 1e-15 (a value above 1e-9 would mean the replay is not the episode).
    The replay's ISO 2631-1 a_w at the CG (``comfort.seats.cg.a_w``) then equals the env's
    own running ``a_w_env`` to round-off, except on a ``terminated`` episode: the env's
    account stops before the final state, the replay's includes it.

    ``policy``: a callable ``obs -> action`` in [-1, 1], an object with ``predict`` (e.g. a
    Stable-Baselines3 model) or ``act``, a :class:`~ridelab.controllers.SampledController`,
    or a controller name whose law reads the env's sensors (``"passive"``, ``"skyhook"``
    with ``sensors=["zc1_dot", ...]``, ``"lqr"`` with ``sensors="x"``).

    Returns a pandas DataFrame: columns ``episode, seed, return, length`` (control steps),
    ``a_w_env`` (the env's ISO 2631-1 a_w at the CG, m/s^2), ``terminated``,
    ``replay_rel_err`` (above) and the flattened ``simulate`` metrics.

    The policy's output passes the env's own action check (shape ``(m,)``, finite; clipped
    to [-1, 1], or refused with ``strict_actions=True``): a wrong output, or an exception
    the policy raises, stops the run with a one-line
    :class:`~ridelab.errors.SimulationError` naming the policy, the episode and the step
    (the policy's exception chained as its ``__cause__``).

    Parameters
    ----------
    policy
        The policy (see above).
    env_id
        A registered ridelab environment id (:data:`~ridelab.envs.ENV_IDS`).
    episodes
        Number of episodes, a whole number >= 1.
    seed
        Seed of the first episode, a whole number >= 0; episode k uses ``seed + k``.
    obs_transform
        Applied to each observation before the policy sees it, as the wrapper the policy was
        trained under did: e.g. ``vec_normalize.normalize_obs`` of a Stable-Baselines3
        ``VecNormalize`` (its frozen statistics). None: the env's observation as it is.
    num_envs
        None: the episodes one after the other on the single env. A whole number N >= 1:
        N at a time on the vector env (:class:`~ridelab.envs.SuspensionVectorEnv`,
        sub-env i of a round seeded with its episode's seed), each episode the same as on
        the single env (the same seeds, kernel and replay). An object with ``predict``
        is called once per step on the batch of observations, ``(N, n_obs)`` -> ``(N, m)``
        (a Stable-Baselines3 model, as in training: its batched arithmetic may differ from
        one-row calls in the last bits); any other policy once per sub-env and row, a
        controller with its own state per sub-env.
    **env_kwargs
        Keywords of the environment (:class:`~ridelab.envs.EnvSpec`; any ``actuation``).

    Raises
    ------
    ConfigError
        A bad ``episodes``, ``seed``, ``env_id``, environment keyword or policy object.
    SimulationError
        The policy raised, or returned something that is not an action.

    Examples
    --------
    >>> df = evaluate("passive", "ridelab/QuarterCar-v0", episodes=2, episode_s=1.0)
    >>> df[["episode", "seed", "length"]].values.tolist()     # length in control steps
    [[0, 0, 100], [1, 1, 100]]
    >>> df["sim.valid"].tolist(), "rms.z" in df                # the simulate metrics
    ([True, True], True)
    >>> bool((df["replay_rel_err"] < 1e-12).all())             # the replay is the episode
    True
    >>> vec = evaluate("passive", "ridelab/QuarterCar-v0", episodes=2, episode_s=1.0,
    ...                num_envs=2)                              # both at once
    >>> bool((vec["comfort.seats.cg.a_w"] == df["comfort.seats.cg.a_w"]).all())
    True
    >>> evaluate(lambda obs: np.zeros(2), "ridelab/QuarterCar-v0", episodes=1)
    Traceback (most recent call last):
    ...
    ridelab.errors.SimulationError: policy <lambda> at episode 0 (seed 0), step 0: its action ...
    """
    import pandas as pd

    episodes = check_count("episodes", episodes)
    first = check_seed(seed)
    if first is None:
        raise ConfigError("seed must be a whole number >= 0 (episode k uses seed + k), got None")
    if num_envs is not None:
        num_envs = check_count("num_envs", num_envs)
    if obs_transform is not None and not callable(obs_transform):
        raise ConfigError(f"obs_transform must be a callable obs -> obs, got "
                          f"{type(obs_transform).__name__}")  # fmt: skip
    env = _make_env(env_id, env_kwargs, num_envs)
    name = _policy_name(policy)
    try:
        spec = env.unwrapped.spec_
        if num_envs is None:
            act = _with_transform(_as_policy(policy, env), obs_transform)
            runs = [_run_episode(env, act, name, ep, first + ep) for ep in range(episodes)]
            cars = env.unwrapped._car
        else:
            runs = _run_vector(env, policy, obs_transform, name, episodes, first)
            cars = env.unwrapped._batch
        rows = [_replay_row(spec, cars, run, ep, first + ep) for ep, run in enumerate(runs)]
    finally:
        env.close()
    return pd.DataFrame(rows)


def _with_transform(
    act: Callable[[np.ndarray], np.ndarray], transform: Callable[[np.ndarray], np.ndarray] | None
) -> Callable[[np.ndarray], np.ndarray]:
    return act if transform is None else _Transformed(act, transform)


def _replay_row(spec: EnvSpec, cars: Any, run: _Episode, ep: int, seed: int) -> dict[str, Any]:
    """One row of ``evaluate``: the episode ``run`` replayed through ``simulate`` on its road
    and config, with the env's force loop (``cars.replay_controller``) where it has one."""
    from ridelab.simulation import simulate
    from ridelab.studies._table import flatten_metrics

    replay: Any = _Playback(run.forces, spec, run.forces.shape[1])
    if spec.actuation != "force":  # the env's force loop tracking the held commands
        replay = cars.replay_controller(replay)
    t_end = run.length / spec.control_rate
    res = simulate(run.config, replay, run.road, t_end=t_end, output_dt=1.0 / spec.physics_rate)
    row = {
        "episode": ep, "seed": seed, "return": run.ret, "length": run.length,
        "a_w_env": run.info.get("episode_a_w", float("nan")), "terminated": run.terminated,
        "replay_rel_err": _state_error(res.x[:: spec.n_sub], run.states),
    }  # fmt: skip
    row.update(flatten_metrics(res.metrics))
    return row


class _Transformed:
    """A policy fed ``transform(obs)`` (a failure of either is named as the policy's by
    ``_call_policy``, which calls this)."""

    def __init__(self, act: Callable[[np.ndarray], np.ndarray],
                 transform: Callable[[np.ndarray], np.ndarray]) -> None:  # fmt: skip
        self.act, self.transform = act, transform
        if hasattr(act, "reset"):
            self.reset = act.reset

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.act(np.asarray(self.transform(obs)))


def _state_error(replayed: np.ndarray, env_states: np.ndarray) -> float:
    """The largest difference between the replay's car state ``replayed`` (n + 1, 2n) at the
    control instants and the env's (its first 2n entries), relative to the largest
    magnitude of the env's; NaN where the env's state is not finite."""
    ref = env_states[:, : replayed.shape[1]]
    if replayed.shape != ref.shape:
        raise InvariantError(f"the replay has {replayed.shape[0]} control instants, the "
                             f"episode {ref.shape[0]}")  # fmt: skip
    if not np.all(np.isfinite(ref)):
        return float("nan")
    scale = float(np.max(np.abs(ref))) or 1.0
    return float(np.max(np.abs(replayed - ref))) / scale


def _make_env(env_id: Any, env_kwargs: dict[str, Any], num_envs: int | None = None) -> Any:
    """``gym.make(env_id, **env_kwargs)`` of a ridelab environment id (its vector env of
    ``num_envs`` cars, if given); another id, or one Gymnasium cannot make, is refused in
    one line naming the ridelab ids."""
    import gymnasium as gym

    from ridelab.envs._env import SuspensionEnv, SuspensionVectorEnv
    from ridelab.envs._registration import ENV_IDS  # (registers the ids)

    ids = ", ".join(ENV_IDS)
    if not isinstance(env_id, str):
        raise ConfigError(f"env_id must be an environment id ({ids}), got {env_id!r}")
    env: Any
    try:
        if num_envs is None:
            env = gym.make(env_id, **env_kwargs)
        else:
            env = gym.make_vec(env_id, num_envs=num_envs,
                               vectorization_mode="vector_entry_point", **env_kwargs)  # fmt: skip
    except (gym.error.Error, TypeError) as exc:  # an unknown id; another env's keywords
        raise ConfigError(f"cannot make environment {env_id!r} ({one_line(str(exc))}); "
                          f"evaluate runs a ridelab environment: {ids}") from exc  # fmt: skip
    if not isinstance(env.unwrapped, SuspensionEnv | SuspensionVectorEnv):
        kind = type(env.unwrapped).__name__
        env.close()
        raise ConfigError(f"evaluate runs a ridelab environment ({ids}); {env_id!r} is a {kind}")
    return env


@dataclass(frozen=True)
class _Episode:
    """What one env episode did, as the env itself held it."""

    forces: np.ndarray
    """(n, m) the force held over each control period (N), applied after the delay."""
    states: np.ndarray
    """(n + 1, ns) the env's loop state at each control instant (the car's first)."""
    ret: float
    info: dict[str, Any]
    """The last step's info."""
    terminated: bool
    road: Any
    """The episode's road."""
    config: Any
    """The episode's (domain-randomised) config."""

    @property
    def length(self) -> int:
        """Control steps."""
        return len(self.forces)


def _run_episode(
    env: Any, act: Callable[[np.ndarray], np.ndarray], name: str, ep: int, seed: int
) -> _Episode:
    """One episode of the policy ``act`` (named ``name`` in errors) from ``reset(seed)``.

    The policy's output goes through the env's own action check, so a wrong shape or a
    non-finite value is refused naming the policy, the episode and the step; an exception
    of the policy is re-raised as a one-line SimulationError chained to it.
    """
    spec = env.unwrapped.spec_
    car = env.unwrapped._car
    shape = env.action_space.shape
    obs, _ = env.reset(seed=seed)
    n = 0
    if hasattr(act, "reset"):
        _call_policy(act.reset, np.random.default_rng(seed), name, ep, seed, n)
    forces, states, ret = [], [car.replay_record(0)[0]], 0.0
    while True:
        raw = _call_policy(act, obs, name, ep, seed, n)
        try:
            a, _ = check_action(raw, shape, strict=spec.strict_actions, name="its action",
                                layout=ACTION_LAYOUT)  # fmt: skip
        except SimulationError as exc:
            raise SimulationError(f"policy {name} at episode {ep} (seed {seed}), step {n}: "
                                  f"{exc}") from exc  # fmt: skip
        obs, r, term, trunc, info = env.step(a.astype(np.float32))
        # the force the env's kernel holds for this period (N): the float32 action it was
        # given, clipped and scaled there; read back rather than recomputed, so the replay
        # plays what the plant got, not a float64 copy of the policy's output
        state, held = car.replay_record(0)
        forces.append(held)
        states.append(state)
        ret += float(r)
        n += 1
        if term or trunc:
            return _Episode(np.array(forces), np.array(states), ret, info, bool(term),
                            car.roads[0], car.configs[0])  # fmt: skip


def _run_vector(
    env: Any, policy: Any, transform: Callable[[np.ndarray], np.ndarray] | None, name: str,
    episodes: int, first: int,
) -> list[_Episode]:  # fmt: skip
    """The episodes ``first, first + 1, ...`` on the vector env ``env``, ``num_envs`` at a
    time: sub-env i of a round runs the round's i-th episode from ``reset(seed)`` (the
    single env's episode of that seed); a sub-env with no episode left in the last round,
    or whose episode ended, is stepped with zero actions and not recorded."""
    vec = env.unwrapped
    n = vec.num_envs
    batch = vec._batch
    spec = vec.spec_
    m = batch.m
    single = (m,)
    batched = hasattr(policy, "predict") and not isinstance(policy, str)
    acts: list[Callable[[np.ndarray], np.ndarray]] = []
    if not batched:  # one policy per sub-env (a controller keeps its own state)
        acts = [_with_transform(_as_policy(policy, env), transform) for _ in range(n)]
    runs: list[_Episode] = []
    for start in range(0, episodes, n):
        count = min(n, episodes - start)
        seeds = [first + start + i if i < count else first + start for i in range(n)]
        obs, _ = vec.reset(seed=seeds)
        live = np.arange(n) < count
        for i in range(count):
            reset = getattr(acts[i], "reset", None) if acts else None
            if reset is not None:
                _call_policy(reset, np.random.default_rng(seeds[i]), name, start + i, seeds[i], 0)
        forces: list[list[np.ndarray]] = [[] for _ in range(n)]
        states = [[batch.replay_record(i)[0]] for i in range(n)]
        rets = np.zeros(n)
        done: dict[int, _Episode] = {}
        k = 0
        while len(done) < count:
            a = np.zeros((n, m))
            if batched:
                x = obs if transform is None else np.asarray(transform(obs))
                raw = _call_policy(lambda o: policy.predict(o, deterministic=True)[0], x, name,
                                   start, seeds[0], k)  # fmt: skip
                raw = np.asarray(raw)
                if raw.shape != (n, m):
                    raise SimulationError(
                        f"policy {name} at step {k}: predict on a batch of {n} observations "
                        f"returned shape {raw.shape}, expected {(n, m)} (num_envs rows of "
                        f"{ACTION_LAYOUT})"
                    )
            for i in map(int, np.flatnonzero(live)):
                ep = start + i
                r = _call_policy(acts[i], obs[i], name, ep, seeds[i], k) if not batched else raw[i]
                try:
                    a[i], _ = check_action(r, single, strict=spec.strict_actions,
                                           name="its action", layout=ACTION_LAYOUT)  # fmt: skip
                except SimulationError as exc:
                    raise SimulationError(f"policy {name} at episode {ep} (seed {seeds[i]}), "
                                          f"step {k}: {exc}") from exc  # fmt: skip
            obs, rew, term, trunc, info = vec.step(a.astype(np.float32))
            for i in map(int, np.flatnonzero(live)):
                state, held = batch.replay_record(i)
                forces[i].append(held)
                states[i].append(state)
                rets[i] += float(rew[i])
                if term[i] or trunc[i]:
                    shown = [q for q in info if not q.startswith("_") and info[f"_{q}"][i]]
                    last = {key: info[key][i] for key in shown}
                    done[i] = _Episode(
                        np.array(forces[i]), np.array(states[i]), float(rets[i]), last,
                        bool(term[i]), batch.roads[i], batch.configs[i],
                    )  # fmt: skip
                    live[i] = False
            k += 1
        runs.extend(done[i] for i in range(count))
    return runs


def _call_policy(fn: Callable[..., Any], arg: Any, name: str, ep: int, seed: int,
                 step: int) -> Any:  # fmt: skip
    """``fn(arg)``, an exception of the user's policy re-raised as one line naming it."""
    try:
        return fn(arg)
    except Exception as exc:
        detail = one_line(str(exc))
        if not (detail and isinstance(exc, RidelabError)):  # name a foreign error's type
            detail = f"{type(exc).__name__}: {detail}" if detail else type(exc).__name__
        raise SimulationError(f"policy {name} raised at episode {ep} (seed {seed}), step "
                              f"{step}: {detail}") from exc  # fmt: skip
