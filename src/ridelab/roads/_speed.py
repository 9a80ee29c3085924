"""A road driven at a speed that changes with time: the same profile in space, met sooner or
later.

Every road of :mod:`ridelab.roads` is built for the car's constant speed ``V``: its wheel
``i`` sees the profile at distance ``V t - d_i`` (``d_i`` the wheel's distance behind the
front axle). Driven at ``v(t)`` instead, the car has covered ``x(t) = int_0^t v`` and wheel
``i`` sees the profile at ``x(t) - d_i``, which is the constant-speed road at time
``tau(t) = x(t) / V``. :class:`VaryingSpeedRoad` is that time warp of any road, so a bump,
a pothole, a random or a measured road keep their geometry (a bump keeps its length in
metres, the wheelbase its delay in metres) at any speed.

Only the road input changes: the car model has no longitudinal dynamics, so braking or
accelerating does not pitch the body here (no load transfer), and a random road's band
in Hz moves with the speed while its band in 1/m stays.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ridelab.errors import RoadError
from ridelab.roads._base import Road

__all__ = ["SpeedProfile", "VaryingSpeedRoad"]


class SpeedProfile:
    """A speed v(t) (m/s) linear between the points ``(t_k, v_k)`` (s, m/s) and held after
    the last; ``t_0 = 0``, the times increasing, the speeds finite and >= 0 (0: the car
    stands, the road under it still).

    Examples
    --------
    >>> sp = SpeedProfile([(0.0, 10.0), (4.0, 30.0)])   # 10 -> 30 m/s over 4 s, then held
    >>> sp.speed(np.array([0.0, 2.0, 6.0])).tolist()
    [10.0, 20.0, 30.0]
    >>> sp.distance(np.array([4.0, 5.0])).tolist()       # m: 80 m to 4 s, then 30 m/s
    [80.0, 110.0]
    >>> float(sp.time_at(np.array([110.0]))[0])
    5.0
    >>> SpeedProfile([(1.0, 10.0)])
    Traceback (most recent call last):
    ...
    ridelab.errors.RoadError: speed_profile must start at t = 0 s, got t = 1 s
    """

    def __init__(self, points: Any) -> None:
        pts = _points(points)
        self.t = np.array([p[0] for p in pts])
        self.v = np.array([p[1] for p in pts])
        # distance at each point: trapezoids (exact for a speed linear in between)
        self.x = np.concatenate([[0.0], np.cumsum(0.5 * (self.v[1:] + self.v[:-1])
                                                  * np.diff(self.t))])  # fmt: skip

    @property
    def points(self) -> list[list[float]]:
        """The profile's points ``[[t, v], ...]`` (s, m/s)."""
        return [[float(t), float(v)] for t, v in zip(self.t, self.v, strict=True)]

    def speed(self, t: np.ndarray) -> np.ndarray:
        """v(t) (m/s)."""
        return np.interp(np.asarray(t, dtype=float), self.t, self.v)

    def distance(self, t: np.ndarray) -> np.ndarray:
        """x(t) = int_0^t v (m), exact."""
        t = np.asarray(t, dtype=float)
        k = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.t) - 1)
        dt = t - self.t[k]
        last = k == len(self.t) - 1
        kk = np.minimum(k + 1, len(self.t) - 1)
        span = np.where(last, 1.0, self.t[kk] - self.t[k])
        a = np.where(last, 0.0, (self.v[kk] - self.v[k]) / span)  # acceleration on segment k
        return self.x[k] + self.v[k] * dt + 0.5 * a * dt * dt

    def time_at(self, x: np.ndarray) -> np.ndarray:
        """The first time (s) at which the distance reaches ``x`` (m); inf if never."""
        x = np.atleast_1d(np.asarray(x, dtype=float))
        out = np.full(x.shape, np.inf)
        for j, xj in enumerate(x):
            k = int(np.searchsorted(self.x, xj, side="left"))
            if k < len(self.x) and self.x[k] == xj:  # at a point (first of a standing run)
                out[j] = self.t[k]
                continue
            k -= 1
            if k == len(self.t) - 1:  # beyond the last point: the speed held
                if self.v[k] > 0:
                    out[j] = self.t[k] + (xj - self.x[k]) / self.v[k]
                continue
            v0, span = self.v[k], self.t[k + 1] - self.t[k]
            a = (self.v[k + 1] - v0) / span
            d = xj - self.x[k]
            if abs(a) * span < 1e-12 * max(v0, 1e-300):
                out[j] = self.t[k] + d / v0
            else:  # v0 tau + a tau^2 / 2 = d, the root within the segment
                out[j] = self.t[k] + 2.0 * d / (v0 + math.sqrt(max(v0 * v0 + 2.0 * a * d, 0.0)))
        return out


def _points(points: Any) -> list[tuple[float, float]]:
    what = "speed_profile must be a list of [t, v] points (s, m/s), e.g. [[0, 10], [5, 25]]"
    if isinstance(points, SpeedProfile):
        return list(zip(points.t.tolist(), points.v.tolist(), strict=True))
    if isinstance(points, str | bytes) or not isinstance(points, Sequence | np.ndarray):
        raise RoadError(f"{what}; got {points!r}")
    out: list[tuple[float, float]] = []
    for p in points:
        if isinstance(p, str | bytes) or not isinstance(p, Sequence | np.ndarray) or len(p) != 2:
            raise RoadError(f"{what}; got the point {p!r}")
        try:
            t, v = float(p[0]), float(p[1])
        except (TypeError, ValueError):
            raise RoadError(f"{what}; got the point {p!r}") from None
        if isinstance(p[0], bool) or isinstance(p[1], bool):
            raise RoadError(f"{what}; got the point {p!r}")
        if not (math.isfinite(t) and math.isfinite(v)) or v < 0:
            raise RoadError(f"speed_profile: speeds must be finite and >= 0 m/s and times "
                            f"finite, got the point [{t:g}, {v:g}]")  # fmt: skip
        out.append((t, v))
    if not out:
        raise RoadError(f"{what}; got no points")
    if out[0][0] != 0.0:
        raise RoadError(f"speed_profile must start at t = 0 s, got t = {out[0][0]:g} s")
    for (t0, _), (t1, _) in itertools.pairwise(out):
        if not t1 > t0:
            raise RoadError(f"speed_profile times must increase, got {t0:g} s then {t1:g} s")
    return out


class VaryingSpeedRoad(Road):
    """``base`` (a road built for the car at its speed ``V``, m/s) driven at the speed
    ``profile`` instead (see the module docstring): its displacement at time t is the
    base's at ``x(t) / V``.

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> from ridelab.roads import make_road
    >>> from ridelab.vehicles import build_vehicle
    >>> car = build_vehicle(load_config("sun2013-quarter"))       # V = 20 m/s
    >>> bump = make_road("bump", car)                             # starts at 1 s: 20 m on
    >>> slow = VaryingSpeedRoad(bump, car.params.V, SpeedProfile([(0.0, 10.0)]))
    >>> slow.start, slow.describe()["speed_profile"]              # 20 m at 10 m/s: at 2 s
    (2.0, [[0.0, 10.0]])
    >>> make_road("bump", car, speed_profile=[[0, 10]]).start     # as a road option
    2.0
    """

    def __init__(self, base: Road, V: float, profile: SpeedProfile | Any) -> None:
        super().__init__(base.n_wheels)
        if not (isinstance(V, int | float) and math.isfinite(V) and V > 0):
            raise RoadError(f"the road's own speed V must be > 0 m/s, got {V!r}")
        self.base, self.V = base, float(V)
        self.profile = profile if isinstance(profile, SpeedProfile) else SpeedProfile(profile)
        self.name = base.name

    def _tau(self, t: np.ndarray) -> np.ndarray:
        return self.profile.distance(t) / self.V

    def displacement(self, t: np.ndarray) -> np.ndarray:
        return self.base.displacement(self._tau(np.asarray(t, dtype=float)))

    def velocity(self, t: np.ndarray) -> np.ndarray | None:
        t = np.asarray(t, dtype=float)
        v = self.base.velocity(self._tau(t))
        if v is None:
            return None
        return v * (self.profile.speed(t) / self.V)[:, None]  # chain rule: d tau / dt = v / V

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """The base's kinks at the times the car reaches them, and the profile's points
        (where the speed, so the input's slope, kinks)."""
        base = np.array(self.base.breakpoints, dtype=float)
        times = self.profile.time_at(base * self.V) if base.size else np.zeros(0)
        kinks = {float(b) for b in times if np.isfinite(b)} | {float(t) for t in self.profile.t}
        return tuple(sorted(kinks))

    @property
    def start(self) -> float | None:
        """An event road's start (s), when the car reaches it at this speed; None if the
        base has none."""
        start = getattr(self.base, "start", None)
        if start is None:
            return None
        return float(self.profile.time_at(np.array([start * self.V]))[0])

    def describe(self) -> dict:
        return {**self.base.describe(), "speed_profile": self.profile.points}

    def base_t_end(self, t_end: float) -> float:
        """How long (s) the base road must run to cover ``t_end`` of this one."""
        return float(self._tau(np.array([t_end]))[0])
