"""Road inputs: the paper's bump, random roads (ISO 8608), measured profiles.

Every road is built for one vehicle (corner count, wheelbase delay, speed V) and gives
``displacement(t)`` of shape ``(len(t), n_wheels)`` in m. Conventions for spectra (one-sided,
spatial frequency in 1/m, ISO 8608 class geometric means) are those of
:func:`ridelab.roads.iso8608_psd`.
"""

from ridelab.roads._base import Road
from ridelab.roads._bump import BumpRoad, PotholeRoad
from ridelab.roads._file import FileRoad
from ridelab.roads._iso8608 import (
    ISO8608_BAND,
    ISO8608_CLASSES,
    N0,
    PAPER_G0,
    class_G0,
    class_limits,
    classify_G0,
    fit_psd,
    iso8608_psd,
    isotropic_coherence,
    profile_psd,
)
from ridelab.roads._random import COHERENCES, METHODS, RandomRoad, generate_tracks
from ridelab.roads._registry import ROADS, make_road, road_from_options
from ridelab.roads._sampled import SampledRoad
from ridelab.roads._speed import SpeedProfile, VaryingSpeedRoad

__all__ = [
    "COHERENCES",
    "ISO8608_BAND",
    "ISO8608_CLASSES",
    "METHODS",
    "N0",
    "PAPER_G0",
    "ROADS",
    "BumpRoad",
    "FileRoad",
    "PotholeRoad",
    "RandomRoad",
    "Road",
    "SampledRoad",
    "SpeedProfile",
    "VaryingSpeedRoad",
    "class_G0",
    "class_limits",
    "classify_G0",
    "fit_psd",
    "generate_tracks",
    "iso8608_psd",
    "isotropic_coherence",
    "make_road",
    "profile_psd",
    "road_from_options",
]
