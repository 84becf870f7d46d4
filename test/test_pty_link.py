"""The pseudo-terminal harness carries bytes both ways unchanged through pyserial."""

from __future__ import annotations

import serial


def test_pyserial_and_emulator_exchange_exact_bytes(pty_link: object) -> None:
    port = serial.Serial(pty_link.port, 115200, timeout=1.0)  # type: ignore[attr-defined]
    try:
        port.write(b"?LD\r\n\x00\xff\x84")
        assert pty_link.read(8) == b"?LD\r\n\x00\xff\x84"  # type: ignore[attr-defined]
        pty_link.write(b"?LD 98.67\r\n")  # type: ignore[attr-defined]
        assert port.read_until(b"\n") == b"?LD 98.67\r\n"
    finally:
        port.close()
