"""The study file's format: its sections and keys, the value types they hold, and the
field checks every section parser uses (each failing with a one-line :class:`StudyError`).

A study file is TOML. Top-level keys (all SI units)::

    name = "mass"                  # default: the file's stem
    description = "..."
    config = "sun2013"             # base configuration: preset, TOML path (relative to the
                                   # study file) or an inline table of sections
    controllers = ["arc"]          # names of ridelab.controllers.CONTROLLERS
    t_end = 5.0                    # s, length of every run
    output_dt = 1e-3               # s, output grid (metrics are computed on it)
    # dt = 5e-4                    # s, integration step (default output_dt)
    allow_unstable = false         # run closed loops unstable on their plant (each then an
                                   # invalid result, reason unstable) instead of refusing them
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
key, or raising ``n``, leaves the other draws unchanged (:mod:`ridelab.studies._expand`).

A swept key changes the *design model* (what the controller is designed for: the H-infinity
gain and the force-loop model) and the plant alike, unless it is listed in ``plant_only``,
in which case only the simulated car changes (``simulate(..., plant=...)``): the paper's
robustness studies. The H-infinity design depends only on ``vehicle.*``,
``controller.sigma`` and ``design.*``; it is computed once per distinct value of those.

``allow_unstable`` (true or false, default false) is passed to every ``simulate`` call. A
run whose closed loop is unstable on its plant is otherwise *refused* (a row with status
``refused``, reason ``unstable``); with it, the run is simulated and comes back an
*invalid* result (verdict ``invalid``, reason ``unstable``). Either way it is counted in
every table and plot (:mod:`ridelab.studies._outcomes`).

This module is the vocabulary every step of a study shares, and imports none of them. The
steps, in the order the runner (:mod:`ridelab.studies._runner`) calls them:
:mod:`ridelab.studies._parse` (one parser per section, :func:`~ridelab.studies.load_study`)
makes the :class:`~ridelab.studies.Study` of :mod:`ridelab.studies._spec`;
:mod:`ridelab.studies._expand` turns it into runs; :mod:`ridelab.studies._execute` runs them;
the store and the table (:mod:`ridelab.studies._store`, :mod:`ridelab.studies._table`) keep
the results.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from fnmatch import fnmatchcase
from functools import lru_cache
from typing import Any

import numpy as np

from ridelab._files import FileKey, key_names
from ridelab.config import Config
from ridelab.errors import StudyError

__all__ = [
    "ALWAYS_EXCLUDED_METRICS",
    "ALWAYS_INCLUDED_METRICS",
    "DEFAULT_SUMMARY_METRICS",
    "DERIVED_PARAMETERS",
    "DESIGN_KEYS",
    "DESIGN_PREFIXES",
    "DISTRIBUTIONS",
    "MAX_STUDY_RUNS",
    "STUDY_KEYS",
    "TOP_KEYS",
    "Distribution",
    "RoadSpec",
    "check_key",
    "derived_overrides",
    "keep_metric",
    "matches",
    "normalise",
    "positive",
    "scalar",
    "string_list",
]

MAX_STUDY_RUNS = 1_000_000
"""Runs one study may have (grid points x draws x roads x controllers). A million runs of
10 s take about a day on two cores and tens of GB of results; a larger study is refused
when it is loaded (before a run is expanded or a draw made): split it into several."""

DEFAULT_SUMMARY_METRICS = ("rms.z", "rms.theta", "rms.phi", "rms.z_acc", "suspension.max_ratio")
"""The summary metrics when ``summary_metrics`` is not given (those ``metrics`` keeps)."""

STUDY_KEYS = (
    FileKey("name", "string", "the file's stem", "-", "the study's name, in its outputs"),
    FileKey("description", "string", '""', "-", "free text, copied into summary.md"),
    FileKey(
        "config",
        "string or table",
        '"sun2013"',
        "-",
        "the base configuration: a preset name, a TOML path (relative to the study file) "
        "or an inline table of sections, as `ridelab.config.load_config` takes",
    ),
    FileKey(
        "overrides",
        "table",
        "{}",
        "-",
        "fixed dotted configuration overrides of the base, for the design and the plant "
        '(`"design.force_limit" = 2000.0`)',
    ),
    FileKey(
        "controllers",
        "array of strings",
        '["arc"]',
        "-",
        "controller names (`ridelab controllers` lists them), none repeated",
    ),
    FileKey(
        "road",
        "table",
        '{ name = "bump" }',
        "-",
        "one road: `name` (of `ridelab.roads.ROADS`) and that road's options "
        "(`road_class`, `seed`, `speed_profile`...); not with `roads`",
    ),
    FileKey(
        "roads",
        "table of tables",
        "",
        "-",
        "several roads, `[roads.LABEL]` each as `road`; LABEL is the table's `road` column",
    ),
    FileKey(
        "grid",
        "table of arrays",
        "{}",
        "SI of each key",
        "swept keys: the runs are the Cartesian product of these lists",
    ),
    FileKey(
        "random",
        "table",
        "{}",
        "SI of each key",
        "`n` draws per grid point; every other key is `KEY = {DISTRIBUTION = PARAMETERS}` "
        "(see the distributions below)",
    ),
    FileKey(
        "plant_only",
        "array of strings",
        "[]",
        "-",
        "swept keys that change only the simulated car, not the design model (robustness studies)",
    ),
    FileKey("seed", "integer >= 0", "0", "-", "the study seed: every random draw derives from it"),
    FileKey("t_end", "float > 0", "5.0", "s", "length of every run"),
    FileKey("output_dt", "float > 0", "1e-3", "s", "the output grid; metrics are computed on it"),
    FileKey("dt", "float > 0", "output_dt", "s", "the integration step"),
    FileKey(
        "allow_unstable",
        "boolean",
        "false",
        "-",
        "simulate loops unstable on their plant (each an invalid result) instead of refusing them",
    ),
    FileKey(
        "metrics",
        "array of strings",
        '["*"]',
        "-",
        "metrics.json keys to keep as table columns; `*` matches any part of a key",
    ),
    FileKey(
        "summary_metrics",
        "array of strings",
        ", ".join(DEFAULT_SUMMARY_METRICS) + " (those kept by metrics)",
        "-",
        "the metrics of summary.md and the plots",
    ),
)
"""Every key a study file may have at its top level, with its type, default and unit: what
:func:`~ridelab.studies.load_study` accepts and the study-file reference shows."""

TOP_KEYS = key_names(STUDY_KEYS)
"""The names of :data:`STUDY_KEYS`, in order."""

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
    "kv": (
        "valve constant kv = mu / alpha (m^3/(s m sqrt(Pa))) with theta1 = alpha held: sets "
        "actuator.mu = alpha * kv, with the swept theta1 as alpha when theta1 is swept too "
        "(a valve of another size at the same oil and volume)"
    ),
}
"""Sweepable names that set several configuration keys at once."""


def derived_overrides(config: Config, key: str, value: Any, values: Mapping[str, Any]) -> dict:
    """The configuration overrides that swept ``key = value`` stands for.

    ``values`` are all swept values of the run (``kv`` reads the swept ``theta1``).
    A plain configuration key stands for itself.

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> cfg = load_config("sun2013")
    >>> derived_overrides(cfg, "kv", 2 * cfg.actuator.kv, {})["actuator.mu"] / cfg.actuator.mu
    2.0
    >>> derived_overrides(cfg, "kv", cfg.actuator.kv, {"theta1": 1e12})   # mu = theta1 kv
    {'actuator.mu': 100869565.21739131}
    """
    if key == "theta1":
        kv = values.get("kv", config.actuator.kv)
        return {"actuator.alpha": float(value), "actuator.mu": float(value) * float(kv)}
    if key == "kv":
        alpha = values.get("theta1", config.actuator.alpha)
        return {"actuator.mu": float(alpha) * float(value)}
    return {key: value}


DESIGN_PREFIXES = ("vehicle.", "design.")
DESIGN_KEYS = ("controller.sigma",)
"""Swept keys the H-infinity design depends on (with DESIGN_PREFIXES): the design cache key."""

ALWAYS_EXCLUDED_METRICS = ("sim.wall_s",)
"""Wall-clock time is not a result: it would make tables of the same study differ."""
ALWAYS_INCLUDED_METRICS = ("sim.verdict", "sim.valid", "sim.stable", "sim.limits.*.exceeded")
"""Whether a run is a result a car could give is a column of every study table (the
verdict's reasons are the table's ``reason`` column)."""


# -- field checks -------------------------------------------------------------------------
def is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def scalar(where: str, v: Any) -> Any:
    """A swept value must be a TOML scalar (it becomes one table cell)."""
    if isinstance(v, bool | str) or is_number(v):
        return v
    raise StudyError(
        f"{where}: values must be numbers, strings or booleans, got {v!r} (a per-corner key "
        "takes one number that sets every corner)"
    )


def positive(where: str, value: Any, check: str) -> float:
    """A finite number > 0 (``check`` names its unit, e.g. ``"(s)"``)."""
    if not is_number(value) or not math.isfinite(value) or value <= 0:
        raise StudyError(f"{where} must be a number > 0 {check}, got {value!r}")
    return float(value)


def string_list(where: str, value: Any, *, allow_empty: bool) -> tuple[str, ...]:
    """A list of strings (a single string counts as a list of one)."""
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list | tuple) or not all(isinstance(v, str) for v in value):
        raise StudyError(f"{where} must be a list of strings, got {value!r}")
    if not value and not allow_empty:
        raise StudyError(f"{where} must not be empty")
    return tuple(value)


# -- swept keys ---------------------------------------------------------------------------
def _config_field(key: str) -> Any:
    """The dataclass field of dotted config key ``section.name``, or None."""
    section, _, name = key.partition(".")
    if section not in Config.SECTIONS:
        return None
    cls = type(getattr(Config(), section))
    for f in dataclasses.fields(cls):
        if f.name == name:
            return f
    return None


def _known_config_keys(section: str) -> list[str]:
    return [f.name for f in dataclasses.fields(type(getattr(Config(), section)))]


def check_key(where: str, key: str) -> None:
    """A sweepable key: a config key, a road option or a derived parameter."""
    if key in DERIVED_PARAMETERS or key.startswith("road."):
        if key == "road." or key == "road.name":
            raise StudyError(
                f"{where}: {key!r} cannot be swept; list several roads as [roads.LABEL] tables"
            )
        return
    section, _, name = key.partition(".")
    if section not in Config.SECTIONS or not name:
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


def normalise(key: str, value: Any) -> Any:
    """Numbers of numeric config keys as floats (1200 and 1200.0 are the same study)."""
    f = _config_field(key)
    if ((f is not None and "unit" in f.metadata) or key in DERIVED_PARAMETERS) and is_int(value):
        return float(value)
    return value


# -- metric patterns ----------------------------------------------------------------------
def matches(name: str, pattern: str) -> bool:
    """Whether metric ``name`` matches ``pattern`` (``fnmatch``; a group name keeps its
    members: ``suspension`` matches ``suspension.max_ratio``)."""
    return fnmatchcase(name, pattern) or name.startswith(pattern + ".")


@lru_cache(maxsize=8192)
def keep_metric(name: str, patterns: tuple[str, ...]) -> bool:
    """Whether the flattened metric ``name`` is a column of a table kept by ``patterns``."""
    # cached: asked for every metric of every run (~200 names x 1000s of runs)
    if name in ALWAYS_EXCLUDED_METRICS:
        return False
    if any(matches(name, p) for p in ALWAYS_INCLUDED_METRICS):
        return True
    return any(matches(name, p) for p in patterns)


# -- the value types of the sections ------------------------------------------------------
@dataclass(frozen=True)
class Distribution:
    """A distribution of one ``[random]`` parameter (see :data:`DISTRIBUTIONS`).

    Attributes
    ----------
    kind : ``uniform``, ``loguniform``, ``normal``, ``integers`` or ``choice``.
    params : its parameters, in the varied key's own unit (kg for ``vehicle.M``):
        ``[low, high]``, ``[mean, std]`` or the choices.

    Examples
    --------
    >>> d = Distribution.parse("random.vehicle.M", {"uniform": [1100.0, 1300.0]})
    >>> d, d.describe()
    (Distribution(kind='uniform', params=(1100.0, 1300.0)), 'uniform [1100, 1300]')
    >>> 1100.0 <= d.draw(np.random.default_rng(0)) <= 1300.0
    True
    >>> Distribution.parse("random.vehicle.M", {"uniform": [1300.0, 1100.0]})
    Traceback (most recent call last):
    ...
    ridelab.errors.StudyError: random.vehicle.M: uniform needs low < high, got [1300.0, 1100.0]
    """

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
            return cls(kind, tuple(scalar(where, v) for v in params))
        if len(params) != 2 or not all(is_number(p) for p in params):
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
            if not (is_int(a) and is_int(b)) or a > b:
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


@dataclass(frozen=True)
class RoadSpec:
    """One road of a study: a label (the ``road`` column), a registry name and its options.

    Attributes
    ----------
    label : the road's name in the result table.
    name : a key of :data:`ridelab.roads.ROADS`.
    options : ``(keyword, value)`` pairs of :func:`ridelab.make_road` (SI units).

    Examples
    --------
    >>> rough = RoadSpec("rough", "random", (("road_class", "C"),))
    >>> rough.to_data(), rough.takes_seed
    ({'name': 'random', 'road_class': 'C'}, True)
    """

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
