"""Stability-margin parameter keys: what a key (``vehicle.M``, ``actuator.Ps``, ``theta1``,
...) names on a plant config, its nominal value, and whether it enters the loop.

The keys a user may give are listed in :mod:`ridelab.analysis._margins`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from ridelab.errors import ConfigError

DERIVED_KEYS: dict[str, str] = {
    "theta1": "true theta1 = alpha at a fixed valve (alpha and mu together)",
    "actuator.kv": "valve constant kv = mu / alpha (mu at fixed alpha)",
}
"""Parameter keys that are not config fields, and what they vary."""

_SECTIONS = ("vehicle", "actuator")


@dataclass(frozen=True)
class _Param:
    key: str
    section: str  # "vehicle" | "actuator" | "derived"
    name: str
    nominal: float | tuple[float, ...]
    enters: bool  # False: an actuator key where the loop has no actuator dynamics


def _numeric_fields(params_obj: Any) -> dict[str, Any]:
    out = {}
    for f in dataclasses.fields(params_obj):
        v = getattr(params_obj, f.name)
        out[f.name] = v
    return out


def _unknown(key: str, plant_cfg: Any) -> ConfigError:
    veh = ", ".join(f.name for f in dataclasses.fields(plant_cfg.vehicle))
    act = ", ".join(f.name for f in dataclasses.fields(plant_cfg.actuator))
    return ConfigError(
        f"unknown stability-margin parameter {key!r}: give a plant key vehicle.<{veh}> or "
        f"actuator.<{act}>, or a derived key ({', '.join(DERIVED_KEYS)})"
    )


def _resolve(key: str, plant_cfg: Any, valve: bool) -> _Param:
    if not isinstance(key, str):
        raise ConfigError(f"a stability-margin parameter must be a dotted key, got {key!r}")
    act = plant_cfg.actuator
    if key == "theta1":
        return _Param(key, "derived", "theta1", float(act.alpha), valve)
    if key == "actuator.kv":
        return _Param(key, "derived", "kv", float(act.kv), valve)
    section, _, name = key.partition(".")
    if section in ("controller", "design") or (
        section not in _SECTIONS and hasattr(plant_cfg, section) and section != "name"
    ):
        raise ConfigError(
            f"{key!r} is a design key (it changes the controller, not the plant); stability "
            f"margins vary plant keys vehicle.* and actuator.*, or the derived keys "
            f"{', '.join(DERIVED_KEYS)}"
        )
    if section not in _SECTIONS or not name:
        raise _unknown(key, plant_cfg)
    values = _numeric_fields(getattr(plant_cfg, section))
    if name not in values:
        raise _unknown(key, plant_cfg)
    v = values[name]
    if isinstance(v, tuple):
        per_corner = tuple(float(x) for x in v)
        nominal: float | tuple[float, ...] = per_corner
        zero = all(x == 0.0 for x in per_corner)
    elif isinstance(v, int | float) and not isinstance(v, bool):
        nominal = float(v)
        zero = nominal == 0.0
    else:
        raise ConfigError(
            f"{key} is {v!r}, not a number: a stability margin varies a number by a ratio"
        )
    if zero:
        raise ConfigError(f"{key} is 0 on the plant: a ratio to nominal cannot vary it")
    return _Param(key, section, name, nominal, section == "vehicle" or valve)
