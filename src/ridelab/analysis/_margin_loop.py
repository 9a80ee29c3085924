"""What the stability-margin searches ask of the closed loop at a point of the parameter
space (a point: key -> ratio to the nominal plant value).

The loop itself (``_Evaluator``) is built by the entry, :mod:`ridelab.analysis._margins`,
and handed down; the searches (``_bisection``, ``_box``, ``_maps``, ``_confirm``) see only
this contract, so they never import the entry that calls them.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol

from ridelab.analysis._margin_keys import _Param
from ridelab.analysis._margin_records import Crossing


class LoopAtPoint(Protocol):
    """The linearised closed loop of one controller on plants varied from a nominal one."""

    ctrl: Any
    """The controller, built once on the design model."""

    design_cfg: Any
    """The design model (a Config)."""

    def param(self, key: str) -> _Param:
        """The parameter ``key`` resolved on the nominal plant (ConfigError if unknown)."""
        ...

    def plant_config(self, point: Mapping[str, float]) -> Any:
        """The plant Config at ``point``."""
        ...

    def value(self, point: Mapping[str, float]) -> tuple[float, bool, float | None]:
        """(largest max Re eig over the estimates (1/s), unstable?, the worst estimate)."""
        ...

    def mode(self, point: Mapping[str, float], ratio: float) -> Crossing:
        """The most unstable mode at ``point``, reported as a crossing at ``ratio``."""
        ...
