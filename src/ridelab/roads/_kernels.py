"""Compiled inner loop of :class:`~ridelab.roads._sampled.SampledRoad` (numba, cached).

Imported lazily by the first ``displacement`` call, so ``import ridelab`` does not pay for
numba. One pass per output element, no temporaries: the numpy formulation needed a dozen
passes over ``len(t) * n_wheels`` arrays and was 10x slower (see benchmarks/bench_roads.py).
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["read_linear"]


@numba.njit(cache=True, nogil=True)
def read_linear(
    t: np.ndarray,
    profiles: np.ndarray,
    i0: int,
    dt: float,
    rows: np.ndarray,
    delays: np.ndarray,
    snap: float,
    out: np.ndarray,
) -> None:  # pragma: no cover - compiled; covered through SampledRoad.displacement
    """``out[k, w]`` = row ``rows[w]`` of ``profiles`` read linearly at grid position
    ``(t[k] - delays[w]) / dt + i0``; positions within ``snap`` steps of a node read the node
    exactly. Positions outside the grid are clamped to its end intervals (the caller checks
    the range first)."""
    n = profiles.shape[1]
    for k in range(t.shape[0]):
        for w in range(rows.shape[0]):
            u = (t[k] - delays[w]) / dt + i0
            near = math.floor(u + 0.5)
            if abs(u - near) < snap:
                u = near
            i = math.floor(u)
            if i < 0:
                i = 0
            elif i > n - 2:
                i = n - 2
            f = u - i
            row = rows[w]
            # (1 - f) y0 + f y1 is exact at f = 0 and f = 1, unlike y0 + f (y1 - y0).
            out[k, w] = (1.0 - f) * profiles[row, i] + f * profiles[row, i + 1]
