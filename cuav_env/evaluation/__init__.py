"""Offline evaluations of the simulator's perception modes (``cuav evaluate ...``)."""
