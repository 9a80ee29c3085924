"""Sensors: named measured signals of any vehicle, a noise / bias / lag model, and a
road-preview sensor."""

from ridelab.sensors._noise import SensorNoise
from ridelab.sensors._preview import RoadPreview
from ridelab.sensors._signals import SensorSet, available_sensors, sensor_set

__all__ = ["RoadPreview", "SensorNoise", "SensorSet", "available_sensors", "sensor_set"]
