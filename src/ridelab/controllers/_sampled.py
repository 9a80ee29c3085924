"""Sampled controllers: a discrete-time law under zero-order hold."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from ridelab.controllers._base import Controller
from ridelab.errors import ConfigError
from ridelab.sensors import RoadPreview, SensorNoise

__all__ = ["SampledController"]


def _check_column_names(names: tuple[str, ...], what: str) -> None:
    from ridelab.controllers._linear_law import check_output_names

    check_output_names(names, what)


class SampledController(Controller):
    """A discrete-time law run every ``1 / rate`` seconds, its output held in between.

    At each sample ``t_k = k / rate`` the engine measures the ``sensors`` (with the sensor
    model ``noise``: white noise, bias, first-order lag), calls ``step(t_k, y, state)`` and
    applies the returned force ``u`` (N) from ``t_k + delay`` until the next new command
    takes over. Between samples the car is integrated exactly (the held force is a constant
    input). Measurements are taken before the new command is applied, so an accelerometer
    sees the force held from the previous sample.

    Subclass and implement :meth:`step` (and :meth:`reset` for a stateful law). A plain
    Python ``step`` costs one call per sample. To keep the law inside the compiled loop, set
    ``compiled_step`` to a numba ``@njit`` function with the in-place signature::

        compiled_step(t: float, y: float64[:], state: float64[:], u: float64[:]) -> None

    which reads ``y`` (p,), updates ``state`` (k,) in place and writes the force into ``u``
    (m,). :meth:`step` then calls it, so both paths run the same law.

    Parameters
    ----------
    rate
        Sample rate (Hz).
    sensors
        Signal names (:func:`ridelab.sensors.sensor_set`).
    n_corners
        Number of actuators m.
    delay
        Computation delay (s) from sample to actuation, ``0 <= delay <= 1 / rate``.
    noise
        :class:`~ridelab.sensors.SensorNoise` (default none).
    preview
        A :class:`~ridelab.sensors.RoadPreview`: the road ahead of each wheel, appended to
        ``y`` after the sensors, in the order of its ``names(car)`` (default none).
    name
        Display name (default the class name, lower case).
    state_names
        Output columns for the first entries of the state (see :attr:`state_names`).

    Examples
    --------
    >>> class Sky(SampledController):
    ...     def step(self, t, y, state):
    ...         return -2500.0 * y, state
    >>> ctrl = Sky(rate=1000.0, sensors=["zc1_dot"], n_corners=1)
    >>> ctrl.step(0.0, np.array([0.1]), ctrl.reset(None))[0]
    array([-250.])
    """

    law_methods: ClassVar[tuple[str, ...]] = ("step",)
    compiled_step: Any = None
    preview: RoadPreview | None = None
    """The road-preview sensor whose signals follow the sensors in ``y``, or None."""
    state_names: tuple[str, ...] = ()
    """Names for the first entries of the state: each becomes an output column (the value
    after the latest sample, held), e.g. a filter's estimate."""

    def __init__(
        self,
        rate: float,
        sensors: tuple[str, ...] | list[str],
        n_corners: int,
        *,
        delay: float = 0.0,
        noise: SensorNoise | None = None,
        name: str | None = None,
        state_names: tuple[str, ...] | list[str] | None = None,
        preview: RoadPreview | None = None,
    ) -> None:
        try:
            rate = float(rate)
            delay = float(delay)
        except (TypeError, ValueError):
            raise ConfigError(f"rate and delay must be numbers, got {rate!r}, {delay!r}") from None
        if not (np.isfinite(rate) and rate > 0):
            raise ConfigError(f"a sampled controller's rate must be > 0 Hz, got {rate!r}")
        if not (np.isfinite(delay) and 0.0 <= delay <= 1.0 / rate * (1 + 1e-12)):
            raise ConfigError(
                f"delay must be in [0, 1/rate] = [0, {1.0 / rate:g}] s, got {delay!r}"
            )
        if isinstance(sensors, str):
            sensors = (sensors,)
        if int(n_corners) != n_corners or n_corners < 1:
            raise ConfigError(f"n_corners must be a whole number >= 1, got {n_corners!r}")
        self.rate = rate
        self.delay = delay
        self.sensors = tuple(sensors)
        self._m = int(n_corners)
        self.noise = noise if noise is not None else SensorNoise()
        if preview is not None and not isinstance(preview, RoadPreview):
            raise ConfigError(
                f"preview must be a ridelab.sensors.RoadPreview or None, got {preview!r:.60}"
            )
        self.preview = preview
        self.name = name or type(self).__name__.lower()
        if state_names is not None:
            self.state_names = tuple(state_names)
        _check_column_names(self.state_names, "state_names")

    @property
    def n_corners(self) -> int:
        return self._m

    @property
    def period(self) -> float:
        return 1.0 / self.rate

    def reset(self, rng: np.random.Generator | None) -> np.ndarray:
        """Initial discrete state (k,); ``rng`` is the run's seeded generator."""
        return np.zeros(0)

    def step(self, t: float, y: np.ndarray, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One sample: measured ``y`` (p,) at ``t`` (s) -> (force u (m,), N; next state)."""
        fn = type(self).compiled_step
        if fn is None:
            raise NotImplementedError(
                f"{type(self).__name__} must implement step(t, y, state) or set compiled_step"
            )
        new = np.array(state, dtype=float, copy=True)
        u = np.zeros(self._m)
        fn(float(t), np.ascontiguousarray(y, dtype=float), new, u)
        return u, new

    def describe(self) -> dict[str, Any]:
        return {
            **super().describe(),
            "rate": self.rate,
            "delay": self.delay,
            "sensors": list(self.sensors),
            "compiled": type(self).compiled_step is not None,
            **({"preview": self.preview.describe()} if self.preview is not None else {}),
        }
