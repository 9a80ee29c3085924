"""Roads by name: the one place that maps a name (CLI, study files) to a road class."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ridelab.errors import RoadError
from ridelab.roads._base import Road
from ridelab.roads._bump import BumpRoad, PotholeRoad
from ridelab.roads._file import FileRoad
from ridelab.roads._random import RandomRoad
from ridelab.vehicles import Vehicle

__all__ = ["ROADS", "make_road", "road_from_options"]


def _bump(vehicle: Vehicle, *, t_end: float | None = None, dt: float | None = None, **options: Any):
    # A bump is defined in closed form for all t: the run's length and grid do not matter.
    return BumpRoad(vehicle, **options)


def _pothole(
    vehicle: Vehicle, *, t_end: float | None = None, dt: float | None = None, **options: Any
):
    return PotholeRoad(vehicle, **options)


def _random(vehicle: Vehicle, *, t_end: float | None = None, dt: float | None = None, **options):
    # RandomRoad validates t_end (None is refused with a message); dt None -> 1 ms.
    return RandomRoad(vehicle, t_end=t_end, dt=1e-3 if dt is None else dt, **options)


def _file(
    vehicle: Vehicle,
    *,
    t_end: float | None = None,
    dt: float | None = None,
    path: str | None = None,
    **options: Any,
):
    if path is None:
        raise RoadError("the file road needs path= (a CSV profile; see ridelab.roads.FileRoad)")
    return FileRoad(vehicle, path, t_end=t_end, dt=1e-3 if dt is None else dt, **options)


ROADS: dict[str, Callable[..., Road]] = {
    "bump": _bump,
    "file": _file,
    "pothole": _pothole,
    "random": _random,
}
"""Registered road factories ``factory(vehicle, *, t_end, dt, **options) -> Road``.

Every factory accepts ``t_end`` (s, length of the run the road must cover) and ``dt`` (s, the
simulation's output grid) even if it does not need them, so callers can treat roads alike.
``random`` and ``file`` need ``t_end``; ``file`` needs ``path``.
"""


def make_road(
    name: str,
    vehicle: Vehicle,
    *,
    t_end: float | None = None,
    dt: float | None = None,
    **options: Any,
) -> Road:
    """Build the road called ``name`` for ``vehicle``.

    Parameters
    ----------
    name
        A key of :data:`ROADS`.
    vehicle
        The car (corner count, geometry, speed V).
    t_end, dt
        Length (s) and sample interval (s) of the run; sampled roads are generated to cover
        ``[0, t_end]`` on (at least) this grid.
    **options
        The road's own keywords (e.g. ``height_left`` for the bump).
    """
    try:
        factory = ROADS[name]
    except KeyError:
        raise RoadError(f"unknown road {name!r}; known roads: {', '.join(sorted(ROADS))}") from None
    try:
        return factory(vehicle, t_end=t_end, dt=dt, **options)
    except TypeError as exc:
        raise RoadError(f"road {name!r}: {exc}") from None


def road_from_options(
    vehicle: Vehicle,
    *,
    road: str,
    t_end: float,
    dt: float,
    road_class: str | None,
    road_method: str | None,
    seed: int | None,
    road_file: str | None,
    G0: float | None = None,
) -> Road:
    """The road a command line asks for (``--road``, ``--road-class``, ``--road-method``,
    ``--seed``, ``--road-file``; ``G0`` for a ``--road-g0`` option if there is one).

    Parameters
    ----------
    vehicle
        The car.
    road
        A key of :data:`ROADS`: ``bump``, ``pothole``, ``random`` or ``file``.
    t_end, dt
        Run length and output step (s).
    road_class
        ``random`` only: ISO 8608 class "A" … "H" (geometric mean ``Gd(n0)``).
    road_method
        ``random`` only: ``white-velocity`` (default: the paper's), ``filtered``, ``harmonic``.
    seed
        ``random`` only: non-negative int; ``None`` means 0, so that runs of different
        controllers without ``--seed`` meet the same road. Ignored by the other roads (a
        CLI may pass one seed for everything).
    road_file
        ``file`` only: path of the CSV profile.
    G0
        ``random`` only: explicit ``Gd(n0)`` (m³), exclusive with ``road_class``. Neither
        given: the paper's 256e-6 m³ (ISO 8608 class C; the paper's "grade D" is a mislabel).

    Raises
    ------
    RoadError
        Unknown road, an option that does not apply to the chosen road, or a bad value.
    """
    if road not in ROADS:
        raise RoadError(f"unknown road {road!r}; known roads: {', '.join(sorted(ROADS))}")
    given = {
        "--road-class": road_class,
        "--road-method": road_method,
        "--road-file": road_file,
        "G0": G0,
    }
    applies = {"random": ("--road-class", "--road-method", "G0"), "file": ("--road-file",)}
    wrong = [k for k, v in given.items() if v is not None and k not in applies.get(road, ())]
    if wrong:
        raise RoadError(
            f"{', '.join(wrong)} do(es) not apply to --road {road}; "
            + "; ".join(f"{', '.join(v)} go(es) with --road {k}" for k, v in applies.items())
        )
    if road == "random":
        if seed is not None and not (
            isinstance(seed, int | np.integer) and not isinstance(seed, bool) and seed >= 0
        ):
            raise RoadError(f"--seed must be a non-negative integer, got {seed!r}")
        return make_road(
            "random",
            vehicle,
            t_end=t_end,
            dt=dt,
            method=road_method or "white-velocity",
            road_class=road_class,
            G0=G0,
            seed=0 if seed is None else int(seed),
        )
    if road == "file":
        if road_file is None:
            raise RoadError("--road file needs --road-file PATH (a CSV profile)")
        return make_road("file", vehicle, t_end=t_end, dt=dt, path=road_file)
    return make_road(road, vehicle, t_end=t_end, dt=dt)
