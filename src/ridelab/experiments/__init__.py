"""Paper reproductions: the runs and tables of a publication's experiments."""

from ridelab.experiments._decisions import DECISIONS, Decision
from ridelab.experiments._sun2013 import (
    BASELINES,
    SYSTEMS,
    Reproduction,
    Scenario,
    baseline_comparison,
    reproduce_sun2013,
    seed_summary,
)

__all__ = [
    "BASELINES",
    "DECISIONS",
    "SYSTEMS",
    "Decision",
    "Reproduction",
    "Scenario",
    "baseline_comparison",
    "reproduce_sun2013",
    "seed_summary",
]
