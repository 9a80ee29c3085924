"""All metrics of one run: the contract keys plus the extension keys of later modules."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ridelab.metrics._comfort import comfort_metrics
from ridelab.metrics._contract import contract_metrics
from ridelab.metrics._effort import effort_metrics
from ridelab.metrics._road_holding import G_STANDARD, road_holding_metrics

__all__ = ["run_metrics"]


class _Columns:
    """A run as the metrics read it: the result's own arrays, its per-corner arrays
    (deflections, their rates, tyre deflections: properties computed on each access)
    computed once each, and a ``metrics_memo`` the families share for what several of
    them derive (the per-corner statistics of :func:`~ridelab.metrics._stats.corner_stats`,
    the valve masks).

    The reductions are compiled passes (``metrics._stats``) that read the (N, m) arrays in
    place: nothing is copied for them (column-major copies, which numpy's reductions
    needed to be fast, cost a page fault per 4 KiB on every fresh run)."""

    def __init__(self, result: Any) -> None:
        self._result = result
        self.metrics_memo: dict[Any, Any] = {}

    def __getattr__(self, name: str) -> Any:
        # called only for names not set here yet: a per-corner array is kept on the
        # instance (found directly from then on); the rest is the result's
        value = getattr(self._result, name)
        if name in _PER_CORNER:
            setattr(self, name, value)
        return value


_PER_CORNER = ("f", "u", "deflection", "deflection_rate", "tyre_deflection")
"""The (N, m) arrays of a result the metrics read, kept once computed."""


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
        (:func:`~ridelab.metrics.effort_metrics`). For a 10 s run at 1 kHz they take
        0.2 to 0.5 of the run's ``simulate`` (``benchmarks/bench_metrics.py``).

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
