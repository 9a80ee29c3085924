"""Paper reproductions: the runs and tables of a publication's experiments."""

from ridelab.experiments._decisions import DECISIONS, Decision
from ridelab.experiments._sun2013 import (
    BASELINES,
    ROBUST_PARAMS,
    ROBUST_SYSTEMS,
    SYSTEMS,
    Reproduction,
    Scenario,
    baseline_comparison,
    make_controllers,
    reproduce_sun2013,
    robustness_study,
    seed_summary,
)

__all__ = [
    "BASELINES",
    "DECISIONS",
    "ROBUST_PARAMS",
    "ROBUST_SYSTEMS",
    "SYSTEMS",
    "Decision",
    "Reproduction",
    "Scenario",
    "baseline_comparison",
    "make_controllers",
    "reproduce_sun2013",
    "robustness_study",
    "seed_summary",
]
