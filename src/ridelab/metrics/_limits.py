"""Physical limits of a run: what a real car and actuator could not have done.

Pure functions of a :class:`~ridelab.simulation.SimResult` (duck-typed). Each limit reports
whether it was exceeded, the first time it was, the fraction of the run's output samples in
which it was (``time_fraction``) and, for a bound, the worst ratio to it. The validity
verdict (:func:`~ridelab.metrics.run_verdict`) reads these figures.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ridelab.metrics._stats import PEAK, as_rows, corner_stats, crossing_stats

__all__ = ["lifted_mask", "run_limits", "stop_contact_mask", "valve_masks"]


def _limit(result: Any, name: str, limit: float | None, t: np.ndarray) -> dict[str, Any]:
    """The per-corner array ``result.<name>`` (N, k) against a positive ``limit`` (None: no
    limit to exceed)."""
    values = getattr(result, name)
    worst = float(np.max(corner_stats(result, name)[:, PEAK])) if values.size else 0.0
    if limit is None or not np.isfinite(limit):
        return {"exceeded": False, "first_time": None, "time_fraction": 0.0,
                "worst_ratio": None, "limit": None}  # fmt: skip
    # no sample is over a limit its largest magnitude is within (the usual case: no pass)
    over = _first(np.abs(values) > limit, t) if worst > limit else _first(None, t)
    return {**over, "worst_ratio": worst / limit, "limit": float(limit)}


def _first(mask: np.ndarray | None, t: np.ndarray) -> dict[str, Any]:
    """Whether any corner of ``mask`` (N, k) or (N,) is set at some sample, the first time
    one is and the fraction of the samples with one (None: none is)."""
    if mask is None or not mask.size:
        return {"exceeded": False, "first_time": None, "time_fraction": 0.0}
    count, first = crossing_stats(as_rows(mask, bool))
    hit = count > 0
    return {"exceeded": hit, "first_time": float(t[first]) if hit else None,
            "time_fraction": count / mask.shape[0]}  # fmt: skip


def lifted_mask(result: Any) -> np.ndarray:
    """(N, m) bool: the wheel's total load ``W + k_t (yo − y)`` is below zero (a linear
    tyre pulling it down) or, with a unilateral tyre, at zero (the wheel in the air)."""
    car = result.vehicle
    load = car.static_wheel_loads() + np.asarray(car.params.k_t) * (-result.tyre_deflection)
    if getattr(car.params, "tyre", "linear") == "unilateral":
        return np.asarray(load <= 0.0)
    return np.asarray(load < 0.0)


def stop_contact_mask(result: Any) -> np.ndarray:
    """(N, m) bool: the suspension is past its bump stop (compression ``T q <= −bump_stop``)
    or its rebound stop (extension ``T q >= rebound_stop``); all False without stops."""
    p = result.vehicle.params
    defl = np.asarray(result.deflection)
    on = np.zeros(defl.shape, dtype=bool)
    bump, rebound = getattr(p, "bump_stop", None), getattr(p, "rebound_stop", None)
    if bump is not None:
        on |= defl <= -bump
    if rebound is not None:
        on |= defl >= rebound
    return on


def valve_masks(result: Any) -> tuple[np.ndarray, np.ndarray]:
    """(N, m) bool masks ``(no_drop, spool_at_limit)``: no pressure drop left in the
    commanded direction (``Ps − sgn(u) f / A <= 0`` with ``u != 0``), and the spool at its
    travel limit ``xv_max`` (all False without one); both all False without valves."""
    memo = getattr(result, "metrics_memo", None)  # a run's metrics share one (metrics._run)
    if memo is not None:
        if "valve_masks" not in memo:
            memo["valve_masks"] = _valve_masks(result)
        masks: tuple[np.ndarray, np.ndarray] = memo["valve_masks"]
        return masks
    return _valve_masks(result)


def _valve_masks(result: Any) -> tuple[np.ndarray, np.ndarray]:
    u, f = np.asarray(result.u), np.asarray(result.f)
    act = result.config.actuator
    none = np.zeros(u.shape, dtype=bool)
    if not _nonzero(result, "u"):
        return none, none
    # no drop needs sgn(u) f / A >= Ps, so |f| / A >= Ps somewhere: where the largest |f|
    # gives less (the usual case), the mask is all False without forming it (the rounded
    # quotient keeps the order of |f|, so this is the mask's own test)
    if float(np.max(corner_stats(result, "f")[:, PEAK])) / act.A < act.Ps:
        no_drop = none
    else:
        no_drop = ((act.Ps - np.sign(u) * f / act.A) <= 0.0) & (u != 0.0)
    spool = act.xv_max * (1 - 1e-12) if act.xv_max is not None else None
    if spool is None or float(np.max(corner_stats(result, "u")[:, PEAK])) < spool:
        at = none
    else:
        at = np.abs(u) >= spool
    return no_drop, at


def _nonzero(result: Any, name: str) -> bool:
    """Whether the per-corner array ``result.<name>`` holds a value other than zero."""
    values = getattr(result, name)
    return bool(values.size) and not bool(np.all(corner_stats(result, name)[:, PEAK] == 0.0))


def run_limits(result: Any) -> dict[str, dict[str, Any]]:
    """``travel`` (|T q| > y_max), ``force`` (|f| > Ps A), ``spool`` (|u| at the travel limit
    xv_max, where one is set), ``lift_off`` (a wheel's total load W + k_t (w - y) < 0: the
    linear tyre pulls the wheel down; with unilateral tyres the wheel flies instead, which is
    reported with its time fraction but is not exceeding a limit), ``stop_contact`` (a
    suspension on a modelled stop: reported, not exceeded) and ``valve_saturation`` (no
    pressure drop left in the commanded direction, Ps - sgn(u) f / A <= 0), each with
    ``exceeded``, ``first_time`` (s) and ``time_fraction`` (of the output samples with any
    corner over) and, where it is a bound, ``worst_ratio`` and ``limit``."""
    t = result.t
    car = result.vehicle
    act = result.config.actuator
    out: dict[str, dict[str, Any]] = {}
    out["travel"] = _limit(result, "deflection", car.params.y_max, t)
    active = _nonzero(result, "f")
    out["force"] = _limit(result, "f", act.Ps * act.A if active else None, t)
    valve = _nonzero(result, "u")
    no_drop, at = valve_masks(result)
    if valve and act.xv_max is not None:
        u_peak = float(np.max(corner_stats(result, "u")[:, PEAK]))
        out["spool"] = {**_first(at, t), "worst_ratio": u_peak / act.xv_max,
                        "limit": act.xv_max}  # fmt: skip
    else:
        out["spool"] = {"exceeded": False, "first_time": None, "time_fraction": 0.0,
                        "worst_ratio": None, "limit": None}  # fmt: skip
    tyre = getattr(car.params, "tyre", "linear")
    first = _first(lifted_mask(result), t)
    # flight is what a unilateral tyre models: reported, not a limit the run exceeded
    out["lift_off"] = {**first, "exceeded": first["exceeded"] and tyre == "linear",
                       "tyre": tyre}  # fmt: skip
    # a modelled stop is part of the car: contact is reported, the verdict judges how long
    out["stop_contact"] = {**_first(stop_contact_mask(result), t), "exceeded": False}
    if valve:
        out["valve_saturation"] = _first(no_drop, t)
    else:
        out["valve_saturation"] = {"exceeded": False, "first_time": None, "time_fraction": 0.0}
    return out
