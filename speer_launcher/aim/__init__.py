"""Aiming and release: servo calibration tables, the release go/no-go check (pure cores) and the
servo backends of the aim node."""
