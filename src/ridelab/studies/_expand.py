"""Run expansion: a study's runs (grid points x samples x roads x controllers), the seeded
random draws, and what each run hands the simulation.

Runs are numbered grid point, sample, road, controller (fastest). Sample ``s`` draws each
random key ``k`` from its own stream ``default_rng([seed, crc32(k), s])``, so every grid
point, road and controller meets the same draws (paired comparisons), and adding a key or
raising ``n`` leaves the other draws unchanged.
"""

from __future__ import annotations

import itertools
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ridelab.config import theta1_overrides
from ridelab.studies._schema import DESIGN_KEYS, DESIGN_PREFIXES, RoadSpec

if TYPE_CHECKING:
    from ridelab.studies._spec import Study

__all__ = ["Run", "RunInputs", "draws", "iter_runs", "run_inputs"]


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
    >>> run = next(iter(study.runs()))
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
    """What one run needs beyond the study: overrides of design model and plant, the road."""

    design_overrides: dict[str, Any]
    plant_overrides: dict[str, Any]
    road: RoadSpec
    road_options: dict[str, Any]
    design_key: tuple[tuple[str, Any], ...]
    seed: int | None


def draws(study: Study, sample: int) -> tuple[tuple[str, Any], ...]:
    """The random values of sample ``sample``: each key from its own seeded stream."""
    return tuple(
        (key, dist.draw(np.random.default_rng([study.seed, zlib.crc32(key.encode()), sample])))
        for key, dist in study.random
    )


def iter_runs(study: Study) -> Iterator[Run]:
    """Runs in run-id order: grid point, sample, road, controller (fastest)."""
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


def run_inputs(study: Study, run: Run) -> RunInputs:
    """Split a run's values into design-model overrides, plant-only overrides and road
    options (derived parameters expanded)."""
    design: dict[str, Any] = {}
    plant: dict[str, Any] = {}
    road = study.road(run.road)
    options = dict(road.options)
    for key, value in run.values:
        if key.startswith("road."):
            opt = key[len("road.") :]
            if opt != "seed" or road.takes_seed:
                options[opt] = value
            continue
        if key == "theta1":
            expanded = theta1_overrides(study.config, value)
        else:
            expanded = {key: value}
        (plant if key in study.plant_only else design).update(expanded)
    design_key = tuple(
        sorted(
            (k, v) for k, v in design.items() if k.startswith(DESIGN_PREFIXES) or k in DESIGN_KEYS
        )
    )
    seed = options.get("seed", 0) if road.takes_seed else None
    return RunInputs(design, plant, road, options, design_key, seed)
