"""Electrohydraulic actuator (valve law, leakage, saturation) and an ideal force source."""

from ridelab.actuators._hydraulic import (
    ElectroHydraulic,
    IdealForce,
    build_actuator,
    disturbance,
    disturbance_mean_scalar,
    disturbance_scalar,
    hydraulic_natural_frequency,
    valve_command_scalar,
    valve_flow_scalar,
)

__all__ = [
    "ElectroHydraulic",
    "IdealForce",
    "build_actuator",
    "disturbance",
    "disturbance_mean_scalar",
    "disturbance_scalar",
    "hydraulic_natural_frequency",
    "valve_command_scalar",
    "valve_flow_scalar",
]
