"""Sensors: named measured signals of any vehicle, and a noise / bias / lag model."""

from ridelab.sensors._noise import SensorNoise
from ridelab.sensors._signals import SensorSet, available_sensors, sensor_set

__all__ = ["SensorNoise", "SensorSet", "available_sensors", "sensor_set"]
