"""Full car, half car, quarter car -> state-space matrices, labels, corner geometry."""

from ridelab.vehicles._model import Vehicle, build_vehicle

__all__ = ["Vehicle", "build_vehicle"]
