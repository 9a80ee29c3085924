"""Study files: the schema, its validation, and the expansion of a study into runs.

A study file is TOML. Top-level keys (all SI units)::

    name = "mass"                  # default: the file's stem
    description = "..."
    config = "sun2013"             # base configuration: preset, TOML path (relative to the
                                   # study file) or an inline table of sections
    controllers = ["arc"]          # names of ridelab.controllers.CONTROLLERS
    t_end = 5.0                    # s, length of every run
    output_dt = 1e-3               # s, output grid (metrics are computed on it)
    # dt = 5e-4                    # s, integration step (default output_dt)
    seed = 2013                    # study seed: every random draw derives from it
    plant_only = ["vehicle.M"]     # swept keys that change only the simulated car
    metrics = ["rms.*", "suspension.max_ratio"]   # metric columns to keep (default all)
    summary_metrics = ["rms.z"]    # metrics of summary.md and the plots

    [overrides]                    # fixed dotted overrides of the base (design and plant)
    "design.force_limit" = 2000.0

    [road]                         # one road: name + its options ...
    name = "bump"
    # [roads.LABEL]                # ... or several, each labelled (the table's `road` column)

    [grid]                         # Cartesian product over lists
    "vehicle.M" = [1100.0, 1200.0, 1300.0]

    [random]                       # n draws per grid point
    n = 500
    theta1 = { uniform = [0.67e12, 2.68e12] }
    "road.seed" = { integers = [0, 2147483647] }

Swept keys are dotted configuration keys (``vehicle.M``, ``actuator.Ps``, ``controller.h``,
``design.force_limit``; see :mod:`ridelab.config`), road options (``road.seed``,
``road.road_class`` ...: applied to every road of the study; ``road.seed`` only to random
roads) or a derived parameter of :data:`DERIVED_PARAMETERS`.

Runs are the product ``grid points x samples x roads x controllers``, numbered in that order
(the controller varies fastest, so rows of one car and road sit together). Sample ``s`` draws
each random key ``k`` from its own stream ``default_rng([seed, crc32(k), s])``: every grid
point, road and controller meets the same cars and roads (paired comparisons), and adding a
key, or raising ``n``, leaves the other draws unchanged.

A swept key changes the *design model* (what the controller is designed for: the H-infinity
gain and the force-loop model) and the plant alike, unless it is listed in ``plant_only``,
in which case only the simulated car changes (``simulate(..., plant=...)``): the paper's
robustness studies. The H-infinity design depends only on ``vehicle.*``,
``controller.sigma`` and ``design.*``; it is computed once per distinct value of those.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import re
import zlib
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property, lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from ridelab._files import read_toml
from ridelab.config import (
    Config,
    apply_overrides,
    config_from_dict,
    config_to_dict,
    load_config,
    parse_value,
    theta1_overrides,
)
from ridelab.config._loader import PRESETS
from ridelab.errors import RidelabError, StudyError

__all__ = [
    "DERIVED_PARAMETERS",
    "DISTRIBUTIONS",
    "Distribution",
    "RoadSpec",
    "Run",
    "Study",
    "load_study",
]

DISTRIBUTIONS = {
    "uniform": "[low, high]: uniform on [low, high)",
    "loguniform": "[low, high]: log-uniform on [low, high), 0 < low",
    "normal": "[mean, std]: normal, std > 0",
    "integers": "[low, high]: uniform integers low..high, both included",
    "choice": "[v1, v2, ...]: one of the values, equally likely",
}
"""Distributions of ``[random]`` parameters: ``key = {NAME = PARAMETERS}``."""

DERIVED_PARAMETERS = {
    "theta1": (
        "hydraulic parameter theta1 = 4 beta_e / V_t (N/m^5) with the valve constant "
        "kv = mu / alpha of the base config held fixed: sets actuator.alpha = theta1 and "
        "actuator.mu = theta1 * kv (a bulk-modulus change; sweeping actuator.alpha alone "
        "would also change kv)"
    ),
}
"""Sweepable names that set several configuration keys at once."""

_TOP_KEYS = (
    "name",
    "description",
    "config",
    "overrides",
    "controllers",
    "road",
    "roads",
    "grid",
    "random",
    "plant_only",
    "seed",
    "t_end",
    "output_dt",
    "dt",
    "metrics",
    "summary_metrics",
    "_faults",
)
_SECTIONS = Config.SECTIONS
_DESIGN_PREFIXES = ("vehicle.", "design.")
_DESIGN_KEYS = ("controller.sigma",)
_ALWAYS_EXCLUDED_METRICS = ("sim.wall_s",)
"""Wall-clock time is not a result: it would make tables of the same study differ."""
_ALWAYS_INCLUDED_METRICS = ("sim.valid", "sim.stable", "sim.limits.*.exceeded")
"""Whether a run is a result a car could give is a column of every study table."""

DEFAULT_SUMMARY_METRICS = ("rms.z", "rms.theta", "rms.phi", "rms.z_acc", "suspension.max_ratio")


# -- small value helpers ------------------------------------------------------------------
def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _scalar(where: str, v: Any) -> Any:
    """A swept value must be a TOML scalar (it becomes one table cell)."""
    if isinstance(v, bool | str) or _is_number(v):
        return v
    raise StudyError(
        f"{where}: values must be numbers, strings or booleans, got {v!r} (a per-corner key "
        "takes one number that sets every corner)"
    )


def _config_field(key: str) -> Any:
    """The dataclass field of dotted config key ``section.name``, or None."""
    section, _, name = key.partition(".")
    if section not in _SECTIONS:
        return None
    cls = type(getattr(Config(), section))
    for f in dataclasses.fields(cls):
        if f.name == name:
            return f
    return None


def _known_config_keys(section: str) -> list[str]:
    return [f.name for f in dataclasses.fields(type(getattr(Config(), section)))]


# -- distributions ------------------------------------------------------------------------
@dataclass(frozen=True)
class Distribution:
    """A distribution of one ``[random]`` parameter (see :data:`DISTRIBUTIONS`)."""

    kind: str
    params: tuple[Any, ...]

    @classmethod
    def parse(cls, where: str, spec: Any) -> Distribution:
        """Validate ``{kind = [parameters]}`` read at ``where`` (e.g. ``random.vehicle.M``)."""
        known = ", ".join(f"{k} = {v}" for k, v in DISTRIBUTIONS.items())
        if not isinstance(spec, Mapping) or len(spec) != 1:
            raise StudyError(
                f"{where} must be a table with one distribution, e.g. "
                f"{{uniform = [1100.0, 1300.0]}}; got {spec!r}. Distributions: {known}"
            )
        ((kind, params),) = spec.items()
        if kind not in DISTRIBUTIONS:
            raise StudyError(f"{where}: unknown distribution {kind!r}; known: {known}")
        if not isinstance(params, list | tuple):
            raise StudyError(f"{where}: {kind} takes {DISTRIBUTIONS[kind]}, got {params!r}")
        params = tuple(params)
        if kind == "choice":
            if not params:
                raise StudyError(f"{where}: choice needs at least one value, got []")
            return cls(kind, tuple(_scalar(where, v) for v in params))
        if len(params) != 2 or not all(_is_number(p) for p in params):
            raise StudyError(
                f"{where}: {kind} takes two numbers {DISTRIBUTIONS[kind]}, got {list(params)!r}"
            )
        a, b = params
        if not (math.isfinite(a) and math.isfinite(b)):
            raise StudyError(f"{where}: {kind} parameters must be finite, got {list(params)!r}")
        if kind in ("uniform", "loguniform") and not a < b:
            raise StudyError(f"{where}: {kind} needs low < high, got [{a}, {b}]")
        if kind == "loguniform" and not a > 0:
            raise StudyError(f"{where}: loguniform needs 0 < low, got low = {a}")
        if kind == "normal" and not b > 0:
            raise StudyError(f"{where}: normal takes [mean, std] with std > 0, got std = {b}")
        if kind == "integers":
            if not (_is_int(a) and _is_int(b)) or a > b:
                raise StudyError(f"{where}: integers needs integers low <= high, got [{a}, {b}]")
            return cls(kind, (int(a), int(b)))
        return cls(kind, (float(a), float(b)))

    def draw(self, rng: np.random.Generator) -> Any:
        """One value (Python scalar) from ``rng``."""
        a = self.params
        if self.kind == "uniform":
            return float(rng.uniform(a[0], a[1]))
        if self.kind == "loguniform":
            return float(math.exp(rng.uniform(math.log(a[0]), math.log(a[1]))))
        if self.kind == "normal":
            return float(rng.normal(a[0], a[1]))
        if self.kind == "integers":
            return int(rng.integers(a[0], a[1], endpoint=True))
        return a[int(rng.integers(len(a)))]

    def representatives(self) -> tuple[Any, ...]:
        """Values a valid study must accept (bounds of the support; each choice)."""
        if self.kind == "normal":
            return (self.params[0],)
        return self.params

    def to_data(self) -> dict[str, list[Any]]:
        return {self.kind: list(self.params)}

    def describe(self) -> str:
        shown = ", ".join(f"{p:.4g}" if isinstance(p, float) else repr(p) for p in self.params)
        return f"{self.kind} [{shown}]"


# -- roads and runs -----------------------------------------------------------------------
@dataclass(frozen=True)
class RoadSpec:
    """One road of a study: a label (the ``road`` column), a registry name and its options."""

    label: str
    name: str
    options: tuple[tuple[str, Any], ...] = ()

    @property
    def takes_seed(self) -> bool:
        # Only random roads draw anything; road.seed is ignored by the others (as for the
        # CLI's --seed), so one study can mix a bump and random roads.
        return self.name == "random"

    def to_data(self) -> dict[str, Any]:
        return {"name": self.name, **dict(self.options)}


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


@dataclass(frozen=True)
class Faults:
    """Test-only fault injection (``[_faults]``): not part of the documented study format.

    ``fail``: run ids that raise inside the run (recorded as failed). ``crash_once``: run ids
    whose worker process dies (``os._exit``) the first time it starts them; ``marker_dir``
    remembers that it did, so the retry succeeds.
    """

    fail: frozenset[int] = frozenset()
    crash_once: frozenset[int] = frozenset()
    marker_dir: str | None = None

    def to_data(self) -> dict[str, Any]:
        out: dict[str, Any] = {"fail": sorted(self.fail), "crash_once": sorted(self.crash_once)}
        if self.marker_dir is not None:
            out["marker_dir"] = self.marker_dir
        return out


# -- the study ----------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Study:
    """A validated study: base configuration, what is varied, and how runs are made.

    Build it with :func:`load_study`. It is immutable; :meth:`runs` expands it, :attr:`hash`
    identifies its results (a hash of :meth:`to_dict`, the resolved study).

    Attributes
    ----------
    name, description : str
    config : Config
        The base configuration with the study's fixed overrides applied.
    controllers : tuple of str
    roads : tuple of RoadSpec
    grid : tuple of (key, tuple of values)
    random : tuple of (key, Distribution)
    n : int
        Draws per grid point (1 when there is no ``[random]``, which then draws nothing).
    plant_only : tuple of str
    seed : int
    t_end, output_dt : float
        Run length and output grid (s).
    dt : float or None
        Integration step (s); None: ``output_dt``.
    metrics : tuple of str
        Patterns of the metric columns kept (``fnmatch``; a group name keeps its members).
    summary_metrics : tuple of str
        Metrics of ``summary.md`` and the plots.
    faults : Faults or None
        Test-only fault injection.
    """

    name: str
    description: str
    config: Config
    controllers: tuple[str, ...]
    roads: tuple[RoadSpec, ...]
    grid: tuple[tuple[str, tuple[Any, ...]], ...]
    random: tuple[tuple[str, Distribution], ...]
    n: int
    plant_only: tuple[str, ...]
    seed: int
    t_end: float
    output_dt: float
    dt: float | None
    metrics: tuple[str, ...]
    summary_metrics: tuple[str, ...]
    faults: Faults | None = None
    source: Path | None = field(default=None, compare=False)

    # -- identity ------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The resolved study as plain data: what ``study.toml`` holds.

        The base configuration is written out in full, with the fixed overrides already
        applied, so the resolved study reproduces the results without the original files.
        """
        out: dict[str, Any] = {
            "name": self.name,
            "description": self.description,
            "controllers": list(self.controllers),
            "t_end": self.t_end,
            "output_dt": self.output_dt,
        }
        if self.dt is not None:
            out["dt"] = self.dt
        out.update(
            seed=self.seed,
            plant_only=list(self.plant_only),
            metrics=list(self.metrics),
            summary_metrics=list(self.summary_metrics),
            config=config_to_dict(self.config),
            roads={r.label: r.to_data() for r in self.roads},
        )
        if self.grid:
            out["grid"] = {k: list(v) for k, v in self.grid}
        if self.random:
            out["random"] = {"n": self.n, **{k: d.to_data() for k, d in self.random}}
        if self.faults is not None:
            out["_faults"] = self.faults.to_data()
        return out

    @cached_property
    def hash(self) -> str:
        """Hash (16 hex digits) of the resolved study: results of two studies are
        interchangeable exactly when their hashes agree."""
        text = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]

    def to_toml(self) -> str:
        """``study.toml``: the resolved study; :func:`load_study` reads it back to the same
        :attr:`hash`."""
        head = (
            f"# Resolved ridelab study {self.name!r} (hash {self.hash}).\n"
            "# Written by ridelab.studies.sweep; load_study() reads it back unchanged.\n"
        )
        return head + dumps_toml(self.to_dict())

    # -- expansion -----------------------------------------------------------------
    @property
    def swept_keys(self) -> tuple[str, ...]:
        """Every swept key in column order: grid keys, then random keys."""
        return tuple(k for k, _ in self.grid) + tuple(k for k, _ in self.random)

    @property
    def n_grid_points(self) -> int:
        return math.prod(len(v) for _, v in self.grid)

    @property
    def n_runs(self) -> int:
        return self.n_grid_points * self.n * len(self.roads) * len(self.controllers)

    def draws(self, sample: int) -> tuple[tuple[str, Any], ...]:
        """The random values of sample ``sample``: each key from its own seeded stream."""
        return tuple(
            (key, dist.draw(np.random.default_rng([self.seed, zlib.crc32(key.encode()), sample])))
            for key, dist in self.random
        )

    def iter_runs(self) -> Iterator[Run]:
        """Runs in run-id order: grid point, sample, road, controller (fastest)."""
        keys = [k for k, _ in self.grid]
        memo: dict[int, tuple[tuple[str, Any], ...]] = {}  # draws shared by grid points
        run_id = 0
        for point in itertools.product(*(v for _, v in self.grid)):
            fixed = tuple(zip(keys, point, strict=True))
            for s in range(self.n):
                if s not in memo:
                    memo[s] = self.draws(s)
                drawn = memo[s]
                for road in self.roads:
                    for ctrl in self.controllers:
                        yield Run(run_id, s, ctrl, road.label, fixed + drawn)
                        run_id += 1

    def runs(self) -> list[Run]:
        """All runs (a list of :class:`Run`, index = run id)."""
        return list(self.iter_runs())

    def road(self, label: str) -> RoadSpec:
        for r in self.roads:
            if r.label == label:
                return r
        raise KeyError(label)

    def inputs(self, run: Run) -> RunInputs:
        """Split a run's values into design-model overrides, plant-only overrides and road
        options (derived parameters expanded)."""
        design: dict[str, Any] = {}
        plant: dict[str, Any] = {}
        road = self.road(run.road)
        options = dict(road.options)
        for key, value in run.values:
            if key.startswith("road."):
                opt = key[len("road.") :]
                if opt != "seed" or road.takes_seed:
                    options[opt] = value
                continue
            if key == "theta1":
                expanded = theta1_overrides(self.config, value)
            else:
                expanded = {key: value}
            (plant if key in self.plant_only else design).update(expanded)
        design_key = tuple(
            sorted(
                (k, v)
                for k, v in design.items()
                if k.startswith(_DESIGN_PREFIXES) or k in _DESIGN_KEYS
            )
        )
        seed = options.get("seed", 0) if road.takes_seed else None
        return RunInputs(design, plant, road, options, design_key, seed)

    def keep_metric(self, name: str) -> bool:
        """Whether the flattened metric ``name`` (e.g. ``rms.z``) is a column of the table."""
        return _keep(name, self.metrics)


def _matches(name: str, pattern: str) -> bool:
    from fnmatch import fnmatchcase

    return fnmatchcase(name, pattern) or name.startswith(pattern + ".")


@lru_cache(maxsize=8192)
def _keep(name: str, patterns: tuple[str, ...]) -> bool:
    # cached: asked for every metric of every run (~200 names x 1000s of runs)
    if name in _ALWAYS_EXCLUDED_METRICS:
        return False
    if any(_matches(name, p) for p in _ALWAYS_INCLUDED_METRICS):
        return True
    return any(_matches(name, p) for p in patterns)


# -- TOML output --------------------------------------------------------------------------
_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def _toml_key(key: str) -> str:
    return key if _BARE_KEY.fullmatch(key) else json.dumps(key)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # JSON string escapes are valid TOML basic-string escapes
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, Mapping):
        return "{" + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot write {v!r} as TOML")


def dumps_toml(doc: Mapping[str, Any]) -> str:
    """TOML text of a study dict: nested tables as ``[a.b]`` sections, except the
    distributions of ``[random]``, which are inline tables."""
    lines: list[str] = []

    def table(path: list[str], mapping: Mapping[str, Any]) -> None:
        inline = path[:1] == ["random"]
        subs = [(k, v) for k, v in mapping.items() if isinstance(v, Mapping) and not inline]
        flat = [(k, v) for k, v in mapping.items() if not (isinstance(v, Mapping) and not inline)]
        if path and (flat or not subs):  # a table of sub-tables only needs no header
            lines.append("")
            lines.append("[" + ".".join(_toml_key(p) for p in path) + "]")
        for k, v in flat:
            lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
        for k, v in subs:
            table([*path, k], v)

    table([], doc)
    return "\n".join(lines).lstrip("\n") + "\n"


# -- loading and validation ---------------------------------------------------------------
def _read_study_file(path: Path) -> dict[str, Any]:
    return read_toml(path, "study file", StudyError)


def _apply_study_overrides(doc: dict[str, Any], overrides: Mapping[str, Any]) -> None:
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


def _require(where: str, value: Any, check: str) -> float:
    if not _is_number(value) or not math.isfinite(value) or value <= 0:
        raise StudyError(f"{where} must be a number > 0 {check}, got {value!r}")
    return float(value)


def _check_grid(t_end: float, output_dt: float, dt: float | None) -> None:
    """Refuse run settings every run of the study would fail on (t_end not a whole number
    of output_dt, dt not dividing output_dt), by the simulation's own grid arithmetic."""
    from ridelab.errors import SimulationError
    from ridelab.simulation._api import _grid

    try:
        _grid(t_end, output_dt, dt)
    except SimulationError as exc:
        raise StudyError(f"t_end / output_dt / dt: {exc}; every run would fail") from None


def _string_list(where: str, value: Any, *, allow_empty: bool) -> tuple[str, ...]:
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list | tuple) or not all(isinstance(v, str) for v in value):
        raise StudyError(f"{where} must be a list of strings, got {value!r}")
    if not value and not allow_empty:
        raise StudyError(f"{where} must not be empty")
    return tuple(value)


def _load_base_config(spec: Any, base_dir: Path) -> Config:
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


def _parse_roads(doc: Mapping[str, Any], base_dir: Path) -> tuple[RoadSpec, ...]:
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


def _check_key(where: str, key: str) -> None:
    """A sweepable key: a config key, a road option or a derived parameter."""
    if key in DERIVED_PARAMETERS or key.startswith("road."):
        if key == "road." or key == "road.name":
            raise StudyError(
                f"{where}: {key!r} cannot be swept; list several roads as [roads.LABEL] tables"
            )
        return
    section, _, name = key.partition(".")
    if section not in _SECTIONS or not name:
        raise StudyError(
            f"{where}: unknown key {key!r}; swept keys look like vehicle.M, actuator.Ps, "
            f"controller.h, design.force_limit, road.seed or one of "
            f"{', '.join(DERIVED_PARAMETERS)}"
        )
    if _config_field(key) is None:
        raise StudyError(
            f"{where}: unknown key {key!r}; known keys of [{section}]: "
            f"{', '.join(_known_config_keys(section))}"
        )


def _normalise(key: str, value: Any) -> Any:
    """Numbers of numeric config keys as floats (1200 and 1200.0 are the same study)."""
    f = _config_field(key)
    if ((f is not None and "unit" in f.metadata) or key in DERIVED_PARAMETERS) and _is_int(value):
        return float(value)
    return value


def _check_values(study: Study, where: str, key: str, values: Sequence[Any]) -> None:
    """Refuse values no run could use (a config key that fails validation, a bad road option)
    up front, naming the key."""
    for v in values:
        if key.startswith("road."):
            continue  # checked when the roads are built (_check_roads)
        overrides = theta1_overrides(study.config, v) if key == "theta1" else {key: v}
        if key == "theta1" and not (_is_number(v) and v > 0):
            raise StudyError(f"{where}: theta1 must be a number > 0 (N/m^5), got {v!r}")
        try:
            apply_overrides(study.config, overrides)
        except RidelabError as exc:
            raise StudyError(f"{where}: {exc}") from None


def _check_roads(study: Study) -> None:
    """Build every road once for the base car with the first value of each swept road key,
    so an unknown road option or a bad value fails here rather than in every run."""
    from ridelab.roads import make_road
    from ridelab.vehicles import build_vehicle

    car = build_vehicle(study.config)
    first = dict(next(study.iter_runs()).values) if study.n_runs else {}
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


def load_study(
    path_or_mapping: str | Path | Mapping[str, Any],
    *,
    overrides: Mapping[str, Any] | None = None,
) -> Study:
    """Read and validate a study (TOML file or mapping); see the module docstring.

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
        doc = _read_study_file(source)
        base_dir, default_name = source.resolve().parent, source.stem
    if overrides:
        _apply_study_overrides(doc, overrides)

    unknown = [k for k in doc if k not in _TOP_KEYS]
    if unknown:
        public = ", ".join(k for k in _TOP_KEYS if not k.startswith("_"))
        raise StudyError(f"unknown study key {unknown[0]!r}; known keys: {public}")

    name = doc.get("name", default_name)
    description = doc.get("description", "")
    if not isinstance(name, str) or not isinstance(description, str):
        raise StudyError("name and description must be strings")

    config = _load_base_config(doc.get("config", "sun2013"), base_dir)
    fixed = doc.get("overrides", {})
    if not isinstance(fixed, Mapping):
        raise StudyError(f"[overrides] must be a table of dotted keys, got {fixed!r}")
    try:
        config = apply_overrides(config, fixed)
    except RidelabError as exc:
        raise StudyError(f"overrides: {exc}") from None

    from ridelab.controllers import needs_design

    controllers = _string_list("controllers", doc.get("controllers", ["arc"]), allow_empty=False)
    for i, c in enumerate(controllers):
        try:
            needs_design(c)  # resolves built-ins, baselines and plugins; says what is known
        except RidelabError as exc:
            raise StudyError(f"controllers[{i}]: {exc}") from None
    if len(set(controllers)) != len(controllers):
        raise StudyError(f"controllers must not repeat a name, got {list(controllers)}")

    roads = _parse_roads(doc, base_dir)
    t_end = _require("t_end", doc.get("t_end", 5.0), "(s)")
    output_dt = _require("output_dt", doc.get("output_dt", 1e-3), "(s)")
    dt = doc.get("dt")
    if dt is not None and not (isinstance(dt, str) and dt.lower() == "none"):
        dt = _require("dt", dt, "(s)")
    else:
        dt = None
    _check_grid(t_end, output_dt, dt)
    seed = doc.get("seed", 0)
    if not _is_int(seed) or seed < 0:
        raise StudyError(f"seed must be a non-negative integer, got {seed!r}")

    grid_doc = doc.get("grid", {})
    if not isinstance(grid_doc, Mapping):
        raise StudyError(f"[grid] must be a table of KEY = [values], got {grid_doc!r}")
    grid = []
    for key, values in grid_doc.items():
        where = f"grid.{key}"
        _check_key(where, key)
        if not isinstance(values, list | tuple):
            raise StudyError(
                f"{where} must be a list of values, e.g. [1100.0, 1200.0]; got {values!r}"
            )
        if not values:
            raise StudyError(f"{where} is empty: give at least one value, e.g. [1100.0, 1200.0]")
        vals = tuple(_normalise(key, _scalar(where, v)) for v in values)
        if len(set(vals)) != len(vals):
            raise StudyError(f"{where} repeats a value: {list(vals)}")
        grid.append((key, vals))

    random_doc = doc.get("random", {})
    if not isinstance(random_doc, Mapping):
        raise StudyError(
            f"[random] must be a table (n = N and KEY = {{dist = [...]}}), got {random_doc!r}"
        )
    random_doc = dict(random_doc)
    n = random_doc.pop("n", None)
    random = []
    for key, spec in random_doc.items():
        where = f"random.{key}"
        _check_key(where, key)
        if key in grid_doc:
            raise StudyError(f"{where}: {key!r} is already swept in [grid]; sweep it in one place")
        dist = Distribution.parse(where, spec)
        random.append((key, dist))
    if random or n is not None:
        if n is None:
            raise StudyError("random.n is missing: how many draws? e.g. n = 100")
        if not _is_int(n) or n <= 0:
            raise StudyError(f"random.n must be an integer >= 1, got {n!r}")
        if not random:
            raise StudyError(
                f"random.n = {n} but [random] has no distributions, e.g. "
                "theta1 = {uniform = [0.67e12, 2.68e12]}"
            )
    n = int(n) if random else 1

    swept = [k for k, _ in grid] + [k for k, _ in random]
    if "theta1" in swept and (clash := {"actuator.alpha", "actuator.mu"} & set(swept)):
        raise StudyError(
            f"theta1 sets actuator.alpha and actuator.mu; do not also sweep {sorted(clash)[0]}"
        )
    plant_only = _string_list("plant_only", doc.get("plant_only", []), allow_empty=True)
    for i, key in enumerate(plant_only):
        where = f"plant_only[{i}]"
        if key not in swept:
            raise StudyError(
                f"{where}: {key!r} is not swept; plant_only names keys of [grid] or [random] "
                f"(swept: {', '.join(swept) or 'none'})"
            )
        if not (key.startswith(("vehicle.", "actuator.")) or key == "theta1"):
            raise StudyError(
                f"{where}: {key!r} is not a property of the car; only vehicle.*, actuator.* "
                "and theta1 can change the plant alone (controller and design keys act on "
                "the controller; road keys on the road)"
            )

    metrics = _string_list("metrics", doc.get("metrics", ["*"]), allow_empty=False)
    summary_default = [m for m in DEFAULT_SUMMARY_METRICS if any(_matches(m, p) for p in metrics)]
    summary_metrics = _string_list(
        "summary_metrics", doc.get("summary_metrics", summary_default), allow_empty=True
    )
    faults = _parse_faults(doc.get("_faults"))

    study = Study(
        name=name,
        description=description,
        config=config,
        controllers=controllers,
        roads=roads,
        grid=tuple(grid),
        random=tuple(random),
        n=n,
        plant_only=plant_only,
        seed=int(seed),
        t_end=t_end,
        output_dt=output_dt,
        dt=dt,
        metrics=metrics,
        summary_metrics=summary_metrics,
        faults=faults,
        source=source,
    )
    for key, values in grid:
        _check_values(study, f"grid.{key}", key, values)
    for key, dist in random:
        _check_values(study, f"random.{key}", key, dist.representatives())
    _check_roads(study)
    return study


def _parse_faults(spec: Any) -> Faults | None:
    if spec is None:
        return None
    if not isinstance(spec, Mapping) or set(spec) - {"fail", "crash_once", "marker_dir"}:
        raise StudyError("_faults takes fail = [run ids], crash_once = [run ids], marker_dir")
    fail = spec.get("fail", [])
    crash = spec.get("crash_once", [])
    if not all(_is_int(i) for i in [*fail, *crash]):
        raise StudyError("_faults.fail and _faults.crash_once must be lists of run ids")
    marker = spec.get("marker_dir")
    if crash and not isinstance(marker, str):
        raise StudyError("_faults.crash_once needs marker_dir (a directory path)")
    return Faults(frozenset(fail), frozenset(crash), marker)
