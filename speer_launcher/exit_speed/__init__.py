"""Exit speed on the launcher: the light-gate edge stream before the edge-to-speed core (edges.py)."""
