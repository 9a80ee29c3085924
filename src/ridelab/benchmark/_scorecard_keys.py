"""Every key of ``scorecard.json``: the one table its reference page is generated from.

A key is a dotted path; ``[]`` is a list's entry, and a placeholder in angle brackets
stands for a variable name (:data:`PLACEHOLDERS`). ``tests/test_bench_formats.py`` walks a
scorecard the bench wrote and checks that each of its paths matches exactly one entry here,
so a key added to the scorecard without a line here fails the suite.
"""

from __future__ import annotations

from ridelab._files import FileKey

__all__ = ["PLACEHOLDERS", "SCORECARD_KEYS", "matching_key"]

PLACEHOLDERS = {
    "criterion": "a criterion key of `criteria` (a_w, tyre_rms, travel_rms, ...)",
    "car": "a car label of the suite (`[cars.LABEL]`)",
    "verdict": "a verdict: valid, caution, invalid, refused or failed",
    "parameter": "a tolerance parameter (actuator.Ps, kv, theta1, ...)",
    "option": "a road option of the scenario (road_class, method, ...)",
    "unit": "a sensor unit (m, m/s, m/s^2, rad, rad/s, N)",
    "reason": "a reason code of a study row (unstable, diverged, ...)",
}


def _k(name: str, type_: str, unit: str, meaning: str) -> FileKey:
    return FileKey(name, type_, "", unit, meaning)


_C = "controllers[]."
_S = "controllers[].scenarios[]."
_R = "controllers[].robustness.<car>."
_P = "controllers[].sensing.<car>."

SCORECARD_KEYS = (
    _k("schema", "string", "-", 'always "ridelab.scorecard"'),
    _k("schema_version", "integer", "-", "the layout's version; raised when a key changes"),
    _k("ridelab_version", "string", "-", "the ridelab that wrote the scorecard"),
    # -- the suite, as run -------------------------------------------------------------
    _k("suite.name", "string", "-", "the suite's name"),
    _k("suite.version", "integer", "-", "the suite's version"),
    _k("suite.hash", "string", "-", "hash of the resolved suite: scorecards rank together "
       "only on one hash"),
    _k("suite.description", "string", "-", "the suite's description"),
    _k("suite.source", "string", "-", "the suite file (or the shipped suite's name)"),
    _k("suite.t_end", "float", "s", "length of every run"),
    _k("suite.output_dt", "float", "s", "the output grid"),
    _k("suite.seed", "integer", "-", "the seed the tolerance draws derive from"),
    _k("suite.references[]", "string", "-", "the reference controllers"),
    _k("suite.baseline", "string", "-", "what beats compares with"),
    _k("suite.no_worse", "float", "-", "travel and tyre load margin of beats"),
    _k("suite.lift_off_max", "float", "-", "lift-off fraction above which a scenario flies"),
    _k("suite.min_valid_fraction", "float", "-", "rank rule: valid runs against passive's"),
    _k("suite.min_robust_fraction", "float", "-", "rank rule: tolerance draws stable and valid"),
    _k("suite.weights.comfort", "float", "-", "the index's comfort weight"),
    _k("suite.weights.road_holding", "float", "-", "the index's road-holding weight"),
    _k("suite.weights.travel", "float", "-", "the index's travel weight"),
    _k("suite.weights.robustness", "float", "-", "the index's robustness weight"),
    _k("suite.cars[].label", "string", "-", "the car's label"),
    _k("suite.cars[].config", "string", "-", "its preset or TOML file"),
    _k("suite.cars[].model", "string", "-", "full, half or quarter"),
    _k("suite.cars[].tyre", "string", "-", "linear or unilateral"),
    _k("suite.cars[].scenarios[]", "string", "-", "the scenarios it drives"),
    _k("suite.cars[].tolerance", "boolean", "-", "whether the tolerance box is driven on it"),
    _k("suite.scenarios[].label", "string", "-", "the scenario's label"),
    _k("suite.scenarios[].road", "string", "-", "its road"),
    _k("suite.scenarios[].options.<option>", "any", "SI", "the road's options"),
    _k("suite.scenarios[].speed", "float or null", "m/s", "its speed (null: the car's)"),
    _k("suite.scenarios[].seeds[]", "integer or null", "-", "its road seeds (null: not random)"),
    _k("suite.tolerance", "table or null", "-", "the tolerance box (null: none)"),
    _k("suite.tolerance.n", "integer", "-", "draws per car"),
    _k("suite.tolerance.scenario", "string", "-", "the scenario the draws drive"),
    _k("suite.tolerance.parameters.<parameter>.relative", "float", "-",
       "uniform over nominal x [1 - relative, 1 + relative]"),
    _k("suite.tolerance.parameters.<parameter>.range", "string", "-",
       '"adaptation": uniform over the adaptation bounds'),
    _k("suite.sensing.noise.<unit>", "float", "the unit", "sensor noise standard deviation"),
    _k("suite.sensing.bias.<unit>", "float", "the unit", "sensor bias"),
    _k("suite.sensing.delay", "float", "s", "computation delay"),
    # -- the criteria and rules, stated ----------------------------------------------------
    _k("criteria.<criterion>.unit", "string", "-", "the criterion's unit"),
    _k("criteria.<criterion>.meaning", "string", "-", "what it measures"),
    _k("criteria.<criterion>.source", "string", "-", "the metrics.json key(s) it is read from"),
    _k("criteria.<criterion>.better", "string", "-", '"lower": every criterion is a cost'),
    _k("rules.loss", "string", "-", "the loss rule, in words"),
    _k("rules.flight", "string", "-", "the flight rule, with the suite's limit"),
    _k("rules.beats", "string", "-", "the beats rule, with the suite's baseline and margin"),
    _k("rules.index", "string", "-", "how the composite index is computed"),
    _k("rules.rank", "string", "-", "the rank rule, with the suite's fractions"),
    # -- one controller ---------------------------------------------------------------------
    _k(_C + "name", "string", "-", "the controller's name"),
    _k(_C + "source", "string", "-", "where it came from (built-in, module:factory, file)"),
    _k(_C + "reference", "boolean", "-", "whether it is one of the suite's references"),
    _k(_C + "rank", "integer", "-", "its rank, 1 first"),
    _k(_C + "demoted", "string", "-", "why it is ranked after the others (empty: it is not)"),
    _k(_C + "headline", "string", "-", "the verdict in one sentence"),
    _k(_C + "index", "float", "-", "the composite index in [-1, 1] (passive about 0)"),
    _k(_C + "components.comfort", "float", "-", "mean over scenarios of clip(log2(passive / "
       "a_w), -1, 1); -1 for a loss"),
    _k(_C + "components.road_holding", "float", "-", "the same of tyre_rms"),
    _k(_C + "components.travel", "float", "-", "the same of travel_rms"),
    _k(_C + "components.robustness", "float", "-", "2 f - 1, f the fraction of tolerance draws "
       "stable and valid (NaN: no tolerance box)"),
    _k(_C + "n_scenarios", "integer", "-", "scenarios it drove (cars x their scenarios)"),
    _k(_C + "beats_baseline", "integer", "-", "scenarios on which it beats the baseline"),
    _k(_C + "flights", "integer", "-", "scenarios on which its wheels left the road (flight)"),
    _k(_C + "counts.runs", "integer", "-", "its runs on the scenarios"),
    _k(_C + "counts.<verdict>", "integer", "-", "its runs of that verdict"),
    _k(_C + "valid_fraction", "float", "-", "fraction of runs valid or caution"),
    _k(_C + "not_made_for.<car>", "string", "-", "why it could not be made for that car"),
    _k(_S + "car", "string", "-", "the car"),
    _k(_S + "scenario", "string", "-", "the scenario"),
    _k(_S + "runs", "integer", "-", "its runs (one per seed)"),
    _k(_S + "ok", "integer", "-", "runs that were not refused or failed"),
    _k(_S + "verdicts.<verdict>", "integer", "-", "runs of that verdict"),
    _k(_S + "verdict", "string", "-", "the worst verdict of its runs"),
    _k(_S + "reasons[]", "string", "-", "the reason codes of its runs"),
    _k(_S + "loss", "boolean", "-", "a run refused, failed or invalid: -1 on every criterion"),
    _k(_S + "criteria.<criterion>", "float", "the criterion's", "mean over its ok runs"),
    _k(_S + "seeds[]", "integer or null", "-", "the road seed of each run"),
    _k(_S + "vs_passive.<criterion>", "float or null", "-", "the criterion over passive's"),
    _k(_S + "vs_baseline.<criterion>", "float or null", "-", "the criterion over the "
       "baseline's"),
    _k(_S + "flight", "boolean", "-", "its wheels left the road beyond lift_off_max and "
       "passive"),
    _k(_S + "beats_baseline", "boolean", "-", "whether it beats the baseline here"),
    _k(_R + "draws", "integer", "-", "tolerance draws on the car"),
    _k(_R + "stable_valid", "integer", "-", "draws that ran with a verdict valid or caution"),
    _k(_R + "fraction", "float", "-", "stable_valid / draws"),
    _k(_R + "verdicts.<verdict>", "integer", "-", "draws of that verdict"),
    _k(_R + "reasons[]", "string", "-", "the reason codes of the draws that were not valid"),
    _k(_R + "worst.sample", "integer", "-", "the worst draw's number"),
    _k(_R + "worst.verdict", "string", "-", "its verdict"),
    _k(_R + "worst.reason", "string", "-", "its reason code"),
    _k(_R + "worst.a_w", "float", "m/s^2", "its a_w"),
    _k(_R + "worst.parameters.<parameter>", "float", "SI", "its plant parameters"),
    _k(_R + "a_w[]", "float", "m/s^2", "a_w of every draw, in draw order"),
    _k(_P + "kind", "string", "-", "the law's kind (continuous, sampled, force loop...)"),
    _k(_P + "signals[]", "string", "-", "the sensors it reads"),
    _k(_P + "privileged[]", "string", "-", "those a real car cannot measure"),
    _k(_P + "rate_hz", "float or null", "Hz", "its sample rate (null: continuous)"),
    _k(_P + "delay_s", "float or null", "s", "its computation delay"),
    _k(_P + "suite_noise", "boolean", "-", "whether the suite's sensor noise reached it"),
    _k(_P + "preview.times[]", "float", "s", "its preview sensor's look-ahead times"),
    _k(_P + "preview.<option>", "any", "SI", "its preview sensor (range, resolution, noise...)"),
)  # fmt: skip
"""Every key of ``scorecard.json``: its path, type, unit and meaning."""


def _parts(path: str) -> list[str]:
    return path.replace("[]", ".[]").split(".")


def matching_key(path: str) -> FileKey | None:
    """The entry of :data:`SCORECARD_KEYS` a concrete path matches (``None``: no entry).

    A placeholder matches one name; a name of a variable map may contain dots (the tolerance
    parameter ``actuator.Ps``), so a placeholder also matches a run of names ending where the
    rest of the pattern can match.

    Examples
    --------
    >>> matching_key("controllers[].scenarios[].criteria.a_w").name
    'controllers[].scenarios[].criteria.<criterion>'
    >>> matching_key("suite.tolerance.parameters.actuator.Ps.relative").name
    'suite.tolerance.parameters.<parameter>.relative'
    >>> matching_key("controllers[].nonsense") is None
    True
    """
    concrete = _parts(path)
    for key in SCORECARD_KEYS:
        if _match(_parts(key.name), concrete):
            return key
    return None


def _match(pattern: list[str], concrete: list[str]) -> bool:
    if not pattern:
        return not concrete
    head, rest = pattern[0], pattern[1:]
    if head.startswith("<") and head.endswith(">"):
        return any(
            concrete[i - 1] != "[]" and _match(rest, concrete[i:])
            for i in range(1, len(concrete) + 1)
            if "[]" not in concrete[:i]
        )
    return bool(concrete) and concrete[0] == head and _match(rest, concrete[1:])
