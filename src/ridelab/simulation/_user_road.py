"""A user's road behind the user-code boundary (:class:`UserRoad`): what ``simulate``
integrates in place of a road that is not ridelab's own."""

from __future__ import annotations

from typing import Any

import numpy as np

from ridelab.controllers._user import call_user, real_array, short_repr
from ridelab.errors import RoadError
from ridelab.roads import Road

__all__ = ["UserRoad"]


class UserRoad(Road):
    """A user's :class:`Road` behind the user-code boundary: ``displacement`` and
    ``velocity`` are called through :func:`~ridelab.controllers._user.call_user` and their
    results checked (finite real arrays of shape ``(len(t), n_wheels)``), so a road that
    raises or returns NaN, complex numbers or the wrong shape is one RoadError naming it,
    not a traceback from numpy or numba, nor a run called unstable."""

    def __init__(self, road: Road) -> None:
        super().__init__(road.n_wheels)
        self.inner = road
        self.name = getattr(road, "name", "road")
        self.label = self.name if self.name != Road.name else type(road).__name__
        """How the messages name the road: its ``name``, or its class if it kept the default."""

    def _checked(self, what: str, t: np.ndarray, value: Any) -> np.ndarray:
        shape = (len(t), self.n_wheels)
        arr = real_array(value)
        if arr is None or arr.shape != shape or not np.all(np.isfinite(arr)):
            got = "None" if value is None else short_repr(value)
            if arr is not None and arr.shape != shape:
                got = f"an array of shape {arr.shape}"
            elif arr is not None:
                got = f"non-finite values {got}"
            unit = "m/s" if what == "velocity" else "m"
            raise RoadError(
                f"road {self.label!r}: {what}(t) returned {got}; it must be a finite real "
                f"array of shape (len(t), n_wheels) = {shape} ({unit})"
            )
        return arr

    def displacement(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        out = call_user(self.label, "displacement(t)", self.inner.displacement, t, kind="road",
                        error=RoadError)  # fmt: skip
        return self._checked("displacement", t, out)

    def velocity(self, t: np.ndarray) -> np.ndarray | None:
        t = np.asarray(t, dtype=float)
        out = call_user(self.label, "velocity(t)", self.inner.velocity, t, kind="road",
                        error=RoadError)  # fmt: skip
        return None if out is None else self._checked("velocity", t, out)

    @property
    def breakpoints(self) -> tuple[float, ...]:
        try:
            return tuple(float(b) for b in self.inner.breakpoints)
        except Exception as exc:
            raise RoadError(
                f"road {self.label!r}: breakpoints must be a sequence of times (s): {exc}"
            ) from exc

    def describe(self) -> dict:
        out = call_user(self.label, "describe()", self.inner.describe, kind="road", error=RoadError)
        return dict(out) if isinstance(out, dict) else {"name": self.name}

    def __getattr__(self, name: str) -> Any:  # profiles, V ... of the user's road
        if name in ("inner", "label"):  # not yet set (copy, pickle): no recursion
            raise AttributeError(name)
        return getattr(self.inner, name)
