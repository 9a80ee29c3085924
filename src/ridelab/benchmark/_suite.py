"""A bench suite: the cars, roads, tolerances, sensing and scoring rules a scorecard rests on.

A suite is a TOML file. The two shipped with ridelab (``standard`` and ``quick``) live in
``ridelab/benchmark/suites/``; a user's suite has the same format. Every scorecard carries
the suite's name, version and :attr:`Suite.hash`, and only scorecards of the same hash are
ranked together. Format (all values SI)::

    suite = "standard"            # the suite's name
    version = 1                   # an integer >= 1: raise it whenever a scenario changes
    description = "..."
    t_end = 8.0                   # s, length of every run
    output_dt = 1e-3              # s, output grid (metrics are computed on it)
    seed = 2024                   # the tolerance draws derive from it
    references = ["passive", "arc", "arc-robust", "skyhook", "lqg", "hinf-of"]
    baseline = "arc"              # what "beats" compares with (one of the references)
    no_worse = 0.02               # "no worse travel and tyre load": within 2 % of baseline
    lift_off_max = 0.01           # comfort bought with the wheels off the road is not won
    min_valid_fraction = 0.8      # valid on fewer runs than 0.8 x passive's: ranked last
    min_robust_fraction = 0.9     # stable and valid on fewer draws: ranked after all others

    [weights]                     # the composite index (normalised by their sum)
    comfort = 0.4
    road_holding = 0.25
    travel = 0.15
    robustness = 0.2

    [cars.real]                   # a car: a preset or a TOML file (relative to the suite)
    config = "sun2013-real"
    tolerance = true              # drive the tolerance box on this car
    # scenarios = ["bump", ...]   # default: every scenario

    [scenarios.iso-C-20]          # a scenario: a road of ridelab.roads.ROADS ...
    road = "random"
    speed = 20.0                  # m/s (vehicle.V of the simulated car); default the car's
    seeds = [1, 2, 3]             # random roads: one run per seed
    options = { method = "band-limited", road_class = "C", coherence = "isotropic" }

    [tolerance]                   # Monte Carlo over the plant; the controller stays nominal
    n = 40                        # draws per car (refused or unstable ones count as failures)
    scenario = "iso-C-20"         # the road the draws drive (its first seed)
    [tolerance.parameters]
    "actuator.Ps" = { relative = 0.10 }    # uniform over nominal x [0.9, 1.1]
    kv = { relative = 0.10 }               # valve constant, theta1 held
    "actuator.A" = { relative = 0.05 }
    "vehicle.M" = { relative = 0.15 }
    theta1 = { range = "adaptation" }      # uniform over [controller.theta_min, theta_max]

    [sensing]                     # applied to every controller that samples its sensors
    delay = 0.0                   # s, computation delay (at most one sample period)
    noise = { "m" = 1e-4, "m/s^2" = 0.02 }     # standard deviation by the sensor's unit
    bias = { "m/s^2" = 0.01 }                  # bias by the sensor's unit

Each section is checked when the suite is loaded; a bad suite is refused with one line
(:class:`~ridelab.errors.BenchError`) before any run.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from ridelab._files import FileKey, key_names, read_toml
from ridelab.config import Config, config_to_dict, load_config
from ridelab.errors import BenchError, RidelabError

__all__ = [
    "SUITES",
    "SUITE_SECTIONS",
    "TOLERANCE_KEYS",
    "CarSpec",
    "ScenarioSpec",
    "Sensing",
    "Suite",
    "Tolerance",
    "load_suite",
    "shipped_suites",
    "suite_path",
]

SUITES = {"standard": "standard-v2", "quick": "quick-v1"}
"""The suites shipped with ridelab, by name: the file (``ridelab/benchmark/suites/FILE.toml``)
of the suite's latest version. Every version stays shipped under its file's name
(``"standard-v1"``), so an old scorecard's suite can be run again."""

DEFAULT_REFERENCES = ("passive", "arc", "arc-robust", "skyhook", "lqg", "hinf-of")
DEFAULT_WEIGHTS = {"comfort": 0.4, "road_holding": 0.25, "travel": 0.15, "robustness": 0.2}

SUITE_KEYS = (
    FileKey("suite", "string", "required", "-", "the suite's name, on every scorecard"),
    FileKey(
        "version",
        "integer >= 1",
        "required",
        "-",
        "raise it whenever a scenario changes: scorecards rank together only on one suite hash",
    ),
    FileKey("description", "string", '""', "-", "free text, shown on the scorecard"),
    FileKey("t_end", "float > 0", "8.0", "s", "length of every run"),
    FileKey(
        "output_dt",
        "float > 0",
        "1e-3",
        "s",
        "the output grid, at most t_end / 10; metrics are computed on it",
    ),
    FileKey("seed", "integer >= 0", "0", "-", "the tolerance draws derive from it"),
    FileKey(
        "references",
        "array of strings",
        "[" + ", ".join(f'"{r}"' for r in DEFAULT_REFERENCES) + "]",
        "-",
        "controllers every scorecard includes; must include passive",
    ),
    FileKey("baseline", "string", '"arc"', "-", "what beats compares with: one of the references"),
    FileKey(
        "no_worse",
        "float >= 0",
        "0.02",
        "-",
        "no worse travel and tyre load: within this fraction of the baseline's",
    ),
    FileKey(
        "lift_off_max",
        "float in [0, 1]",
        "0.01",
        "-",
        "a scenario whose mean lift-off fraction exceeds this and passive's flies: its "
        "comfort is not won",
    ),
    FileKey(
        "min_valid_fraction",
        "float in [0, 1]",
        "0.8",
        "-",
        "valid on fewer runs than this times passive's: ranked last",
    ),
    FileKey(
        "min_robust_fraction",
        "float in [0, 1]",
        "0.9",
        "-",
        "stable and valid on fewer tolerance draws of a car: ranked after all others",
    ),
    FileKey("weights", "table", "see [weights]", "-", "the composite index's weights"),
    FileKey("cars", "table of tables", "required", "-", "the cars, `[cars.LABEL]` each"),
    FileKey("scenarios", "table of tables", "required", "-", "the roads, `[scenarios.LABEL]` each"),
    FileKey("tolerance", "table", "none", "-", "the Monte Carlo over the plant"),
    FileKey("sensing", "table", "ideal sensors", "-", "sensor delay, noise and bias"),
)
"""The suite file's top-level keys."""

WEIGHT_SECTION = tuple(
    FileKey(k, "float >= 0", f"{v:g}", "-", f"weight of {k.replace('_', ' ')} in the index "
            "(the weights are normalised by their sum)")
    for k, v in DEFAULT_WEIGHTS.items()
)  # fmt: skip
"""``[weights]``: the composite index's weights."""

SCENARIO_SECTION = (
    FileKey(
        "road",
        "string",
        "required",
        "-",
        "a road of `ridelab.roads.ROADS` other than file (bump, random, pothole...)",
    ),
    FileKey("speed", "float > 0", "the car's vehicle.V", "m/s", "the car's forward speed"),
    FileKey(
        "seeds",
        "array of integers >= 0",
        "[1] (random roads only)",
        "-",
        "random roads: one run per seed; other roads take none",
    ),
    FileKey("options", "table", "{}", "SI", "the road's options, as `ridelab.roads.make_road`"),
)
"""``[scenarios.LABEL]``: one road at one speed."""

CAR_SECTION = (
    FileKey("config", "string", "required", "-", "a preset or a TOML file (relative to the suite)"),
    FileKey("scenarios", "array of strings", "every scenario", "-", "the scenarios it drives"),
    FileKey("tolerance", "boolean", "false", "-", "drive the tolerance box on this car"),
)
"""``[cars.LABEL]``: one car."""

TOLERANCE_SECTION = (
    FileKey("n", "integer >= 1", "required", "-", "draws per car; refused or unstable ones count "
            "as failures"),
    FileKey("scenario", "string", "required", "-", "the scenario the draws drive (its first seed)"),
    FileKey(
        "parameters",
        "table",
        "required",
        "-",
        'plant parameters: `KEY = { relative = FRACTION }` (uniform over nominal x [1 - '
        'FRACTION, 1 + FRACTION]) or, for theta1, `{ range = "adaptation" }` (uniform over '
        "[controller.theta_min, controller.theta_max])",
    ),
)  # fmt: skip
"""``[tolerance]``: the Monte Carlo over the plant (the controller stays nominal)."""

SENSING_SECTION = (
    FileKey("delay", "float >= 0", "0.0", "s", "computation delay, at most one sample period"),
    FileKey(
        "noise",
        "table",
        "{}",
        "the sensor's unit",
        'standard deviation by the sensor\'s unit (`"m" = 1e-4`, `"m/s^2" = 0.02`)',
    ),
    FileKey("bias", "table", "{}", "the sensor's unit", "bias by the sensor's unit"),
)
"""``[sensing]``: applied to every controller that samples its sensors."""

SUITE_SECTIONS = {
    "": SUITE_KEYS,
    "weights": WEIGHT_SECTION,
    "cars.LABEL": CAR_SECTION,
    "scenarios.LABEL": SCENARIO_SECTION,
    "tolerance": TOLERANCE_SECTION,
    "sensing": SENSING_SECTION,
}
"""Every key of a suite file by its table (``""``: the top level), each with its type,
default, unit and meaning: what the parser accepts and the suite-file reference shows.
``[tolerance.parameters]`` takes the keys of :data:`TOLERANCE_KEYS`."""

TOP_KEYS = key_names(SUITE_KEYS)
WEIGHT_KEYS = key_names(WEIGHT_SECTION)
TOLERANCE_KEYS = (
    "actuator.Ps",
    "actuator.A",
    "kv",
    "theta1",
    "vehicle.M",
    "vehicle.Ix",
    "vehicle.Iy",
)
"""Plant parameters the tolerance box may vary (each a key of a study's ``[random]``)."""

MAX_SUITE_RUNS = 100_000
"""Runs one suite may ask of one controller (a 10-hour bench on two cores)."""


@dataclass(frozen=True)
class CarSpec:
    """A car of the suite: its label, where its configuration comes from, the configuration,
    the scenarios it drives and whether the tolerance box is driven on it."""

    label: str
    source: str
    config: Config
    scenarios: tuple[str, ...]
    tolerance: bool

    @property
    def n_corners(self) -> int:
        return {"full": 4, "half": 2, "quarter": 1}[self.config.vehicle.model]


@dataclass(frozen=True)
class ScenarioSpec:
    """A scenario: a road (a name of :data:`ridelab.roads.ROADS` and its options), the speed
    it is driven at (None: the car's), and the seeds of a random road (``(None,)`` for a
    deterministic one)."""

    label: str
    road: str
    options: tuple[tuple[str, Any], ...]
    speed: float | None
    seeds: tuple[int | None, ...]

    @property
    def stationary(self) -> bool:
        """A random road (statistics over a stretch) rather than an event (a bump)."""
        return self.road == "random"


@dataclass(frozen=True)
class Tolerance:
    """The tolerance box: ``n`` draws per car on scenario ``scenario``; ``parameters`` are
    ``(key, kind, value)`` with kind ``"relative"`` (± value of the nominal) or
    ``"range"`` (``"adaptation"``: the controller's [theta_min, theta_max])."""

    n: int
    scenario: str
    parameters: tuple[tuple[str, str, Any], ...]

    def distributions(self, config: Config) -> dict[str, dict[str, list[float]]]:
        """The study ``[random]`` distributions of this box around ``config``'s nominal."""
        out: dict[str, dict[str, list[float]]] = {}
        for key, kind, value in self.parameters:
            if kind == "range":
                lo, hi = config.controller.theta_min, config.controller.theta_max
            else:
                x0 = nominal(config, key)
                lo, hi = x0 * (1.0 - value), x0 * (1.0 + value)
            out[key] = {"uniform": [float(lo), float(hi)]}
        return out


@dataclass(frozen=True)
class Sensing:
    """What the suite's sensors add to a controller that samples them: noise (standard
    deviation) and bias by the sensor's SI unit, and a computation delay (s)."""

    noise: tuple[tuple[str, float], ...] = ()
    bias: tuple[tuple[str, float], ...] = ()
    delay: float = 0.0

    @property
    def is_zero(self) -> bool:
        return self.delay == 0.0 and not any(v for _, v in (*self.noise, *self.bias))


@dataclass(frozen=True, eq=False)
class Suite:
    """A validated bench suite (:func:`load_suite`). :attr:`hash` identifies it: a sha256
    of the resolved suite, the cars' full configurations included, so a preset that changes
    between releases changes the hash.

    Examples
    --------
    >>> s = load_suite("standard")
    >>> [c.label for c in s.cars], s.tolerance.n, s.runs_per_controller()
    (['real', 'paper', 'half', 'quarter'], 40, 120)
    >>> s.scenario("iso-D-30").speed, s.scenario("iso-D-30").seeds        # m/s
    (30.0, (1, 2, 3))
    """

    name: str
    version: int
    description: str
    t_end: float
    output_dt: float
    seed: int
    references: tuple[str, ...]
    baseline: str
    no_worse: float
    lift_off_max: float
    min_valid_fraction: float
    min_robust_fraction: float
    weights: tuple[tuple[str, float], ...]
    cars: tuple[CarSpec, ...]
    scenarios: tuple[ScenarioSpec, ...]
    tolerance: Tolerance | None
    sensing: Sensing
    resolved: Mapping[str, Any]
    source: str

    @property
    def hash(self) -> str:
        text = json.dumps(self.resolved, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def scenario(self, label: str) -> ScenarioSpec:
        for s in self.scenarios:
            if s.label == label:
                return s
        raise KeyError(label)

    def runs_per_controller(self) -> int:
        """Runs one controller makes on this suite (scenarios x seeds x cars + draws)."""
        n = 0
        for car in self.cars:
            n += sum(len(self.scenario(s).seeds) for s in car.scenarios)
            if car.tolerance and self.tolerance is not None:
                n += self.tolerance.n
        return n

    def describe(self) -> dict[str, Any]:
        """The suite as a scorecard states it (name, version, hash, rules, cars, scenarios)."""
        return {
            "name": self.name,
            "version": self.version,
            "hash": self.hash,
            "description": self.description,
            "source": self.source,
            "t_end": self.t_end,
            "output_dt": self.output_dt,
            "seed": self.seed,
            "references": list(self.references),
            "baseline": self.baseline,
            "no_worse": self.no_worse,
            "lift_off_max": self.lift_off_max,
            "min_valid_fraction": self.min_valid_fraction,
            "min_robust_fraction": self.min_robust_fraction,
            "weights": dict(self.weights),
            "cars": [
                {
                    "label": c.label,
                    "config": c.source,
                    "model": c.config.vehicle.model,
                    "tyre": c.config.vehicle.tyre,
                    "scenarios": list(c.scenarios),
                    "tolerance": c.tolerance,
                }
                for c in self.cars
            ],
            "scenarios": [
                {
                    "label": s.label,
                    "road": s.road,
                    "options": dict(s.options),
                    "speed": s.speed,
                    "seeds": list(s.seeds),
                }
                for s in self.scenarios
            ],
            "tolerance": None
            if self.tolerance is None
            else {
                "n": self.tolerance.n,
                "scenario": self.tolerance.scenario,
                "parameters": {k: {kind: v} for k, kind, v in self.tolerance.parameters},
            },
            "sensing": {
                "noise": dict(self.sensing.noise),
                "bias": dict(self.sensing.bias),
                "delay": self.sensing.delay,
            },
        }


def nominal(config: Config, key: str) -> float:
    """The nominal value of a tolerance key on ``config``."""
    if key == "kv":
        return float(config.actuator.kv)
    if key == "theta1":
        return float(config.actuator.theta1)
    section, name = key.split(".", 1)
    return float(getattr(getattr(config, section), name))


def shipped_suites() -> list[str]:
    """Every shipped suite file's name (``standard-v1``, ``quick-v1`` ...).

    Examples
    --------
    >>> shipped_suites()
    ['quick-v1', 'standard-v1', 'standard-v2']
    """
    folder = resources.files("ridelab.benchmark").joinpath("suites")
    return sorted(p.name[: -len(".toml")] for p in folder.iterdir() if p.name.endswith(".toml"))


def suite_path(name: str) -> Path | None:
    """The file of a shipped suite (a name of :data:`SUITES` or a file's name such as
    ``standard-v1``), or None."""
    stem = SUITES.get(name, name)
    if stem not in shipped_suites():
        return None
    return Path(str(resources.files("ridelab.benchmark").joinpath(f"suites/{stem}.toml")))


def load_suite(suite: str | Path | Mapping[str, Any] | Suite = "standard") -> Suite:
    """Read and validate a bench suite.

    Parameters
    ----------
    suite
        A shipped suite's name (``"standard"``, ``"quick"``), a suite TOML file, the same
        content as a mapping, or a :class:`Suite` (returned as is).

    Raises
    ------
    BenchError
        One line naming the offending key and what would be right.

    Examples
    --------
    >>> s = load_suite("quick")
    >>> s.name, s.version, s.baseline, len(s.hash)
    ('quick', 1, 'arc', 16)
    >>> load_suite({"suite": "x", "version": 0})
    Traceback (most recent call last):
    ...
    ridelab.errors.BenchError: suite 'x': version must be an integer >= 1, got 0
    """
    if isinstance(suite, Suite):
        return suite
    if isinstance(suite, Mapping):
        doc = json.loads(json.dumps(suite))
        base, source = Path.cwd(), "<mapping>"
    else:
        text = str(suite)
        shipped = suite_path(text) if not text.endswith(".toml") else None
        if shipped is None and not text.endswith(".toml"):
            raise BenchError(
                f"unknown suite {text!r}: give a shipped suite "
                f"({', '.join([*SUITES, *shipped_suites()])}) or a suite TOML file"
            )
        path = shipped if shipped is not None else Path(text)
        doc = read_toml(path, "bench suite", BenchError)
        base = path.resolve().parent
        source = f"{path.stem} (shipped)" if shipped is not None else str(path)
    return _parse(doc, base, source)


def _parse(doc: dict[str, Any], base: Path, source: str) -> Suite:
    name = doc.get("suite")
    if not isinstance(name, str) or not name.strip():
        raise BenchError(f"suite must be the suite's name (a non-empty string), got {name!r}")
    where = f"suite {name!r}"
    _refuse_unknown(where, doc, TOP_KEYS, known="known keys")
    version = doc.get("version")
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise BenchError(f"{where}: version must be an integer >= 1, got {version!r}")
    description = doc.get("description", "")
    if not isinstance(description, str):
        raise BenchError(f"{where}: description must be a string")
    t_end = _number(where, "t_end", doc.get("t_end", 8.0), low=0.0)
    output_dt = _number(where, "output_dt", doc.get("output_dt", 1e-3), low=0.0)
    if output_dt > t_end / 10:
        raise BenchError(f"{where}: output_dt ({output_dt} s) must be at most t_end / 10")
    seed = doc.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise BenchError(f"{where}: seed must be an integer >= 0, got {seed!r}")
    references = _references(where, doc)
    baseline = doc.get("baseline", "arc")
    if baseline not in references:
        raise BenchError(
            f"{where}: baseline {baseline!r} must be one of the references "
            f"({', '.join(references)})"
        )
    if "passive" not in references:
        raise BenchError(f"{where}: the references must include 'passive' (every ratio uses it)")
    no_worse = _number(where, "no_worse", doc.get("no_worse", 0.02), low=0.0, strict=False)
    mvf = _number(
        where, "min_valid_fraction", doc.get("min_valid_fraction", 0.8), low=0.0, strict=False
    )
    mrf = _number(
        where, "min_robust_fraction", doc.get("min_robust_fraction", 0.9), low=0.0, strict=False
    )
    lift = _number(where, "lift_off_max", doc.get("lift_off_max", 0.01), low=0.0, strict=False)
    for key, v in (
        ("min_valid_fraction", mvf),
        ("min_robust_fraction", mrf),
        ("lift_off_max", lift),
    ):
        if v > 1:
            raise BenchError(f"{where}: {key} must be in [0, 1], got {v}")
    weights = _weights(where, doc.get("weights", {}))
    scenarios = _scenarios(where, doc.get("scenarios"))
    labels = [s.label for s in scenarios]
    cars = _cars(where, doc.get("cars"), labels, base)
    tolerance = _tolerance(where, doc.get("tolerance"), labels)
    if tolerance is None and any(c.tolerance for c in cars):
        raise BenchError(f"{where}: a car asks for the tolerance box but there is no [tolerance]")
    if tolerance is not None and not any(c.tolerance for c in cars):
        raise BenchError(f"{where}: [tolerance] is given but no car has tolerance = true")
    sensing = _sensing(where, doc.get("sensing", {}))
    resolved = {
        **{k: v for k, v in doc.items() if k != "cars"},
        "cars": {c.label: {"config": config_to_dict(c.config), "scenarios": list(c.scenarios),
                           "tolerance": c.tolerance} for c in cars},
    }  # fmt: skip
    suite = Suite(
        name=name,
        version=version,
        description=description.strip(),
        t_end=t_end,
        output_dt=output_dt,
        seed=seed,
        references=references,
        baseline=baseline,
        no_worse=no_worse,
        lift_off_max=lift,
        min_valid_fraction=mvf,
        min_robust_fraction=mrf,
        weights=weights,
        cars=cars,
        scenarios=scenarios,
        tolerance=tolerance,
        sensing=sensing,
        resolved=json.loads(json.dumps(resolved)),
        source=source,
    )
    if suite.runs_per_controller() > MAX_SUITE_RUNS:
        raise BenchError(
            f"{where}: {suite.runs_per_controller():,} runs per controller, more than "
            f"{MAX_SUITE_RUNS:,}; make the suite smaller"
        )
    return suite


def _refuse_unknown(
    where: str, table: Mapping[str, Any], keys: Sequence[str], *, what: str = "key",
    known: str = "known",
) -> None:  # fmt: skip
    """One line naming the first key of ``table`` that is not one of ``keys``."""
    unknown = [k for k in table if k not in keys]
    if unknown:
        raise BenchError(f"{where}: unknown {what} {unknown[0]!r}; {known}: {', '.join(keys)}")


def _number(where: str, key: str, value: Any, *, low: float, strict: bool = True) -> float:
    ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or (value <= low if strict else value < low):
        op = ">" if strict else ">="
        raise BenchError(f"{where}: {key} must be a number {op} {low:g}, got {value!r}")
    return float(value)


def _references(where: str, doc: Mapping[str, Any]) -> tuple[str, ...]:
    from ridelab.controllers import needs_design

    refs = doc.get("references", list(DEFAULT_REFERENCES))
    if not isinstance(refs, list) or not refs or not all(isinstance(r, str) for r in refs):
        raise BenchError(f"{where}: references must be a non-empty list of controller names")
    if len(set(refs)) != len(refs):
        raise BenchError(f"{where}: references must not repeat a name, got {refs}")
    for i, r in enumerate(refs):
        try:
            needs_design(r)
        except RidelabError as exc:
            raise BenchError(f"{where}: references[{i}]: {exc}") from None
    return tuple(refs)


def _weights(where: str, table: Any) -> tuple[tuple[str, float], ...]:
    if not isinstance(table, Mapping):
        raise BenchError(f"{where}: [weights] must be a table of {', '.join(WEIGHT_KEYS)}")
    _refuse_unknown(where, table, WEIGHT_KEYS, what="weight")
    default = DEFAULT_WEIGHTS
    out = []
    for k in WEIGHT_KEYS:
        out.append(
            (k, _number(where, f"weights.{k}", table.get(k, default[k]), low=0.0, strict=False))
        )
    if sum(v for _, v in out) <= 0:
        raise BenchError(f"{where}: the weights must not all be 0")
    return tuple(out)


SCENARIO_KEYS = key_names(SCENARIO_SECTION)


def _scenarios(where: str, table: Any) -> tuple[ScenarioSpec, ...]:
    from ridelab.roads import ROADS

    if not isinstance(table, Mapping) or not table:
        raise BenchError(f"{where}: scenarios is empty; give at least one [scenarios.LABEL] table")
    out = []
    for label, spec in table.items():
        w = f"{where}: scenarios.{label}"
        if not label.replace("-", "").replace("_", "").isalnum():
            raise BenchError(f"{w}: a label has letters, digits, '-' and '_' only")
        if not isinstance(spec, Mapping):
            raise BenchError(f"{w} must be a table with road = NAME")
        _refuse_unknown(w, spec, SCENARIO_KEYS)
        road = spec.get("road")
        if road not in ROADS or road == "file":
            known = ", ".join(r for r in ROADS if r != "file")
            raise BenchError(f"{w}: road must be one of {known}, got {road!r}")
        options = spec.get("options", {})
        if not isinstance(options, Mapping) or "seed" in options:
            raise BenchError(f"{w}: options must be a table of road options (seeds go in seeds)")
        speed = spec.get("speed")
        if speed is not None:
            speed = _number(w, "speed (m/s)", speed, low=0.0)
        seeds_raw = spec.get("seeds")
        if road == "random":
            if seeds_raw is None:
                seeds_raw = [1]
            ok = (
                isinstance(seeds_raw, list)
                and seeds_raw
                and all(
                    isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds_raw
                )
            )
            if not ok or len(set(seeds_raw)) != len(seeds_raw):
                raise BenchError(f"{w}: seeds must be a list of distinct integers >= 0")
            seeds: tuple[int | None, ...] = tuple(seeds_raw)
        else:
            if seeds_raw is not None:
                raise BenchError(
                    f"{w}: seeds are for random roads; a {road} road is the same every run"
                )
            seeds = (None,)
        out.append(ScenarioSpec(label, road, tuple(sorted(options.items())), speed, seeds))
    return tuple(out)


CAR_KEYS = key_names(CAR_SECTION)


def _cars(where: str, table: Any, scenarios: Sequence[str], base: Path) -> tuple[CarSpec, ...]:
    if not isinstance(table, Mapping) or not table:
        raise BenchError(
            f"{where}: cars is empty; give at least one [cars.LABEL] with config = ..."
        )
    out = []
    for label, spec in table.items():
        w = f"{where}: cars.{label}"
        if not isinstance(spec, Mapping):
            raise BenchError(f"{w} must be a table with config = PRESET")
        _refuse_unknown(w, spec, CAR_KEYS)
        source = spec.get("config")
        if not isinstance(source, str):
            raise BenchError(f"{w}: config must be a preset name or a TOML file")
        path = base / source
        try:
            config = load_config(str(path) if source.endswith(".toml") else source)
        except RidelabError as exc:
            raise BenchError(f"{w}: {exc}") from None
        chosen = spec.get("scenarios", list(scenarios))
        if not isinstance(chosen, list) or not chosen:
            raise BenchError(f"{w}: scenarios must be a non-empty list of scenario labels")
        for s in chosen:
            if s not in scenarios:
                raise BenchError(f"{w}: unknown scenario {s!r}; scenarios: {', '.join(scenarios)}")
        tol = spec.get("tolerance", False)
        if not isinstance(tol, bool):
            raise BenchError(f"{w}: tolerance must be true or false")
        out.append(CarSpec(label, source, config, tuple(chosen), tol))
    return tuple(out)


def _tolerance(where: str, table: Any, scenarios: Sequence[str]) -> Tolerance | None:
    if table is None:
        return None
    w = f"{where}: tolerance"
    if not isinstance(table, Mapping):
        raise BenchError(f"{w} must be a table with n, scenario and [tolerance.parameters]")
    _refuse_unknown(w, table, key_names(TOLERANCE_SECTION))
    n = table.get("n")
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise BenchError(f"{w}.n must be an integer >= 1, got {n!r}")
    scenario = table.get("scenario")
    if scenario not in scenarios:
        raise BenchError(
            f"{w}.scenario must be a scenario label ({', '.join(scenarios)}), got {scenario!r}"
        )
    params = table.get("parameters")
    if not isinstance(params, Mapping) or not params:
        raise BenchError(
            f'{w}.parameters must be a non-empty table, e.g. "actuator.Ps" = {{relative = 0.1}}'
        )
    out = []
    for key, spec in params.items():
        pw = f"{w}.parameters.{key}"
        if key not in TOLERANCE_KEYS:
            raise BenchError(f"{pw}: unknown parameter; known: {', '.join(TOLERANCE_KEYS)}")
        if not isinstance(spec, Mapping) or len(spec) != 1:
            raise BenchError(
                f'{pw} must be {{relative = FRACTION}} or, for theta1, {{range = "adaptation"}}'
            )
        ((kind, value),) = spec.items()
        if kind == "relative":
            v = _number(pw, "relative", value, low=0.0)
            if v >= 1:
                raise BenchError(f"{pw}: relative must be < 1 (a fraction of the nominal), got {v}")
            out.append((key, kind, v))
        elif kind == "range" and key == "theta1" and value == "adaptation":
            out.append((key, kind, value))
        else:
            raise BenchError(
                f'{pw} must be {{relative = FRACTION}} or, for theta1, {{range = "adaptation"}}'
            )
    return Tolerance(n, str(scenario), tuple(out))


def _sensing(where: str, table: Any) -> Sensing:
    w = f"{where}: sensing"
    if not isinstance(table, Mapping):
        raise BenchError(f"{w} must be a table (delay, noise, bias)")
    _refuse_unknown(w, table, key_names(SENSING_SECTION))
    delay = _number(w, "delay (s)", table.get("delay", 0.0), low=0.0, strict=False)
    parts = {}
    for key in ("noise", "bias"):
        by_unit = table.get(key, {})
        if not isinstance(by_unit, Mapping):
            raise BenchError(
                f'{w}.{key} must be a table of sensor unit -> value, e.g. "m/s^2" = 0.02'
            )
        for unit, v in by_unit.items():
            _number(
                f"{w}.{key}", repr(unit), v, low=0.0 if key == "noise" else -math.inf, strict=False
            )
        parts[key] = tuple(sorted((str(u), float(v)) for u, v in by_unit.items()))
    return Sensing(parts["noise"], parts["bias"], delay)
