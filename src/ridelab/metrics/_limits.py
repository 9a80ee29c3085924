"""Physical limits of a run: what a real car and actuator could not have done.

Pure functions of a :class:`~ridelab.simulation.SimResult` (duck-typed). Each limit reports
whether it was exceeded, the first time it was, and the worst ratio to the limit.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["run_limits"]


def _limit(values: np.ndarray, limit: float | None, t: np.ndarray) -> dict[str, Any]:
    """``values`` (N, k) against a positive ``limit`` (None: no limit to exceed)."""
    worst = float(np.max(np.abs(values))) if values.size else 0.0
    if limit is None or not np.isfinite(limit):
        return {"exceeded": False, "first_time": None, "worst_ratio": None, "limit": None}
    over = np.any(np.abs(values) > limit, axis=1) if values.size else np.zeros(len(t), bool)
    first = float(t[np.argmax(over)]) if np.any(over) else None
    return {"exceeded": bool(np.any(over)), "first_time": first,
            "worst_ratio": worst / limit, "limit": float(limit)}  # fmt: skip


def _first(mask: np.ndarray, t: np.ndarray) -> dict[str, Any]:
    any_row = np.any(mask, axis=1) if mask.ndim == 2 else mask
    hit = bool(np.any(any_row))
    return {"exceeded": hit, "first_time": float(t[np.argmax(any_row)]) if hit else None}


def run_limits(result: Any) -> dict[str, dict[str, Any]]:
    """``travel`` (|T q| > y_max), ``force`` (|f| > Ps A), ``spool`` (|u| at the travel limit
    xv_max, where one is set), ``lift_off`` (a wheel's total load W + k_t (w - y) < 0: the
    linear tyre pulls the wheel down; with unilateral tyres the wheel flies instead, which is
    reported with its time fraction but is not exceeding a limit) and ``valve_saturation``
    (no pressure drop left in the commanded direction, Ps - sgn(u) f / A <= 0), each with
    ``exceeded`` and ``first_time`` (s) and, where it is a bound, ``worst_ratio``."""
    t = result.t
    car = result.vehicle
    act = result.config.actuator
    out: dict[str, dict[str, Any]] = {}
    out["travel"] = _limit(result.deflection, car.params.y_max, t)
    active = bool(np.any(result.f))
    out["force"] = _limit(result.f, act.Ps * act.A if active else None, t)
    valve = bool(np.any(result.u))
    if valve and act.xv_max is not None:
        at = np.abs(result.u) >= act.xv_max * (1 - 1e-12)
        out["spool"] = {**_first(at, t), "worst_ratio": float(np.max(np.abs(result.u))
                                                               / act.xv_max),
                        "limit": act.xv_max}  # fmt: skip
    else:
        out["spool"] = {"exceeded": False, "first_time": None, "worst_ratio": None,
                        "limit": None}  # fmt: skip
    load = car.static_wheel_loads() + np.asarray(car.params.k_t) * (-result.tyre_deflection)
    lifted = load < 0.0
    tyre = getattr(car.params, "tyre", "linear")
    first = _first(lifted, t)
    # flight is what a unilateral tyre models: reported, not a limit the run exceeded
    out["lift_off"] = {**first, "exceeded": first["exceeded"] and tyre == "linear",
                       "tyre": tyre,
                       "time_fraction": float(np.mean(np.any(lifted, axis=1)))}  # fmt: skip
    if valve:
        drop = act.Ps - np.sign(result.u) * result.f / act.A
        out["valve_saturation"] = _first((drop <= 0.0) & (result.u != 0.0), t)
    else:
        out["valve_saturation"] = {"exceeded": False, "first_time": None}
    return out
