"""All metrics of one run: the contract keys plus the extension keys of later modules."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ridelab.metrics._comfort import comfort_metrics
from ridelab.metrics._contract import contract_metrics
from ridelab.metrics._effort import effort_metrics
from ridelab.metrics._road_holding import G_STANDARD, road_holding_metrics

__all__ = ["run_metrics"]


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
        default the CG and above each corner (see :mod:`ridelab.metrics._comfort`).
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
    out = contract_metrics(result)
    out["comfort"] = comfort_metrics(result, seats)
    out["road_holding"] = road_holding_metrics(result, g)
    out["effort"] = effort_metrics(result)
    return out
