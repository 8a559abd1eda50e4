"""Perception for air-to-air drone observation: works on any camera data, simulated or real.

Imports neither ``cuav_env`` nor ``policies``.
"""

from perception.types import Box, Detection
from perception.validation import Config, ConfigError, option

__all__ = ["Box", "Detection", "Config", "ConfigError", "option"]
