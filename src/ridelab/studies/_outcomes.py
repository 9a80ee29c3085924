"""What became of each run of a study, and how many runs each group's figures rest on.

Every run is a row of the result table, whatever happened to it. Its ``status`` says
whether it produced a result:

``ok``
    The run was simulated and gave finite metrics. Its ``sim.verdict`` (``valid``,
    ``caution`` or ``invalid``, :mod:`ridelab.metrics`) says whether a car could give it.
``refused``
    ridelab declined to simulate it, for what its inputs are: a closed loop unstable on this
    plant (reason ``unstable``; ``allow_unstable = true`` in the study file runs it, flagged
    invalid), a parameter value that fails validation, a design that cannot be made.
``failed``
    It was started and gave no result: it diverged, a metric came out non-finite, a
    controller's own code raised, the worker process died, or anything unexpected.

Its ``reason`` is a short text without per-run numbers, so that runs refused or failed for
one cause share one reason: a code where ridelab knows the cause (``unstable``,
``diverged``, ``non_finite``, ``worker_lost``), else the exception type and its message
with the numbers replaced by ``#``. For an ok run it lists the codes of the verdict's
reasons at the verdict's level (``unstable, travel`` for an invalid run; empty when valid).
``error`` keeps the full message of a refused or failed run.

The tallies here are pure functions of the table (pandas, imported by the caller's table).
"""

from __future__ import annotations

import re
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ridelab.metrics import LEVELS

__all__ = [
    "COUNT_COLUMNS",
    "STATUSES",
    "UNSTABLE_HINT",
    "GroupTally",
    "ReasonGroup",
    "all_failed",
    "by_reason",
    "failure_reason",
    "group_index",
    "normalise_message",
    "outcome_line",
    "outcomes",
    "tally",
    "verdict_reason",
]

STATUSES = ("ok", "refused", "failed")
"""Values of the ``status`` column, from best to worst."""

COUNT_COLUMNS = ("runs", "ok", "valid", "caution", "invalid", "refused", "failed")
"""The counts of a group, in table order: ``ok = valid + caution + invalid`` and
``runs = ok + refused + failed``."""

UNSTABLE_HINT = (  # what to change, for the runs refused as unstable
    "set allow_unstable = true in the study file to run them anyway (each then an invalid "
    "result, reason unstable)"
)

# a number not inside a name (y1_dot, sun2013), an exponent (m^3) or a unit (1/s)
_NUMBER = re.compile(r"(?<![\w.^])[-+]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][-+]?\d+)?(?![\w/])")


def normalise_message(text: str) -> str:
    """``text`` with every number replaced by ``#`` (names holding digits are kept).

    Examples
    --------
    >>> normalise_message("vehicle.M must be > 0 (kg), got -523.25 in sun2013 run 3")
    'vehicle.M must be > # (kg), got # in sun2013 run #'
    >>> normalise_message("max Re eig +82.36 1/s at 8.01 Hz (y1_dot, f1), 1e-3 s")
    'max Re eig # 1/s at # Hz (y1_dot, f1), # s'
    """
    return _NUMBER.sub("#", " ".join(str(text).split()))


def failure_reason(exc: BaseException) -> tuple[str, str]:
    """``(status, reason)`` of a run that raised ``exc``: ``refused`` or ``failed``, and a
    reason without per-run numbers (see the module docstring).

    An exception with a string attribute ``code`` gives that code; ridelab's own refusals
    are recognised by type and message.

    Examples
    --------
    >>> from ridelab.errors import ConfigError, SimulationError
    >>> failure_reason(SimulationError(
    ...     "the arc closed loop is unstable on this plant: max Re eig +82.4 1/s"))
    ('refused', 'unstable')
    >>> failure_reason(ConfigError("vehicle.M must be > 0 (kg), got -52.5"))
    ('refused', 'ConfigError: vehicle.M must be > # (kg), got #')
    >>> failure_reason(RuntimeError("injected failure of run 3"))
    ('failed', 'RuntimeError: injected failure of run #')
    """
    from ridelab.errors import (
        ConfigError,
        ControllerError,
        DesignError,
        RoadError,
        SimulationError,
    )

    text = str(exc)
    code = getattr(exc, "code", None)
    # a ControllerError is a ConfigError too, but a controller's own code broke: a failure
    refusal = isinstance(exc, ConfigError | RoadError | DesignError)
    refusal = refusal and not isinstance(exc, ControllerError)
    if isinstance(code, str) and code:
        return ("refused" if refusal else "failed"), code
    if isinstance(exc, SimulationError) and "unstable on this plant" in text:
        return "refused", "unstable"
    if isinstance(exc, SimulationError) and " diverged" in text:
        return "failed", "diverged"
    return ("refused" if refusal else "failed"), f"{type(exc).__name__}: {normalise_message(text)}"


def verdict_reason(sim: Mapping[str, Any]) -> str | None:
    """The ``reason`` of an ok run: the codes of its verdict's reasons at the verdict's
    level, worst first, joined by ``", "``; None for a valid run.

    Examples
    --------
    >>> verdict_reason({"verdict": "invalid", "reasons": [
    ...     {"code": "unstable", "level": "invalid"}, {"code": "travel", "level": "invalid"},
    ...     {"code": "valve_saturation", "level": "caution"}]})
    'unstable, travel'
    >>> verdict_reason({"verdict": "valid", "reasons": []}) is None
    True
    """
    level = sim.get("verdict")
    if level not in LEVELS or level == "valid":
        return None
    codes = [str(r.get("code")) for r in sim.get("reasons") or () if r.get("level") == level]
    return ", ".join(dict.fromkeys(codes)) or None


def _codes(reason: Any) -> list[str]:
    if not isinstance(reason, str) or not reason:
        return []
    return [c.strip() for c in reason.split(", ") if c.strip()]


@dataclass
class GroupTally:
    """What became of the runs of one group.

    Attributes
    ----------
    key : the group's values of the grouping columns.
    label : those values joined by ``" / "`` (as the plots label a group).
    runs, ok, valid, caution, invalid, refused, failed : int
        Counts (see :data:`COUNT_COLUMNS`).
    reasons : ``{"refused"|"failed"|"invalid"|"caution": Counter(reason -> runs)}``; an
        invalid run counts once under each code of its ``reason``.
    """

    key: tuple[Any, ...]
    label: str
    runs: int = 0
    ok: int = 0
    valid: int = 0
    caution: int = 0
    invalid: int = 0
    refused: int = 0
    failed: int = 0
    reasons: dict[str, Counter[str]] = field(
        default_factory=lambda: {k: Counter() for k in ("refused", "failed", "invalid", "caution")}
    )

    def counts(self) -> dict[str, int]:
        """The counts as ``{column: n}`` in :data:`COUNT_COLUMNS` order."""
        return {c: int(getattr(self, c)) for c in COUNT_COLUMNS}

    def top(self, kind: str, *, width: int = 48) -> str:
        """The reasons of ``kind`` (``"refused"``, ...): the only one, or the two most
        common with their counts and how many others; each cut to ``width`` characters.
        Empty when there are none."""
        common = self.reasons[kind].most_common()

        def cut(text: str) -> str:
            return text if len(text) <= width else text[: width - 1] + "…"

        if len(common) <= 1:
            return cut(common[0][0]) if common else ""
        shown = ", ".join(f"{cut(r)} {n}" for r, n in common[:2])
        return shown + (f" + {len(common) - 2} more" if len(common) > 2 else "")

    def describe(self, n: int | None = None) -> str:
        """One line: how many runs a statistic of this group rests on, and why the others
        do not count or are marked.

        ``n`` is the number of runs the statistic uses (default: the ok runs).

        Examples
        --------
        >>> g = GroupTally(("arc",), "arc", runs=100, ok=64, valid=60, invalid=4, refused=36)
        >>> g.reasons["refused"]["unstable"] = 36
        >>> g.reasons["invalid"]["travel"] = 4
        >>> g.describe()
        'arc: 64 of 100 runs (36 refused: unstable; 4 invalid: travel)'
        """
        n = self.ok if n is None else n
        parts = [
            f"{getattr(self, kind)} {kind}" + (f": {self.top(kind)}" if self.top(kind) else "")
            for kind in ("refused", "failed", "invalid", "caution")
            if getattr(self, kind)
        ]
        why = f" ({'; '.join(parts)})" if parts else ""
        return f"{self.label}: {n} of {self.runs} runs{why}"


def _text(v: Any) -> str | None:
    return v if isinstance(v, str) and v else None


def _column(df: Any, name: str, default: Any) -> np.ndarray:
    """Column ``name`` of ``df`` as an object array (``default`` everywhere if absent)."""
    if name in df:
        return np.asarray(df[name].tolist(), dtype=object)
    return np.full(len(df), default, dtype=object)


def outcomes(df: Any, *, status: str = "status", verdict: str = "sim.verdict") -> np.ndarray:
    """Per row of ``df``: ``valid``, ``caution`` or ``invalid`` (an ok run, by its verdict),
    else ``refused`` or ``failed`` (an object array).

    Without a ``status`` column every row counts as ok; an ok row without a verdict as
    ``invalid`` where ``sim.valid`` is False, else as valid; a status this ridelab does not
    write as failed.

    Examples
    --------
    >>> import pandas as pd
    >>> outcomes(pd.DataFrame({"status": ["ok", "refused", "ok"],
    ...                        "sim.verdict": ["caution", None, "invalid"]})).tolist()
    ['caution', 'refused', 'invalid']
    """
    st = _column(df, status, "ok")
    vd = _column(df, verdict, None)
    known = _among(vd, LEVELS)
    level = np.where(known, vd, "valid").astype(object)
    va = _column(df, "sim.valid", None)
    for i in np.flatnonzero(~known).tolist():  # no verdict: sim.valid says, if it is there
        if va[i] is False or va[i] is np.False_:
            level[i] = "invalid"
    gone = np.where(_among(st, ("refused",)), "refused", "failed")
    return np.asarray(np.where(_among(st, ("ok",)), level, gone), dtype=object)


def _among(values: np.ndarray, choices: Sequence[str]) -> np.ndarray:
    """Element-wise: is the value one of the strings ``choices`` (missing values of any
    kind, NaN or pandas' NA, are not)?"""
    allowed = set(choices)
    return np.fromiter((isinstance(v, str) and v in allowed for v in values), bool, len(values))


def tally(
    df: Any,
    by: Sequence[str],
    *,
    status: str = "status",
    verdict: str = "sim.verdict",
    reason: str = "reason",
) -> list[GroupTally]:
    """Per group of ``by`` (in order of first occurrence): what became of its runs.

    Parameters
    ----------
    df : pandas.DataFrame
        A result table, every run a row (rows are classified as by :func:`outcomes`).
    by : grouping columns (empty: one group of every run, labelled ``"all"``).
    status, verdict, reason : the column names.

    Examples
    --------
    >>> import pandas as pd
    >>> df = pd.DataFrame({"controller": ["arc", "arc", "arc", "passive"],
    ...                    "status": ["ok", "refused", "ok", "ok"],
    ...                    "reason": [None, "unstable", "travel", None],
    ...                    "sim.verdict": ["valid", None, "invalid", "valid"]})
    >>> for g in tally(df, ["controller"]):
    ...     print(g.describe())
    ...     print(g.counts())
    arc: 2 of 3 runs (1 refused: unstable; 1 invalid: travel)
    {'runs': 3, 'ok': 2, 'valid': 1, 'caution': 0, 'invalid': 1, 'refused': 1, 'failed': 0}
    passive: 1 of 1 runs
    {'runs': 1, 'ok': 1, 'valid': 1, 'caution': 0, 'invalid': 0, 'refused': 0, 'failed': 0}
    """
    codes, keys = group_index(df, by)
    groups = [GroupTally(k, " / ".join(str(v) for v in k)) for k in keys]
    levels = outcomes(df, status=status, verdict=verdict)
    for kind in ("valid", "caution", "invalid", "refused", "failed"):
        counts = np.bincount(codes[levels == kind], minlength=len(groups))
        for g, c in zip(groups, counts.tolist(), strict=True):
            setattr(g, kind, c)
    for g in groups:
        g.ok = g.valid + g.caution + g.invalid
        g.runs = g.ok + g.refused + g.failed
    st = _column(df, status, "ok")
    rs = _column(df, reason, None)
    for i in np.flatnonzero(levels != "valid").tolist():  # only these have reasons
        g, level, r = groups[codes[i]], levels[i], rs[i]
        if level in ("refused", "failed"):
            why = f"status {st[i]!r}" if st[i] not in STATUSES else _text(r) or "unknown"
            g.reasons[level][why] += 1
        else:
            for code in _codes(r) or ["unknown"]:
                g.reasons[level][code] += 1
    return groups


def group_index(df: Any, by: Sequence[str]) -> tuple[np.ndarray, list[tuple[Any, ...]]]:
    """The group of each row of ``df`` by the columns ``by``: ``(codes, keys)``, where row
    ``i`` belongs to the group ``keys[codes[i]]``; groups in order of first occurrence
    (empty ``by``: one group ``("all",)``).

    Examples
    --------
    >>> import pandas as pd
    >>> codes, keys = group_index(pd.DataFrame({"c": ["b", "a", "b"]}), ["c"])
    >>> codes.tolist(), keys
    ([0, 1, 0], [('b',), ('a',)])
    """
    n = len(df)
    if not by:
        return np.zeros(n, dtype=np.intp), [("all",)] if n else []
    cols = list(by)
    codes = df.groupby(cols, sort=False, dropna=False).ngroup().to_numpy(dtype=np.intp)
    firsts = np.unique(codes, return_index=True)[1]  # the first row of each group, by code
    keys = list(df[cols].iloc[firsts].itertuples(index=False, name=None))
    return codes, keys


def outcome_line(df: Any) -> str:
    """One line on what became of a table's runs (for a CLI or a log).

    Examples
    --------
    >>> import pandas as pd
    >>> df = pd.DataFrame({"status": ["ok", "ok", "refused", "failed"],
    ...                    "reason": [None, "travel", "unstable", "diverged"],
    ...                    "sim.verdict": ["valid", "invalid", None, None]})
    >>> outcome_line(df)
    '4 runs: 2 ok (1 valid, 0 caution, 1 invalid), 1 refused, 1 failed'
    """
    (g,) = tally(df, []) or [GroupTally(("all",), "all")]
    return (
        f"{g.runs} runs: {g.ok} ok ({g.valid} valid, {g.caution} caution, {g.invalid} "
        f"invalid), {g.refused} refused, {g.failed} failed"
    )


def all_failed(df: Any) -> str | None:
    """If no run of a result table gave a result (each refused or failed): a one-line
    account (how many, the most common reason); else None. The CLI exits non-zero on it.

    Examples
    --------
    >>> import pandas as pd
    >>> df = pd.DataFrame({"status": ["refused", "refused", "failed"],
    ...                    "reason": ["unstable", "unstable", "diverged"]})
    >>> print(all_failed(df))  # doctest: +NORMALIZE_WHITESPACE
    every run of the study was refused or failed (3 of 3: 2 refused, 1 failed); most common
    reason (2 runs): unstable; set allow_unstable = true in the study file to run them
    anyway (each then an invalid result, reason unstable)
    """
    if len(df) == 0 or "status" not in df or bool((df["status"] == "ok").any()):
        return None
    n = len(df)
    refused = int((df["status"] == "refused").sum())
    if refused == 0:
        head = f"every run of the study failed ({n} of {n})"
    elif refused == n:
        head = f"every run of the study was refused ({n} of {n})"
    else:
        head = (
            f"every run of the study was refused or failed ({n} of {n}: {refused} refused, "
            f"{n - refused} failed)"
        )
    column = "reason" if "reason" in df else "error" if "error" in df else None
    top = ""
    if column is not None:
        counts = df[column].fillna("unknown").astype(str).value_counts()
        top = f"; most common reason ({int(counts.iloc[0])} runs): {counts.index[0]}"
        if counts.index[0] == "unstable":
            top += f"; {UNSTABLE_HINT}"
    return head + top


@dataclass
class ReasonGroup:
    """The runs that share one reason of one kind.

    Attributes
    ----------
    kind : ``refused``, ``failed``, ``invalid`` or ``caution``.
    reason : the reason (a code or a message without per-run numbers).
    runs : how many runs.
    groups : ``Counter(group label -> runs)``.
    run_ids : their run ids, in table order.
    values : ``{swept key: [value of each run]}``.
    example : the full message of the first (refused and failed runs; else None).
    """

    kind: str
    reason: str
    runs: int = 0
    groups: Counter[str] = field(default_factory=Counter)
    run_ids: list[int] = field(default_factory=list)
    values: dict[str, list[Any]] = field(default_factory=dict)
    example: str | None = None


def by_reason(
    df: Any,
    by: Sequence[str],
    *,
    swept: Sequence[str] = (),
    kinds: Sequence[str] = ("refused", "failed"),
    status: str = "status",
    verdict: str = "sim.verdict",
    reason: str = "reason",
) -> list[ReasonGroup]:
    """The runs of ``kinds`` grouped by reason, most runs first: one entry per reason,
    whatever numbers its messages hold. An invalid or caution run counts under each code of
    its ``reason``.

    Parameters
    ----------
    df : pandas.DataFrame
        A result table (``run_id``, ``status``, ``reason``, ``error`` columns).
    by : the grouping columns whose labels :attr:`ReasonGroup.groups` counts.
    swept : columns whose values of the affected runs :attr:`ReasonGroup.values` keeps.
    kinds : which runs: any of ``refused``, ``failed``, ``invalid``, ``caution``.
    status, verdict, reason : the column names.

    Examples
    --------
    >>> import pandas as pd
    >>> df = pd.DataFrame({"run_id": [0, 1, 2, 3], "controller": ["arc"] * 4,
    ...                    "status": ["failed", "ok", "failed", "refused"],
    ...                    "reason": ["RuntimeError: run #", None, "RuntimeError: run #",
    ...                               "unstable"],
    ...                    "error": ["RuntimeError: run 0", None, "RuntimeError: run 2",
    ...                              "SimulationError: ... unstable on this plant ..."]})
    >>> [(r.kind, r.reason, r.runs, r.run_ids, r.example)
    ...  for r in by_reason(df, ["controller"])]  # doctest: +NORMALIZE_WHITESPACE
    [('failed', 'RuntimeError: run #', 2, [0, 2], 'RuntimeError: run 0'),
     ('refused', 'unstable', 1, [3], 'SimulationError: ... unstable on this plant ...')]
    """
    n = len(df)
    codes_of, keys = group_index(df, by)
    labels = [" / ".join(str(k) for k in key) for key in keys]
    ids = _column(df, "run_id", None) if "run_id" in df else np.arange(n)
    st = _column(df, status, "ok")
    rs = _column(df, reason, None)
    errors = _column(df, "error", None)
    present = [k for k in swept if k in df]
    vals = {k: _column(df, k, None) for k in present}
    out: dict[tuple[str, str], ReasonGroup] = {}
    levels = outcomes(df, status=status, verdict=verdict)
    for i in np.flatnonzero(_among(levels, kinds)).tolist():
        level = levels[i]
        if level in ("refused", "failed"):
            codes = [f"status {st[i]!r}" if st[i] not in STATUSES else _text(rs[i]) or "unknown"]
        else:
            codes = _codes(rs[i]) or ["unknown"]
        for code in codes:
            g = out.get((level, code))
            if g is None:
                g = out[(level, code)] = ReasonGroup(level, code, values={k: [] for k in present})
                if level in ("refused", "failed"):
                    g.example = _text(errors[i])
            g.runs += 1
            g.groups[labels[codes_of[i]]] += 1
            g.run_ids.append(int(ids[i]))
            for k in present:
                g.values[k].append(vals[k][i])
    return sorted(out.values(), key=lambda g: (-g.runs, g.run_ids[0]))
