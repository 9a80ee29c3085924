"""Two-parameter stability maps: the largest max Re eig of the loop over a grid of two
parameters' ratios.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ridelab.analysis._margin_loop import LoopAtPoint
from ridelab.analysis._margin_records import StabilityMap
from ridelab.errors import RidelabError


def _ratios(name: str, values: Sequence[float] | np.ndarray) -> tuple[float, ...]:
    arr = np.asarray(values, dtype=float).ravel()
    if arr.size < 2 or not np.all(np.isfinite(arr)) or np.any(arr <= 0.0):
        raise RidelabError(f"{name} must be at least 2 finite ratios > 0")
    return tuple(float(v) for v in arr)


def _map(
    ev: LoopAtPoint,
    kx: str,
    ky: str,
    ratios_x: Sequence[float] | np.ndarray,
    ratios_y: Sequence[float] | np.ndarray,
) -> StabilityMap:
    if kx == ky:
        raise RidelabError(f"a stability map needs two different parameters, got {kx!r} twice")
    ev.param(kx)
    ev.param(ky)
    rx, ry = _ratios("ratios_x", ratios_x), _ratios("ratios_y", ratios_y)
    Z = np.empty((len(ry), len(rx)))
    for i, y in enumerate(ry):
        for j, x in enumerate(rx):
            Z[i, j] = ev.value({kx: x, ky: y})[0]
    Z.setflags(write=False)
    return StabilityMap(kx, ky, rx, ry, Z)
