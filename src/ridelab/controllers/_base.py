"""The controller interface: explicit state in, command and state rate out, no hidden mutation."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np

__all__ = ["Controller"]


class Controller(ABC):
    """A suspension controller for one car.

    A controller is immutable. Its only state is the array returned by :meth:`init_state`
    and evolved by the rate that :meth:`command` returns, so runs are reproducible and safe
    to parallelise. All array arguments may carry leading batch axes (e.g. a whole time
    history of shape ``(N, 2n)``), which is how results are post-processed.

    Attributes
    ----------
    name : registry name.
    actuation : ``"none"`` (no actuator force), ``"force"`` (the command is a force applied
        by an ideal actuator, N) or ``"valve"`` (the command is a spool opening, m, for the
        electrohydraulic actuator).
    """

    name: ClassVar[str]
    actuation: ClassVar[str]

    def init_state(self) -> np.ndarray:
        """Initial controller state (shape ``(k,)``; ``k = 0`` for static controllers)."""
        return np.zeros(0)

    @abstractmethod
    def command(
        self, t: float, x: np.ndarray, f: np.ndarray, state: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Command and controller-state rate.

        Parameters
        ----------
        t : time (s).
        x : (..., 2n) measured car state.
        f : (..., m) measured actuator forces (N).
        state : (..., k) controller state.

        Returns
        -------
        command : (..., m) valve openings (m) or forces (N), see :attr:`actuation`.
        state_rate : (..., k) time derivative of ``state``.
        """

    def virtual_force(self, x: np.ndarray) -> np.ndarray:
        """The H-infinity virtual force ``Fa = H x`` (N), zeros if the controller has none."""
        return np.zeros((*np.shape(x)[:-1], self.n_corners))

    def theta_hat(self, state: np.ndarray) -> np.ndarray:
        """The theta1 estimate carried in ``state`` (N/m^5), 0 if none."""
        return np.zeros(np.shape(state)[:-1])

    @property
    @abstractmethod
    def n_corners(self) -> int:
        """Number of actuators m."""

    def describe(self) -> dict:
        return {"name": self.name, "actuation": self.actuation}
