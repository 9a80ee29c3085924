"""The paper's bump (eq. 18) and a generic single bump or pothole."""

from __future__ import annotations

import math

import numpy as np

from ridelab.errors import RoadError
from ridelab.roads._base import Road
from ridelab.vehicles import Vehicle

__all__ = ["BumpRoad", "PotholeRoad"]


class BumpRoad(Road):
    """A (1 - cos) bump met by each wheel in turn (paper eq. 18).

    ``yo(t) = (h/2)(1 - cos(2 pi (t - t_i)/width))`` for ``t_i <= t <= t_i + width``, else 0,
    with ``t_i = start + delay_i`` (rear wheels follow the front after (a + b)/V) and ``h``
    the height of the wheel's side (left / right track).

    Parameters
    ----------
    vehicle
        The car the road is for (corner count, side of each wheel, wheelbase delay).
    height_left, height_right
        Bump height on the left and right track (m); negative for a pothole.
    start
        Time the front wheels reach the bump (s).
    width
        Duration of the bump at speed V (s); the paper's cos(8 pi t) over 0.25 s (default).
    length
        Length of the bump along the road (m), instead of ``width``: ``width = length / V``.

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> from ridelab.vehicles import build_vehicle
    >>> road = BumpRoad(build_vehicle(load_config("sun2013")))
    >>> road(1.125).round(4).tolist()   # front wheels at the crest, rear ones not yet there
    [0.04, 0.03, 0.0, 0.0]
    """

    name = "bump"

    def __init__(
        self,
        vehicle: Vehicle,
        *,
        height_left: float = 0.04,
        height_right: float = 0.03,
        start: float = 1.0,
        width: float | None = None,
        length: float | None = None,
    ) -> None:
        super().__init__(vehicle.n_corners)
        self.V = float(vehicle.params.V)
        if width is not None and length is not None:
            raise RoadError(f"bump: give width ({width} s) or length ({length} m), not both")
        if length is not None:
            if not (math.isfinite(length) and length > 0):
                raise RoadError(f"bump length must be > 0 m, got {length}")
            if not (math.isfinite(self.V) and self.V > 0):
                raise RoadError(f"bump length needs a vehicle speed V > 0 m/s, got {self.V}")
            width = length / self.V
        width = 0.25 if width is None else width
        for label, v in (("height_left", height_left), ("height_right", height_right)):
            if not math.isfinite(v):
                raise RoadError(f"bump {label} must be finite (m), got {v}")
        if not (math.isfinite(start) and start >= 0):
            raise RoadError(f"bump start must be >= 0 s, got {start}")
        if not (math.isfinite(width) and width > 0):
            raise RoadError(f"bump width must be > 0 s, got {width}")
        heights = np.array([height_left, height_right])
        self.heights = heights[vehicle.corner_track]
        self.onsets = start + vehicle.corner_delay
        self.start, self.width = float(start), float(width)
        self.height_left, self.height_right = float(height_left), float(height_right)

    def _evaluate(self, t: np.ndarray, derivative: bool) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        out = np.zeros((t.size, self.n_wheels))
        # only the samples inside each wheel's window are evaluated (a bump run is mostly
        # flat road); t is usually sorted, else fall back to a mask
        ordered = t.size > 1 and bool(np.all(t[1:] >= t[:-1]))
        idx: slice | np.ndarray
        for i, (onset, height) in enumerate(zip(self.onsets, self.heights, strict=True)):
            if ordered:
                lo = np.searchsorted(t, onset, side="left")
                hi = np.searchsorted(t, onset + self.width, side="right")
                idx = slice(lo, hi)
            else:
                idx = np.nonzero((t >= onset) & (t <= onset + self.width))[0]
            phase = 2.0 * np.pi * (t[idx] - onset) / self.width
            if derivative:
                out[idx, i] = np.pi * height / self.width * np.sin(phase)
            else:
                out[idx, i] = 0.5 * height * (1.0 - np.cos(phase))
        return out

    def displacement(self, t: np.ndarray) -> np.ndarray:
        return self._evaluate(t, derivative=False)

    def velocity(self, t: np.ndarray) -> np.ndarray:
        return self._evaluate(t, derivative=True)

    @property
    def breakpoints(self) -> tuple[float, ...]:
        edges = np.concatenate([self.onsets, self.onsets + self.width])
        return tuple(sorted(set(np.round(edges, 12).tolist())))

    def describe(self) -> dict:
        return {
            **super().describe(),
            "height_left": self.height_left,
            "height_right": self.height_right,
            "start": self.start,
            "width": self.width,
            "length": self.width * self.V,
        }


class PotholeRoad(BumpRoad):
    """A single (1 - cos) pothole of given depth and length along the road.

    The same shape as :class:`BumpRoad`, downwards: ``yo = -(depth/2)(1 - cos(2 pi s/length))``
    over the pothole's length ``s`` in [0, length], met by the front wheels at ``start`` and
    by the rear ones ``(a + b)/V`` later. A real pothole has sharp edges; the tyre's contact
    patch rounds them off, which the (1 - cos) shape stands in for.

    Parameters
    ----------
    vehicle
        The car (corner count, tracks, wheelbase delay, speed V).
    depth
        Depth (m), ``> 0``.
    length
        Length along the road (m), ``> 0``; the wheel spends ``length / V`` s in it.
    start
        Time the front wheels reach it (s).
    side
        ``"both"`` (default), ``"left"`` or ``"right"``: which track has the pothole.

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> from ridelab.vehicles import build_vehicle
    >>> car = build_vehicle(load_config("sun2013"))           # V = 20 m/s
    >>> hole = PotholeRoad(car, depth=0.05, length=0.5, start=1.0, side="left")
    >>> hole(1.0125).round(4).tolist()     # front-left wheel at the bottom (m)
    [-0.05, 0.0, 0.0, 0.0]
    """

    name = "pothole"

    def __init__(
        self,
        vehicle: Vehicle,
        *,
        depth: float = 0.05,
        length: float = 0.5,
        start: float = 1.0,
        side: str = "both",
    ) -> None:
        if not (math.isfinite(depth) and depth > 0):
            raise RoadError(f"pothole depth must be > 0 m, got {depth}")
        if side not in ("both", "left", "right"):
            raise RoadError(f"pothole side must be 'both', 'left' or 'right', got {side!r}")
        super().__init__(
            vehicle,
            height_left=-depth if side in ("both", "left") else 0.0,
            height_right=-depth if side in ("both", "right") else 0.0,
            start=start,
            length=length,
        )
        self.depth, self.side = float(depth), side

    def describe(self) -> dict:
        return {**super().describe(), "depth": self.depth, "side": self.side}
