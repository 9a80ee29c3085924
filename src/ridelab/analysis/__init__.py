"""Frequency-domain and robustness analysis: transmissibilities of the linear(ised) closed loop and
stationary random-road responses."""

from ridelab.analysis._frequency import (
    DEFAULT_FREQS,
    FrequencyResponse,
    LinearLoop,
    RoadPattern,
    frequency_response,
    linear_loop,
    road_patterns,
    wheel_response,
)
from ridelab.analysis._margin_keys import DERIVED_KEYS
from ridelab.analysis._margin_records import (
    BoxResult,
    Confirmation,
    Crossing,
    ParamMargin,
    StabilityMap,
)
from ridelab.analysis._margin_result import StabilityMargins
from ridelab.analysis._margins import stability_map, stability_margins
from ridelab.analysis._random_road import random_road_rms

__all__ = [
    "DEFAULT_FREQS",
    "DERIVED_KEYS",
    "BoxResult",
    "Confirmation",
    "Crossing",
    "FrequencyResponse",
    "LinearLoop",
    "ParamMargin",
    "RoadPattern",
    "StabilityMap",
    "StabilityMargins",
    "frequency_response",
    "linear_loop",
    "random_road_rms",
    "road_patterns",
    "stability_map",
    "stability_margins",
    "wheel_response",
]
