"""Roads by name: the one place that maps a name (CLI, study files) to a road class."""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import numpy as np

from ridelab.errors import RoadError
from ridelab.roads._base import Road
from ridelab.roads._bump import BumpRoad, PotholeRoad
from ridelab.roads._file import FileRoad
from ridelab.roads._random import RandomRoad
from ridelab.roads._sampled import check_grid
from ridelab.roads._speed import SpeedProfile, VaryingSpeedRoad
from ridelab.vehicles import Vehicle

__all__ = ["ROADS", "make_road", "road_from_options"]


def _bump(
    vehicle: Vehicle, *, t_end: float | None = None, dt: float | None = None, **options: Any
) -> Road:
    # A bump is defined in closed form for all t: the run's length and grid do not matter.
    return BumpRoad(vehicle, **options)


def _pothole(
    vehicle: Vehicle, *, t_end: float | None = None, dt: float | None = None, **options: Any
) -> Road:
    return PotholeRoad(vehicle, **options)


def _random(
    vehicle: Vehicle, *, t_end: float | None = None, dt: float | None = None, **options: Any
) -> Road:
    # RandomRoad validates t_end (None is refused with a message); dt None -> 1 ms.
    return RandomRoad(vehicle, t_end=t_end, dt=1e-3 if dt is None else dt, **options)


def _file(
    vehicle: Vehicle,
    *,
    t_end: float | None = None,
    dt: float | None = None,
    path: str | None = None,
    **options: Any,
) -> Road:
    if path is None:
        raise RoadError("the file road needs path= (a CSV profile; see ridelab.roads.FileRoad)")
    # FileRoad validates the grid first thing too; this is where None is refused (dt None ->
    # 1 ms), with the same message
    t_end_s, dt_s = check_grid(t_end, dt, "file")
    return FileRoad(vehicle, path, t_end=t_end_s, dt=dt_s, **options)


ROADS: dict[str, Callable[..., Road]] = {
    "bump": _bump,
    "file": _file,
    "pothole": _pothole,
    "random": _random,
}
"""Registered road factories ``factory(vehicle, *, t_end, dt, **options) -> Road``.

Every factory accepts ``t_end`` (s, length of the run the road must cover) and ``dt`` (s, the
simulation's output grid) even if it does not need them, so callers can treat roads alike.
``random`` and ``file`` need ``t_end``; ``file`` needs ``path``. The ``random`` road's
``band-limited`` method checks ``dt`` but builds its grid from its band.
"""

_BUILTIN_FACTORIES = dict(ROADS)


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
        ``[0, t_end]`` on (at least) this grid, except the ``band-limited`` random road,
        whose grid is fixed in space by its band (so its road is the same at any ``dt``).
    **options
        The road's own keywords: those of the road's class (e.g. ``height_left`` for the
        bump, m; ``method``, ``road_class``, ``seed``, ``band`` ... for ``random``, see
        :class:`~ridelab.roads.RandomRoad`); and, for any road, ``speed_profile``: points
        ``[[t, v], ...]`` (s, m/s) of a speed that varies with time (linear between them,
        held after the last; :class:`~ridelab.roads.VaryingSpeedRoad`: the same road in
        space, driven at that speed instead of the car's ``V``).

    Returns
    -------
    Road
        Called with a time ``t`` (s) it gives the profile under each wheel (m, ``(n_wheels,)``).

    Raises
    ------
    RoadError
        An unknown road or option, or a bad value.

    Examples
    --------
    >>> import numpy as np
    >>> from ridelab.config import load_config
    >>> from ridelab.vehicles import build_vehicle
    >>> car = build_vehicle(load_config("sun2013"))
    >>> make_road("bump", car)(1.125).round(4).tolist()      # m, at t = 1.125 s
    [0.04, 0.03, 0.0, 0.0]
    >>> road = make_road("random", car, t_end=1.0, road_class="C", seed=1)
    >>> road.displacement(np.array([0.0, 0.5])).shape        # (times, wheels)
    (2, 4)
    >>> make_road("random", car, t_end=1.0, dt=5e-4, method="band-limited").dx   # m
    0.022084805653710248
    >>> make_road("bump", car, depht=0.1)
    Traceback (most recent call last):
    ...
    ridelab.errors.RoadError: road 'bump' has no option 'depht'; its options: height_left, ...
    """
    if not isinstance(name, str):
        raise RoadError(f"a road name is a string ({', '.join(sorted(ROADS))}), got {name!r}")
    try:
        factory = ROADS[name]
    except KeyError:
        raise RoadError(f"unknown road {name!r}; known roads: {', '.join(sorted(ROADS))}") from None
    profile = options.pop("speed_profile", None)
    if profile is not None:  # the same road in space, met at a speed that varies
        profile = SpeedProfile(profile)
        if t_end is not None:
            t_end = float(profile.distance(np.array([float(t_end)]))[0]) / vehicle.params.V
    _check_options(name, options)
    try:
        road = factory(vehicle, t_end=t_end, dt=dt, **options)
    except RoadError:
        raise
    except (TypeError, ValueError) as exc:
        raise RoadError(f"road {name!r}: {exc}") from None
    return road if profile is None else VaryingSpeedRoad(road, vehicle.params.V, profile)


_ROAD_CLASSES: dict[str, type[Road]] = {
    "bump": BumpRoad,
    "file": FileRoad,
    "pothole": PotholeRoad,
    "random": RandomRoad,
}
"""The class behind each built-in factory: its keywords are the road's options."""

_SIMPLE_TYPES: dict[str, tuple[type, ...]] = {
    "float": (int, float, np.integer, np.floating),
    "int": (int, np.integer),
    "str": (str,),
    "bool": (bool, np.bool_),
}


@functools.lru_cache(maxsize=32)
def _keyword_parameters(cls: type) -> tuple[tuple[str, Any], ...]:
    """The keyword-only parameters of a road class's constructor (cached: asked per run)."""
    import inspect

    return tuple(
        (p.name, p)
        for p in list(inspect.signature(cls.__init__).parameters.values())[2:]  # type: ignore[misc]
        if p.kind == inspect.Parameter.KEYWORD_ONLY
    )


def _check_options(name: str, options: dict[str, Any]) -> None:
    """Refuse an option the road does not have, or a value of the wrong kind (a string for a
    number), naming the option, before the road is built."""
    import inspect

    cls = _ROAD_CLASSES.get(name)
    if cls is None or ROADS.get(name) is not _BUILTIN_FACTORIES.get(name):
        return  # a factory registered by someone else checks its own options
    params = dict(_keyword_parameters(cls))
    if name == "file":
        params.pop("t_end", None)
        params.pop("dt", None)
        params["path"] = inspect.Parameter("path", inspect.Parameter.KEYWORD_ONLY)
    for key in ("t_end", "dt"):
        params.pop(key, None)
    for key, value in options.items():
        if key not in params:
            known = ", ".join(params) or "none"
            raise RoadError(f"road {name!r} has no option {key!r}; its options: {known}")
        annotation = str(params[key].annotation).replace(" ", "")
        optional = annotation.endswith("|None") or annotation.startswith("None|")
        base = annotation.removesuffix("|None").removeprefix("None|")
        kinds = _SIMPLE_TYPES.get(base)
        if kinds is None or (value is None and optional):
            continue
        is_bool = isinstance(value, bool | np.bool_)
        if not isinstance(value, kinds) or (is_bool and base != "bool"):
            what = {"float": "a number", "int": "an integer", "str": "a string"}.get(
                base, "true or false"
            )
            raise RoadError(
                f"road {name!r}: option {key} must be {what}"
                + (" or None" if optional else "")
                + f", got {value!r}"
            )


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
        ``random`` only: ``white-velocity`` (default: the paper's), ``filtered`` (low-cut
        only; its content above the ISO band and its velocity depend on ``dt``),
        ``harmonic`` (on the ``V dt`` grid) or ``band-limited`` (ISO 8608's band at both
        ends, the same road at any ``dt``).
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

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> from ridelab.vehicles import build_vehicle
    >>> car = build_vehicle(load_config("sun2013"))
    >>> road = road_from_options(car, road="random", t_end=1.0, dt=1e-3, road_class="D",
    ...                          road_method=None, seed=None, road_file=None)
    >>> type(road).__name__, road.n_wheels
    ('RandomRoad', 4)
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
