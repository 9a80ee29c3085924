"""Road holding of one run: dynamic tyre load against the static wheel load.

The model's coordinates are measured from static equilibrium, so the tyre's *dynamic* force
is ``k_t (y_i − yo_i)`` (the extension of tyre i times its stiffness). ridelab reports the
dynamic tyre **load** with the sign a vehicle engineer reads it, ``ΔF_i = k_t,i (yo_i − y_i)``
(N, positive when the tyre is pressed harder); its magnitude is ``|k_t (y − yo)|``. The
total vertical load is ``W_i + ΔF_i`` with ``W_i`` the static wheel load
(:meth:`~ridelab.vehicles.Vehicle.static_wheel_loads`). The wheel lifts off when the
unloading exceeds the static load, ``ΔF_i < −W_i``; the linear model keeps the tyre
bilateral (it pulls the wheel down), so a lift-off flag means the model's results are no
longer physical beyond that instant.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ridelab.metrics._stats import LOW, PEAK, as_rows, crossing_stats, rms_of, row_stats

__all__ = ["G_STANDARD", "dynamic_tyre_load", "road_holding_metrics"]

G_STANDARD = 9.80665
"""Standard gravity (m/s²) for the static wheel loads."""


def dynamic_tyre_load(result: Any) -> np.ndarray:
    """``ΔF = k_t (yo − y)`` (N), shape ``(N, m)``: positive = more load than static. With
    unilateral tyres (``vehicle.tyre = "unilateral"``) the contact force cannot pull, so
    ``ΔF = max(−W, k_t (yo − y))``: the load falls to zero while the wheel flies.

    Parameters
    ----------
    result
        A :class:`~ridelab.simulation.SimResult` (duck-typed).

    Examples
    --------
    >>> import ridelab
    >>> res = ridelab.simulate("sun2013", "passive", "bump", t_end=1.0,
    ...                        road_options={"start": 0.2})
    >>> dF = dynamic_tyre_load(res)
    >>> dF.shape                                  # (samples, wheels)
    (1001, 4)
    >>> bool(abs(dF).max() < min(res.vehicle.static_wheel_loads(G_STANDARD)))   # no lift-off
    True
    """
    k_t = np.asarray(result.vehicle.params.k_t, dtype=float)
    dF = -np.asarray(result.tyre_deflection) * k_t
    if getattr(result.vehicle.params, "tyre", "linear") == "unilateral":
        W = np.asarray(result.vehicle.static_wheel_loads(G_STANDARD), dtype=float)
        dF = np.maximum(dF, -W)
    return dF


def road_holding_metrics(result: Any, g: float = G_STANDARD) -> dict[str, Any]:
    """Tyre-load metrics of one run (the ``"road_holding"`` key of ``metrics.json``).

    Parameters
    ----------
    result
        A :class:`~ridelab.simulation.SimResult` (duck-typed: ``t``, ``tyre_deflection``,
        ``vehicle``).
    g
        Gravity (m/s²) for the static loads.

    Returns
    -------
    dict
        Per wheel (lists in corner order): ``static_load`` W (N), ``dynamic_rms`` and
        ``dynamic_peak`` of ``ΔF`` (N), ``rms_ratio`` = RMS/W and ``peak_ratio`` = peak/W
        (dimensionless), ``min_load`` = min(W + ΔF) (N), ``lift_off`` (bool: W + ΔF < 0 at
        some sample) and ``lift_off_time`` (s spent with W + ΔF < 0); over all wheels
        ``max_rms_ratio``, ``max_peak_ratio``, ``lift_off_any`` and ``lift_off_fraction`` (the
        fraction of the run's samples with at least one wheel lifted).

    Examples
    --------
    >>> import ridelab
    >>> res = ridelab.simulate("sun2013", "passive", "bump", t_end=1.0,
    ...                        road_options={"start": 0.2})
    >>> rh = road_holding_metrics(res)
    >>> [round(w) for w in rh["static_load"]]     # N, FL FR RL RR
    [3598, 3229, 3365, 2949]
    >>> round(rh["max_peak_ratio"], 2), rh["lift_off_any"]
    (0.39, False)
    """
    W = np.asarray(result.vehicle.static_wheel_loads(g), dtype=float)
    dF = as_rows(dynamic_tyre_load(result))  # (m, N)
    t = np.asarray(result.t, dtype=float)
    dt = float(t[-1] - t[0]) / max(t.size - 1, 1)
    stats = row_stats(dF)
    rms, pk = rms_of(stats, dF.shape[1]), stats[:, PEAK]
    # min(W + dF) is W + min(dF): adding a constant keeps the order
    min_load = W + stats[:, LOW]
    # a unilateral tyre's load reaches exactly zero in flight; a linear one's goes negative
    unilateral = getattr(result.vehicle.params, "tyre", "linear") == "unilateral"
    low = min_load <= 0.0 if unilateral else min_load < 0.0
    if np.any(low):  # the samples of a wheel whose least load is a lift-off
        total = W[:, None] + dF
        lifted = total <= 0.0 if unilateral else total < 0.0
        per_wheel = np.count_nonzero(lifted, axis=1)
        count, _ = crossing_stats(lifted)
    else:
        per_wheel, count = np.zeros(W.size, dtype=np.int64), 0
    return {
        "g": float(g),
        "static_load": W.tolist(),
        "dynamic_rms": rms.tolist(),
        "dynamic_peak": pk.tolist(),
        "rms_ratio": (rms / W).tolist(),
        "peak_ratio": (pk / W).tolist(),
        "min_load": min_load.tolist(),
        "lift_off": [bool(v) for v in low],
        "lift_off_time": (per_wheel * dt).tolist(),
        "max_rms_ratio": float(np.max(rms / W)),
        "max_peak_ratio": float(np.max(pk / W)),
        "lift_off_any": bool(np.any(low)),
        "lift_off_fraction": count / t.size if t.size else 0.0,
    }
