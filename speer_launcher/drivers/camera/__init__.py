"""Camera backends: sim renderer, V4L2."""
