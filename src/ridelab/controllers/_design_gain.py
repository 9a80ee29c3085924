"""The H-infinity gain a factory builds its controller on: ``(car, H, P)`` of a design model.

Its own room so that the registry and the factories it registers (``arc-robust``) both take
it from below, and the registry stays the one module that imports every factory.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ridelab.config import Config
from ridelab.errors import ConfigError
from ridelab.vehicles import Vehicle, build_vehicle

__all__ = ["design_gain"]


def design_gain(
    config: Config, design: Any, use_cache: bool
) -> tuple[Vehicle, np.ndarray, np.ndarray]:
    """(design car, gain ``H`` (m, 2n), Lyapunov matrix ``P`` (2n, 2n)) of ``config``: those of
    ``design`` (checked against the model), else the cached or newly solved design."""
    vehicle = build_vehicle(config)
    if design is None:
        from ridelab.synthesis import load_or_design

        design = load_or_design(config, use_cache=use_cache)
    else:  # a given Design must be this model's (another object cannot be checked)
        from ridelab.synthesis import check_design_model

        check_design_model(design, config)
    H = np.asarray(design.H, dtype=float)
    if H.shape != (vehicle.n_corners, vehicle.n_states):
        raise ConfigError(
            f"design gain H has shape {H.shape}, the vehicle needs "
            f"{(vehicle.n_corners, vehicle.n_states)}"
        )
    return vehicle, H, np.asarray(design.P, dtype=float)
