"""Sensors: what the controllers measure of the joint state."""

from cobot_uk.sensors.encoder import Encoders

__all__ = ["Encoders"]
