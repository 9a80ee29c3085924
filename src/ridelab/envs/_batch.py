"""State of N cars in episodes: the shared machinery of the single and the vector env."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from ridelab.config import Config, apply_overrides, load_config
from ridelab.controllers import SampledController
from ridelab.envs._checks import check_count, check_flag, check_known_keys, is_real
from ridelab.errors import ConfigError, InvariantError
from ridelab.roads import class_G0
from ridelab.sensors import RoadPreview, SensorNoise, sensor_set
from ridelab.studies._schema import derived_overrides
from ridelab.vehicles import build_vehicle

__all__ = ["ACTUATIONS", "Batch", "EnvSpec", "RewardWeights", "spec_from_keywords"]

ACTUATIONS = ("force", "arc", "backstepping")
_ELEMENT_KEYS = ("vehicle.tyre", "vehicle.bump_stop", "vehicle.rebound_stop")
"""Config keys that can give the car plant elements (``VehicleConfig.nonlinear``)."""
_ROAD_KEYS = ("road_class", "road_seed")

MAX_EPISODE_STEPS = 10_000_000
"""Physics steps one episode may have (about 2.8 h at 1 kHz): its road and buffers are
held in memory, so a longer one is refused when the env is made, not a MemoryError."""


@dataclass(frozen=True)
class RewardWeights:
    """The reward: what a control period costs, so that passive scores about -1 per second
    and no way of ending or wrecking an episode pays.

    Each period of length ``dt`` (``1 / control_rate``) scores

        r = -dt [ (comfort aw2 / aw2_p + travel tr2 / tr2_p + tyre ty2 / ty2_p) / W
                  + power P / 1 kW + rate du2 + lift L ]

    with ``aw2`` the mean squared ISO 2631-1 Wk-weighted vertical acceleration at the CG
    (m/s^2, a causal filter carried in the env), ``tr2`` the mean of (deflection / y_max)^2,
    ``ty2`` of (dynamic / static tyre load)^2 over the period's physics steps and the
    corners, ``P = sum |F_i s_i'|`` the actuators' mechanical power (W), ``du2`` the mean
    squared change of the scaled action, ``L`` 1 if a wheel's load went below zero in the
    period (a wheel off the road: with ``vehicle.tyre = "unilateral"`` the tyre's load then
    stops at zero, ``ty2`` counts it as -1, with the linear tyre it pulls the wheel down), ``W =
    comfort + travel + tyre``; ``aw2_p, tr2_p, ty2_p`` are the *passive car's* mean of each
    on the spec's road class and speed (``normalize=True``; the env's own zero-force run,
    20 s on three seeds, memoised), so passive scores ``-1`` per second on average and a
    better suspension closer to 0, each term counting by its weight whatever its unit.
    A wheel off the road costs ``lift`` (10) times passive's rate while it lasts.

    An episode ended early (the travel beyond y_max, with ``terminate_on_travel``: by
    default on a car without bump/rebound stops; with stops the travel is theirs to hold, or a
    non-finite state) pays, on its last period, the rest of the episode at ``termination``
    per second (10: ten times passive's) or at its own mean rate so far if that is worse:
    ending never costs less than going on would have.

    ``normalize=False`` gives the raw weighted sum (``-(comfort aw2 + travel tr2 + tyre ty2
    + power P / 1 kW + rate du2 + lift L)``, with ``lift`` and ``termination`` as given; with
    both 0 the reward of ridelab 0.1).

    Examples
    --------
    >>> w = RewardWeights(power=0.5)     # all dimensionless
    >>> w.power, w.lift, w.termination, w.normalize
    (0.5, 10.0, 10.0, True)
    >>> RewardWeights(comfort=-1.0)
    Traceback (most recent call last):
    ...
    ridelab.errors.ConfigError: reward weight comfort must be a finite number >= 0, got -1.0
    >>> RewardWeights.from_mapping({"comfrot": 2.0})
    Traceback (most recent call last):
    ...
    ridelab.errors.ConfigError: unknown reward term 'comfrot'; known terms: comfort, travel, ...
    """

    comfort: float = 1.0
    travel: float = 1.0
    tyre: float = 1.0
    power: float = 0.0
    rate: float = 0.1
    lift: float = 10.0
    termination: float = 10.0
    normalize: bool = True

    def __post_init__(self) -> None:
        for name in _REWARD_TERMS:
            if name == "normalize":
                if not isinstance(self.normalize, bool):
                    raise ConfigError(f"reward normalize must be true or false, got "
                                      f"{self.normalize!r}")  # fmt: skip
                continue
            v = getattr(self, name)
            if not (is_real(v) and math.isfinite(v) and v >= 0):
                raise ConfigError(f"reward weight {name} must be a finite number >= 0, got {v!r}")

    @classmethod
    def from_mapping(cls, weights: Any) -> RewardWeights:
        """The weights of a ``{term: weight}`` mapping (terms left out keep their default);
        an unknown term is refused, naming the known ones."""
        if isinstance(weights, cls):
            return weights
        known = ", ".join(_REWARD_TERMS)
        if not isinstance(weights, Mapping):
            raise ConfigError(f"reward must be a RewardWeights or a mapping of terms ({known}) "
                              f"to weights, got {weights!r}")  # fmt: skip
        check_known_keys(weights, _REWARD_TERMS, "reward term", f"known terms: {known}")
        return cls(**dict(weights))


_REWARD_TERMS = (
    "comfort", "travel", "tyre", "power", "rate", "lift", "termination", "normalize",
)  # fmt: skip

OBS_SCALES = {"m/s": 1.0, "m/s^2": 10.0, "rad": 0.05, "rad/s": 0.5, "rad/s^2": 5.0,
              "m/m": 0.05}  # fmt: skip
"""Scales of the observation's entries by unit with ``normalize=True`` (a length: y_max; a
force: force_limit): a body's velocities are of order 1 m/s, a wheel's accelerations of
10 m/s^2, pitch and roll of 0.05 rad on a rough road."""


def episode_road(spec: EnvSpec, car: Any, t_end: float, road_class: str, seed: int) -> Any:
    """The road of an episode on ``car``: ``spec.road`` with its ``road_options``, sampled
    on the physics grid (a random one of the episode's class and seed)."""
    from ridelab.roads import make_road

    opts = dict(spec.road_options)
    if spec.road == "random":
        return make_road("random", car, t_end=t_end, dt=spec.h, seed=seed,
                         method=spec.road_method, road_class=road_class, **opts)  # fmt: skip
    return make_road(spec.road, car, t_end=t_end, dt=spec.h, **opts)


class EpisodeCost:
    """What ending an episode early costs: the rest of it at ``termination`` per second (or
    the episode's own mean rate so far, if worse), on its last period. Tracks each car's
    return and elapsed time."""

    def __init__(self, spec: EnvSpec, n: int) -> None:
        self.rate = float(spec.reward.termination)
        self.episode_s = float(spec.episode_s)
        self.returns = np.zeros(n)
        self.elapsed = np.zeros(n)
        self.dt = 1.0 / spec.control_rate

    def reset(self, c: int) -> None:
        self.returns[c] = 0.0
        self.elapsed[c] = 0.0

    def settle(self, rewards: np.ndarray, terminated: np.ndarray, active: np.ndarray) -> None:
        """Add each active car's period to its account and charge an early end (in place)."""
        if len(rewards) == 1:  # the single env: scalars (a step costs a few microseconds)
            if active[0]:
                self.returns[0] += rewards[0]
                self.elapsed[0] += self.dt
            if not (terminated[0] and active[0]):
                return
            ended: Any = (0,)
        else:
            self.returns += rewards  # 0 where inactive
            self.elapsed += self.dt * active
            if not terminated.any():
                return
            ended = np.flatnonzero(terminated & active)
        for c in ended:
            left = max(0.0, self.episode_s - self.elapsed[c])
            own = -self.returns[c] / max(self.elapsed[c], self.dt)
            penalty = max(self.rate, own) * left
            rewards[c] -= penalty
            self.returns[c] -= penalty


class _Policy(SampledController):
    """Stands for the agent in the engine's closed loop: its sensors, rate and noise."""

    def step(  # pragma: no cover - the env feeds actions itself
        self, t: float, y: np.ndarray, state: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError


@dataclass
class EnvSpec:
    """Everything that defines an environment (validated once).

    The fields are the keywords of :class:`~ridelab.envs.SuspensionEnv` (units there:
    rates in Hz, times in s, forces in N).

    Examples
    --------
    >>> spec = EnvSpec("sun2013-quarter", control_rate=50.0)
    >>> spec.config.vehicle.model, spec.control_rate, spec.physics_rate, spec.sensors
    ('quarter', 50.0, 1000.0, ('x',))
    >>> EnvSpec("sun2013", control_rate=300.0)
    Traceback (most recent call last):
    ...
    ridelab.errors.ConfigError: physics_rate (1000.0 Hz) must be a whole multiple of ...
    """

    config: Config
    actuation: str = "force"
    control_rate: float = 100.0
    physics_rate: float = 1000.0
    episode_s: float = 10.0
    sensors: tuple[str, ...] = ("x",)
    noise: SensorNoise = field(default_factory=SensorNoise)
    preview: int = 0
    preview_dt: float = 0.01
    road_class: str = "C"
    road_method: str = "band-limited"
    road: str = "random"
    road_options: Mapping[str, Any] = field(default_factory=dict)
    force_limit: float | None = None
    reward: RewardWeights = field(default_factory=RewardWeights)
    randomize: Mapping[str, Any] = field(default_factory=dict)
    overrides: Mapping[str, Any] = field(default_factory=dict)
    terminate_on_travel: bool | None = None
    delay: float = 0.0
    strict_actions: bool = False
    normalize: bool = False

    def __post_init__(self) -> None:
        from ridelab.studies._spec import Distribution

        if not isinstance(self.config, Config):
            self.config = load_config(self.config)
        if not isinstance(self.overrides, Mapping):
            raise ConfigError(
                "overrides must be a mapping of dotted config keys to values "
                f"(e.g. {{'vehicle.M': 1100.0}}), got {self.overrides!r}"
            )
        if self.overrides:  # the car's own parameters, before anything reads the config
            self.config = apply_overrides(self.config, dict(self.overrides))
            self.overrides = dict(self.overrides)
        if self.actuation not in ACTUATIONS:
            raise ConfigError(f"actuation must be one of {', '.join(ACTUATIONS)}, got "
                              f"{self.actuation!r}")  # fmt: skip
        for name in ("control_rate", "physics_rate", "episode_s", "preview_dt"):
            v = getattr(self, name)
            if not (is_real(v) and math.isfinite(v) and v > 0):
                raise ConfigError(f"{name} must be a finite number > 0, got {v!r}")
        ratio = self.physics_rate / self.control_rate
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ConfigError(
                f"physics_rate ({self.physics_rate} Hz) must be a whole multiple of "
                f"control_rate ({self.control_rate} Hz)"
            )
        n = self.episode_s * self.control_rate
        if self.episode_s * self.physics_rate > MAX_EPISODE_STEPS:
            raise ConfigError(
                f"episode_s = {self.episode_s:g} s is {self.episode_s * self.physics_rate:.3g} "
                f"physics steps, more than the {MAX_EPISODE_STEPS:,} an episode may have "
                "(its road is held in memory); use shorter episodes"
            )
        if abs(n - round(n)) > 1e-9 or round(n) < 1:
            raise ConfigError(f"episode_s ({self.episode_s} s) must be a whole number of "
                              "control periods")  # fmt: skip
        d = self.delay * self.physics_rate if is_real(self.delay) else -1.0
        if not (0.0 <= d <= ratio * (1 + 1e-12) and abs(d - round(d)) < 1e-9):
            raise ConfigError(
                f"delay must be a whole number of physics steps in [0, 1/control_rate] s, "
                f"got {self.delay!r}"
            )
        self.preview = check_count("preview", self.preview, minimum=0)
        if self.preview:
            p = self.preview_dt * self.physics_rate
            if abs(p - round(p)) > 1e-9 or round(p) < 1:
                raise ConfigError(
                    f"preview_dt must be a whole number (>= 1) of physics steps "
                    f"({1.0 / self.physics_rate:g} s), got {self.preview_dt!r}"
                )
        self.sensors = _sensor_names(self.sensors)
        sensor_set(build_vehicle(self.config), self.sensors)  # names checked here
        if not isinstance(self.noise, SensorNoise):
            raise ConfigError(f"noise must be a ridelab.sensors.SensorNoise, got "
                              f"{type(self.noise).__name__}")  # fmt: skip
        self.reward = RewardWeights.from_mapping(self.reward)
        if self.force_limit is None:
            fl = self.config.design.force_limit
            self.force_limit = 2000.0 if fl is None else float(fl)
        if not (is_real(self.force_limit) and math.isfinite(self.force_limit)
                and self.force_limit > 0):  # fmt: skip
            raise ConfigError(f"force_limit must be a finite number > 0 N, got "
                              f"{self.force_limit!r}")  # fmt: skip
        if self.terminate_on_travel is None:  # stops hold the travel: nothing to end on
            self.terminate_on_travel = not self.config.vehicle.has_stops
        self.terminate_on_travel = check_flag("terminate_on_travel", self.terminate_on_travel)
        self.strict_actions = check_flag("strict_actions", self.strict_actions)
        self.normalize = check_flag("normalize", self.normalize)
        class_G0(self.road_class)  # an unknown class fails now, not at the first reset
        self._check_road()
        if not isinstance(self.randomize, Mapping):
            raise ConfigError(f"randomize must be a mapping of config keys (or road_class) to "
                              f"distributions, got {self.randomize!r}")  # fmt: skip
        dists = {}
        for key, spec in dict(self.randomize).items():
            if key == "road_seed":
                raise ConfigError(
                    "randomize.road_seed: every episode already draws its own road seed "
                    "from reset(seed); remove it (or fix the road with a seeded reset)"
                )
            if key == "road_class":
                dists[key] = _road_class_distribution(spec)
                continue
            dists[key] = Distribution.parse(f"randomize.{key}", spec)
            if key not in _ROAD_KEYS:
                for v in dists[key].representatives():
                    # a bad key or value fails now; kv and theta1 set mu / alpha as a
                    # study's do (studies._schema.DERIVED_PARAMETERS)
                    apply_overrides(self.config, derived_overrides(self.config, key, v, {}))
        self._dists = dists

    def _check_road(self) -> None:
        """``road`` a registered road and ``road_options`` its keywords, checked by building
        it once for the spec's car (a random road's seed, class and method are the env's)."""
        from ridelab.roads import ROADS

        if not isinstance(self.road, str) or self.road not in ROADS:
            raise ConfigError(f"road must be one of {', '.join(sorted(ROADS))}, got {self.road!r}")
        if not isinstance(self.road_options, Mapping):
            raise ConfigError(f"road_options must be a mapping of the road's keywords, got "
                              f"{self.road_options!r}")  # fmt: skip
        self.road_options = dict(self.road_options)
        if self.road == "random":
            own = sorted({"seed", "road_class", "method"} & set(self.road_options))
            if own:
                raise ConfigError(
                    f"road_options {', '.join(own)}: a random road's seed comes from reset(seed), "
                    "its class and method from road_class and road_method"
                )
        episode_road(self, build_vehicle(self.config), 1.0, self.road_class, 0)

    @property
    def n_sub(self) -> int:
        """Physics steps per control period."""
        return round(self.physics_rate / self.control_rate)

    @property
    def delay_steps(self) -> int:
        """Physics steps by which an action is applied late (the computation delay)."""
        return round(self.delay * self.physics_rate)

    @property
    def h(self) -> float:
        return 1.0 / self.physics_rate

    @property
    def n_steps(self) -> int:
        return round(self.episode_s * self.control_rate) * self.n_sub

    @property
    def preview_steps(self) -> np.ndarray:
        d = max(1, round(self.preview_dt * self.physics_rate))
        return np.arange(1, self.preview + 1, dtype=np.int64) * d

    @property
    def road_preview(self) -> RoadPreview | None:
        """The observation's road preview as the sensor it is: the road ``preview_dt,
        2 preview_dt, ..`` ahead of each wheel, corner by corner (None without preview).
        A controller given it (``preview=spec.road_preview``, e.g. an exported policy's
        :class:`~ridelab.controllers.MLPController`) reads what the policy read."""
        if not self.preview:
            return None
        return RoadPreview(tuple(float(d) * self.h for d in self.preview_steps))

    def observation_names(self) -> tuple[str, ...]:
        """Names of the observation's entries: the sensors, then the road preview."""
        car = build_vehicle(self.config)
        names = sensor_set(car, self.sensors).names
        pv = self.road_preview
        return names + (pv.names(car) if pv is not None else ())

    def observation_scales(self) -> np.ndarray:
        """A fixed physical scale of each observation entry, by its unit (:data:`OBS_SCALES`;
        a force by ``force_limit``, a length by ``y_max``): with ``normalize=True`` the env
        observes each entry over its scale, so a policy's inputs are of order 1 and the
        same in ``simulate`` (``MLPController(..., obs_scale=spec.observation_scales())``);
        fixed, not running statistics, so a trained policy is portable."""
        car = build_vehicle(self.config)
        units = list(sensor_set(car, self.sensors).units)
        pv = self.road_preview
        if pv is not None:
            units += list(pv.units(car))
        y_max = float(self.config.vehicle.y_max)
        limit = float(self.force_limit) if self.force_limit is not None else 2000.0
        special = {"m": y_max, "N": limit}
        return np.array([special.get(u, OBS_SCALES.get(u, 1.0)) for u in units])

    @property
    def draws_elements(self) -> bool:
        """Whether an episode's car may have plant elements (unilateral tyres, stops): the
        config's, or ones the domain randomisation may draw."""
        return self.config.vehicle.nonlinear or any(k in _ELEMENT_KEYS for k in self._dists)

    @property
    def engine_stepped(self) -> bool:
        """Whether the engine's kernel steps the cars: a force loop,
        or plant elements (:attr:`draws_elements`)."""
        return self.actuation != "force" or self.draws_elements

    @property
    def randomises_car(self) -> bool:
        return any(k not in _ROAD_KEYS for k in self._dists)

    def draw(self, rng: np.random.Generator) -> tuple[Config, str, int]:
        """(config, road class, road seed) of one episode, from ``rng`` in a fixed order."""
        drawn: dict[str, Any] = {}
        road_class = self.road_class
        for key in sorted(self._dists):
            v = self._dists[key].draw(rng)
            if key == "road_class":
                road_class = str(v)
            elif key != "road_seed":
                drawn[key] = v
        overrides: dict[str, Any] = {}
        for key, v in drawn.items():  # kv reads the drawn theta1, as in a study
            overrides.update(derived_overrides(self.config, key, v, drawn))
        road_seed = int(rng.integers(0, 2**31 - 1))
        cfg = apply_overrides(self.config, overrides) if overrides else self.config
        return cfg, road_class, road_seed


ENV_KEYWORDS = tuple(f.name for f in fields(EnvSpec) if f.name != "config")
"""The keywords of the environments besides ``config`` (the fields of :class:`EnvSpec`)."""


def spec_from_keywords(config: Any, kwargs: Mapping[str, Any]) -> EnvSpec:
    """The :class:`EnvSpec` of an environment's keywords; an unknown keyword is refused in
    one line naming the known ones (rather than the dataclass's TypeError).

    Examples
    --------
    >>> spec_from_keywords("sun2013-quarter", {"episode_s": 1.0}).episode_s
    1.0
    >>> spec_from_keywords("sun2013-quarter", {"episode_len": 1.0})
    Traceback (most recent call last):
    ...
    ridelab.errors.ConfigError: unknown environment keyword 'episode_len'; known keywords: ...
    """
    check_known_keys(kwargs, ENV_KEYWORDS, "environment keyword",
                     f"known keywords: config, {', '.join(ENV_KEYWORDS)}")  # fmt: skip
    return EnvSpec(config=config, **kwargs)


def _sensor_names(sensors: Any) -> tuple[str, ...]:
    """``sensors`` (a name or a sequence of names) as a tuple; the names are checked by
    :func:`ridelab.sensors.sensor_set`."""
    if isinstance(sensors, str):
        return (sensors,)
    if isinstance(sensors, Mapping) or not hasattr(sensors, "__iter__"):
        raise ConfigError(f"sensors must be a sensor name or a list of names, got {sensors!r}")
    return tuple(sensors)


def _road_class_distribution(spec: Any) -> Any:
    """``randomize["road_class"]``: a list of ISO 8608 classes (or a ``{"choice": [...]}``
    table), each checked now rather than when an episode draws it."""
    from ridelab.studies._spec import Distribution

    where = "randomize.road_class"
    if isinstance(spec, str):
        spec = [spec]
    if not isinstance(spec, Mapping):
        if not isinstance(spec, list | tuple):
            raise ConfigError(f"{where} must be a list of ISO 8608 classes (e.g. ['B', 'C']), "
                              f"got {spec!r}")  # fmt: skip
        spec = {"choice": list(spec)}
    dist = Distribution.parse(where, spec)
    if dist.kind != "choice":
        raise ConfigError(f"{where} must be a list of ISO 8608 classes (a choice), got "
                          f"{dist.describe()}")  # fmt: skip
    for name in dist.params:
        class_G0(name)
    return dist


@dataclass
class CarMatrices:
    """One car's discretised loop and the rows of the reward terms and sensors."""

    PhiT: np.ndarray
    GT: np.ndarray
    Gn1T: np.ndarray
    Gn2T: np.ndarray
    GhT: np.ndarray
    acc_row: np.ndarray
    T: np.ndarray
    tyre: np.ndarray
    W0: np.ndarray
    y_max: float
    YsT: np.ndarray
    YwT: np.ndarray
    YhT: np.ndarray
    n_lag: int
    lag_index: np.ndarray
    std: np.ndarray
    bias: np.ndarray
    loop: Any


def car_matrices(spec: EnvSpec, config: Config) -> CarMatrices:
    """The engine's closed loop of a sampled law (the agent) with ideal actuators on the car
    of ``config``, discretised at the physics step."""
    from ridelab.simulation._linear import closed_loop, discretise

    car = build_vehicle(config)
    m = car.n_corners
    law = _Policy(spec.control_rate, spec.sensors, m, noise=spec.noise, name="agent")
    loop = closed_loop(car, None, law, 0.0)
    disc = discretise(loop, spec.h)
    sens = sensor_set(car, spec.sensors)
    std, bias, tau = spec.noise.resolve(sens.names)
    z_acc = sensor_set(car, ["z_acc"])
    if loop.Y is None:
        raise InvariantError("a sampled law's ClosedLoop carries its sensor read-out")
    Ys, Yw, Yh = loop.Y
    return CarMatrices(
        PhiT=disc.PhiT, GT=disc.GT, Gn1T=disc.Gn1T, Gn2T=disc.Gn2T, GhT=disc.GhT,
        acc_row=np.concatenate([z_acc.Cx[0], z_acc.DF[0], z_acc.Dw[0]]),
        T=np.ascontiguousarray(car.T),
        tyre=np.asarray(car.params.k_t, dtype=float), W0=car.static_wheel_loads(),
        y_max=float(car.params.y_max),
        YsT=np.ascontiguousarray(Ys.T), YwT=np.ascontiguousarray(Yw.T),
        YhT=np.ascontiguousarray(Yh.T),
        n_lag=loop.n_l, lag_index=np.nonzero(tau > 0)[0], std=std, bias=bias, loop=loop,
    )  # fmt: skip


_MATRIX_FIELDS = (
    "PhiT",
    "GT",
    "Gn1T",
    "Gn2T",
    "GhT",
    "acc_row",
    "T",
    "tyre",
    "W0",
    "YsT",
    "YwT",
    "YhT",
)


class Batch:
    """N linear cars with ideal actuators, each in its own episode, scored with the
    reward's effective ``weights`` (``envs._make.effective_weights``); ``serial`` picks the
    one-car kernel (no threads)."""

    def __init__(self, spec: EnvSpec, n: int, weights: np.ndarray, *, serial: bool = False) -> None:
        from ridelab.envs import _kernel as EK
        from ridelab.metrics._iso2631 import weighting_sos
        from ridelab.simulation._kernel import Road, Step

        if spec.engine_stepped:
            raise InvariantError(
                "the batched kernel drives linear cars with ideal actuators (make_batch)"
            )
        self.spec = spec
        self.n = n
        self.kernel = EK.step_car if serial else EK.step_cars
        self.observe = EK.observe_cars
        base = car_matrices(spec, spec.config)
        self.base = base
        self.m = build_vehicle(spec.config).n_corners
        n_mat = n if spec.randomises_car else 1
        self.mats = {f: np.repeat(np.asarray(getattr(base, f))[None], n_mat, axis=0)
                     for f in _MATRIX_FIELDS}  # fmt: skip
        self.mats["y_max"] = np.full(n_mat, base.y_max)
        ns = base.PhiT.shape[0]
        n_nodes = spec.n_steps + 1 + int(spec.preview_steps[-1] if spec.preview else 0)
        self.n_nodes = n_nodes
        self.S = np.zeros((n, ns))
        self.sos = np.ascontiguousarray(weighting_sos("Wk", spec.physics_rate))
        self.Z = np.zeros((n, self.sos.shape[0], 2))
        self.K = np.zeros(n, dtype=np.int64)
        self.W = np.zeros((n, n_nodes, self.m))
        self.Wd = np.zeros((n, 0, self.m))  # no rows: linear between nodes (until a road
        # with a closed-form velocity, an event, is drawn: then its slopes, as simulate)
        self.hv = np.zeros((n, self.m))
        self.hv_old = np.zeros((n, self.m))
        self.prev = np.zeros((n, self.m))
        self.terms = np.zeros((n, EK.N_TERMS))
        p = len(base.std)
        self.n_obs = p + self.m * spec.preview
        self.obs = np.zeros((n, self.n_obs), dtype=np.float32)
        self.noise = np.zeros((n, p))
        self.rngs: list[np.random.Generator | None] = [None] * n
        self.roads: list[Any] = [None] * n
        self.configs: list[Config] = [spec.config] * n
        self.aw2_sum = np.zeros(n)
        self.samples = np.zeros(n, dtype=np.int64)
        self.rewards = np.zeros(n)
        self.terminated = np.zeros(n, dtype=bool)
        self.truncated = np.zeros(n, dtype=bool)
        # the spec's derived values, looked up once (a step is a few microseconds)
        self._n_sub, self._h, self._n_steps = spec.n_sub, spec.h, spec.n_steps
        self._preview = spec.preview_steps
        if spec.force_limit is None:
            raise InvariantError("EnvSpec.__post_init__ fills it in")
        self._limit = float(spec.force_limit)
        self._weights = weights
        self.cost = EpisodeCost(spec, n)
        self._inv_scale = (1.0 / spec.observation_scales()).astype(np.float32)
        if not spec.normalize:
            self._inv_scale = None
        self._stop_on_travel = bool(spec.terminate_on_travel)
        self._delay_steps = spec.delay_steps
        self._noisy = bool(np.any(base.std > 0))
        M = self.mats
        self._cars = EK.Cars(self.S, self.Z, self.K, self.hv, self.hv_old, self.prev,
                             self.terms, self.aw2_sum, self.samples)  # fmt: skip
        self._steps = Step(spec.h, M["PhiT"], M["GT"], M["Gn1T"], M["Gn2T"], M["GhT"])
        self._road = Road(self.W, self.Wd)
        self._rows = EK.TermRows(M["acc_row"], M["T"], M["tyre"], M["W0"], M["y_max"],
                                 np.zeros(n_mat), self.sos)  # fmt: skip
        self._sensing = EK.Sensing(M["YsT"], M["YwT"], M["YhT"], self._preview, self.noise,
                                   self.obs)  # fmt: skip
        self._control = EK.Control(self._n_sub, self._n_steps, self._delay_steps, self._limit,
                                   self._weights, self._stop_on_travel)  # fmt: skip
        self._outcome = EK.Outcome(self.rewards, self.terminated, self.truncated)
        self._entry: Callable[..., object] | None = None

    # -- episodes ------------------------------------------------------------------------
    def reset_car(self, c: int, rng: np.random.Generator) -> None:

        spec = self.spec
        self.rngs[c] = rng
        cfg, road_class, road_seed = spec.draw(rng)
        if cfg.vehicle.nonlinear:  # engine_stepped covers every key that could do this
            raise InvariantError("a car with plant elements in the linear batch")
        self.configs[c] = cfg
        if spec.randomises_car:
            mats = car_matrices(spec, cfg)
            for f in _MATRIX_FIELDS:
                self.mats[f][c] = getattr(mats, f)
            self.mats["y_max"][c] = mats.y_max
        car = build_vehicle(cfg)
        t_nodes = np.arange(self.n_nodes) * spec.h
        road = episode_road(spec, car, float(t_nodes[-1]), road_class, road_seed)
        self.roads[c] = road
        self.W[c] = road.displacement(t_nodes)
        v = road.velocity(t_nodes)
        if v is not None:  # a closed-form slope: the engine's cubic Hermite between nodes
            if self.Wd.shape[1] == 0:
                self.Wd = np.zeros((self.n, self.n_nodes, self.m))
                self._road = self._road._replace(Wd=self.Wd)
            self.Wd[c] = v
        self.S[c] = 0.0
        if self.base.n_lag:  # lagged sensors start settled on their initial signal
            y0 = sensor_set(car, spec.sensors).measure(np.zeros(car.n_states),
                                                       np.zeros(self.m), self.W[c, 0])  # fmt: skip
            nx = car.n_states
            self.S[c, nx : nx + self.base.n_lag] = y0[self.base.lag_index]
        self.Z[c] = 0.0
        self.K[c] = 0
        self.hv[c] = 0.0
        self.prev[c] = 0.0
        self.aw2_sum[c] = 0.0
        self.samples[c] = 0
        self.cost.reset(c)
        self._draw_noise(c)

    def _draw_noise(self, c: int) -> None:
        base = self.base
        if self._noisy:
            rng = self.rngs[c]
            if rng is None:
                raise InvariantError("rng is not None")
            self.noise[c] = base.bias + base.std * rng.standard_normal(len(base.std))
        else:
            self.noise[c] = base.bias

    def observe_all(self, active: np.ndarray) -> None:
        self.observe(self._cars, self.W, self._sensing, active)
        if self._inv_scale is not None:  # the rows just observed, once
            self.obs[active] *= self._inv_scale

    def step(self, actions: np.ndarray, active: np.ndarray) -> np.ndarray:
        """Apply the scaled ``actions`` (n, m) in [-1, 1] to the cars with ``active`` and
        advance them one control period; returns the rewards (n,) (0 where inactive)."""
        a = np.ascontiguousarray(actions, dtype=np.float64).reshape(self.n, self.m)
        on = np.ascontiguousarray(active, dtype=np.bool_).reshape(self.n)
        if self._noisy:
            for c in np.flatnonzero(on):
                self._draw_noise(int(c))  # the measurement at the end of this period
        args = (self._cars, self._steps, self._road, self._rows, self._sensing,
                self._control, on, a, self._outcome)  # fmt: skip
        if self._entry is None:  # the records are fixed, a and on of one type: bind once
            from ridelab.simulation._kernel import entry_point

            self._entry = entry_point(self.kernel, args)
        self._entry(*args)
        if self._inv_scale is not None:  # the rows just observed, once
            self.obs[on] *= self._inv_scale
        self.cost.settle(self.rewards, self.terminated, on)
        return self.rewards

    def status(self) -> tuple[np.ndarray, np.ndarray]:
        """(terminated, truncated) of every car after its last step."""
        return self.terminated, self.truncated

    def info_terms(self, c: int) -> dict[str, float]:
        from ridelab.envs import _kernel as EK

        t = self.terms[c]
        return {
            "aw2": float(t[EK.T_AW2]), "travel2": float(t[EK.T_TRAVEL2]),
            "tyre2": float(t[EK.T_TYRE2]), "power": float(t[EK.T_POWER]),
            "action_rate2": float(t[EK.T_RATE]), "travel_max": float(t[EK.T_TRAVEL_MAX]),
            "lift_off": bool(t[EK.T_LIFT] > 0.5), "t": float(self.K[c] * self.spec.h),
        }  # fmt: skip

    def replay_record(self, c: int) -> tuple[np.ndarray, np.ndarray]:
        """(car ``c``'s state, the force it holds over this period (N)): what ``evaluate``
        records to replay an episode through ``simulate``."""
        return self.S[c].copy(), self.hv[c].copy()

    def info_arrays(self) -> dict[str, np.ndarray]:
        """:meth:`info_terms` of every car at once: one array (n,) per key."""
        from ridelab.envs import _kernel as EK

        t = self.terms
        return {
            "aw2": t[:, EK.T_AW2].copy(), "travel2": t[:, EK.T_TRAVEL2].copy(),
            "tyre2": t[:, EK.T_TYRE2].copy(), "power": t[:, EK.T_POWER].copy(),
            "action_rate2": t[:, EK.T_RATE].copy(), "travel_max": t[:, EK.T_TRAVEL_MAX].copy(),
            "lift_off": t[:, EK.T_LIFT] > 0.5, "t": self.K * self.spec.h,
        }  # fmt: skip

    def episode_a_w(self, c: int) -> float:
        """ISO 2631-1 a_w at the CG over the episode so far (m/s^2)."""
        return float(np.sqrt(self.aw2_sum[c] / max(self.samples[c], 1)))

    def frame_state(self, c: int) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray]:
        """(car, positions q, road under the wheels, force / limit) of car ``c`` now."""
        car = build_vehicle(self.configs[c])
        k = int(min(self.K[c], self.n_nodes - 1))
        return car, self.S[c, : car.n_dof].copy(), self.W[c, k].copy(), self.hv[c] / self._limit
