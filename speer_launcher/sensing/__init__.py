"""Sensing cores (pure): rangefinder averaging, camera model, landing-site selection."""
