"""Controllers by name: the one place that maps a name to a controller and its design."""

from __future__ import annotations

from typing import Any

import numpy as np

from ridelab.actuators import build_actuator
from ridelab.config import Config
from ridelab.controllers._base import Controller
from ridelab.controllers._laws import ARC, Backstepping, Ideal, Passive
from ridelab.errors import ConfigError
from ridelab.vehicles import build_vehicle

__all__ = ["CONTROLLERS", "make_controller"]

CONTROLLERS: dict[str, type[Controller]] = {
    "passive": Passive,
    "ideal": Ideal,
    "backstepping": Backstepping,
    "arc": ARC,
}
"""Registered controller classes by name."""


def make_controller(
    name: str, config: Config, *, design: Any = None, use_cache: bool = True
) -> Controller:
    """Build controller ``name`` on the *design* model ``config``.

    Parameters
    ----------
    name
        A key of :data:`CONTROLLERS`.
    config
        What the controller believes about the car (design model); the simulated plant may
        differ (``simulate(..., plant=...)``).
    design
        An H-infinity design with ``H`` (m x 2n) and ``P`` (2n x 2n); if None and the
        controller needs one, it is computed (or loaded from the design cache).
    use_cache
        Whether a design computed here may come from / go to the on-disk cache.
    """
    if name not in CONTROLLERS:
        raise ConfigError(
            f"unknown controller {name!r}; known controllers: {', '.join(CONTROLLERS)}"
        )
    vehicle = build_vehicle(config)
    cls = CONTROLLERS[name]
    if cls is Passive:
        return Passive(vehicle)
    if design is None:
        from ridelab.synthesis import load_or_design

        design = load_or_design(config, use_cache=use_cache)
    H = np.asarray(design.H, dtype=float)
    if H.shape != (vehicle.n_corners, vehicle.n_states):
        raise ConfigError(
            f"design gain H has shape {H.shape}, the vehicle needs "
            f"{(vehicle.n_corners, vehicle.n_states)}"
        )
    if cls is Ideal:
        return Ideal(vehicle, H)
    actuator = build_actuator(config)
    if actuator.is_ideal:
        raise ConfigError(
            f"controller {name!r} commands hydraulic valves; it needs "
            f"actuator.kind = electrohydraulic, got {config.actuator.kind!r}"
        )
    return cls(vehicle, actuator, config.controller, H, np.asarray(design.P, dtype=float))
