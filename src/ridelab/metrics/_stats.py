"""The metrics' sufficient statistics, each set in one compiled pass over a run's rows.

A run's metrics reduce a few arrays (forces, openings, deflections, tyre loads, weighted
accelerations) to sums, extremes and first crossings. Written as numpy expressions each
reduction makes its own temporaries and its own pass; these kernels make one pass per
array and no temporary, which is most of the metrics' time on a 10 s run
(``benchmarks/bench_metrics.py``). The figures are the definitions' own: every kernel is
held to its numpy expression in ``tests/test_metric_stats.py``. Sums are accumulated in
time order, where numpy adds pairwise, so a sum may differ from numpy's by rounding (a few
units in its last place times the square root of the run's length, below 1e-13 of it).
Extremes, counts and first crossings are exact.

Every kernel takes signals as the rows of a ``(k, N)`` float array of any layout, time
along the row (:func:`as_rows` of a run's ``(N, k)`` array: its transpose, read in
place), and releases the GIL.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import numpy as np
from numba import njit, types

__all__ = [
    "as_rows",
    "corner_stats",
    "crossing_stats",
    "effort_stats",
    "rms_of",
    "row_stats",
    "vibration_stats",
    "warm_up",
]

# One signature per kernel, of any layout and read-only (a C, F or strided array, a
# writeable one or not, all pass): numba compiles each kernel once, where a kernel typed by
# its calls compiles again for every layout it meets (about 0.4 s each). It is compiled (or
# loaded from numba's cache) on its first call, not at import: a process that never scores
# a run (a study's parent) does not pay the 0.5 s of loading them.
_ROWS = types.Array(types.float64, 2, "A", readonly=True)
_MASK = types.Array(types.boolean, 2, "A", readonly=True)
_GRID = types.Array(types.float64, 1, "A", readonly=True)


class _OnFirstCall:
    """A kernel compiled for its one signature on its first call (see above)."""

    def __init__(self, signature: tuple, fn: Callable[..., Any]) -> None:
        self._signature, self._fn = signature, fn
        self._jit: Any = None
        functools.update_wrapper(self, fn)

    def __call__(self, *args: Any) -> Any:
        if self._jit is None:
            self._jit = njit(self._signature, cache=True, nogil=True)(self._fn)
        return self._jit(*args)


def _kernel(*signature: Any) -> Callable[[Callable[..., Any]], Any]:
    return lambda fn: _OnFirstCall(signature, fn)


SUMSQ, PEAK, LOW, HIGH = range(4)
"""Columns of :func:`row_stats`: the sum of squares, max |x|, min x and max x."""


@_kernel(_ROWS)
def row_stats(x: np.ndarray) -> np.ndarray:
    """``(k, 4)``: per row the sum of squares, the largest magnitude, the least and the
    largest value (NaN in every column of a row that holds a NaN; zeros for an empty row's
    sum and ``±inf`` for its extremes)."""
    k, n = x.shape
    out = np.empty((k, 4))
    for i in range(k):
        s2 = 0.0
        lo = np.inf
        hi = -np.inf
        for j in range(n):
            v = x[i, j]
            s2 += v * v
            if v < lo:
                lo = v
            if v > hi:
                hi = v
        pk = (abs(lo) if abs(lo) > abs(hi) else abs(hi)) if n else 0.0
        if s2 != s2:  # a NaN reached the sum: no extreme is meaningful
            pk = lo = hi = np.nan
        out[i, SUMSQ] = s2
        out[i, PEAK] = pk
        out[i, LOW] = lo
        out[i, HIGH] = hi
    return out


@_kernel(_MASK)
def crossing_stats(mask: np.ndarray) -> tuple[int, int]:
    """Over the columns (samples) of the boolean ``(k, N)`` ``mask``: how many have any row
    set, and the first that has (-1 where none has)."""
    k, n = mask.shape
    count = 0
    first = -1
    for j in range(n):
        for i in range(k):
            if mask[i, j]:
                count += 1
                if first < 0:
                    first = j
                break
    return count, first


@_kernel(_ROWS, types.int64)
def vibration_stats(x: np.ndarray, window: int) -> np.ndarray:
    """``(k, 4)`` for weighted signals ``x`` (rows): the sum of squares, the sum of fourth
    powers, the largest magnitude and the largest sum of squares over ``window``
    consecutive samples (``1 <= window <= N``); the last is the difference of running sums
    that numpy's ``cumsum`` forms, in its order, so the MTVV built on it is numpy's to the
    bit."""
    k, n = x.shape
    out = np.empty((k, 4))
    ring = np.empty(window)  # the running sum `window` samples back
    for i in range(k):
        s4 = 0.0
        pk = 0.0
        cs = 0.0
        best = -np.inf
        for j in range(n):
            v = x[i, j]
            a2 = v * v
            cs += a2
            s4 += a2 * a2
            a = abs(v)
            if a > pk:
                pk = a
            slot = j % window
            if j == window - 1:
                best = cs
            elif j >= window:
                d = cs - ring[slot]
                if d > best:
                    best = d
            ring[slot] = cs
        if cs != cs:
            pk = best = np.nan
        out[i, 0] = cs
        out[i, 1] = s4
        out[i, 2] = pk
        out[i, 3] = best
    return out


@_kernel(_ROWS, _ROWS, _ROWS, _GRID, types.float64)
def effort_stats(
    f: np.ndarray, rate: np.ndarray, q: np.ndarray, t: np.ndarray, ps: float
) -> tuple[np.ndarray, np.ndarray]:
    """An actuator set's power figures: ``f`` forces (N), ``rate`` deflection rates (m/s)
    and ``q`` valve flows (m³/s), rows per actuator, on the time grid ``t`` (s), supply
    pressure ``ps`` (Pa).

    Returns the energies ``[net, positive, absorbed, supply]`` (J: trapezoid integrals of
    ``Σ f rate`` over the actuators, of each actuator's positive part, of its negative
    part's magnitude, and of ``ps Σ|q|``) and the peaks ``[max |Σ f rate|, max ps Σ|q|]``
    (W). Each sample's sums are numpy's ``np.sum(..., axis=0)`` (actuators in order), so the
    peaks are exact."""
    m, n = f.shape
    energy = np.zeros(4)
    peak_mech = 0.0
    peak_supply = -np.inf if n else 0.0
    p0 = p1 = p2 = p3 = 0.0  # the previous sample's sums
    for j in range(n):
        c0 = c1 = c2 = c3 = 0.0
        for i in range(m):
            p = f[i, j] * rate[i, j]
            c0 += p
            if p > 0.0:
                c1 += p
            elif p < 0.0:
                c2 -= p
            c3 += abs(q[i, j])
        c3 *= ps
        if abs(c0) > peak_mech or c0 != c0:
            peak_mech = abs(c0)
        if c3 > peak_supply or c3 != c3:
            peak_supply = c3
        if j > 0:
            h = t[j] - t[j - 1]
            energy[0] += h * (c0 + p0) / 2.0
            energy[1] += h * (c1 + p1) / 2.0
            energy[2] += h * (c2 + p2) / 2.0
            energy[3] += h * (c3 + p3) / 2.0
        p0, p1, p2, p3 = c0, c1, c2, c3
    return energy, np.array([peak_mech, peak_supply])


def warm_up() -> float:
    """Compile (or load from numba's cache) every kernel of this module now; the seconds
    it took. Called where a process would otherwise wait idle for the engine's kernels to
    compile in the background (``simulation.compiling_in_background``), so that a fresh
    install's first metrics do not compile these on the critical path.

    Examples
    --------
    >>> warm_up() >= 0.0
    True
    """
    import time

    t0 = time.perf_counter()
    x = np.zeros((1, 2))
    row_stats(x)
    crossing_stats(np.zeros((1, 2), dtype=bool))
    vibration_stats(x, 1)
    effort_stats(x, x, x, np.zeros(2), 1.0)
    return time.perf_counter() - t0


def as_rows(a: np.ndarray, dtype: type = float) -> np.ndarray:
    """The ``(N, k)`` (or ``(N,)``) samples ``a`` as ``(k, N)`` rows: a transposed view,
    no copy.

    The kernels read these in place, as fast as contiguous rows for a car's few
    corners."""
    x: np.ndarray = np.asarray(a, dtype=dtype)
    return x.reshape(x.shape[0], -1).T


def corner_stats(result: Any, name: str) -> np.ndarray:
    """:func:`row_stats` of the per-corner array ``result.<name>`` (``(m, 4)``), computed
    once for a run's metrics (kept in its ``metrics_memo``, which the contract, the limits
    and the effort all read)."""
    memo = getattr(result, "metrics_memo", None)
    key = ("row_stats", name)
    if memo is not None and key in memo:
        stats: np.ndarray = memo[key]
        return stats
    stats = row_stats(as_rows(getattr(result, name)))
    if memo is not None:
        memo[key] = stats
    return stats


def rms_of(stats: np.ndarray, n: int) -> np.ndarray:
    """Root mean square per row of :func:`row_stats`' ``stats`` over ``n`` samples."""
    return np.sqrt(stats[:, SUMSQ] / n)
