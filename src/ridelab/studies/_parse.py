"""Parsing, the first step of a study: a study file (or mapping) in, a validated
:class:`~ridelab.studies.Study` out, read once.

One parser per section of :mod:`ridelab.studies._schema`, the checks that span sections, and
:func:`load_study`, which runs them in order. Every parser takes the study document (a plain
dict, TOML already read) and returns the section's validated value, or raises a one-line
:class:`StudyError` naming the key and what would be right. The road check builds the roads
of the first run, which it takes from the next step (:mod:`ridelab.studies._expand`).
"""

from __future__ import annotations

import json
from collections.abc import Collection, Mapping, Sequence
from pathlib import Path
from typing import Any

from ridelab._files import read_toml
from ridelab.config import (
    Config,
    apply_overrides,
    config_from_dict,
    load_config,
    parse_value,
)
from ridelab.config._loader import PRESETS
from ridelab.errors import RidelabError, StudyError
from ridelab.studies._expand import iter_runs
from ridelab.studies._schema import (
    DEFAULT_SUMMARY_METRICS,
    DERIVED_PARAMETERS,
    MAX_STUDY_RUNS,
    TOP_KEYS,
    Distribution,
    RoadSpec,
    check_key,
    derived_overrides,
    is_int,
    is_number,
    matches,
    normalise,
    positive,
    scalar,
    string_list,
)
from ridelab.studies._spec import Study

__all__ = [
    "apply_study_overrides",
    "check_roads",
    "check_values",
    "load_study",
    "parse_config",
    "parse_controllers",
    "parse_grid",
    "parse_identity",
    "parse_metrics",
    "parse_options",
    "parse_plant_only",
    "parse_random",
    "parse_roads",
    "parse_seed",
    "parse_timing",
]

Grid = tuple[tuple[str, tuple[Any, ...]], ...]
Random = tuple[tuple[str, Distribution], ...]


def load_study(
    path_or_mapping: str | Path | Mapping[str, Any],
    *,
    overrides: Mapping[str, Any] | None = None,
    extra_controllers: Collection[str] = (),
) -> Study:
    """Read and validate a study (TOML file or mapping; every key: the study-file reference).

    Parameters
    ----------
    path_or_mapping
        Path of a study TOML file, or the same content as a mapping. Relative paths inside
        (``config``, a file road's ``path``) are relative to the file (to the working
        directory for a mapping).
    overrides
        Dotted study keys to set before validation, e.g. ``{"random.n": 20, "t_end": 2.0,
        "controllers": ["arc"]}`` (``grid.vehicle.M`` sets the key ``vehicle.M`` of
        ``[grid]``). String values are parsed as TOML values, as from a command line.
    extra_controllers
        Controller names the study may list besides the registered ones: controllers that
        the caller supplies as factories (``sweep(..., factories={name: factory})``), such
        as the bench's user controllers.

    Returns
    -------
    Study

    Raises
    ------
    StudyError
        Naming the offending key and what would be right: unknown key, empty grid, bad
        distribution, ``random.n <= 0``, unknown controller or road, invalid values.

    Examples
    --------
    >>> s = load_study({"controllers": ["arc"], "grid": {"vehicle.M": [1100.0, 1300.0]},
    ...                 "plant_only": ["vehicle.M"], "t_end": 2.0})
    >>> s.n_runs, [r.values for r in s.runs()]
    (2, [(('vehicle.M', 1100.0),), (('vehicle.M', 1300.0),)])
    """
    if isinstance(path_or_mapping, Mapping):
        doc = json.loads(json.dumps(path_or_mapping))  # a deep copy we may edit
        base_dir, source, default_name = Path.cwd(), None, "study"
    else:
        source = Path(path_or_mapping)
        doc = read_toml(source, "study file", StudyError)
        base_dir, default_name = source.resolve().parent, source.stem
    if overrides:
        apply_study_overrides(doc, overrides)

    unknown = [k for k in doc if k not in TOP_KEYS]
    if unknown:
        raise StudyError(f"unknown study key {unknown[0]!r}; known keys: {', '.join(TOP_KEYS)}")
    name, description = parse_identity(doc, default_name)
    config = parse_config(doc, base_dir)
    controllers = parse_controllers(doc, extra_controllers)
    roads = parse_roads(doc, base_dir)
    t_end, output_dt, dt = parse_timing(doc)
    allow_unstable = parse_options(doc)
    seed = parse_seed(doc)
    grid = parse_grid(doc)
    random, n = parse_random(doc, grid)
    plant_only = parse_plant_only(doc, grid, random)
    metrics, summary_metrics = parse_metrics(doc)

    study = Study(
        name=name,
        description=description,
        config=config,
        controllers=controllers,
        roads=roads,
        grid=grid,
        random=random,
        n=n,
        plant_only=plant_only,
        seed=seed,
        t_end=t_end,
        output_dt=output_dt,
        dt=dt,
        metrics=metrics,
        summary_metrics=summary_metrics,
        allow_unstable=allow_unstable,
        source=source,
    )
    if study.n_runs > MAX_STUDY_RUNS:
        raise StudyError(
            f"the study has {study.n_runs:.4g} runs ({study.n_grid_points:,} grid points x "
            f"{study.n:,} draws x {len(study.roads)} roads x {len(study.controllers)} "
            f"controllers), more than the {MAX_STUDY_RUNS:,} one study may have; split it"
        )
    check_values(study)
    check_roads(study)
    return study


# -- the document ---------------------------------------------------------------------------
def apply_study_overrides(doc: dict[str, Any], overrides: Mapping[str, Any]) -> None:
    """Set dotted study keys in place: ``random.n``, ``t_end``, ``grid.vehicle.M``,
    ``roads.rough.road_class``. The path descends through existing tables as far as it can;
    the rest is the key (so ``grid.vehicle.M`` sets the key ``vehicle.M`` of ``[grid]``).
    String values are read as TOML values (``"20"`` is 20, ``"[1100, 1300]"`` a list), and
    stay strings where they are not TOML (``"filtered"``)."""
    for dotted, value in overrides.items():
        if isinstance(value, str):  # as from a command line: a TOML value, else a string
            value = parse_value(value)
        parts = str(dotted).split(".")
        node = doc
        i = 0
        while i < len(parts) - 1 and isinstance(node.get(parts[i]), dict):
            node = node[parts[i]]
            i += 1
        if i == 0 and len(parts) > 1 and parts[0] in ("grid", "random", "overrides", "road"):
            node = doc.setdefault(parts[0], {})
            i = 1
        node[".".join(parts[i:])] = value


# -- one parser per section -----------------------------------------------------------------
def parse_identity(doc: Mapping[str, Any], default_name: str) -> tuple[str, str]:
    """``name`` (default: the file's stem) and ``description``."""
    name = doc.get("name", default_name)
    description = doc.get("description", "")
    if not isinstance(name, str) or not isinstance(description, str):
        raise StudyError("name and description must be strings")
    return name, description


def parse_config(doc: Mapping[str, Any], base_dir: Path) -> Config:
    """``config`` (preset, TOML path or table) with the fixed ``[overrides]`` applied."""
    config = _base_config(doc.get("config", "sun2013"), base_dir)
    fixed = doc.get("overrides", {})
    if not isinstance(fixed, Mapping):
        raise StudyError(f"[overrides] must be a table of dotted keys, got {fixed!r}")
    try:
        return apply_overrides(config, fixed)
    except RidelabError as exc:
        raise StudyError(f"overrides: {exc}") from None


def _base_config(spec: Any, base_dir: Path) -> Config:
    if isinstance(spec, Mapping):
        try:
            return config_from_dict(spec, name=str(spec.get("name", "custom")))
        except RidelabError as exc:
            raise StudyError(f"config: {exc}") from None
    if not isinstance(spec, str):
        raise StudyError(
            f"config must be a preset name ({', '.join(PRESETS)}), a TOML path or a table, "
            f"got {spec!r}"
        )
    target = spec
    if spec not in PRESETS and not Path(spec).is_absolute():
        target = str(base_dir / spec)
    try:
        return load_config(target)
    except RidelabError as exc:
        raise StudyError(f"config: {exc}") from None


def parse_controllers(doc: Mapping[str, Any], extra: Collection[str] = ()) -> tuple[str, ...]:
    """``controllers``: known names (built-ins, baselines, plugins, or one of ``extra``, the
    names the caller supplies factories for), none repeated."""
    from ridelab.controllers import needs_design

    controllers = string_list("controllers", doc.get("controllers", ["arc"]), allow_empty=False)
    for i, c in enumerate(controllers):
        if c in extra:
            continue
        try:
            needs_design(c)  # resolves built-ins, baselines and plugins; says what is known
        except RidelabError as exc:
            raise StudyError(f"controllers[{i}]: {exc}") from None
    if len(set(controllers)) != len(controllers):
        raise StudyError(f"controllers must not repeat a name, got {list(controllers)}")
    return controllers


def parse_roads(doc: Mapping[str, Any], base_dir: Path) -> tuple[RoadSpec, ...]:
    """``[road]`` (one road, default the bump) or ``[roads.LABEL]`` tables."""
    from ridelab.roads import ROADS

    if "road" in doc and "roads" in doc:
        raise StudyError("give either [road] (one road) or [roads.LABEL] tables, not both")
    if "roads" in doc:
        tables = doc["roads"]
        if not isinstance(tables, Mapping) or not tables:
            raise StudyError("[roads] must hold at least one [roads.LABEL] table")
        items = list(tables.items())
        prefix = "roads."
    else:
        table = doc.get("road", {"name": "bump"})
        if not isinstance(table, Mapping):
            raise StudyError(f"[road] must be a table with name = ROAD, got {table!r}")
        items = [(None, table)]
        prefix = ""
    specs = []
    for label, table in items:
        where = f"{prefix}{label}" if label is not None else "road"
        if not isinstance(table, Mapping):
            raise StudyError(f"[{where}] must be a table with name = ROAD, got {table!r}")
        name = table.get("name")
        if name not in ROADS:
            raise StudyError(
                f"{where}.name: unknown road {name!r}; known roads: {', '.join(sorted(ROADS))}"
            )
        options = {k: v for k, v in table.items() if k != "name"}
        if name == "file" and isinstance(options.get("path"), str):
            p = Path(options["path"])
            options["path"] = str(p if p.is_absolute() else (base_dir / p).resolve())
        if name == "random":
            options.setdefault("seed", 0)  # what the road uses anyway; written out resolved
        specs.append(RoadSpec(label if label is not None else name, name, tuple(options.items())))
    labels = [r.label for r in specs]
    if len(set(labels)) != len(labels):
        raise StudyError(f"road labels must be unique, got {labels}")
    return tuple(specs)


def parse_timing(doc: Mapping[str, Any]) -> tuple[float, float, float | None]:
    """``t_end``, ``output_dt`` and ``dt`` (s), checked by the simulation's grid rules."""
    t_end = positive("t_end", doc.get("t_end", 5.0), "(s)")
    output_dt = positive("output_dt", doc.get("output_dt", 1e-3), "(s)")
    dt = doc.get("dt")
    if dt is not None and not (isinstance(dt, str) and dt.lower() == "none"):
        dt = positive("dt", dt, "(s)")
    else:
        dt = None
    _check_grid(t_end, output_dt, dt)
    return t_end, output_dt, dt


def _check_grid(t_end: float, output_dt: float, dt: float | None) -> None:
    """Refuse run settings every run of the study would fail on (t_end not a whole number
    of output_dt, dt not dividing output_dt), by the simulation's own grid arithmetic."""
    from ridelab.errors import SimulationError
    from ridelab.simulation._api import _grid

    try:
        _grid(t_end, output_dt, dt)
    except SimulationError as exc:
        raise StudyError(f"t_end / output_dt / dt: {exc}; every run would fail") from None


def parse_options(doc: Mapping[str, Any]) -> bool:
    """``allow_unstable``: true or false (default false), passed to every ``simulate``.

    Examples
    --------
    >>> parse_options({"allow_unstable": True}), parse_options({})
    (True, False)
    >>> parse_options({"allow_unstable": "yes"})
    Traceback (most recent call last):
    ...
    ridelab.errors.StudyError: allow_unstable must be true or false, got 'yes'
    """
    value = doc.get("allow_unstable", False)
    if not isinstance(value, bool):
        raise StudyError(f"allow_unstable must be true or false, got {value!r}")
    return value


def parse_seed(doc: Mapping[str, Any]) -> int:
    """``seed``: the study seed every random draw derives from."""
    seed = doc.get("seed", 0)
    if not is_int(seed) or seed < 0:
        raise StudyError(f"seed must be a non-negative integer, got {seed!r}")
    return int(seed)


def parse_grid(doc: Mapping[str, Any]) -> Grid:
    """``[grid]``: ``KEY = [values]``, each list non-empty and without repeats."""
    grid_doc = doc.get("grid", {})
    if not isinstance(grid_doc, Mapping):
        raise StudyError(f"[grid] must be a table of KEY = [values], got {grid_doc!r}")
    grid = []
    for key, values in grid_doc.items():
        where = f"grid.{key}"
        check_key(where, key)
        if not isinstance(values, list | tuple):
            raise StudyError(
                f"{where} must be a list of values, e.g. [1100.0, 1200.0]; got {values!r}"
            )
        if not values:
            raise StudyError(f"{where} is empty: give at least one value, e.g. [1100.0, 1200.0]")
        vals = tuple(normalise(key, scalar(where, v)) for v in values)
        if len(set(vals)) != len(vals):
            raise StudyError(f"{where} repeats a value: {list(vals)}")
        grid.append((key, vals))
    return tuple(grid)


def parse_random(doc: Mapping[str, Any], grid: Grid) -> tuple[Random, int]:
    """``[random]``: ``n`` draws of ``KEY = {distribution = [...]}``; ``n`` is 1 without it."""
    random_doc = doc.get("random", {})
    if not isinstance(random_doc, Mapping):
        raise StudyError(
            f"[random] must be a table (n = N and KEY = {{dist = [...]}}), got {random_doc!r}"
        )
    random_doc = dict(random_doc)
    n = random_doc.pop("n", None)
    gridded = {k for k, _ in grid}
    random = []
    for key, spec in random_doc.items():
        where = f"random.{key}"
        check_key(where, key)
        if key in gridded:
            raise StudyError(f"{where}: {key!r} is already swept in [grid]; sweep it in one place")
        random.append((key, Distribution.parse(where, spec)))
    if random or n is not None:
        if n is None:
            raise StudyError("random.n is missing: how many draws? e.g. n = 100")
        if not is_int(n) or n <= 0:
            raise StudyError(f"random.n must be an integer >= 1, got {n!r}")
        if not random:
            raise StudyError(
                f"random.n = {n} but [random] has no distributions, e.g. "
                "theta1 = {uniform = [0.67e12, 2.68e12]}"
            )
    return tuple(random), int(n) if random else 1


def parse_plant_only(doc: Mapping[str, Any], grid: Grid, random: Random) -> tuple[str, ...]:
    """``plant_only``: swept properties of the car that change only the simulated plant
    (checked together with what is swept, and the theta1 / alpha / mu clash)."""
    swept = [k for k, _ in grid] + [k for k, _ in random]
    if "theta1" in swept and (clash := {"actuator.alpha", "actuator.mu"} & set(swept)):
        raise StudyError(
            f"theta1 sets actuator.alpha and actuator.mu; do not also sweep {sorted(clash)[0]}"
        )
    if "kv" in swept and "actuator.mu" in swept:
        raise StudyError("kv sets actuator.mu; do not also sweep actuator.mu")
    plant_only = string_list("plant_only", doc.get("plant_only", []), allow_empty=True)
    for i, key in enumerate(plant_only):
        where = f"plant_only[{i}]"
        if key not in swept:
            raise StudyError(
                f"{where}: {key!r} is not swept; plant_only names keys of [grid] or [random] "
                f"(swept: {', '.join(swept) or 'none'})"
            )
        if not (key.startswith(("vehicle.", "actuator.")) or key in DERIVED_PARAMETERS):
            raise StudyError(
                f"{where}: {key!r} is not a property of the car; only vehicle.*, actuator.*, "
                "theta1 and kv can change the plant alone (controller and design keys act on "
                "the controller; road keys on the road)"
            )
    return plant_only


def parse_metrics(doc: Mapping[str, Any]) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """``metrics`` (patterns of the kept columns) and ``summary_metrics`` (default: those
    of :data:`DEFAULT_SUMMARY_METRICS` that are kept). The names are checked against a
    probe run before a sweep starts (``ridelab.studies._runner``)."""
    metrics = string_list("metrics", doc.get("metrics", ["*"]), allow_empty=False)
    summary_default = [m for m in DEFAULT_SUMMARY_METRICS if any(matches(m, p) for p in metrics)]
    summary_metrics = string_list(
        "summary_metrics", doc.get("summary_metrics", summary_default), allow_empty=True
    )
    return metrics, summary_metrics


# -- checks across sections -----------------------------------------------------------------
def check_values(study: Study) -> None:
    """Refuse swept values no run could use (a config key that fails validation) up front,
    naming the key: every grid value, and the representatives of each distribution."""
    for key, values in study.grid:
        _check_values(study, f"grid.{key}", key, values)
    for key, dist in study.random:
        _check_values(study, f"random.{key}", key, dist.representatives())


def _check_values(study: Study, where: str, key: str, values: Sequence[Any]) -> None:
    for v in values:
        if key.startswith("road."):
            continue  # checked when the roads are built (check_roads)
        if key in DERIVED_PARAMETERS and not (is_number(v) and v > 0):
            unit = "N/m^5" if key == "theta1" else "m^3/(s m sqrt(Pa))"
            raise StudyError(f"{where}: {key} must be a number > 0 ({unit}), got {v!r}")
        overrides = derived_overrides(study.config, key, v, {})
        try:
            apply_overrides(study.config, overrides)
        except RidelabError as exc:
            raise StudyError(f"{where}: {exc}") from None


def check_roads(study: Study) -> None:
    """Build every road once for the base car with the first value of each swept road key,
    so an unknown road option or a bad value fails here rather than in every run."""
    from ridelab.roads import make_road
    from ridelab.vehicles import build_vehicle

    car = build_vehicle(study.config)
    first = dict(next(iter_runs(study)).values) if study.n_runs else {}
    for road in study.roads:
        opts = dict(road.options)
        for key, value in first.items():
            if key.startswith("road.") and (key != "road.seed" or road.takes_seed):
                opts[key[len("road.") :]] = value
        where = "road" if len(study.roads) == 1 else f"roads.{road.label}"
        try:
            make_road(road.name, car, t_end=study.t_end, dt=study.dt or study.output_dt, **opts)
        except RidelabError as exc:
            raise StudyError(f"{where}: {exc}") from None
