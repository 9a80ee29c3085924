"""Expansion, the second step of a study: a validated study in, its runs out, and what each
run hands the simulation.

:func:`expand` is the entry point (``expand(study) -> list[Run]``); :func:`run_inputs`
splits one run's values into design-model overrides, plant overrides and road options.

Runs are numbered grid point, sample, road, controller (fastest). Sample ``s`` draws each
random key ``k`` from its own stream ``default_rng([seed, crc32(k), s])``, so every grid
point, road and controller meets the same draws (paired comparisons), and adding a key or
raising ``n`` leaves the other draws unchanged.

Expansion reads a study through :class:`RunSpace`, the fields it needs, and imports nothing
of the description module (:mod:`ridelab.studies._spec`): a :class:`~ridelab.studies.Study`
is one, and so is anything else that declares the same fields.
"""

from __future__ import annotations

import itertools
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from ridelab.config import Config
from ridelab.studies._schema import (
    DESIGN_KEYS,
    DESIGN_PREFIXES,
    Distribution,
    RoadSpec,
    derived_overrides,
)

__all__ = [
    "Run",
    "RunInputs",
    "RunSpace",
    "draws",
    "expand",
    "iter_runs",
    "road_spec",
    "run_inputs",
]


class RunSpace(Protocol):
    """What expansion reads of a study (the fields of :class:`~ridelab.studies.Study` of the
    same names): what is varied, and the base configuration the values apply to."""

    @property
    def config(self) -> Config: ...
    @property
    def controllers(self) -> tuple[str, ...]: ...
    @property
    def roads(self) -> tuple[RoadSpec, ...]: ...
    @property
    def grid(self) -> tuple[tuple[str, tuple[Any, ...]], ...]: ...
    @property
    def random(self) -> tuple[tuple[str, Distribution], ...]: ...
    @property
    def n(self) -> int: ...
    @property
    def plant_only(self) -> tuple[str, ...]: ...
    @property
    def seed(self) -> int: ...


@dataclass(frozen=True, slots=True)
class Run:
    """One simulation of a study.

    Attributes
    ----------
    run_id : position in the study's run order (0-based); the key of the result table.
    sample : index of the random draw (0 without ``[random]``).
    controller : controller name.
    road : road label.
    values : ``(key, value)`` of every swept key, in the study's column order.

    Examples
    --------
    >>> from ridelab.studies import load_study
    >>> study = load_study({"controllers": ["passive", "arc"],
    ...                     "roads": {"bump": {"name": "bump"},
    ...                               "rough": {"name": "random", "road_class": "C"}},
    ...                     "random": {"n": 3, "vehicle.M": {"uniform": [1100.0, 1300.0]}},
    ...                     "t_end": 1.0, "seed": 7})
    >>> run = expand(study)[0]
    >>> run.run_id, run.sample, run.controller, run.road, run.values[0][0]
    (0, 0, 'passive', 'bump', 'vehicle.M')
    >>> 1100.0 <= run.values[0][1] <= 1300.0            # kg, drawn with the study's seed
    True
    """

    run_id: int
    sample: int
    controller: str
    road: str
    values: tuple[tuple[str, Any], ...]


@dataclass(frozen=True)
class RunInputs:
    """What one run needs beyond the study: overrides of design model and plant, the road.

    Attributes
    ----------
    design_overrides : dotted overrides of the design model (and of the plant with it).
    plant_overrides : dotted overrides of the simulated plant alone (``plant_only`` keys).
    road : the run's road.
    road_options : keywords of :func:`ridelab.make_road` (the road's, then swept ones).
    design_key : the design-relevant overrides, sorted: which H-infinity design the run uses.
    seed : the random road's seed (None for other roads).
    """

    design_overrides: dict[str, Any]
    plant_overrides: dict[str, Any]
    road: RoadSpec
    road_options: dict[str, Any]
    design_key: tuple[tuple[str, Any], ...]
    seed: int | None


def expand(study: RunSpace) -> list[Run]:
    """All runs of ``study`` (index = run id): grid point, sample, road, controller (fastest).

    Examples
    --------
    >>> from ridelab.studies import load_study
    >>> study = load_study({"controllers": ["passive", "arc"],
    ...                     "grid": {"vehicle.M": [1100.0, 1300.0]}, "t_end": 1.0})
    >>> [(r.run_id, r.controller, dict(r.values)["vehicle.M"]) for r in expand(study)]
    [(0, 'passive', 1100.0), (1, 'arc', 1100.0), (2, 'passive', 1300.0), (3, 'arc', 1300.0)]
    """
    return list(iter_runs(study))


def iter_runs(study: RunSpace) -> Iterator[Run]:
    """The runs of :func:`expand`, one at a time."""
    keys = [k for k, _ in study.grid]
    memo: dict[int, tuple[tuple[str, Any], ...]] = {}  # draws shared by grid points
    run_id = 0
    for point in itertools.product(*(v for _, v in study.grid)):
        fixed = tuple(zip(keys, point, strict=True))
        for s in range(study.n):
            if s not in memo:
                memo[s] = draws(study, s)
            drawn = memo[s]
            for road in study.roads:
                for ctrl in study.controllers:
                    yield Run(run_id, s, ctrl, road.label, fixed + drawn)
                    run_id += 1


def draws(study: RunSpace, sample: int) -> tuple[tuple[str, Any], ...]:
    """The random values of sample ``sample``: each key from its own seeded stream."""
    return tuple(
        (key, dist.draw(np.random.default_rng([study.seed, zlib.crc32(key.encode()), sample])))
        for key, dist in study.random
    )


def road_spec(study: RunSpace, label: str) -> RoadSpec:
    """The road of ``study`` labelled ``label`` (KeyError if there is none)."""
    for r in study.roads:
        if r.label == label:
            return r
    raise KeyError(label)


def run_inputs(study: RunSpace, run: Run) -> RunInputs:
    """Split a run's values into design-model overrides, plant-only overrides and road
    options (derived parameters expanded).

    Examples
    --------
    >>> from ridelab.studies import load_study
    >>> study = load_study({"controllers": ["arc"], "road": {"name": "random"},
    ...                     "grid": {"vehicle.M": [1100.0], "road.seed": [3]},
    ...                     "plant_only": ["vehicle.M"], "t_end": 1.0})
    >>> inputs = run_inputs(study, expand(study)[0])
    >>> inputs.plant_overrides, inputs.design_overrides, inputs.seed   # kg; plant only
    ({'vehicle.M': 1100.0}, {}, 3)
    """
    design: dict[str, Any] = {}
    plant: dict[str, Any] = {}
    road = road_spec(study, run.road)
    options = dict(road.options)
    swept = dict(run.values)
    for key, value in run.values:
        if key.startswith("road."):
            opt = key[len("road.") :]
            if opt != "seed" or road.takes_seed:
                options[opt] = value
            continue
        expanded = derived_overrides(study.config, key, value, swept)
        (plant if key in study.plant_only else design).update(expanded)
    design_key = tuple(
        sorted(
            (k, v) for k, v in design.items() if k.startswith(DESIGN_PREFIXES) or k in DESIGN_KEYS
        )
    )
    seed = options.get("seed", 0) if road.takes_seed else None
    return RunInputs(design, plant, road, options, design_key, seed)
