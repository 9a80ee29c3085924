"""What the bench runs: the controllers a user brings and the references, each made for a
car with the suite's sensing, and what each one reads.

A user's controller may be a registered name, a plugin, ``"module:factory"``, a
:class:`~ridelab.controllers.Controller` object, a factory ``factory(config) -> Controller``
(called once per car with that car's configuration), or a trained policy
(:func:`policy_controller`). Every one but a registered reference runs through a factory the
study's workers call, which applies the suite's sensing to a controller that samples its
sensors (noise and bias by the sensor's unit, the computation delay).
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ridelab.benchmark._suite import Sensing, Suite
from ridelab.config import Config
from ridelab.controllers import SampledController
from ridelab.errors import BenchError, RidelabError
from ridelab.sensors import SensorNoise

__all__ = [
    "Entrant",
    "PolicyController",
    "describe_sensing",
    "entrants",
    "policy_controller",
    "sensed",
]


@dataclass(frozen=True)
class Entrant:
    """A controller on the bench: its name, where it comes from (``registered``,
    ``plugin``, ``module:factory``, ``object``, ``factory``, ``policy``), whether it is a
    reference, and the factory its runs are made with (None: a registered name, made by the
    study itself with its shipped design)."""

    name: str
    source: str
    reference: bool
    factory: Callable[[Config], Any] | None


class _Named:
    """Factory of a name (a plugin or ``module:factory``) with the suite's sensing.

    A ``module:factory`` module found where this process found it (the current directory
    of the ``ridelab`` command, say) is found there by the worker too, even one started
    before that folder was on this process's ``sys.path``."""

    def __init__(self, name: str, sensing: Sensing) -> None:
        self.name, self.sensing = name, sensing
        self.folder = _module_folder(name)

    def __call__(self, config: Config) -> Any:
        import sys

        from ridelab.controllers import make_controller

        if self.folder is not None and self.folder not in sys.path:
            sys.path.append(self.folder)
        return sensed(make_controller(self.name, config), config, self.sensing)


def _module_folder(name: str) -> str | None:
    """The ``sys.path`` entry a top-level ``module:factory`` module was found in, if it is a
    plain file of a folder (None for packages, plugins and registered names)."""
    import importlib.util
    from pathlib import Path

    if ":" not in name or "." in name.split(":", 1)[0]:
        return None
    try:
        spec = importlib.util.find_spec(name.split(":", 1)[0])
    except (ImportError, ValueError):
        return None
    if spec is None or not spec.origin or spec.submodule_search_locations is not None:
        return None
    return str(Path(spec.origin).resolve().parent)


class _Made:
    """Factory around a user's object or factory, with the suite's sensing."""

    def __init__(self, thing: Any, sensing: Sensing) -> None:
        self.thing, self.sensing = thing, sensing

    def __call__(self, config: Config) -> Any:
        if _is_controller(self.thing):
            ctrl = copy.deepcopy(self.thing)  # the user's object is never changed
        else:
            try:
                ctrl = self.thing(config)
            except RidelabError:
                raise
            except Exception as exc:
                raise BenchError(
                    f"the controller factory {_label(self.thing)} raised "
                    f"{type(exc).__name__}: {exc}"
                ) from None
            if not _is_controller(ctrl):
                raise BenchError(
                    f"the controller factory {_label(self.thing)} returned {type(ctrl).__name__}, "
                    "not a controller"
                )
        return sensed(ctrl, config, self.sensing)


def _is_controller(x: Any) -> bool:
    # a class (a factory of its instances) has the attributes too: it is not an instance
    return not isinstance(x, type) and hasattr(x, "n_corners") and hasattr(x, "command")


def _label(x: Any) -> str:
    return getattr(x, "__qualname__", None) or type(x).__name__


def sensed(ctrl: Any, config: Config, sensing: Sensing) -> Any:
    """``ctrl`` with the suite's sensing when it samples its sensors (a
    :class:`~ridelab.controllers.SampledController`): noise and bias of each sensor by its
    unit, and the suite's delay where it is longer than the controller's own (at most one
    sample period). Other controllers are returned as they are."""
    if not isinstance(ctrl, SampledController) or sensing.is_zero:
        return ctrl
    from ridelab.sensors import sensor_set
    from ridelab.vehicles import build_vehicle

    signals = sensor_set(build_vehicle(config), tuple(ctrl.sensors))
    noise, bias = dict(sensing.noise), dict(sensing.bias)
    ctrl.noise = SensorNoise(
        std={n: noise.get(u, 0.0) for n, u in zip(signals.names, signals.units, strict=True)},
        bias={n: bias.get(u, 0.0) for n, u in zip(signals.names, signals.units, strict=True)},
        tau=ctrl.noise.tau,
    )
    ctrl.delay = min(max(float(ctrl.delay), sensing.delay), 1.0 / float(ctrl.rate))
    if ctrl.preview is not None:  # a road-preview sensor measures heights: the "m" noise
        import dataclasses

        ctrl.preview = dataclasses.replace(
            ctrl.preview, std=noise.get("m", 0.0), bias=bias.get("m", 0.0)
        )
    return ctrl


def describe_sensing(ctrl: Any, config: Config) -> dict[str, Any]:
    """What a controller reads on ``config``'s car: its kind, signals, the privileged ones
    (not measurable on a car), its sample rate (None: continuous) and whether the suite's
    noise reached it."""
    from ridelab.controllers import CommandLaw, ForceLoopLaw, SampledLaw, law_of
    from ridelab.sensors import sensor_set
    from ridelab.vehicles import build_vehicle

    car = build_vehicle(config)
    offer = law_of(ctrl)
    reader = offer.virtual if isinstance(offer, ForceLoopLaw) else offer
    # a bare command() reads the whole state; a force loop, its virtual law's sensors
    names = ("x",) if isinstance(reader, CommandLaw) else reader.law.sensors
    signals = sensor_set(car, tuple(names)) if names else None
    noise = getattr(ctrl, "noise", None)
    sampled = reader.law if isinstance(reader, SampledLaw) else None
    preview = getattr(sampled, "preview", None)
    return {
        "kind": offer.label,
        "signals": list(signals.names) if signals is not None else [],
        "privileged": [n for n, p in zip(signals.names, signals.privileged, strict=True) if p]
        if signals is not None
        else [],
        "rate_hz": float(ctrl.rate) if isinstance(ctrl, SampledController) else None,
        "delay_s": float(ctrl.delay) if isinstance(ctrl, SampledController) else None,
        "suite_noise": bool(noise is not None and not noise.is_zero),
        # the road ahead of each wheel (not privileged: a car can have the sensor)
        **({"preview": preview.describe()} if preview is not None else {}),
    }


class PolicyController(SampledController):
    """A trained policy ``policy(obs) -> action`` run as a sampled controller, exactly as the
    Gymnasium envs define it: ``obs`` the named sensors (float32), ``action`` in [-1, 1] per
    actuator (clipped), the force ``action * force_limit`` (N). Made by
    :func:`policy_controller` for each car.

    Examples
    --------
    >>> import numpy as np
    >>> ctrl = PolicyController(lambda obs: 2.0 * obs, sensors=["s1"], n_corners=1,
    ...                         rate=100.0, force_limit=1000.0, name="mine")
    >>> ctrl.step(0.0, np.array([0.25]), ctrl.reset(None))[0]    # 0.5 x 1000 N
    array([500.])
    >>> ctrl.step(0.0, np.array([3.0]), ctrl.reset(None))[0]     # clipped to 1
    array([1000.])
    """

    def __init__(
        self,
        policy: Callable[[np.ndarray], Any],
        *,
        sensors: Sequence[str],
        n_corners: int,
        rate: float,
        force_limit: float,
        name: str,
        preview: Any = None,
    ) -> None:
        super().__init__(rate, tuple(sensors), n_corners, name=name, preview=preview)
        self.policy = policy
        self.force_limit = float(force_limit)

    def step(self, t: float, y: np.ndarray, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        action = np.asarray(self.policy(np.asarray(y, dtype=np.float32)), dtype=float)
        return np.clip(action.reshape(-1), -1.0, 1.0) * self.force_limit, state


@dataclass(frozen=True)
class _PolicyFactory:
    policy: Callable[[np.ndarray], Any]
    sensors: tuple[str, ...]
    rate: float
    force_limit: float | None
    name: str
    preview: Any = None

    def __call__(self, config: Config) -> PolicyController:
        limit = self.force_limit if self.force_limit is not None else config.design.force_limit
        if limit is None:
            raise BenchError(
                f"policy {self.name!r}: give force_limit (N); the car's design.force_limit is unset"
            )
        return PolicyController(
            self.policy,
            sensors=self.sensors,
            n_corners=config.vehicle.n_corners,
            rate=self.rate,
            force_limit=limit,
            name=self.name,
            preview=self.preview,
        )


def policy_controller(
    policy: Callable[[np.ndarray], Any],
    *,
    sensors: Sequence[str] = ("x",),
    rate: float = 100.0,
    force_limit: float | None = None,
    name: str = "policy",
    preview: Any = None,
) -> Callable[[Config], PolicyController]:
    """A policy trained on the envs, as the bench (or ``simulate``) runs it.

    Parameters
    ----------
    policy
        ``policy(obs) -> action``: ``obs`` the env's observation (the named ``sensors``,
        float32), ``action`` the normalised forces in [-1, 1] (e.g. ``lambda o:
        model.predict(o, deterministic=True)[0]`` for stable-baselines3).
    sensors, rate, force_limit
        The env's ``sensors``, ``control_rate`` (Hz) and ``force_limit`` (N; default the
        car's ``design.force_limit``, as in the env).
    preview
        The env's road preview (``EnvSpec.road_preview``) when it was trained with one.
    name
        The controller's name on the scorecard.

    Returns
    -------
    A factory ``factory(config) -> PolicyController`` for each car of a suite.

    Examples
    --------
    >>> import numpy as np
    >>> from ridelab.config import load_config
    >>> make = policy_controller(lambda obs: -np.ones(1), sensors=["s1"], rate=100.0)
    >>> ctrl = make(load_config("sun2013-quarter"))
    >>> ctrl.step(0.0, np.zeros(1), ctrl.reset(None))[0]      # -1 x force_limit (N)
    array([-2000.])
    """
    if not callable(policy):
        raise BenchError(f"policy must be callable as policy(obs) -> action, got {policy!r}")
    return _PolicyFactory(policy, tuple(sensors), float(rate), force_limit, str(name), preview)


def entrants(controllers: Any, suite: Suite) -> list[Entrant]:
    """The user's controllers (any of the forms above, one or a list, or a mapping of name
    to controller) and the suite's references, in that order, each once.

    Raises
    ------
    BenchError
        An unknown name, a name given twice, or a thing that is not a controller.
    """
    from ridelab.controllers import CONTROLLERS, needs_design

    if controllers is None:
        items: list[tuple[str | None, Any]] = []
    elif isinstance(controllers, Mapping):
        items = [(str(k), v) for k, v in controllers.items()]
    elif isinstance(controllers, str) or not isinstance(controllers, Sequence):
        items = [(None, controllers)]
    else:
        items = [(None, c) for c in controllers]
    out: list[Entrant] = []
    for given, thing in items:
        if isinstance(thing, str):
            name = given or thing
            try:
                needs_design(thing)  # resolves the name; says what is known
            except RidelabError as exc:
                raise BenchError(str(exc)) from None
            if thing in CONTROLLERS:
                source = "registered"
            else:
                source = "module:factory" if ":" in thing else "plugin"
            if thing in suite.references and given is None:
                continue  # a reference: it runs anyway
            # a registered name under its own name is made by the study (with its shipped
            # design); anything else by a factory in the worker, which applies the sensing
            # (and loads its design from the cache the parent filled)
            plain = given is None and source == "registered"
            factory = None if plain else _Named(thing, suite.sensing)
            out.append(Entrant(name, source, False, factory))
        elif _is_controller(thing):
            name = given or str(getattr(thing, "name", "") or type(thing).__name__.lower())
            out.append(Entrant(name, "object", False, _Made(thing, suite.sensing)))
        elif isinstance(thing, _PolicyFactory):
            out.append(Entrant(given or thing.name, "policy", False, _Made(thing, suite.sensing)))
        elif callable(thing):
            name = given or str(getattr(thing, "__name__", "") or type(thing).__name__.lower())
            out.append(Entrant(name, "factory", False, _Made(thing, suite.sensing)))
        else:
            raise BenchError(
                f"cannot bench {thing!r}: give a controller name, a Controller, a factory "
                "factory(config) -> Controller or a policy_controller(...)"
            )
    names = [e.name for e in out]
    for e in out:
        if names.count(e.name) > 1:
            raise BenchError(f"controller name {e.name!r} is given twice; name them with a mapping")
        if e.name in suite.references:
            raise BenchError(
                f"controller name {e.name!r} is a reference of suite {suite.name!r}; name yours "
                f"otherwise (a mapping {{'my-{e.name}': ...}})"
            )
        if not e.name or any(c in e.name for c in "/\\#\n"):
            raise BenchError(f"controller name {e.name!r} must be non-empty without / \\ or #")
    out += [Entrant(r, "registered", True, None) for r in suite.references]
    return out
