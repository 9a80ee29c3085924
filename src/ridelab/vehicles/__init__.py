"""Full car, half car, quarter car -> state-space matrices, labels, corner geometry, and the
plant elements beyond the linear model (unilateral tyres, bump and rebound stops)."""

from ridelab.vehicles._elements import PlantElements, plant_elements
from ridelab.vehicles._model import Vehicle, build_vehicle

__all__ = ["PlantElements", "Vehicle", "build_vehicle", "plant_elements"]
