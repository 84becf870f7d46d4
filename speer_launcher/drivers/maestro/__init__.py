"""Pololu Maestro servo controller: protocol bytes (protocol.py) and the pyserial link (serial_link.py)."""
