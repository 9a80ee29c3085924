"""Controllers: passive, ideal, backstepping, ARC — one interface, explicit state."""

from ridelab.controllers._base import Controller
from ridelab.controllers._laws import ARC, Backstepping, ForceLoop, Ideal, LawMatrices, Passive
from ridelab.controllers._registry import CONTROLLERS, make_controller

__all__ = [
    "ARC",
    "CONTROLLERS",
    "Backstepping",
    "Controller",
    "ForceLoop",
    "Ideal",
    "LawMatrices",
    "Passive",
    "make_controller",
]
