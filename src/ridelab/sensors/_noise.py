"""A sensor model for sampled controllers: white noise, bias and a first-order lag.

The measured signal is ``y_meas = y_lag + bias + std * n_k`` at each sample ``k``, where
``y_lag`` follows ``tau y_lag' = y - y_lag`` (integrated exactly with the plant; ``tau = 0``
means no lag) and ``n_k`` are independent standard normal draws from the run's seeded stream.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ridelab.errors import ConfigError

__all__ = ["SensorNoise"]


def _per_signal(
    what: str, value: float | Mapping[str, float], names: tuple[str, ...]
) -> np.ndarray:
    if isinstance(value, Mapping):
        unknown = sorted(set(value) - set(names))
        if unknown:
            raise ConfigError(
                f"sensor noise {what} names {unknown[0]!r}, which is not among the "
                f"controller's sensors ({', '.join(names)})"
            )
        arr = np.array([float(value.get(n, 0.0)) for n in names])
    else:
        arr = np.full(len(names), float(value))
    return arr


@dataclass(frozen=True)
class SensorNoise:
    """Noise (standard deviation), bias and lag (s) of a controller's sensors.

    Each may be one number for every sensor or a mapping ``{sensor name: value}`` (others 0),
    in the sensor's SI unit (``std`` and ``bias``) or seconds (``tau``).

    Examples
    --------
    >>> SensorNoise(std={"z_acc": 0.05}, tau=1e-3).resolve(("s1", "z_acc"))[0].tolist()
    [0.0, 0.05]
    """

    std: float | Mapping[str, float] = 0.0
    bias: float | Mapping[str, float] = 0.0
    tau: float | Mapping[str, float] = 0.0

    def resolve(self, names: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(std, bias, tau) arrays aligned with ``names``; raises ConfigError on bad values."""
        std = _per_signal("std", self.std, names)
        bias = _per_signal("bias", self.bias, names)
        tau = _per_signal("tau", self.tau, names)
        for what, arr in (("std", std), ("tau", tau)):
            if not np.all(np.isfinite(arr)) or np.any(arr < 0):
                raise ConfigError(f"sensor noise {what} must be finite and >= 0, got {arr}")
        if not np.all(np.isfinite(bias)):
            raise ConfigError(f"sensor noise bias must be finite, got {bias}")
        return std, bias, tau

    @property
    def is_zero(self) -> bool:
        vals: list[float] = []
        for v in (self.std, self.bias, self.tau):
            vals.extend(v.values() if isinstance(v, Mapping) else [v])
        return all(float(v) == 0.0 and not math.isnan(float(v)) for v in vals)
