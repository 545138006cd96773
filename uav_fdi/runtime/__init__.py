"""Closed-loop runtime: plant, sensors, controllers (and later observers and diagnosis)."""
