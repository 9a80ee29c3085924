"""The road interface: what every road input gives the simulation engine."""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

__all__ = ["Road"]


class Road(ABC):
    """Road displacement under each wheel of one car, as a function of time.

    A road is built for a vehicle (its corner count, wheelbase delay and speed are fixed at
    construction) and is immutable. Subclasses implement :meth:`displacement`; those whose
    time derivative is known in closed form also implement :meth:`velocity` (the engine then
    interpolates the input by cubic Hermite; otherwise piecewise linearly between samples).

    Parameters
    ----------
    n_wheels
        Number of wheels the road gives a displacement for.

    Attributes
    ----------
    n_wheels : int
        Number of wheels (columns of :meth:`displacement`), in the vehicle's corner order.
    name : str
        Registry name (``"bump"``, ``"random"``, ``"file"`` ...).

    Examples
    --------
    A ramp on every wheel of a quarter car, with its exact velocity:

    >>> class Ramp(Road):
    ...     name = "ramp"
    ...     def displacement(self, t):
    ...         return np.repeat(0.01 * np.asarray(t)[:, None], self.n_wheels, axis=1)  # m
    ...     def velocity(self, t):
    ...         return np.full((len(t), self.n_wheels), 0.01)                          # m/s
    >>> ramp = Ramp(n_wheels=1)
    >>> ramp(2.0).tolist(), ramp.describe()
    ([0.02], {'name': 'ramp', 'n_wheels': 1})
    """

    name: str = "road"

    def __init__(self, n_wheels: int) -> None:
        self.n_wheels = int(n_wheels)

    @abstractmethod
    def displacement(self, t: np.ndarray) -> np.ndarray:
        """Road elevation under each wheel (m), shape ``(len(t), n_wheels)`` for times t (s)."""

    def velocity(self, t: np.ndarray) -> np.ndarray | None:
        """Exact time derivative of :meth:`displacement` (m/s), or None if not known."""
        return None

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """Times (s) where the displacement or its derivatives are not smooth (kinks)."""
        return ()

    def describe(self) -> dict:
        """Plain-data description for reports and metadata."""
        return {"name": self.name, "n_wheels": self.n_wheels}

    def __call__(self, t: float) -> np.ndarray:
        """Displacement at one time (m), shape ``(n_wheels,)``."""
        return self.displacement(np.array([float(t)]))[0]
