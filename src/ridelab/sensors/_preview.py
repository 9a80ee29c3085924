"""A road-preview sensor: the road height (and slope) ahead of each wheel.

A camera or lidar on the body scans the road in front of the front wheels. The rear wheels
run in the front wheels' tracks one wheelbase later, so what lies ahead of a rear wheel is
what the front sensor has already seen (or sees, further than a wheelbase ahead). A
preview sample ``tau`` seconds ahead of corner i is the road that wheel will meet at
``t + tau``: for the built-in roads, whose rear wheels follow the front tracks delayed by
``(a + b) / V`` (:attr:`ridelab.vehicles.Vehicle.corner_delay`), this is exactly the front
sensor's record. The sensor sees at most ``range`` metres ahead of the front axle: a sample
of corner i is visible when ``V (tau - delay_i) <= range``; one beyond is refused when the
sensor is built for a car, never silently cut.

A preview signal is *not privileged*: a production car can have it. Its noise is white
(``std`` per sample, m) on top of a fixed ``bias`` (m); the slope (m/m), where asked, is
the centred difference of the heights over ``resolution`` metres, with the noise that
difference gives.

Past the end of a run's road (a random or file road is generated to cover the run, and a
seed gives the same road to every controller whatever it previews), the preview sees the
road held at its last point: the run's facts record for how long of the run's end the
preview looked beyond it (``preview_beyond_road_s``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ridelab.errors import ConfigError
from ridelab.vehicles import Vehicle

__all__ = ["RoadPreview"]


def _number(name: str, value: Any, *, positive: bool = False, inf: bool = False) -> float:
    if isinstance(value, bool):
        raise ConfigError(f"RoadPreview: {name} must be a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"RoadPreview: {name} must be a number, got {value!r}") from None
    if math.isnan(v) or (math.isinf(v) and not (inf and v > 0)):
        raise ConfigError(f"RoadPreview: {name} must be finite, got {value!r}")
    if v < 0 or (positive and v == 0):
        raise ConfigError(f"RoadPreview: {name} must be {'> 0' if positive else '>= 0'}, got {v}")
    return v


@dataclass(frozen=True)
class RoadPreview:
    """The road ahead of each wheel at look-ahead times ``times`` (s).

    Parameters
    ----------
    times
        Look-ahead times (s, >= 0, increasing): sample j of corner i reads the road that
        wheel meets at ``t + times[j]``. Build from distances with :meth:`at_distances` or
        a uniform window with :meth:`window`.
    slope
        Also measure the road's slope (m/m) at each sample.
    std
        White noise on each height sample (m); a slope gets ``std sqrt(2) / resolution``.
    bias
        Fixed offset of every height sample (m).
    range
        Farthest distance ahead of the front axle the sensor sees (m); ``inf``: unlimited.
    resolution
        Spacing (m) of the heights whose difference gives the slope.

    Examples
    --------
    >>> from ridelab.config import load_config
    >>> from ridelab.vehicles import build_vehicle
    >>> car = build_vehicle(load_config("sun2013-half"))
    >>> pv = RoadPreview.window(0.1, 0.05, range=5.0)
    >>> pv.times, pv.names(car)[:4]
    ((0.0, 0.05, 0.1), ('w1_ahead0', 'w1_ahead1', 'w1_ahead2', 'w2_ahead0'))
    >>> RoadPreview((0.5,), range=5.0).check(car)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ridelab.errors.ConfigError: RoadPreview: corner 1 0.5 s ahead is 10 m ahead of the ...
    """

    times: tuple[float, ...]
    slope: bool = False
    std: float = 0.0
    bias: float = 0.0
    range: float = math.inf
    resolution: float = field(default=0.05)

    def __post_init__(self) -> None:
        raw = self.times
        if isinstance(raw, int | float) and not isinstance(raw, bool):
            raw = (raw,)
        if isinstance(raw, str) or not hasattr(raw, "__iter__"):
            raise ConfigError(f"RoadPreview: times must be a list of seconds, got {raw!r}")
        times = tuple(_number("times", v) for v in raw)
        if not times:
            raise ConfigError("RoadPreview: times must hold at least one look-ahead time (s)")
        if any(b <= a for a, b in zip(times, times[1:], strict=False)):  # noqa: RUF007
            raise ConfigError(f"RoadPreview: times must increase, got {list(times)}")
        object.__setattr__(self, "times", times)
        if not isinstance(self.slope, bool):
            raise ConfigError(f"RoadPreview: slope must be true or false, got {self.slope!r}")
        object.__setattr__(self, "std", _number("std (m)", self.std))
        bias = self.bias
        if isinstance(bias, bool) or not isinstance(bias, int | float) or not math.isfinite(bias):
            raise ConfigError(f"RoadPreview: bias must be a finite number (m), got {bias!r}")
        object.__setattr__(self, "bias", float(bias))
        object.__setattr__(self, "range", _number("range (m)", self.range, positive=True, inf=True))
        res = _number("resolution (m)", self.resolution, positive=True)
        object.__setattr__(self, "resolution", res)

    @classmethod
    def window(cls, horizon: float, dt: float, **options: Any) -> RoadPreview:
        """Samples every ``dt`` s from 0 to ``horizon`` s ahead (both included)."""
        horizon = _number("horizon (s)", horizon)
        dt = _number("dt (s)", dt, positive=True)
        n = horizon / dt
        if abs(n - round(n)) > 1e-9 * max(1.0, n):
            raise ConfigError(
                f"RoadPreview: horizon ({horizon:g} s) must be a whole number of dt ({dt:g} s)"
            )
        return cls(tuple(j * dt for j in range(round(n) + 1)), **options)

    @classmethod
    def at_distances(cls, distances: Any, V: float, **options: Any) -> RoadPreview:
        """Samples at ``distances`` (m) ahead of each wheel at speed ``V`` (m/s)."""
        V = _number("V (m/s)", V, positive=True)
        if isinstance(distances, int | float) and not isinstance(distances, bool):
            distances = (distances,)
        return cls(tuple(_number("distances", d) / V for d in distances), **options)

    @property
    def n_per_corner(self) -> int:
        """Signals per corner: a height per time, and a slope per time if asked."""
        return len(self.times) * (2 if self.slope else 1)

    @property
    def horizon(self) -> float:
        """The farthest look-ahead time (s)."""
        return self.times[-1]

    def size(self, car: Vehicle) -> int:
        """Number of signals on ``car``."""
        return car.n_corners * self.n_per_corner

    def names(self, car: Vehicle) -> tuple[str, ...]:
        """Signal names, corner by corner: ``w{c}_ahead{j}`` then ``w{c}_slope{j}``."""
        out: list[str] = []
        for c in range(1, car.n_corners + 1):
            out.extend(f"w{c}_ahead{j}" for j in range(len(self.times)))
            if self.slope:
                out.extend(f"w{c}_slope{j}" for j in range(len(self.times)))
        return tuple(out)

    def units(self, car: Vehicle) -> tuple[str, ...]:
        one = ("m",) * len(self.times) + (("m/m",) * len(self.times) if self.slope else ())
        return one * car.n_corners

    def check(self, car: Vehicle) -> None:
        """Refuse a sample the sensor cannot see on ``car`` (beyond ``range``)."""
        if math.isinf(self.range):
            return
        V = float(car.params.V)
        delays = np.asarray(car.corner_delay, dtype=float)
        reach = self.resolution / 2 if self.slope else 0.0
        for i, d in enumerate(delays):
            ahead = V * (self.horizon - d) + reach
            if ahead > self.range * (1 + 1e-12):
                raise ConfigError(
                    f"RoadPreview: corner {i + 1} {self.horizon:g} s ahead is {ahead:.3g} m "
                    f"ahead of the front axle at V = {V:g} m/s, beyond the sensor's range "
                    f"{self.range:g} m"
                )

    def beyond(self, t_cover: float | None, t_end: float) -> float:
        """Seconds of a run ending at ``t_end`` in which the preview reads the road past the
        time it is generated to cover, ``t_cover`` (None: defined everywhere)."""
        if t_cover is None:
            return 0.0
        return float(min(t_end, max(0.0, t_end + self.horizon - t_cover)))

    def measure(
        self,
        car: Vehicle,
        road: Any,
        t: np.ndarray,
        rng: np.random.Generator | None,
        t_max: float | None = None,
    ) -> np.ndarray:
        """The signals at sample times ``t`` (n,): (n, :meth:`size`), corner by corner in
        the order of :meth:`names`; noise drawn from ``rng`` (None or ``std = 0``: none).

        ``road`` is a :class:`ridelab.roads.Road` of ``car`` (its ``displacement(t)`` is
        ``(len(t), n_wheels)``); ``t_max``: the last time it is generated for, beyond which
        the road is seen as it is there (held)."""
        t = np.asarray(t, dtype=float).reshape(-1)
        m, nt = car.n_corners, len(self.times)
        tau = np.asarray(self.times)
        when = (t[:, None] + tau[None, :]).reshape(-1)
        hi = None if t_max is None else float(t_max)

        def at(times: np.ndarray) -> np.ndarray:
            times = times if hi is None else np.minimum(times, hi)
            return np.asarray(road.displacement(times), dtype=float)

        H = at(when).reshape(len(t), nt, m)
        if rng is not None and self.std > 0:
            H = H + self.std * rng.standard_normal(H.shape)
        if self.bias:
            H = H + self.bias
        if not self.slope:  # (n, m, nt): corner by corner, in one copy
            return np.ascontiguousarray(H.transpose(0, 2, 1)).reshape(len(t), m * nt)
        half = 0.5 * self.resolution / float(car.params.V)
        ahead, back = at(when + half), at(np.maximum(when - half, 0.0))
        S = ((ahead - back) / self.resolution).reshape(len(t), nt, m)
        if rng is not None and self.std > 0:
            S = S + (self.std * math.sqrt(2.0) / self.resolution) * rng.standard_normal(S.shape)
        both = np.concatenate([H.transpose(0, 2, 1), S.transpose(0, 2, 1)], axis=2)
        return np.ascontiguousarray(both).reshape(len(t), -1)

    def readout(
        self,
        car: Vehicle,
        road: Any,
        t: np.ndarray,
        rng: np.random.Generator | None,
        t_max: float | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`measure` in the form a driver reads: ``(R, rows, cols)`` with signal e of
        sample n equal to ``R[n + rows[e], cols[e]]``. Where the sample times are uniform,
        every look-ahead a whole number of their spacing and there is no noise (the usual
        case: a window at the law's rate), consecutive windows overlap and ``R`` is the road
        once per distinct time ((n + window, m), ``rows`` the look-ahead in samples);
        otherwise ``R`` is :meth:`measure`'s table (``rows`` 0, ``cols`` the signals)."""
        t = np.asarray(t, dtype=float).reshape(-1)
        m, nt, n = car.n_corners, len(self.times), len(t)
        tau = np.asarray(self.times)
        noisy = rng is not None and self.std > 0
        offsets = None
        if n >= 2 and not noisy and not self.slope:
            dt = (t[-1] - t[0]) / (n - 1)
            steps = tau / dt if dt > 0 else tau
            if dt > 0 and np.max(np.abs(np.diff(t) - dt)) <= 1e-9 * dt:
                whole = np.rint(steps).astype(np.int64)
                if np.max(np.abs(steps - whole)) <= 1e-9:
                    offsets = whole
        if offsets is None:
            table = self.measure(car, road, t, rng, t_max)
            cols = np.arange(table.shape[1], dtype=np.int64)
            return table, np.zeros_like(cols), cols
        grid = t[0] + dt * np.arange(n + int(offsets[-1]))
        times = grid if t_max is None else np.minimum(grid, float(t_max))
        R = np.ascontiguousarray(road.displacement(times), dtype=float)
        if self.bias:
            R = R + self.bias
        rows = np.tile(offsets, m)  # corner by corner, as names() orders them
        cols = np.repeat(np.arange(m, dtype=np.int64), nt)
        return R, rows, cols

    def describe(self) -> dict[str, Any]:
        return {
            "times": list(self.times),
            "slope": self.slope,
            "std": self.std,
            "bias": self.bias,
            "range": self.range if math.isfinite(self.range) else "inf",
            "resolution": self.resolution,
        }
