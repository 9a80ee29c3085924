"""A closed loop prepared once, and the solvers that integrate it.

:func:`prepare` resolves (config, controller, plant, design) into a :class:`PreparedLoop`:
the configs, the controller and the typed law it offers, the plant's car and actuator, the
engine's closed loop at the loop's linearisation point and its stability. ``simulate``,
``frequency_response``, ``stability_margins`` and ``random_road_rms`` accept one in place of
their (config, controller, plant, design) arguments, so a loop run many times (a study's
runs on one car, a bump and a random road, a margin search) is resolved and built once.

:class:`Fast` and :class:`Scipy` are the two solvers as objects (``method="fast"`` and
``"scipy"`` are their names), each carrying its own options.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from ridelab.actuators import ElectroHydraulic
from ridelab.config import Config
from ridelab.controllers import Controller, ForceLoopLaw, Law, LinearLaw, fast_refusal, law_of
from ridelab.controllers._capability import keep_on, kept_on
from ridelab.errors import SimulationError
from ridelab.simulation._linear import ClosedLoop, closed_loop, valve_law_cancels
from ridelab.simulation._setup import LoopSetup, setup_loop
from ridelab.simulation._stability import Stability, loop_stability, stability_of
from ridelab.vehicles import Vehicle

__all__ = ["STIFF_RATE_LIMIT", "Fast", "PreparedLoop", "Scipy", "Solver", "prepare", "solver_of"]


@dataclass(frozen=True)
class Fast:
    """The compiled exponential integrator (``method="fast"``).

    Attributes
    ----------
    dt : integration step (s) dividing the output step; None: the output step, or a tenth
        of it where the valve law does not cancel (see ``simulate``).

    Examples
    --------
    >>> import ridelab
    >>> res = ridelab.simulate("sun2013-quarter", "arc", t_end=0.1, method=Fast(dt=5e-4))
    >>> res.info["method"], res.info["dt"]
    ('fast', 0.0005)
    """

    dt: float | None = None
    name = "fast"


@dataclass(frozen=True)
class Scipy:
    """The LSODA reference on the readable numpy laws (``method="scipy"``).

    Attributes
    ----------
    rtol : relative tolerance of LSODA.

    Examples
    --------
    >>> import ridelab
    >>> res = ridelab.simulate("sun2013-quarter", "passive", t_end=0.1, method=Scipy(1e-10))
    >>> res.info["method"], res.info["rtol"]
    ('scipy', 1e-10)
    """

    rtol: float = 1e-9
    name = "scipy"


Solver = Fast | Scipy


def solver_of(method: Any, dt: float | None, rtol: float) -> Solver:
    """The solver a ``method=`` name stands for, with ``dt`` (fast) or ``rtol`` (scipy), or
    a :class:`Fast` / :class:`Scipy` given as the method itself."""
    if isinstance(method, Fast | Scipy):
        return method
    if method == "fast":
        return Fast(dt)
    if method == "scipy":
        return Scipy(rtol)
    raise SimulationError(
        f"unknown method {method!r}; known methods: fast, scipy (or a Fast / Scipy solver)"
    )


@dataclass(frozen=True, eq=False)
class PreparedLoop:
    """One closed loop, resolved and built once: what ``simulate`` runs, kept to run again.

    Attributes
    ----------
    setup : the resolved parts (design and
        plant configs, controller, the plant's car and actuator, the design's facts).
    law : the typed law the controller offers (:func:`~ridelab.controllers.law_of`).

    Examples
    --------
    >>> import ridelab
    >>> loop = ridelab.prepare("sun2013-quarter", "arc")
    >>> type(loop.law).__name__, loop.closed.L.shape, loop.stability.stable
    ('ForceLoopLaw', (5, 5), True)
    >>> bump = ridelab.simulate(loop, road="bump", t_end=0.5)
    >>> rough = ridelab.simulate(loop, road="random", t_end=0.5)
    >>> bump.controller, rough.controller
    ('arc', 'arc')
    """

    setup: LoopSetup
    law: Law

    @property
    def controller(self) -> Controller:
        return self.setup.controller

    @property
    def vehicle(self) -> Vehicle:
        """The plant's car."""
        return self.setup.vehicle

    @property
    def hydraulics(self) -> ElectroHydraulic | None:
        """The plant's electrohydraulic actuator where the law drives it, else None."""
        return self.setup.hydraulics

    @property
    def design_config(self) -> Config:
        return self.setup.design_config

    @property
    def plant_config(self) -> Config:
        return self.setup.plant_config

    @property
    def theta0(self) -> float:
        """The estimate at which the loop is linearised (N/m^5): a force loop's initial
        theta_hat, 0 for other laws."""
        return float(self.law.loop.gains.theta0) if isinstance(self.law, ForceLoopLaw) else 0.0

    @cached_property
    def fast_refusal(self) -> str | None:
        """Why the compiled engine cannot run the controller as it defines itself, or None."""
        return fast_refusal(self.controller)

    @cached_property
    def closed(self) -> ClosedLoop:
        """The engine's closed loop at :attr:`theta0` (what the fast engine integrates and
        the stability check reads); a SimulationError for a law the engine cannot run."""
        if self.fast_refusal is not None:
            raise SimulationError(self.fast_refusal)
        return closed_loop(self.vehicle, self.hydraulics, self.controller, self.theta0)

    @cached_property
    def stability(self) -> Stability:
        """The loop's stability at :attr:`theta0` (``assessed=False`` where it has no
        continuous linear loop: a sampled or bare law)."""
        law = self.law
        virtual = law.virtual if isinstance(law, ForceLoopLaw) else law
        if self.fast_refusal is not None or not isinstance(virtual, LinearLaw):
            # no continuous linear loop: loop_stability says which reason
            return loop_stability(self.vehicle, self.hydraulics, self.controller)
        th = self.theta0 if isinstance(law, ForceLoopLaw) else None
        return stability_of(self.vehicle, self.closed, th)

    def stability_at(self, theta_hat: float) -> Stability:
        """The stability of the loop linearised at another estimate (an adaptive loop's
        final one)."""
        if theta_hat == self.theta0:
            return self.stability
        return loop_stability(self.vehicle, self.hydraulics, self.controller, theta_hat)

    @cached_property
    def valve_exact(self) -> bool:
        """Whether the law's valve inversion is exact on the plant."""
        return valve_law_cancels(self.hydraulics, self.controller)


STIFF_RATE_LIMIT = 1e8
"""Fastest mode (1/s) a car's model (``Ap``) may have; a car's fastest, the wheel hop, is
about 1e2 1/s. Beyond it (a mass of micrograms, a stiffness of 1e15 N/m) the model is
numerically stiff: double precision cannot integrate it, so ``simulate`` refuses it, saying
so (it is not an instability)."""


@functools.lru_cache(maxsize=256)
def _fastest_rate(car: Vehicle) -> float:
    """Spectral radius of the car's Ap (1/s), inf if it has non-finite entries; vehicles are
    immutable and shared, so this is computed once per parameter set."""
    with np.errstate(all="ignore"):
        if not np.all(np.isfinite(car.Ap)):
            return math.inf
        return float(np.max(np.abs(np.linalg.eigvals(car.Ap))))


def _check_stiffness(cfg: Config, role: str) -> None:
    """Refuse a car whose model no integrator can resolve (see STIFF_RATE_LIMIT), naming the
    implausible parameters, before a controller is designed for it."""
    from ridelab.config._loader import implausible_parameters
    from ridelab.vehicles import build_vehicle

    car = build_vehicle(cfg)
    rate = _fastest_rate(car)
    finite = math.isfinite(rate)
    if finite and math.isfinite(rate) and rate <= STIFF_RATE_LIMIT:
        return
    found = implausible_parameters(cfg)
    cause = (
        f"physically implausible: {'; '.join(found)}"
        if found
        else "check the parameters and their units"
    )
    speed = f"a rate of {rate:.3g} 1/s" if math.isfinite(rate) else "a rate beyond double precision"
    raise SimulationError(
        f"the {role} is numerically stiff, not unstable: its fastest mode has {speed} (a "
        f"car's is about 1e2 1/s; the limit is {STIFF_RATE_LIMIT:.0e} 1/s), which cannot be "
        f"integrated in double precision; {cause}"
    )


def resolve_loop_configs(config: Any, plant: Any) -> tuple[Config, Config]:
    """(design model, plant) configs from ``config`` and ``plant``, refusing arguments of
    the wrong kind with one line each."""
    import os

    from ridelab.config import apply_overrides, load_config

    if isinstance(config, Config):
        design_cfg = config
    elif isinstance(config, str | os.PathLike):
        design_cfg = load_config(os.fspath(config))
    else:
        raise SimulationError(
            f"config must be a Config, a preset name or a TOML path, got {type(config).__name__}"
        )
    if plant is None:
        plant_cfg = design_cfg
    elif isinstance(plant, Config):
        plant_cfg = plant
    elif isinstance(plant, str | os.PathLike):  # a preset or file is a plant config too
        plant_cfg = load_config(os.fspath(plant))
    elif isinstance(plant, Mapping) and all(isinstance(k, str) for k in plant):
        plant_cfg = apply_overrides(design_cfg, plant)
    else:
        raise SimulationError(
            "plant must be a Config, a preset name or TOML path, or a mapping of dotted "
            f"overrides such as {{'vehicle.M': 1300.0}}; got {type(plant).__name__} {plant!r}"
        )
    return design_cfg, plant_cfg


def check_design_argument(design: Any) -> None:
    """Refuse a ``design`` that is not an object with a finite gain H (m, 2n) and Lyapunov
    matrix P (2n, 2n)."""
    if design is None:
        return
    try:
        H = np.asarray(design.H, dtype=float)
        P = np.asarray(design.P, dtype=float)
    except AttributeError:
        raise SimulationError(
            "design must be a ridelab.synthesis.Design (or any object with the gain H "
            f"and the Lyapunov matrix P), got {type(design).__name__}"
        ) from None
    except (TypeError, ValueError):
        raise SimulationError("design.H and design.P must be arrays of numbers") from None
    if H.ndim != 2 or P.ndim != 2 or P.shape != (H.shape[1], H.shape[1]):
        raise SimulationError(
            f"design.H must be (m, 2n) and design.P (2n, 2n), got {H.shape} and {P.shape}"
        )
    if not (np.all(np.isfinite(H)) and np.all(np.isfinite(P))):
        raise SimulationError("design.H and design.P must be finite")


def check_stiffness(design_cfg: Config, plant_cfg: Config) -> None:
    """Refuse a design model or plant no integrator can resolve (:data:`STIFF_RATE_LIMIT`)."""
    if plant_cfg is design_cfg:
        _check_stiffness(design_cfg, "car")
    else:
        _check_stiffness(design_cfg, "design model")
        _check_stiffness(plant_cfg, "plant")


def prepare(
    config: Config | str | Path = "sun2013",
    controller: str | Controller = "passive",
    *,
    plant: Config | Mapping[str, Any] | None = None,
    design: Any = None,
    use_cache: bool = True,
) -> PreparedLoop:
    """Resolve and build one closed loop (see :class:`PreparedLoop`).

    Parameters
    ----------
    config, controller, plant, design, use_cache
        As for :func:`ridelab.simulate`: the design model, the controller (a registered
        name, ``"module:factory"`` or an object), the simulated car if it differs, a given
        H-infinity design, whether a design may come from the disk cache.

    Returns
    -------
    PreparedLoop

    Examples
    --------
    >>> import ridelab
    >>> loop = ridelab.prepare("sun2013", "lqr", plant={"vehicle.M": 1300.0})
    >>> loop.plant_config.vehicle.M, loop.design_config.vehicle.M        # kg
    (1300.0, 1200.0)
    """
    design_cfg, plant_cfg = resolve_loop_configs(config, plant)
    check_design_argument(design)
    check_stiffness(design_cfg, plant_cfg)
    return loop_for(design_cfg, plant_cfg, controller, design=design, use_cache=use_cache)


def prepared_of(setup: LoopSetup) -> PreparedLoop:
    """The prepared loop of parts already resolved and checked."""
    return PreparedLoop(setup, law_of(setup.controller))


_LOOPS = "_ridelab_loops"
"""The name :func:`loop_for` keeps a controller object's prepared loops under, beside its
law (``controllers._capability.kept_on``): ``[(design model, plant, design, loop), ...]``."""

LOOPS_KEPT = 4
"""How many (design model, plant, design) loops a controller keeps, the most recently run:
a study or a margin search varies the plant from run to run, and a loop holds its car's
matrices."""


def loop_for(
    design_cfg: Config,
    plant_cfg: Config,
    controller: str | Controller,
    *,
    design: Any = None,
    use_cache: bool = True,
) -> PreparedLoop:
    """The prepared loop of ``controller`` on (``design_cfg``, ``plant_cfg``), checked
    configs. A controller object is immutable (its law is kept in it, ``law_of``), so its
    loop on the same design model, plant (equal configs) and ``design`` (the same object)
    is resolved, built and checked for stability once and kept in it
    (:data:`LOOPS_KEPT`): ``simulate(config, ctrl, ...)`` called again costs what a
    :class:`PreparedLoop` does. A name builds its controller, and its loop, each time."""
    if not isinstance(controller, Controller):
        return prepared_of(
            setup_loop(design_cfg, controller, plant=plant_cfg, design=design, use_cache=use_cache)
        )
    kept = kept_on(controller, _LOOPS, [])
    for i, (d, p, g, loop) in enumerate(kept):
        if (
            g is design
            and (d is design_cfg or d == design_cfg)
            and (p is plant_cfg or p == plant_cfg)
        ):  # the most recently run last: the first to be dropped first
            keep_on(controller, _LOOPS, [*kept[:i], *kept[i + 1 :], kept[i]])
            return loop
    loop = prepared_of(
        setup_loop(design_cfg, controller, plant=plant_cfg, design=design, use_cache=use_cache)
    )
    keep_on(controller, _LOOPS, [*kept[1 - LOOPS_KEPT :], (design_cfg, plant_cfg, design, loop)])
    return loop


def check_no_loop_parts(prepared: PreparedLoop, **given: Any) -> None:
    """Refuse (config, controller, plant, design) arguments next to a prepared loop, which
    already has its own: one line naming them."""
    extra = [k for k, v in given.items() if v is not None]
    if extra:
        raise SimulationError(
            f"a PreparedLoop already has its controller, plant and design; do not pass "
            f"{', '.join(extra)} with it (prepare another loop instead)"
        )
