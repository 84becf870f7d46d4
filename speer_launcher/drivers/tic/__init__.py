"""Pololu Tic stepper controller: pure protocol (protocol.py), device interface (device.py),
the serial backend (serial_backend.py) and the in-process sim backend (sim_backend.py)."""
