"""The scorecard: every criterion of every controller on every scenario, relative to passive
and to the baseline, the robustness over the tolerance box, a headline, the composite index
and the rank.

Rules (each stated on the scorecard):

* **A scenario** of a car is the mean of each criterion over its seeds. Its verdict is the
  worst of its runs' (``refused`` / ``failed`` worse than ``invalid``, worse than
  ``caution``, worse than ``valid``). A scenario with a run that is not ``ok`` or is
  ``invalid`` is a **loss**: it scores -1 on every criterion of the index and never beats
  the baseline.
* **Flight**: a scenario whose mean lift-off fraction exceeds ``lift_off_max`` and passive's
  on the same scenario *flies*: its comfort is not counted as won (its comfort score is at
  most 0) and its road holding scores -1; it never beats the baseline.
* **Beats the baseline** on a scenario: every run ok and none invalid, no flight, the mean
  a_w below the baseline's, and the mean RMS travel / y_max and RMS dynamic tyre load /
  static each at most ``(1 + no_worse)`` times the baseline's. A scenario the baseline
  itself lost (refused, failed or invalid) is beaten by any controller that did not.
* **Robustness** on a car: the fraction of tolerance draws that ran (not refused or failed)
  with a verdict that is not invalid; the worst draw is the first that did not, else the one
  of highest a_w.
* **The composite index**, in [-1, 1]: the weighted mean of comfort, road holding and travel
  (each the mean over the controller's scenarios of ``clip(log2(passive / controller), -1,
  1)`` of a_w, RMS tyre load and RMS travel, -1 for a loss) and robustness (``2 f - 1`` of
  the fraction f of draws stable and valid, over the cars with a tolerance box). Passive
  scores 0 on the first three.
* **Rank**: by index, highest first, except that a controller valid on fewer than
  ``min_valid_fraction`` times the runs passive is valid on (a road beyond the car makes
  every controller's run invalid there, passive's included), or stable and valid on fewer
  than ``min_robust_fraction`` of the tolerance draws of a car, is ranked after every one
  that is not (a controller that cannot be built within tolerance is not a candidate).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from ridelab.benchmark._entrants import Entrant
from ridelab.benchmark._suite import TOLERANCE_KEYS, Suite

__all__ = [
    "CRITERIA",
    "SCHEMA",
    "SCHEMA_VERSION",
    "Criterion",
    "Scorecard",
    "criteria",
    "headline",
    "rank",
    "score",
]

SCHEMA = "ridelab.scorecard"
SCHEMA_VERSION = 1


@dataclass(frozen=True)
class Criterion:
    """A criterion of the scorecard: its key, unit, meaning and the metrics.json key(s) it
    is read from."""

    key: str
    unit: str
    meaning: str
    source: str


CRITERIA = (
    Criterion(
        "a_w",
        "m/s^2",
        "ISO 2631-1 weighted RMS vertical acceleration at the centre of gravity",
        "comfort.seats.cg.a_w",
    ),
    Criterion(
        "a_w_seat",
        "m/s^2",
        "the same at the worst seat (the corners above the wheels)",
        "max over comfort.seats.<seat>.a_w, seat != cg",
    ),
    Criterion(
        "vdv",
        "m/s^1.75",
        "ISO 2631-1 vibration dose value at the centre of gravity",
        "comfort.seats.cg.vdv",
    ),
    Criterion(
        "mtvv",
        "m/s^2",
        "ISO 2631-1 maximum transient vibration value (1 s) at the centre of gravity",
        "comfort.seats.cg.mtvv",
    ),
    Criterion(
        "travel_rms",
        "-",
        "RMS suspension travel / y_max, worst corner",
        "max over suspension.rms.<i> / suspension.limit",
    ),
    Criterion(
        "travel_peak", "-", "peak suspension travel / y_max, worst corner", "suspension.max_ratio"
    ),
    Criterion(
        "tyre_rms",
        "-",
        "RMS dynamic tyre load / static load, worst corner",
        "road_holding.max_rms_ratio",
    ),
    Criterion(
        "lift_off",
        "-",
        "fraction of the run with a wheel off the road",
        "road_holding.lift_off_fraction",
    ),
    Criterion(
        "force_peak", "N", "peak actuator force, worst corner", "max over effort.force_peak.<i>"
    ),
    Criterion(
        "power_positive",
        "W",
        "mean mechanical power the actuators deliver (positive part)",
        "effort.mech_power_positive_mean",
    ),
    Criterion(
        "supply_mean",
        "W",
        "mean hydraulic supply power Ps x flow (valve-driven loops)",
        "effort.supply_power_mean",
    ),
    Criterion(
        "supply_peak",
        "W",
        "peak hydraulic supply power (valve-driven loops)",
        "effort.supply_power_peak",
    ),
)
"""Every criterion is better lower."""

INDEX_CRITERIA = {"comfort": "a_w", "road_holding": "tyre_rms", "travel": "travel_rms"}
VERDICT_ORDER = {"valid": 0, "caution": 1, "invalid": 2, "refused": 3, "failed": 4}


def _num(x: Any) -> float:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return math.nan
    return v


def criteria(row: Mapping[str, Any]) -> dict[str, float]:
    """The criteria of one run's row (NaN where the run has none, e.g. a refused run).

    ``row`` holds a run's metrics flattened as a study's table does (``suspension.rms.1``).

    Examples
    --------
    >>> c = criteria({"comfort.seats.cg.a_w": 0.5, "suspension.rms.1": 0.01,
    ...               "suspension.rms.2": 0.02, "suspension.limit": 0.1})
    >>> c["a_w"], round(c["travel_rms"], 6), c["tyre_rms"]      # m/s^2, -, unknown: NaN
    (0.5, 0.2, nan)
    """
    seats = [
        _num(v)
        for k, v in row.items()
        if k.startswith("comfort.seats.") and k.endswith(".a_w") and k != "comfort.seats.cg.a_w"
    ]
    seats = [s for s in seats if not math.isnan(s)]
    limit = _num(row.get("suspension.limit"))
    rms = [_num(v) for k, v in row.items() if k.startswith("suspension.rms.")]
    rms = [r for r in rms if not math.isnan(r)]
    forces = [_num(v) for k, v in row.items() if k.startswith("effort.force_peak.")]
    forces = [f for f in forces if not math.isnan(f)]
    a_w = _num(row.get("comfort.seats.cg.a_w"))
    hydraulic = row.get("effort.hydraulic") is True or row.get("effort.hydraulic") == 1
    return {
        "a_w": a_w,
        "a_w_seat": max(seats) if seats else a_w,
        "vdv": _num(row.get("comfort.seats.cg.vdv")),
        "mtvv": _num(row.get("comfort.seats.cg.mtvv")),
        "travel_rms": max(rms) / limit if rms and limit > 0 else math.nan,
        "travel_peak": _num(row.get("suspension.max_ratio")),
        "tyre_rms": _num(row.get("road_holding.max_rms_ratio")),
        "lift_off": _num(row.get("road_holding.lift_off_fraction")),
        "force_peak": max(forces) if forces else math.nan,
        "power_positive": _num(row.get("effort.mech_power_positive_mean")),
        # a force source draws no hydraulic supply: not applicable rather than zero
        "supply_mean": _num(row.get("effort.supply_power_mean")) if hydraulic else math.nan,
        "supply_peak": _num(row.get("effort.supply_power_peak")) if hydraulic else math.nan,
    }


def run_verdict(row: Mapping[str, Any]) -> str:
    """``valid`` / ``caution`` / ``invalid`` for a run that ran, else its status."""
    if row.get("status") != "ok":
        return str(row.get("status"))
    return str(row.get("sim.verdict") or "invalid")


def _mean(values: Iterable[float]) -> float:
    vals = [v for v in values if not math.isnan(v)]
    return sum(vals) / len(vals) if vals else math.nan


def _ratio(a: float, b: float) -> float | None:
    if math.isnan(a) or math.isnan(b) or b == 0:
        return None
    return a / b


def _clean(x: Any) -> Any:
    """JSON-safe: NaN and inf become None, numpy scalars plain numbers."""
    if isinstance(x, Mapping):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_clean(v) for v in x]
    if isinstance(x, bool) or x is None or isinstance(x, str):
        return x
    if hasattr(x, "item"):
        x = x.item()
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    return x


@dataclass
class Scorecard:
    """The bench's verdict on its controllers (:func:`ridelab.bench`).

    Attributes
    ----------
    data : dict
        The scorecard as ``scorecard.json`` holds it (schema :data:`SCHEMA` version
        :data:`SCHEMA_VERSION`, documented in ``docs/bench.md``).
    table : pandas.DataFrame or None
        Every run of the bench (one row per run, the study tables' columns plus ``car``,
        ``part``, ``scenario``, ``road_seed``); None for a scorecard read from a file.

    Examples
    --------
    >>> from ridelab.benchmark import run_bench
    >>> tiny = {"suite": "tiny", "version": 1, "t_end": 1.0,
    ...          "references": ["passive", "arc"],
    ...          "cars": {"q": {"config": "sun2013-quarter"}},
    ...          "scenarios": {"bump": {"road": "bump", "options": {"start": 0.2}}}}
    >>> card = run_bench("lqr", tiny, workers=1)
    >>> card.ranking, card.controller("lqr")["scenarios"][0]["verdict"]
    (['lqr', 'passive', 'arc'], 'valid')
    >>> Scorecard.from_json(card.to_json()).ranking == card.ranking    # what the file holds
    True
    """

    data: dict[str, Any]
    table: Any = field(default=None, repr=False)
    studies: Any = field(default=None, repr=False)
    """The bench's studies and the factories of its controllers, to run any of its runs
    again (:func:`~ridelab.benchmark.replay`); None for a scorecard read from a file."""

    @property
    def controllers(self) -> list[dict[str, Any]]:
        """The controllers' entries, by rank."""
        return list(self.data["controllers"])

    def controller(self, name: str) -> dict[str, Any]:
        for c in self.data["controllers"]:
            if c["name"] == name:
                return dict(c)
        raise KeyError(name)

    @property
    def ranking(self) -> list[str]:
        """Controller names, best first."""
        return [c["name"] for c in self.data["controllers"]]

    def headline(self, name: str) -> str:
        return str(self.controller(name)["headline"])

    def to_json(self) -> str:
        """``scorecard.json``: deterministic (sorted keys, no times, no paths), so the same
        suite, controllers and seeds give the same bytes on one machine."""
        import json

        return json.dumps(self.data, indent=1, sort_keys=True, allow_nan=False) + "\n"

    @classmethod
    def from_json(cls, text: str, where: str = "scorecard") -> Scorecard:
        """Read a ``scorecard.json`` (BenchError if it is not one of this schema)."""
        import json

        from ridelab.errors import BenchError

        try:
            data = json.loads(text)
        except ValueError as exc:
            raise BenchError(f"{where} is not JSON: {exc}") from None
        if not isinstance(data, dict) or data.get("schema") != SCHEMA:
            raise BenchError(f"{where} is not a ridelab scorecard (no schema {SCHEMA!r})")
        if data.get("schema_version") != SCHEMA_VERSION:
            raise BenchError(
                f"{where} has scorecard schema version {data.get('schema_version')!r}; this "
                f"ridelab reads version {SCHEMA_VERSION}"
            )
        return cls(data)


def score(
    suite: Suite,
    entries: list[Entrant],
    frame: Any,
    sensing: Mapping[str, Mapping[str, Any]],
    not_made: Mapping[str, Mapping[str, str]],
) -> Scorecard:
    """The scorecard of the bench's runs (``frame``: every run's row, as
    :class:`~ridelab.benchmark._run.BenchTable` holds it)."""
    import ridelab

    rows = frame.to_dict("records") if len(frame) else []
    for r in rows:
        r["_crit"] = criteria(r)
        r["_verdict"] = run_verdict(r)
    scen_rows = [r for r in rows if r["part"] == "scenarios"]
    tol_rows = [r for r in rows if r["part"] == "tolerance"]

    grouped: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for r in scen_rows:  # one pass, in run order
        grouped.setdefault((r["controller"], r["car"], r["scenario"]), []).append(r)
    cells: dict[tuple[str, str, str], dict[str, Any]] = {}
    for car in suite.cars:  # the suite's order: cars, their scenarios, the entrants
        for label in car.scenarios:
            for e in entries:
                if (mine := grouped.get((e.name, car.label, label))) is not None:
                    cells[(e.name, car.label, label)] = _cell(mine)

    out_controllers = []
    for e in entries:
        out_controllers.append(
            _controller(
                suite, e, cells, tol_rows, sensing.get(e.name, {}), not_made.get(e.name, {})
            )
        )
    rank(out_controllers, suite.min_valid_fraction, suite.min_robust_fraction)
    for c in out_controllers:
        c["headline"] = headline(suite.baseline, c)
    data = {
        "schema": SCHEMA,
        "schema_version": SCHEMA_VERSION,
        "ridelab_version": ridelab.__version__,
        "suite": suite.describe(),
        "criteria": {
            c.key: {"unit": c.unit, "meaning": c.meaning, "source": c.source, "better": "lower"}
            for c in CRITERIA
        },
        "rules": {
            "loss": "a scenario with a run refused, failed or invalid scores -1 on every "
            "criterion of the index and never beats the baseline",
            "flight": f"a scenario whose mean lift-off fraction exceeds {suite.lift_off_max:g} "
            "and passive's: its comfort is not counted as won (score at most 0), its road "
            "holding scores -1, and it never beats the baseline",
            "beats": f"every run ok and none invalid, no flight, mean a_w below "
            f"{suite.baseline}'s, mean "
            f"RMS travel / y_max and RMS dynamic tyre load / static each within "
            f"{1 + suite.no_worse:g} x {suite.baseline}'s",
            "index": "weighted mean over comfort, road holding and travel of the mean over "
            "scenarios of clip(log2(passive / controller), -1, 1) of a_w, tyre_rms and "
            "travel_rms (-1 for a loss), and of robustness 2 f - 1 (f: tolerance draws "
            "stable and valid)",
            "rank": f"by index, highest first; controllers valid on fewer than "
            f"{suite.min_valid_fraction:g} x the runs passive is valid on, or stable and "
            "valid on fewer than "
            f"{suite.min_robust_fraction:g} of a car's tolerance draws, after all others",
        },
        "controllers": sorted(out_controllers, key=lambda c: c["rank"]),
    }
    return Scorecard(_clean(data), frame)


def _cell(runs: list[dict[str, Any]]) -> dict[str, Any]:
    verdicts = [r["_verdict"] for r in runs]
    worst = max(verdicts, key=lambda v: VERDICT_ORDER.get(v, 5))
    keys = [c.key for c in CRITERIA]
    ok = [r for r in runs if r["status"] == "ok"]
    reasons = sorted({str(r.get("reason") or "") for r in runs} - {""})
    return {
        "runs": len(runs),
        "ok": len(ok),
        "verdicts": {v: verdicts.count(v) for v in sorted(set(verdicts))},
        "verdict": worst,
        "reasons": reasons,
        "loss": worst in ("invalid", "refused", "failed"),
        "criteria": {k: _mean(r["_crit"][k] for r in ok) for k in keys},
        "seeds": [
            None if r.get("road_seed") != r.get("road_seed") else r.get("road_seed") for r in runs
        ],
    }


def _controller(
    suite: Suite,
    e: Entrant,
    cells: Mapping[tuple[str, str, str], dict[str, Any]],
    tol_rows: list[dict[str, Any]],
    sensing: Mapping[str, Any],
    not_made: Mapping[str, str],
) -> dict[str, Any]:
    scenarios = []
    comp: dict[str, list[float]] = {k: [] for k in INDEX_CRITERIA}
    beats = 0
    counts = {"runs": 0, "valid": 0, "caution": 0, "invalid": 0, "refused": 0, "failed": 0}
    for (name, car, label), cell in cells.items():
        if name != e.name:
            continue
        passive = cells.get(("passive", car, label))
        base = cells.get((suite.baseline, car, label))
        entry = {"car": car, "scenario": label, **cell}
        entry["vs_passive"] = {
            k: _ratio(v, passive["criteria"][k]) if passive else None
            for k, v in cell["criteria"].items()
        }
        entry["vs_baseline"] = {
            k: _ratio(v, base["criteria"][k]) if base else None for k, v in cell["criteria"].items()
        }
        entry["flight"] = _flies(cell, passive, suite.lift_off_max)
        entry["beats_baseline"] = (
            name != suite.baseline and not entry["flight"] and _beats(cell, base, suite.no_worse)
        )
        beats += bool(entry["beats_baseline"])
        for part, key in INDEX_CRITERIA.items():
            if cell["loss"] or passive is None:
                comp[part].append(-1.0)
                continue
            value = _log_ratio(passive["criteria"][key], cell["criteria"][key])
            if entry["flight"]:
                value = -1.0 if part == "road_holding" else min(value, 0.0)
            comp[part].append(value)
        counts["runs"] += cell["runs"]
        for v, n in cell["verdicts"].items():
            counts[v] = counts.get(v, 0) + n
        scenarios.append(entry)
    robustness = _robustness(e.name, tol_rows)
    parts = {k: _mean(v) for k, v in comp.items()}
    fr = [r["fraction"] for r in robustness.values() if r["draws"]]
    parts["robustness"] = 2 * _mean(fr) - 1 if fr else math.nan
    weights = {k: w for k, w in suite.weights if not math.isnan(parts.get(k, math.nan))}
    total_w = sum(weights.values())
    index = sum(w * parts[k] for k, w in weights.items()) / total_w if total_w > 0 else math.nan
    n_valid = counts["valid"] + counts["caution"]
    flights = sum(bool(e["flight"]) for e in scenarios)
    return {
        "name": e.name,
        "source": e.source,
        "reference": e.reference,
        "index": index,
        "components": parts,
        "scenarios": scenarios,
        "n_scenarios": len(scenarios),
        "beats_baseline": beats,
        "flights": flights,
        "counts": counts,
        "valid_fraction": n_valid / counts["runs"] if counts["runs"] else 0.0,
        "robustness": robustness,
        "sensing": dict(sensing),
        "not_made_for": dict(not_made),
    }


def _log_ratio(passive: float, value: float) -> float:
    """``clip(log2(passive / value), -1, 1)``: +1 for half of passive's or less, -1 for twice
    or more; 0 when both are 0 (a road that did not excite it), -1 when it is unknown."""
    if math.isnan(passive) or math.isnan(value):
        return -1.0
    if value == 0.0:
        return 0.0 if passive == 0.0 else 1.0
    if passive == 0.0:
        return -1.0
    return max(-1.0, min(1.0, math.log2(passive / value)))


def _flies(cell: Mapping[str, Any], passive: Mapping[str, Any] | None, limit: float) -> bool:
    """Whether the scenario's mean lift-off fraction exceeds ``limit`` and passive's."""
    lift = cell["criteria"]["lift_off"]
    if cell["loss"] or math.isnan(lift) or lift <= limit:
        return False
    ref = passive["criteria"]["lift_off"] if passive is not None else math.nan
    return math.isnan(ref) or lift > ref


def _beats(cell: Mapping[str, Any], base: Mapping[str, Any] | None, no_worse: float) -> bool:
    if cell["loss"]:
        return False
    if base is None or base["loss"]:
        return True
    c, b = cell["criteria"], base["criteria"]
    if any(math.isnan(c[k]) or math.isnan(b[k]) for k in ("a_w", "travel_rms", "tyre_rms")):
        return False
    return bool(
        c["a_w"] < b["a_w"]
        and c["travel_rms"] <= (1 + no_worse) * b["travel_rms"]
        and c["tyre_rms"] <= (1 + no_worse) * b["tyre_rms"]
    )


def _robustness(name: str, tol_rows: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {}
    for car in sorted({r["car"] for r in tol_rows}):
        mine = [r for r in tol_rows if r["car"] == car and r["controller"] == name]
        if not mine:
            continue
        good = [r for r in mine if r["_verdict"] in ("valid", "caution")]
        bad = [r for r in mine if r["_verdict"] not in ("valid", "caution")]
        params = [k for k in mine[0] if k in TOLERANCE_KEYS]
        if bad:
            worst = bad[0]
        else:
            worst = max(good, key=lambda r: r["_crit"]["a_w"])
        verdicts = [r["_verdict"] for r in mine]
        out[car] = {
            "draws": len(mine),
            "stable_valid": len(good),
            "fraction": len(good) / len(mine),
            "verdicts": {v: verdicts.count(v) for v in sorted(set(verdicts))},
            "reasons": sorted({str(r.get("reason") or "") for r in bad} - {""}),
            "worst": {
                "sample": int(worst["sample"]),
                "verdict": worst["_verdict"],
                "reason": str(worst.get("reason") or ""),
                "a_w": worst["_crit"]["a_w"],
                "parameters": {k: _num(worst[k]) for k in params},
            },
            "a_w": [r["_crit"]["a_w"] for r in mine],
        }
    return out


def demoted(
    c: Mapping[str, Any],
    min_valid_fraction: float,
    min_robust_fraction: float,
    passive_valid: float = 1.0,
) -> str:
    """Why a controller entry is ranked after the others ("" when it is not).
    ``passive_valid`` is passive's valid fraction on the same runs."""
    why = []
    if c["valid_fraction"] < min_valid_fraction * passive_valid:
        why.append(
            f"valid on {c['valid_fraction']:.0%} of its runs, below {min_valid_fraction:g} x "
            f"passive's {passive_valid:.0%}"
        )
    for car, r in c["robustness"].items():
        if r["draws"] and r["fraction"] < min_robust_fraction:
            why.append(
                f"stable and valid on {r['fraction']:.0%} of the tolerance draws on {car}, "
                f"below {min_robust_fraction:.0%}"
            )
    return "; ".join(why)


def rank(
    controllers: list[dict[str, Any]], min_valid_fraction: float, min_robust_fraction: float
) -> None:
    """Give each controller entry its ``rank`` (1 = best) in place: by index, highest first,
    with the demoted ones (:func:`demoted`) after all others; ties by name."""
    passive = [c["valid_fraction"] for c in controllers if c["name"] == "passive"]
    passive_valid = passive[0] if passive else 1.0
    for c in controllers:
        c["demoted"] = demoted(c, min_valid_fraction, min_robust_fraction, passive_valid)

    def key(c: Mapping[str, Any]) -> tuple[bool, float, str]:
        idx = c["index"]
        idx = -math.inf if idx is None or (isinstance(idx, float) and math.isnan(idx)) else idx
        return (bool(c["demoted"]), -idx, c["name"])

    for i, c in enumerate(sorted(controllers, key=key), start=1):
        c["rank"] = i


def headline(baseline: str, c: Mapping[str, Any]) -> str:
    """The one sentence of a controller's entry (after :func:`rank`)."""
    n = c["n_scenarios"]
    k = c["counts"]
    rob = [
        f"{r['stable_valid']} of {r['draws']} tolerance draws stable and valid on {car}"
        for car, r in c["robustness"].items()
    ]
    idx = c["index"]
    idx_text = (
        "n/a" if idx is None or (isinstance(idx, float) and math.isnan(idx)) else f"{idx:+.3f}"
    )
    first = (
        f"{c['name']} beats {baseline} on comfort at no worse travel and tyre load on "
        f"{c['beats_baseline']} of {n} scenarios"
        if c["name"] != baseline
        else f"{c['name']} is the baseline ({n} scenarios)"
    )
    bad = k["refused"] + k["failed"]
    if c.get("flights"):
        first += f" (its wheels left the road on {c['flights']} of them)"
    if c.get("not_made_for"):  # its index rests on fewer scenarios than the others'
        first += f" (not made for car {', '.join(c['not_made_for'])}: not benched there)"
    return (
        f"{first}; valid on {k['valid'] + k['caution']} of {k['runs']} runs "
        f"({k['caution']} caution, {k['invalid']} invalid, {bad} refused or failed); "
        f"{'; '.join(rob) if rob else 'no tolerance box'}; index {idx_text}, rank {c['rank']}"
        + (f" (ranked after the others: {c['demoted']})" if c["demoted"] else "")
        + "."
    )
