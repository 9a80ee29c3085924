"""Roads stored as samples on a uniform time grid and read piecewise linearly.

The random and file roads are both of this kind: one profile per road *track* (or per
wheel, for time-based files), sampled on a grid in "front-axle time" ``tau`` (the time at
which the front axle passes a point of the track), and a per-wheel (row, delay) pair: wheel
``i`` at time ``t`` reads row ``rows[i]`` at ``tau = t - delays[i]``. A rear wheel thus rides
on exactly the same samples as the front wheel of its track, one wheelbase later.
"""

from __future__ import annotations

import math

import numpy as np

from ridelab.errors import InvariantError, RoadError
from ridelab.roads._base import Road

__all__ = ["MAX_SAMPLES", "SampledRoad", "check_grid"]

MAX_SAMPLES = 100_000_000
"""Largest number of grid samples a road may hold per track (memory guard: 0.8 GB each)."""

# A time that lies within this many grid steps of a node is read as that node exactly, so
# that sampling at the grid (t = k dt, delays that are whole steps) returns stored samples
# bit for bit instead of a 1e-16-weighted blend of two neighbours.
_SNAP = 1e-9


def check_grid(t_end: float | None, dt: float | None, what: str) -> tuple[float, float]:
    """Validate a run length ``t_end`` (s) and grid step ``dt`` (s) for a sampled road."""
    if t_end is None:
        raise RoadError(f"the {what} road is sampled on a grid: give t_end (s, > 0), got None")
    t_end, dt = float(t_end), float(1e-3 if dt is None else dt)
    if not (math.isfinite(t_end) and t_end > 0):
        raise RoadError(f"{what} road: t_end must be a finite time > 0 s, got {t_end}")
    if not (math.isfinite(dt) and dt > 0):
        raise RoadError(f"{what} road: dt must be a finite step > 0 s, got {dt}")
    if t_end / dt > MAX_SAMPLES:
        raise RoadError(
            f"{what} road: t_end / dt = {t_end / dt:.3g} samples exceeds the limit of "
            f"{MAX_SAMPLES:.0e}; use a larger dt or a shorter run"
        )
    return t_end, dt


class SampledRoad(Road):
    """A road held as samples on a uniform grid, linear between samples.

    ``velocity`` returns None: the input is piecewise linear with a slope that jumps at every
    node, so the engine's linear interpolation between its nodes reproduces it exactly when
    its grid is this road's grid, and a cubic Hermite fit would only add overshoot.

    Parameters
    ----------
    n_wheels
        Number of wheels (columns of :meth:`displacement`).
    profiles
        Samples (m), shape ``(n_rows, N)``; node ``k`` is at front-axle time
        ``tau_k = (k - i0) * dt``.
    dt
        Grid step (s).
    i0
        Index of the node at ``tau = 0`` (the front axle's position at ``t = 0``).
    rows, delays
        Per wheel: the profile row it reads (int, shape ``(n_wheels,)``) and its delay behind
        the front axle (s, shape ``(n_wheels,)``).
    t_end
        Run length (s) the road was built for; it can be read on ``[0, t_end]``.

    Examples
    --------
    One track read by a front wheel and, 0.1 s later, by the rear one:

    >>> road = SampledRoad(2, profiles=[[0.0, 0.0, 0.01, 0.02, 0.03]], dt=0.1, i0=1,
    ...                    rows=[0, 0], delays=[0.0, 0.1], t_end=0.3)
    >>> road.displacement(np.array([0.1, 0.25])).round(4).tolist()    # m
    [[0.01, 0.0], [0.025, 0.015]]
    """

    def __init__(
        self,
        n_wheels: int,
        *,
        profiles: np.ndarray,
        dt: float,
        i0: int,
        rows: np.ndarray,
        delays: np.ndarray,
        t_end: float,
    ) -> None:
        super().__init__(n_wheels)
        profiles = np.array(profiles, dtype=float, order="C", ndmin=2)
        profiles.setflags(write=False)  # immutable: the road is shared between runs
        self._profiles = profiles
        self.dt, self.t_end, self._i0 = float(dt), float(t_end), int(i0)
        self._rows = np.asarray(rows, dtype=np.intp)
        self._delays = np.asarray(delays, dtype=float)
        n = profiles.shape[1]
        if not (self._rows.shape == self._delays.shape == (self.n_wheels,)):
            raise InvariantError("self._rows.shape == self._delays.shape == (self.n_wheels,)")
        # Readable range: every wheel's tau must lie on the grid [0, n - 1] (in steps).
        self._t_lo = float(np.max(self._delays - self._i0 * self.dt))
        self._t_hi = float(np.min(self._delays + (n - 1 - self._i0) * self.dt))
        if not (self._t_lo <= 1e-9 * self.dt and self._t_hi >= self.t_end):
            raise InvariantError("grid too short")

    @property
    def profiles(self) -> np.ndarray:
        """The stored samples (m), shape ``(n_rows, N)``, read-only."""
        return self._profiles

    @property
    def grid_times(self) -> np.ndarray:
        """Front-axle time of each stored sample (s), shape ``(N,)``."""
        return (np.arange(self._profiles.shape[1]) - self._i0) * self.dt

    def displacement(self, t: np.ndarray) -> np.ndarray:
        """Road elevation under each wheel (m), shape ``(len(t), n_wheels)``, for t (s).

        Linear interpolation between grid samples; exact samples on the grid.
        """
        t = np.ascontiguousarray(t, dtype=float).reshape(-1)
        if t.size:
            lo, hi = float(np.min(t)), float(np.max(t))
            slack = _SNAP * self.dt
            if not (lo >= self._t_lo - slack and hi <= self._t_hi + slack):
                raise RoadError(
                    f"{self.name} road was built for 0 <= t <= {self.t_end:g} s (readable up "
                    f"to {self._t_hi:g} s) but was asked for t in [{lo:g}, {hi:g}] s; build "
                    f"it with a t_end that covers the run"
                )
        from ridelab.roads._kernels import read_linear  # numba: compiled on first use only

        out = np.empty((t.size, self.n_wheels))
        read_linear(t, self._profiles, self._i0, self.dt, self._rows, self._delays, _SNAP, out)
        return out

    def describe(self) -> dict:
        return {**super().describe(), "dt": self.dt, "t_end": self.t_end}
