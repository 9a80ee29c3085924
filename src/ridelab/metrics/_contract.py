"""The ``metrics.json`` contract: RMS and peak body motion, suspension use, actuator use.

Pure functions of a :class:`~ridelab.simulation.SimResult` (duck-typed: this module reads
its arrays and never imports the simulation layer).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ridelab.metrics._limits import run_limits
from ridelab.metrics._stats import PEAK, as_rows, corner_stats, rms_of, row_stats
from ridelab.metrics._verdict import law_fallback_fraction, run_verdict

__all__ = ["contract_metrics", "peak", "rms"]

_BODY_KEYS = ("z", "theta", "phi", "z_acc", "theta_acc", "phi_acc")


def rms(a: np.ndarray, axis: int = 0) -> np.ndarray:
    """Root mean square over ``axis`` (same unit as ``a``).

    Parameters
    ----------
    a
        Samples, any shape and unit.
    axis
        The axis reduced (the time axis of a run's arrays).

    Examples
    --------
    >>> rms(np.array([[3.0, 1.0], [-3.0, 1.0]])).tolist()
    [3.0, 1.0]
    """
    # reduce along the last, contiguous axis: numpy reduces narrow (N, 4) arrays along
    # axis 0 about ten times slower than their (4, N) transposed copies
    a = np.ascontiguousarray(np.moveaxis(np.asarray(a, dtype=float), axis, -1))
    return np.sqrt(np.einsum("...i,...i->...", a, a) / a.shape[-1])


def peak(a: np.ndarray, axis: int = 0) -> np.ndarray:
    """Largest magnitude over ``axis`` (same unit as ``a``).

    Parameters
    ----------
    a
        Samples, any shape and unit.
    axis
        The axis reduced.

    Examples
    --------
    >>> peak(np.array([[3.0, 1.0], [-4.0, 2.0]])).tolist()
    [4.0, 2.0]
    >>> peak(np.array([[3.0, 1.0], [-4.0, 2.0]]), axis=1).tolist()
    [3.0, 4.0]
    """
    a = np.ascontiguousarray(np.moveaxis(np.asarray(a, dtype=float), axis, -1))
    return np.max(np.abs(a), axis=-1)


def contract_metrics(result: Any) -> dict[str, Any]:
    """The contract keys of ``metrics.json`` (all SI), RMS and peak over the whole output grid.

    Returns ``{"rms": {z, theta, phi, z_acc, theta_acc, phi_acc}, "peak": {same},
    "suspension": {"peak": [m], "rms": [m], "limit", "max_ratio", "stop_contact_fraction"},
    "actuator": {"peak_force": [m], "peak_valve": [m], "flow_saturated"},
    "theta_hat": {"initial", "final"},
    "sim": {"t_end", "dt", "n_steps", "wall_s", "method", "stable", "stability", "limits",
    "verdict", "reasons", "limit_cycle", "valid"}}``: ``stable`` is the linearised loop's
    verdict (None where there is no continuous linear loop), ``limits`` the physical limits
    of :func:`run_limits`, ``verdict`` the run's validity level (``"valid"``, ``"caution"``
    or ``"invalid"``) with its ``reasons`` (:func:`~ridelab.metrics.run_verdict`), and
    ``valid`` whether the verdict is not ``"invalid"``.

    Parameters
    ----------
    result
        A :class:`~ridelab.simulation.SimResult` (duck-typed).

    Examples
    --------
    >>> import ridelab
    >>> res = ridelab.simulate("sun2013", "passive", "bump", t_end=1.0,
    ...                        road_options={"start": 0.2})
    >>> m = contract_metrics(res)
    >>> round(m["peak"]["z"], 4), round(m["rms"]["z"], 4)      # m
    (0.0221, 0.0105)
    >>> m["suspension"]["max_ratio"] < 1, m["sim"]["verdict"], m["sim"]["valid"]
    (True, 'valid', True)
    """
    cols = result.columns
    body = row_stats(as_rows(np.column_stack([cols[k] for k in _BODY_KEYS])))
    n = len(cols[_BODY_KEYS[0]])  # output samples
    body_rms, body_peak = rms_of(body, n), body[:, PEAK]
    travel = corner_stats(result, "deflection")
    space = travel[:, PEAK]
    limit = float(result.vehicle.params.y_max)
    info = result.info
    limits = run_limits(result)
    verdict = run_verdict(result, limits)
    return {
        "rms": {k: float(v) for k, v in zip(_BODY_KEYS, body_rms, strict=True)},
        "peak": {k: float(v) for k, v in zip(_BODY_KEYS, body_peak, strict=True)},
        "suspension": {
            "peak": [float(v) for v in space],
            "rms": [float(v) for v in rms_of(travel, n)],
            "limit": limit,
            "max_ratio": float(np.max(space) / limit),
            "stop_contact_fraction": limits["stop_contact"]["time_fraction"],
        },
        "actuator": {
            "peak_force": [float(v) for v in corner_stats(result, "f")[:, PEAK]],
            "peak_valve": [float(v) for v in corner_stats(result, "u")[:, PEAK]],
            "flow_saturated": bool(info.get("flow_saturated", False)),
        },
        "theta_hat": {
            "initial": float(result.theta_hat[0]),
            "final": float(result.theta_hat[-1]),
        },
        "sim": {
            "t_end": float(result.t[-1]),
            "dt": float(info.get("dt", np.nan)),
            "n_steps": int(info.get("n_steps", 0)),
            "wall_s": float(info.get("wall_s", np.nan)),
            "method": str(info.get("method", "")),
            "stable": info.get("stable"),
            "stability": info.get("stability"),
            "limits": limits,
            "verdict": verdict["level"],
            "reasons": verdict["reasons"],
            "limit_cycle": verdict["limit_cycle"],
            "law_fallback_fraction": law_fallback_fraction(result),
            "valid": verdict["level"] != "invalid",
            # a design given to the run (simulate(design=...)): its key and whether it was
            # checked to be the design model's; absent when the controller made its own
            **({"design": dict(info["design"])} if isinstance(info.get("design"), dict) else {}),
        },
    }
