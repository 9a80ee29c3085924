"""Metrics: pure functions of a SimResult (RMS/peak, comfort, road holding, actuator effort)."""

from ridelab.metrics._comfort import (
    comfort_metrics,
    corner_positions,
    default_seats,
    point_acceleration,
)
from ridelab.metrics._compare import DEFAULT_COMPARISON, improvement_table, metric_value
from ridelab.metrics._contract import contract_metrics, peak, rms
from ridelab.metrics._effort import effort_metrics, valve_flow
from ridelab.metrics._iso2631 import (
    COMFORT_REACTIONS,
    SEAT_ROTATION_FACTORS,
    WEIGHTINGS,
    Weighting,
    a_w,
    comfort_reaction,
    crest_factor,
    mtvv,
    vdv,
    vibration_summary,
    weight,
    weighting_error_db,
    weighting_response,
    weighting_sections,
    weighting_sos,
    weighting_valid_to_hz,
)
from ridelab.metrics._keys import METRIC_KEYS, MetricKey, metric_key
from ridelab.metrics._road_holding import G_STANDARD, dynamic_tyre_load, road_holding_metrics
from ridelab.metrics._run import run_metrics
from ridelab.metrics._verdict import (
    LEVELS,
    REASON_NAMES,
    limit_cycle,
    run_verdict,
    verdict_label,
    worst_level,
)

__all__ = [
    "COMFORT_REACTIONS",
    "DEFAULT_COMPARISON",
    "G_STANDARD",
    "LEVELS",
    "METRIC_KEYS",
    "REASON_NAMES",
    "SEAT_ROTATION_FACTORS",
    "WEIGHTINGS",
    "MetricKey",
    "Weighting",
    "a_w",
    "comfort_metrics",
    "comfort_reaction",
    "contract_metrics",
    "corner_positions",
    "crest_factor",
    "default_seats",
    "dynamic_tyre_load",
    "effort_metrics",
    "improvement_table",
    "limit_cycle",
    "metric_key",
    "metric_value",
    "mtvv",
    "peak",
    "point_acceleration",
    "rms",
    "road_holding_metrics",
    "run_metrics",
    "run_verdict",
    "valve_flow",
    "vdv",
    "verdict_label",
    "vibration_summary",
    "weight",
    "weighting_error_db",
    "weighting_response",
    "weighting_sections",
    "weighting_sos",
    "weighting_valid_to_hz",
    "worst_level",
]
