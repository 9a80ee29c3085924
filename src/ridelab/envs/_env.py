"""Gymnasium environments of the full, half and quarter car, and the batched vector env."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv

from ridelab.envs._batch import spec_from_keywords
from ridelab.envs._checks import (
    ACTION_LAYOUT,
    RENDER_MODES,
    check_action,
    check_car,
    check_count,
    check_render_mode,
    check_reset_options,
    check_seed,
    check_seeds,
    check_time_limit,
)
from ridelab.envs._make import make_batch
from ridelab.errors import ConfigError, InvariantError, SimulationError

if TYPE_CHECKING:
    from ridelab.config import Config
    from ridelab.roads import Road

__all__ = ["SuspensionEnv", "SuspensionVectorEnv"]


def _spaces(n_obs: int, m: int) -> tuple[spaces.Box, spaces.Box]:
    """The single env's observation and action spaces (float32; the action in [-1, 1])."""
    obs = spaces.Box(-np.inf, np.inf, shape=(n_obs,), dtype=np.float32)
    act = spaces.Box(-1.0, 1.0, shape=(m,), dtype=np.float32)
    return obs, act


class SuspensionEnv(gym.Env):
    """One car on a random ISO 8608 road, driven by an agent at ``control_rate``.

    **Action** (m,) in [-1, 1]: the actuator forces divided by ``force_limit`` (N). With
    ``actuation="force"`` ideal actuators apply them; with ``"arc"`` or ``"backstepping"``
    the electrohydraulic valves are driven by the paper's force loop tracking the action as
    its virtual force (held between control instants). ``step`` takes exactly the action
    space's shape ``(m,)`` (no reshaping: ``(m, 1)`` is refused) of real numbers; NaN or
    inf is refused (:class:`~ridelab.errors.SimulationError`). An entry outside [-1, 1] is
    **clipped** to it (the Gymnasium-friendly default) and ``info["action_clipped"]``
    counts the clipped entries of the step (0 when none); with ``strict_actions=True`` such
    an action is refused instead. ``reset`` takes ``seed`` (None or an int >= 0) and no
    ``options`` (None or an empty mapping). **Observation** (float32): the named
    ``sensors`` (:func:`ridelab.sensors.sensor_set`; default the privileged full state
    ``"x"``) measured at the control instant with the sensor model ``noise``, then
    ``preview`` road heights ahead of each wheel every ``preview_dt`` s. **Reward**: see
    :class:`~ridelab.envs.RewardWeights`; ``info`` carries the raw terms.
    **Termination**: suspension travel beyond y_max (``terminate_on_travel``), or a
    non-finite state; **truncation** after ``episode_s``. **Domain randomisation**:
    ``randomize={"road_class": ["B", "C", "D"], "vehicle.V": {"uniform": [15, 25]}, ...}``
    (any config key, with the study files' distributions), drawn from ``reset(seed=...)``.

    Parameters
    ----------
    config
        Preset name, TOML path or :class:`~ridelab.config.Config` (default ``sun2013``).
    **kwargs
        The fields of :class:`~ridelab.envs.EnvSpec`: ``actuation``, ``control_rate``
        (Hz, default 100), ``physics_rate`` (Hz, default 1000), ``episode_s`` (s, 10),
        ``sensors``, ``noise``, ``preview``, ``preview_dt``, ``road_class`` ("C"),
        ``road_method`` ("band-limited": stationary, ISO 8608's band), ``force_limit`` (N; default
        ``design.force_limit``), ``reward``, ``randomize``, ``terminate_on_travel``,
        ``delay`` (s: the action is applied this long after the control instant, a whole
        number of physics steps up to one control period; the previous force is held),
        ``strict_actions`` (False: out-of-bounds actions are clipped and counted in
        ``info["action_clipped"]``; True: refused), ``overrides`` (dotted config keys to
        values, e.g. ``{"vehicle.M": 1400.0}``), ``normalize`` (each observation entry over
        its fixed physical scale, ``EnvSpec.observation_scales()``), ``road`` ("random", or
        an event: "bump", "pothole") with ``road_options`` (the road's keywords). An
        unknown keyword is refused (:class:`~ridelab.errors.ConfigError`) naming the known
        ones.
    render_mode
        Gymnasium's keyword: None (the envs do not draw yet; a mode is refused).
    car
        The car kind the id pins (``"full"``, ``"half"``, ``"quarter"``; set by the
        registration): a config of another car is refused.

    Examples
    --------
    One 1 s episode of the passive quarter car (zero force), 100 control steps:

    >>> env = SuspensionEnv("sun2013-quarter", episode_s=1.0)
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, obs.dtype, env.action_space.shape      # the full state x; one force
    ((4,), dtype('float32'), (1,))
    >>> steps, done = 0, False
    >>> while not done:
    ...     obs, reward, terminated, truncated, info = env.step(np.zeros(1, np.float32))
    ...     steps, done = steps + 1, terminated or truncated
    >>> steps, terminated, truncated
    (100, False, True)

    An out-of-bounds action is clipped and counted; a malformed one is refused:

    >>> _ = env.reset(seed=0)
    >>> env.step(np.array([1.5]))[4]["action_clipped"]
    1
    >>> env.step(np.zeros((1, 1)))
    Traceback (most recent call last):
    ...
    ridelab.errors.SimulationError: action must have shape (1,) (one force per actuator ...
    """

    # gymnasium declares metadata as a plain (not ClassVar) attribute of Env: override in kind
    metadata: dict[str, Any] = {  # noqa: RUF012
        "render_modes": list(RENDER_MODES),
        "render_fps": 100,
    }

    def __init__(
        self,
        config: Any = "sun2013",
        *,
        render_mode: str | None = None,
        car: str | None = None,
        **kwargs: Any,
    ) -> None:
        check_render_mode(render_mode)
        self.render_mode = render_mode
        self.spec_ = spec_from_keywords(config, kwargs)
        check_car(self.spec_, car)
        self._car: Any = make_batch(self.spec_, 1, serial=True)
        self.observation_space, self.action_space = _spaces(self._car.n_obs, self._car.m)
        self._action_shape: tuple[int, ...] = (self._car.m,)
        self._active = np.ones(1, dtype=bool)
        self._needs_reset = True
        self._window: Any = None
        self._started = False
        # a frame per control period: the window shows the episode at real time
        self.metadata = {**self.metadata, "render_fps": self.spec_.control_rate}

    def render(self) -> np.ndarray | None:
        """The current frame: ``rgb_array`` returns it (``(320, 800, 3)`` uint8: a side and a
        rear view of the car, road, wheels and forces; :func:`ridelab.envs.save_frames`
        writes a list of them as a GIF or MP4), ``human`` shows it in a window (pygame);
        None without a ``render_mode``. Call after ``reset``."""
        if self.render_mode is None:
            return None
        if not self._started:
            raise gym.error.ResetNeeded("call reset() before render(): no car is on a road yet")
        frame = _frame(self._car, 0)
        if self.render_mode == "rgb_array":
            return frame
        self._window = _show(self._window, frame)
        return None

    def close(self) -> None:
        """Close the ``human`` window, if one is open."""
        if self._window is not None:
            import pygame

            pygame.display.quit()
            self._window = None

    @property
    def road(self) -> Road:
        """The road of the current episode (a :class:`ridelab.roads.Road`)."""
        return self._car.roads[0]

    @property
    def episode_config(self) -> Config:
        """The config of the current episode (after domain randomisation)."""
        return self._car.configs[0]

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode: ``seed`` (None or an int >= 0) draws its road and randomised
        config; ``options`` must be None or empty (the env takes no reset options)."""
        check_reset_options(options)
        super().reset(seed=check_seed(seed))
        check_time_limit(self.spec, self.spec_)
        self._car.reset_car(0, self.np_random)
        self._car.observe_all(self._active)
        self._needs_reset = False
        self._started = True
        return self._car.obs[0].copy(), {"t": 0.0}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Apply ``action`` (shape ``(m,)``, clipped to [-1, 1] unless ``strict_actions``)
        for one control period; ``info["action_clipped"]`` counts its clipped entries."""
        if self._needs_reset:
            raise gym.error.ResetNeeded("call reset() before step() (no episode is running: "
                                        "none was started, or the last one ended)")  # fmt: skip
        strict = self.spec_.strict_actions
        a, clipped = check_action(action, self._action_shape, strict=strict, layout=ACTION_LAYOUT)
        reward = self._car.step(a[None, :], self._active)
        terminated, truncated = self._car.status()
        info: dict[str, Any] = self._car.info_terms(0)
        info["action_clipped"] = 0 if clipped is None else int(np.count_nonzero(clipped))
        term, trunc = bool(terminated[0]), bool(truncated[0])
        if term or trunc:
            info["episode_a_w"] = self._car.episode_a_w(0)
            self._needs_reset = True
        return self._car.obs[0].copy(), float(reward[0]), term, trunc, info


class SuspensionVectorEnv(VectorEnv):
    """N cars: linear cars with ideal actuators (``actuation="force"``) stepped in one
    compiled, threaded call; with a force loop (``"arc"``, ``"backstepping"``) or plant
    elements (``vehicle.tyre = "unilateral"``, bump and rebound stops) each car through the
    engine's own kernel in turn, as ``simulate`` runs
    them.

    Equal, step for step, to N :class:`SuspensionEnv` under
    ``gymnasium.vector.SyncVectorEnv`` with the same seeds and ``autoreset_mode`` --
    observations, rewards, flags and infos: sub-env ``i`` of ``reset(seed=s)`` is seeded
    with ``s + i``; with ``autoreset_mode="next_step"`` (default) an episode that ends is
    reset on the next ``step`` (that step ignores the sub-env's action and returns its first
    observation, reward 0), with ``"same_step"`` at once (the last observation and step
    info under ``info["final_obs"]`` / ``info["final_info"]``, Gymnasium's layout). Each
    step's ``info`` holds the single env's entries as arrays with their ``_key`` masks
    (``aw2, travel2, tyre2, power, action_rate2, travel_max, lift_off, t``, with a force
    loop ``theta_hat``, ``action_clipped``, and ``episode_a_w`` where an episode ended).
    ``get_attr`` / ``call`` give each sub-env's ``road``, ``episode_config``, frames
    (``call("render")``) and the single env's spaces.

    ``step`` takes exactly the shape ``(num_envs, m)`` of real numbers (no reshaping) and
    refuses NaN or inf (:class:`~ridelab.errors.SimulationError`), and a call before the
    first ``reset``. Entries outside [-1, 1] are **clipped** (the Gymnasium-friendly
    default): ``info["action_clipped"]`` (with its mask ``info["_action_clipped"]``, the
    sub-envs that applied their action) counts each sub-env's clipped entries;
    ``strict_actions=True`` refuses them instead. ``reset`` takes ``seed`` (None, an
    int >= 0, or a list of ``num_envs`` seeds) and no ``options`` (None or empty).

    Parameters
    ----------
    num_envs
        Number of cars N (a whole number >= 1).
    config
        Preset name, TOML path or :class:`~ridelab.config.Config`.
    **kwargs
        The fields of :class:`~ridelab.envs.EnvSpec` (as for :class:`SuspensionEnv`).

    Examples
    --------
    >>> envs = SuspensionVectorEnv(4, "sun2013-quarter", episode_s=1.0)
    >>> obs, _ = envs.reset(seed=0)          # sub-env i seeded with 0 + i
    >>> obs.shape, envs.action_space.shape
    ((4, 4), (4, 1))
    >>> obs, reward, terminated, truncated, info = envs.step(np.zeros((4, 1), np.float32))
    >>> reward.shape, terminated.tolist()
    ((4,), [False, False, False, False])
    >>> envs.step(np.full((4, 1), 2.0, np.float32))[4]["action_clipped"].tolist()
    [1, 1, 1, 1]

    The agent's force tracked by ARC's hydraulics on every car:

    >>> arcs = SuspensionVectorEnv(2, "sun2013-quarter", actuation="arc", episode_s=0.5)
    >>> obs, _ = arcs.reset(seed=0)
    >>> arcs.step(np.zeros((2, 1), np.float32))[1].shape
    (2,)
    """

    # as SuspensionEnv.metadata: VectorEnv declares it as a plain attribute
    metadata: dict[str, Any] = {  # noqa: RUF012
        "render_modes": ["rgb_array"],
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 16,
        config: Any = "sun2013",
        *,
        render_mode: str | None = None,
        car: str | None = None,
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
        **kwargs: Any,
    ) -> None:
        num_envs = check_count("num_envs", num_envs)
        self.autoreset_mode = _autoreset_mode(autoreset_mode)
        self.metadata = {**self.metadata, "autoreset_mode": self.autoreset_mode}
        if render_mode == "human":
            raise ConfigError(
                "render_mode 'human': the vector env renders rgb_array frames (one per "
                "sub-env); show one car with SuspensionEnv(render_mode='human')"
            )
        check_render_mode(render_mode)
        self.render_mode = render_mode
        self.spec_ = spec_from_keywords(config, kwargs)
        check_car(self.spec_, car)
        self.num_envs = num_envs
        self._batch: Any = make_batch(self.spec_, num_envs)
        obs, act = _spaces(self._batch.n_obs, self._batch.m)
        self.single_observation_space, self.single_action_space = obs, act
        self.observation_space = spaces.Box(-np.inf, np.inf, (num_envs, obs.shape[0]),
                                            np.float32)  # fmt: skip
        self.action_space = spaces.Box(-1.0, 1.0, (num_envs, act.shape[0]), np.float32)
        self._action_shape: tuple[int, ...] = (num_envs, self._batch.m)
        self._autoreset = np.zeros(num_envs, dtype=bool)
        self._needs_reset = True

    def render(self) -> tuple[np.ndarray, ...] | None:
        """Each sub-env's current frame (``rgb_array``; as :meth:`SuspensionEnv.render`),
        None without a ``render_mode``."""
        if self.render_mode is None:
            return None
        if self._needs_reset:
            raise SimulationError("call reset() before render()")
        return tuple(_frame(self._batch, c) for c in range(self.num_envs))

    def reset(
        self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start every sub-env's episode: sub-env ``i`` of ``seed=s`` is seeded ``s + i``
        (or ``seed`` is a list of ``num_envs`` seeds); ``options`` must be None or empty."""
        check_reset_options(options)
        seeds = check_seeds(seed, self.num_envs)
        for c, s in enumerate(seeds):
            rng, _ = seeding.np_random(s)
            self._batch.reset_car(c, rng)
        everyone = np.ones(self.num_envs, dtype=bool)
        self._batch.observe_all(everyone)
        self._autoreset[:] = False
        self._needs_reset = False
        return self._batch.obs.copy(), {}

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every sub-env with its row of ``actions`` (shape ``(num_envs, m)``, clipped
        to [-1, 1] unless ``strict_actions``); a sub-env whose episode ended restarts."""
        if self._needs_reset:
            raise SimulationError("call reset() before step(): the vector env has no "
                                  "episodes until its first reset")  # fmt: skip
        a, clipped = check_action(actions, self._action_shape, name="actions",
                                  strict=self.spec_.strict_actions,
                                  layout=f"num_envs rows of {ACTION_LAYOUT}")  # fmt: skip
        b = self._batch
        restart = self._autoreset.copy()  # next-step mode: ended last step, restart now
        active = ~restart
        rewards = b.step(a, active).copy()
        terminated, truncated = (x.copy() for x in b.status())
        ended = terminated | truncated
        n_clipped = np.zeros(self.num_envs, dtype=np.int64)
        if clipped is not None:
            n_clipped[active] = np.count_nonzero(clipped, axis=1)[active]
        # the single env's step info, as arrays with Gymnasium's masks (0 where masked out)
        infos = _masked({**b.info_arrays(), "action_clipped": n_clipped}, active)
        if ended.any():
            a_w = np.array([b.episode_a_w(c) if ended[c] else 0.0 for c in range(self.num_envs)])
            infos.update(episode_a_w=a_w, _episode_a_w=ended.copy())
        if self.autoreset_mode == AutoresetMode.SAME_STEP and ended.any():
            # Gymnasium's same-step layout: the ended sub-envs' last observation and step
            # info under final_obs / final_info, their first observation in obs and their
            # reset info ({"t": 0.0}) at the top level
            final_obs = np.full(self.num_envs, None, dtype=object)
            for c in np.flatnonzero(ended):
                final_obs[c] = b.obs[c].copy()
            final_info = _masked({k: v for k, v in infos.items() if not k.startswith("_")},
                                 ended)  # fmt: skip
            for key in [k for k in infos if not k.startswith("_")]:
                infos[key] = np.where(ended, np.zeros_like(infos[key]), infos[key])
                infos[f"_{key}"] = infos[f"_{key}"] & ~ended
            self._restart(ended)
            infos["t"][ended] = 0.0
            infos["_t"] = infos["_t"] | ended
            infos.update(final_obs=final_obs, _final_obs=ended.copy(), final_info=final_info,
                         _final_info=ended.copy())  # fmt: skip
            return b.obs.copy(), rewards, terminated, truncated, _present(infos)
        if restart.any():
            self._restart(restart)
            infos["t"][restart] = 0.0  # the reset's info, {"t": 0.0}
            infos["_t"] = infos["_t"] | restart
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            self._autoreset = ended
        return b.obs.copy(), rewards, terminated, truncated, _present(infos)

    def _restart(self, which: np.ndarray) -> None:
        """Reset the sub-envs ``which`` on their own generators (seeded at reset)."""
        b = self._batch
        for c in np.flatnonzero(which):
            rng = b.rngs[c]
            if rng is None:
                raise InvariantError("rng is not None")
            b.reset_car(int(c), rng)
        b.observe_all(which)

    # -- Gymnasium's vector-env attribute access ----------------------------------------
    _PER_CAR = ("road", "episode_config")

    def get_attr(self, name: str) -> tuple[Any, ...]:
        """Each sub-env's value of attribute ``name``, as ``SyncVectorEnv.get_attr``: the
        per-episode ``road`` and ``episode_config``, or what a single env would hold
        (``spec_``, ``render_mode``, ``metadata``, ``observation_space`` and ``action_space``
        as the single env's); anything else is refused in one line."""
        if not isinstance(name, str):
            raise ConfigError(f"get_attr: the name must be a string, got {name!r}")
        if name == "road":
            return tuple(self._batch.roads)
        if name == "episode_config":
            return tuple(self._batch.configs)
        shared = {
            "spec_": self.spec_,
            "render_mode": self.render_mode,
            "metadata": SuspensionEnv.metadata,
            "observation_space": self.single_observation_space,
            "action_space": self.single_action_space,
        }
        if name in shared:
            return (shared[name],) * self.num_envs
        raise ConfigError(
            f"get_attr: sub-envs have no attribute {name!r} here; known: "
            f"{', '.join([*self._PER_CAR, *shared])}"
        )

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        """Call method ``name`` of each sub-env (``render``: each frame), or return its
        attribute as :meth:`get_attr` where it is not callable."""
        if name == "render":
            if self.render_mode is None:
                return (None,) * self.num_envs
            if self._needs_reset:
                raise SimulationError("call reset() before render()")
            return tuple(_frame(self._batch, c) for c in range(self.num_envs))
        values = self.get_attr(name)
        return tuple(v(*args, **kwargs) if callable(v) else v for v in values)


def _frame(batch: Any, c: int) -> np.ndarray:
    from ridelab.envs._render import draw_car

    car, q, road, force = batch.frame_state(c)
    return draw_car(car, q, road, force)


def _show(window: Any, frame: np.ndarray) -> Any:
    """Blit ``frame`` to the pygame window (opened on first use); returns the window."""
    import pygame

    if window is None:
        pygame.display.init()
        window = pygame.display.set_mode((frame.shape[1], frame.shape[0]))
    surf = pygame.surfarray.make_surface(np.transpose(frame, (1, 0, 2)))
    window.blit(surf, (0, 0))
    pygame.event.pump()
    pygame.display.flip()
    return window


def _masked(values: dict[str, np.ndarray], mask: np.ndarray) -> dict[str, Any]:
    """Gymnasium's vector info: each array zeroed where ``mask`` is False, with ``_key``."""
    out: dict[str, Any] = {}
    full = bool(mask.all())  # the usual step: every value as it is (the batch's own copies)
    for key, v in values.items():
        v = np.asarray(v)
        out[key] = v if full else np.where(mask, v, np.zeros_like(v))
        out[f"_{key}"] = mask.copy()
    return out


def _present(infos: dict[str, Any]) -> dict[str, Any]:
    """Without the keys no sub-env has (mask all False), as Gymnasium's infos come."""
    gone = [k for k in infos if not k.startswith("_") and not np.any(infos.get(f"_{k}", True))]
    for k in gone:
        del infos[k], infos[f"_{k}"]
    return infos


_AUTORESET = {"next_step": AutoresetMode.NEXT_STEP, "same_step": AutoresetMode.SAME_STEP}


def _autoreset_mode(mode: Any) -> AutoresetMode:
    if isinstance(mode, AutoresetMode) and mode in _AUTORESET.values():
        return mode
    if isinstance(mode, str):
        key = mode.lower().replace("-", "_")
        key = {"nextstep": "next_step", "samestep": "same_step"}.get(key, key)
        if key in _AUTORESET:
            return _AUTORESET[key]
    raise ConfigError(
        f"autoreset_mode must be 'next_step' or 'same_step' (Gymnasium's AutoresetMode), got "
        f"{mode!r}"
    )
