"""Merging scorecards into a leaderboard: only scorecards of one suite (name, version and
hash) are ranked together."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ridelab.benchmark._score import Scorecard, headline, rank
from ridelab.errors import BenchError

__all__ = ["compare"]


def _read(item: Scorecard | str | Path) -> tuple[Scorecard, str]:
    if isinstance(item, Scorecard):
        return item, "a scorecard"
    from ridelab._files import read_text

    path = Path(item)
    return Scorecard.from_json(read_text(path, "scorecard", BenchError), str(path)), str(path)


def compare(scorecards: Sequence[Scorecard | str | Path]) -> Scorecard:
    """One leaderboard of several scorecards of the same suite.

    The references are in every scorecard; they are taken from the first. Each other
    controller is ranked by the index its own scorecard gave it (the index is relative to
    passive on the same scenarios and seeds, so it compares across scorecards of one suite).

    Raises
    ------
    BenchError
        Fewer than one scorecard, a file that is not a scorecard, scorecards of different
        suites (name, version or hash), or one controller name with different results.

    Examples
    --------
    >>> from ridelab.benchmark import run_bench
    >>> tiny = {"suite": "tiny", "version": 1, "t_end": 1.0,
    ...          "references": ["passive", "arc"],
    ...          "cars": {"q": {"config": "sun2013-quarter"}},
    ...          "scenarios": {"bump": {"road": "bump", "options": {"start": 0.2}}}}
    >>> board = compare([run_bench("lqr", tiny, workers=1), run_bench("skyhook", tiny, workers=1)])
    >>> board.ranking
    ['lqr', 'skyhook', 'passive', 'arc']
    """
    if not scorecards:
        raise BenchError("compare needs at least one scorecard")
    cards = [_read(s) for s in scorecards]
    first, first_where = cards[0]
    suite = first.data["suite"]
    ident = (suite["name"], suite["version"], suite["hash"])
    merged: dict[str, dict[str, Any]] = {}
    origin: dict[str, str] = {}
    for card, where in cards:
        s = card.data["suite"]
        other = (s["name"], s["version"], s["hash"])
        if other != ident:
            raise BenchError(
                f"{where} is a scorecard of suite {other[0]!r} v{other[1]} ({other[2]}), "
                f"{first_where} of {ident[0]!r} v{ident[1]} ({ident[2]}): only scorecards of "
                "the same suite version and hash are ranked together"
            )
        for c in card.data["controllers"]:
            name = c["name"]
            if name in merged:
                if c["reference"] or _same(c, merged[name]):
                    continue
                raise BenchError(
                    f"controller {name!r} is in {origin[name]} and {where} with different "
                    "results; rename one"
                )
            merged[name] = json.loads(json.dumps(c))
            origin[name] = where
    controllers = list(merged.values())
    rank(controllers, float(suite["min_valid_fraction"]), float(suite["min_robust_fraction"]))
    for c in controllers:
        c["from"] = origin[c["name"]]
        c["headline"] = headline(str(suite["baseline"]), c)
    data = {k: v for k, v in first.data.items() if k != "controllers"}
    data["controllers"] = sorted(controllers, key=lambda c: c["rank"])
    data["merged_from"] = [w for _, w in cards]
    return Scorecard(data)


def _same(a: dict[str, Any], b: dict[str, Any]) -> bool:
    drop = ("rank", "headline", "demoted", "from")
    return {k: v for k, v in a.items() if k not in drop} == {
        k: v for k, v in b.items() if k not in drop
    }
