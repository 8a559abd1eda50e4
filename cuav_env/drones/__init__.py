"""Drone catalog, procedural airframes, rotor dynamics and the cascaded controller."""

from cuav_env.drones.catalog import DRONES, TARGET_MODELS, DroneSpec, get_spec
from cuav_env.drones.drone import Drone, DroneState
from cuav_env.drones.payload import Payload

__all__ = ["DRONES", "TARGET_MODELS", "DroneSpec", "get_spec", "Drone", "DroneState", "Payload"]
