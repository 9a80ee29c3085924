"""All metrics of one run: the contract keys plus the extension keys of later modules."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ridelab.metrics._comfort import comfort_metrics
from ridelab.metrics._contract import contract_metrics
from ridelab.metrics._effort import effort_metrics
from ridelab.metrics._road_holding import G_STANDARD, road_holding_metrics

__all__ = ["run_metrics"]


class _Columns:
    """A run as the metrics read it: the result's own arrays, and its per-corner arrays
    (forces, openings, deflections, their rates, tyre deflections) computed once each and
    held column-major.

    The metrics reduce per-corner (N, m) arrays across the corners (any corner over a
    limit) and along time; numpy does both about ten times faster on column-major copies,
    and a copy holds the same numbers, so every figure is the one computed from the result
    itself (elementwise operations and reductions that copy to rows first do not depend on
    the layout; tests/test_metrics.py checks the whole metrics against the result's).
    """

    def __init__(self, result: Any) -> None:
        self._result = result
        self.metrics_memo: dict[str, Any] = {}  # what several metrics derive (valve masks)

    def __getattr__(self, name: str) -> Any:
        # called only for names not set here yet: a per-corner array is copied once and
        # kept on the instance (found directly from then on); the rest is the result's
        value = getattr(self._result, name)
        if name in _PER_CORNER:
            value = np.asfortranarray(value)
            setattr(self, name, value)
        return value


_PER_CORNER = ("f", "u", "deflection", "deflection_rate", "tyre_deflection")
"""The (N, m) arrays of a result the metrics reduce across corners and along time."""


def run_metrics(
    result: Any,
    *,
    seats: Mapping[str, tuple[float, float]] | None = None,
    g: float = G_STANDARD,
) -> dict[str, Any]:
    """Everything ``metrics.json`` holds for one run (contract keys first).

    Parameters
    ----------
    result
        A :class:`~ridelab.simulation.SimResult`.
    seats
        ISO 2631-1 evaluation points ``{name: (x, y)}`` (m, x forward, y left of the CG);
        default the CG and above each corner (see :func:`ridelab.metrics.default_seats`).
    g
        Gravity (m/s²) for the static wheel loads.

    Returns
    -------
    dict
        The contract keys (:func:`~ridelab.metrics.contract_metrics`, unchanged) and
        ``"comfort"`` (:func:`~ridelab.metrics.comfort_metrics`), ``"road_holding"``
        (:func:`~ridelab.metrics.road_holding_metrics`) and ``"effort"``
        (:func:`~ridelab.metrics.effort_metrics`). For a 10 s run at 1 kHz the three
        extension keys cost about 3 ms on top of the contract's 1.5 ms
        (``benchmarks/bench_metrics.py``).

    Examples
    --------
    >>> import ridelab
    >>> res = ridelab.simulate("sun2013", "arc", "bump", t_end=1.0, road_options={"start": 0.2})
    >>> m = run_metrics(res, seats={"driver": (0.5, 0.4)})
    >>> list(m)[-3:]          # after the contract keys
    ['comfort', 'road_holding', 'effort']
    >>> list(m["comfort"]["seats"]), m["road_holding"]["lift_off_any"]
    (['driver'], False)
    """
    run = _Columns(result)
    out = contract_metrics(run)
    out["comfort"] = comfort_metrics(run, seats)
    out["road_holding"] = road_holding_metrics(run, g)
    out["effort"] = effort_metrics(run)
    return out
