"""The compiled law of a static sampled gain ``u = D y`` (the gain in the law's state).

A module of its own, with numba only, so that the engine can run a law whose
``compiled_step`` is :func:`gain_step` on a driver compiled once into numba's cache
(``simulation._kernel.drive_sampled_gain``): a driver that takes a law's function as an
argument is compiled again in every process (numba cannot cache a function-typed
argument), about 4 s a process.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["gain_step"]


@njit(cache=True, nogil=True)
def gain_step(t: float, y: np.ndarray, state: np.ndarray, u: np.ndarray) -> None:
    """``u = D y`` with ``D`` (m, p) row-major in ``state`` (read, never written)."""
    p = y.shape[0]
    for i in range(u.shape[0]):
        acc = 0.0
        for j in range(p):
            acc += state[i * p + j] * y[j]
        u[i] = acc
