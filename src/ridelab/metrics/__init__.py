"""Metrics: pure functions of a SimResult (RMS/peak, comfort, road holding, actuator effort)."""

from ridelab.metrics._contract import contract_metrics, peak, rms
from ridelab.metrics._run import run_metrics

__all__ = ["contract_metrics", "peak", "rms", "run_metrics"]
