"""Frozen, validated parameters; TOML presets; dotted-key overrides."""

from ridelab.config._loader import (
    PRESETS,
    apply_overrides,
    config_from_dict,
    config_to_dict,
    load_config,
    parse_override,
    parse_value,
    theta1_overrides,
)
from ridelab.config._schema import (
    ActuatorParams,
    ArcRobustParams,
    Config,
    ControllerParams,
    DesignParams,
    GroundhookParams,
    HinfOFParams,
    HybridParams,
    LQGParams,
    LQRParams,
    SkyhookParams,
    VehicleParams,
)

__all__ = [
    "PRESETS",
    "ActuatorParams",
    "ArcRobustParams",
    "Config",
    "ControllerParams",
    "DesignParams",
    "GroundhookParams",
    "HinfOFParams",
    "HybridParams",
    "LQGParams",
    "LQRParams",
    "SkyhookParams",
    "VehicleParams",
    "apply_overrides",
    "config_from_dict",
    "config_to_dict",
    "load_config",
    "parse_override",
    "parse_value",
    "theta1_overrides",
]
