"""Muzzle light gates: two photo-interrupters, read as GPIO edges (gpiod_backend.py) or made from
the sim world's launch truth (sim_backend.py)."""
