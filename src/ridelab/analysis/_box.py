"""The worst case over a box of parameter ratios: every vertex, a seeded Latin hypercube
inside, then a compass search from the worst point found (a sampled claim, not a proof).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence

import numpy as np

from ridelab.analysis._margin_loop import LoopAtPoint
from ridelab.analysis._margin_records import BoxResult
from ridelab.errors import RidelabError

BOX_SAMPLES = 256
"""Latin-hypercube points inside a box (after its vertices)."""

BOX_SEED = 2013
"""Seed of the box's Latin hypercube (results are reproducible)."""

MAX_BOX_DIMS = 10
"""At most this many box keys (2^10 vertices)."""


def _check_box(
    box: Mapping[str, Sequence[float]], ev: LoopAtPoint
) -> dict[str, tuple[float, float]]:
    out: dict[str, tuple[float, float]] = {}
    if not box:
        raise RidelabError("the box is empty: give at least one key -> (lo, hi) ratio")
    if len(box) > MAX_BOX_DIMS:
        raise RidelabError(f"a box has at most {MAX_BOX_DIMS} keys, got {len(box)}")
    for key, bounds in box.items():
        ev.param(key)
        try:
            lo, hi = (float(b) for b in bounds)
        except (TypeError, ValueError):
            raise RidelabError(
                f"box[{key!r}] must be (lo, hi) ratios to nominal, got {bounds!r}"
            ) from None
        if not (0.0 < lo <= hi and math.isfinite(hi)):
            raise RidelabError(f"box[{key!r}] must satisfy 0 < lo <= hi, got ({lo}, {hi})")
        out[key] = (lo, hi)
    return out


def _box(
    ev: LoopAtPoint, box: dict[str, tuple[float, float]], samples: int, seed: int
) -> BoxResult:
    keys = list(box)
    lo = np.array([box[k][0] for k in keys])
    hi = np.array([box[k][1] for k in keys])
    seen: dict[tuple[float, ...], float] = {}
    any_unstable = False

    def f(x: np.ndarray) -> float:
        nonlocal any_unstable
        x = np.clip(x, lo, hi)
        t = tuple(float(v) for v in x)
        if t not in seen:
            v, bad, _ = ev.value(dict(zip(keys, t, strict=True)))
            seen[t] = v
            any_unstable |= bad
        return seen[t]

    vertices = []
    for corner in itertools.product(
        *[(a, b) if a != b else (a,) for a, b in zip(lo, hi, strict=True)]
    ):
        x = np.array(corner)
        vertices.append((dict(zip(keys, (float(c) for c in corner), strict=True)), f(x)))
    rng = np.random.default_rng(seed)
    d = len(keys)
    n = max(int(samples), 0)
    if n:
        # Latin hypercube: one point per stratum on every axis, strata shuffled per axis
        u = (rng.permuted(np.tile(np.arange(n), (d, 1)), axis=1).T + rng.random((n, d))) / n
        for row in lo + u * (hi - lo):
            f(row)
    best = np.array(max(seen, key=lambda t: seen[t]))
    # local refinement: compass search from the worst point, steps halved to 1e-3 of the box
    step = 0.25 * (hi - lo)
    fbest = f(best)
    while np.any(step > 1e-3 * (hi - lo)) and len(seen) < len(vertices) + n + 400:
        improved = False
        for j in range(d):
            if step[j] == 0.0:
                continue
            for sgn in (1.0, -1.0):
                trial = best.copy()
                trial[j] += sgn * step[j]
                trial = np.clip(trial, lo, hi)
                ft = f(trial)
                if ft > fbest:
                    best, fbest, improved = trial, ft, True
        if not improved:
            step = step / 2.0
    worst_point = dict(zip(keys, (float(v) for v in best), strict=True))
    mode = ev.mode(worst_point, math.nan)
    return BoxResult(
        box=dict(box), stable=not any_unstable, worst_point=worst_point,
        worst_max_real=float(fbest), worst_mode=mode, vertices=tuple(vertices),
        n_evaluated=len(seen), seed=int(seed),
    )  # fmt: skip
