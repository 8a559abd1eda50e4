"""Scenario presets and target behaviours."""
