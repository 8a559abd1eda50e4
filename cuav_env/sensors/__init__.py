"""Sensors: camera, detector model, weather, radar, navigation (GNSS/IMU)."""
