"""Paper reproductions: the runs and tables of a publication's experiments."""

from ridelab.experiments._decisions import DECISIONS, Decision
from ridelab.experiments._sun2013 import (
    SYSTEMS,
    Reproduction,
    Scenario,
    reproduce_sun2013,
    seed_summary,
)

__all__ = [
    "DECISIONS",
    "SYSTEMS",
    "Decision",
    "Reproduction",
    "Scenario",
    "reproduce_sun2013",
    "seed_summary",
]
