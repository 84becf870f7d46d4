"""Pololu Maestro serial protocol, bytes only (no I/O): commands out, replies in.

Pololu protocol (HARDWARE.md): `0xAA, device, command & 0x7F, data...`; data bytes have bit 7
clear, so 14-bit values go as two 7-bit bytes, low first. Targets and positions are in quarter
microseconds (1500 us = 6000 -> `84 02 70 2E` on channel 2 in the compact form); target 0 stops
the channel's pulses. Replies (Get Position, Get Errors) are two bytes, little endian, with no
framing: a wrong-length or out-of-range reply is the only sign of garbage, so `decode_*` check it.
"""

from __future__ import annotations

import math

from speer_common.errors import BackendError

POLOLU_START = 0xAA  # also the baud-rate detection byte
DEFAULT_DEVICE = 12

SET_TARGET = 0x84
SET_SPEED = 0x87
SET_ACCELERATION = 0x89
GET_POSITION = 0x90
GET_ERRORS = 0xA1

QUARTER_US_PER_S = 4_000_000.0
MAX_14BIT = 0x3FFF
MAX_CHANNEL = 23  # Mini Maestro 24 is the largest
MAX_ACCELERATION = 255

# Get Errors bits (Maestro user's guide, "Errors"); reading them clears them on the device.
ERROR_BITS = {
    0: "serial_signal",
    1: "serial_overrun",
    2: "serial_rx_buffer_full",
    3: "serial_crc",
    4: "serial_protocol",
    5: "serial_timeout",
    6: "script_stack",
    7: "script_call_stack",
    8: "script_program_counter",
}
KNOWN_ERROR_MASK = sum(1 << b for b in ERROR_BITS)
PROTOCOL_ERROR_BIT = 1 << 4
SERIAL_TIMEOUT_BIT = 1 << 5


class MaestroError(BackendError):
    """Any failure talking to the Maestro."""


class MaestroTimeoutError(MaestroError):
    """The device did not answer a query within the timeout (unplugged, powered off, muted)."""


class MaestroGarbageError(MaestroError):
    """A reply of the wrong length, with extra bytes, or a value the device cannot send."""


class MaestroDeviceError(MaestroError):
    """The device reported error bits (Get Errors); `bits` is the raw mask."""

    def __init__(self, bits: int) -> None:
        self.bits = bits
        super().__init__(f"Maestro error bits 0x{bits:04x}: {', '.join(error_names(bits))}", retriable=True)


def error_names(bits: int) -> list[str]:
    names = [name for b, name in ERROR_BITS.items() if bits & (1 << b)]
    unknown = bits & ~KNOWN_ERROR_MASK
    if unknown:
        names.append(f"unknown_0x{unknown:04x}")
    return names


def _check_channel(channel: int) -> None:
    if not 0 <= channel <= MAX_CHANNEL:
        raise ValueError(f"Maestro channel {channel} outside 0-{MAX_CHANNEL}")


def _check_device(device: int) -> None:
    if not 0 <= device <= 0x7F:
        raise ValueError(f"Maestro device number {device} outside 0-127")


def _frame(device: int, command: int, data: bytes) -> bytes:
    _check_device(device)
    return bytes([POLOLU_START, device, command & 0x7F]) + data


def _u14(value: int, what: str) -> bytes:
    if not 0 <= value <= MAX_14BIT:
        raise ValueError(f"{what} {value} outside 0-{MAX_14BIT}")
    return bytes([value & 0x7F, (value >> 7) & 0x7F])


def pulse_to_quarter_us(pulse_s: float) -> int:
    """Pulse width in seconds -> the Maestro's 0.25 us units (0 stops pulses)."""
    if not math.isfinite(pulse_s) or pulse_s < 0.0:
        raise ValueError(f"pulse width {pulse_s!r} s is not a finite non-negative number")
    q = round(pulse_s * QUARTER_US_PER_S)
    if q > MAX_14BIT:
        raise ValueError(f"pulse width {pulse_s * 1e6:.1f} us beyond the protocol's {MAX_14BIT / 4:.0f} us")
    return q


def quarter_us_to_pulse(q: int) -> float:
    return q / QUARTER_US_PER_S


def set_target(device: int, channel: int, target_qus: int) -> bytes:
    _check_channel(channel)
    return _frame(device, SET_TARGET, bytes([channel]) + _u14(target_qus, "target"))


def set_speed(device: int, channel: int, speed: int) -> bytes:
    """speed: 0.25 us per 10 ms (0 = unlimited)."""
    _check_channel(channel)
    return _frame(device, SET_SPEED, bytes([channel]) + _u14(speed, "speed"))


def set_acceleration(device: int, channel: int, accel: int) -> bytes:
    """accel: 0.25 us per 10 ms per 80 ms, 0-255 (0 = unlimited)."""
    _check_channel(channel)
    if not 0 <= accel <= MAX_ACCELERATION:
        raise ValueError(f"acceleration {accel} outside 0-{MAX_ACCELERATION}")
    return _frame(device, SET_ACCELERATION, bytes([channel]) + _u14(accel, "acceleration"))


def get_position(device: int, channel: int) -> bytes:
    _check_channel(channel)
    return _frame(device, GET_POSITION, bytes([channel]))


def get_errors(device: int) -> bytes:
    return _frame(device, GET_ERRORS, b"")


REPLY_LEN = 2


def _u16(reply: bytes, what: str) -> int:
    if len(reply) != REPLY_LEN:
        raise MaestroGarbageError(f"{what}: expected {REPLY_LEN} bytes, got {len(reply)} ({reply.hex(' ')})")
    return reply[0] | (reply[1] << 8)


def decode_position(reply: bytes) -> int:
    """Quarter microseconds; a servo channel never reports more than 14 bits."""
    q = _u16(reply, "Get Position")
    if q > MAX_14BIT:
        raise MaestroGarbageError(f"Get Position: {q} quarter-us is beyond what the device can output")
    return q


def decode_errors(reply: bytes) -> int:
    bits = _u16(reply, "Get Errors")
    if bits & ~KNOWN_ERROR_MASK:
        raise MaestroGarbageError(f"Get Errors: undefined bits set in 0x{bits:04x}")
    return bits
