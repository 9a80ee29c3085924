"""ridelab: model, design and evaluate active vehicle suspensions.

The first system is Sun, Gao & Yao (2013): a 7-DOF full car with four electrohydraulic
actuators, an H-infinity state-feedback virtual force from LMIs and an adaptive robust (ARC)
force loop.

>>> import ridelab
>>> cfg = ridelab.load_config("sun2013")
>>> res = ridelab.simulate(cfg, "passive", "bump", t_end=2.0)
>>> res.metrics["peak"]["z"] > 0
True

Names are imported lazily, so ``import ridelab`` and ``ridelab --help`` stay fast (numba,
cvxpy and matplotlib load only when first needed).
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

_EXPORTS = {
    "ActuatorParams": "ridelab.config",
    "BenchError": "ridelab.errors",
    "Scorecard": "ridelab.benchmark",
    "bench": "ridelab.reporting.scorecard",
    "load_suite": "ridelab.benchmark",
    "CONTROLLERS": "ridelab.controllers",
    "Config": "ridelab.config",
    "ConfigError": "ridelab.errors",
    "ControllerError": "ridelab.errors",
    "ControllerParams": "ridelab.config",
    "Design": "ridelab.synthesis",
    "DesignError": "ridelab.errors",
    "DesignParams": "ridelab.config",
    "ROADS": "ridelab.roads",
    "InvariantError": "ridelab.errors",
    "OutputError": "ridelab.errors",
    "RidelabError": "ridelab.errors",
    "RoadError": "ridelab.errors",
    "SimResult": "ridelab.simulation",
    "SimulationError": "ridelab.errors",
    "StudyError": "ridelab.errors",
    "VehicleParams": "ridelab.config",
    "apply_overrides": "ridelab.config",
    "LinearController": "ridelab.controllers",
    "SampledController": "ridelab.controllers",
    "ForceLoop": "ridelab.controllers",
    "SensorNoise": "ridelab.sensors",
    "available_controllers": "ridelab.controllers",
    "build_vehicle": "ridelab.vehicles",
    "check_controller": "ridelab.simulation",
    "sensor_set": "ridelab.sensors",
    "design_hinf": "ridelab.synthesis",
    "frequency_response": "ridelab.analysis",
    "improvement_table": "ridelab.metrics",
    "load_config": "ridelab.config",
    "load_or_design": "ridelab.synthesis",
    "make_controller": "ridelab.controllers",
    "make_road": "ridelab.roads",
    "run_metrics": "ridelab.metrics",
    "simulate": "ridelab.simulation",
    "simulate_batch": "ridelab.simulation",
    "prepare": "ridelab.simulation",
    "PreparedLoop": "ridelab.simulation",
    "Study": "ridelab.studies",
    "load_study": "ridelab.studies",
    "sweep": "ridelab.reporting.study_summary",
}

__all__ = sorted([*_EXPORTS, "__version__"])


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'ridelab' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return __all__
