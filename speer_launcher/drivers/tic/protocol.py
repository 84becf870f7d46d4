"""Pololu Tic serial protocol, pure: command bytes out, variable blocks in. No I/O here.

Facts from HARDWARE.md (and the Tic user's guide it cites): serial 8-N-1, default 9600 baud,
device number 14, CRC off, command timeout 1000 ms (reset with 0x8C). Compact protocol is
`cmd, data...`; the Pololu protocol, which addresses one device on a shared line, is
`0xAA, device, cmd & 0x7F, data...`. Data bytes have bit 7 clear.

32-bit write: `cmd, msbs, b0 & 0x7F, b1 & 0x7F, b2 & 0x7F, b3 & 0x7F` with b0..b3 the value's
bytes LSB first and bit i of `msbs` = bit 7 of b_i. Note: HARDWARE.md's worked example
`E0 0A 52 02 16 49` for 1234567890 contradicts its own rule (and Pololu's Arduino library and
ticlib, which put the MSB of b0 in bit 0): 0x499602D2 has the MSB set in b0 (D2) and b2 (96),
so msbs = 0x05 and the bytes are `E0 05 52 02 16 49`. We follow the rule.

Get Variable `0xA1, offset, length` answers `length` raw bytes (little-endian fields), no
framing and no checksum: a short answer is a timeout, and garbage is caught only by plausibility
(`check_plausible`), so the driver flushes its input before every request.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from enum import IntEnum, IntFlag

POLOLU_START = 0xAA
DEFAULT_DEVICE = 14
DEFAULT_BAUD = 9600
COMMAND_TIMEOUT_S = 1.0  # factory setting; the keepalive must come faster than this
MAX_BLOCK = 15  # Get Variable answers at most 15 bytes over serial


class Cmd(IntEnum):
    SET_TARGET_POSITION = 0xE0  # 32-bit, microsteps (signed)
    SET_TARGET_VELOCITY = 0xE3  # 32-bit, microsteps per 10,000 s (signed)
    HALT_AND_SET_POSITION = 0xEC  # 32-bit, microsteps: clears "position uncertain"
    SET_MAX_SPEED = 0xE6  # 32-bit, microsteps per 10,000 s
    SET_MAX_ACCEL = 0xEA  # 32-bit, microsteps per 100 s^2
    SET_MAX_DECEL = 0xE9  # 32-bit, microsteps per 100 s^2
    HALT_AND_HOLD = 0x89  # quick: abrupt stop, sets "position uncertain"
    RESET_COMMAND_TIMEOUT = 0x8C  # quick: the keepalive
    DEENERGIZE = 0x86  # quick
    ENERGIZE = 0x85  # quick
    EXIT_SAFE_START = 0x83  # quick
    ENTER_SAFE_START = 0x8F  # quick
    CLEAR_DRIVER_ERROR = 0x8A  # quick
    GO_HOME = 0x97  # 7-bit: 0 reverse, 1 forward (homing to a limit switch)
    GET_VARIABLE = 0xA1  # block read: offset, length


QUICK = frozenset({Cmd.HALT_AND_HOLD, Cmd.RESET_COMMAND_TIMEOUT, Cmd.DEENERGIZE, Cmd.ENERGIZE,
                   Cmd.EXIT_SAFE_START, Cmd.ENTER_SAFE_START, Cmd.CLEAR_DRIVER_ERROR})
WRITE32 = frozenset({Cmd.SET_TARGET_POSITION, Cmd.SET_TARGET_VELOCITY, Cmd.HALT_AND_SET_POSITION,
                     Cmd.SET_MAX_SPEED, Cmd.SET_MAX_ACCEL, Cmd.SET_MAX_DECEL})
WRITE7 = frozenset({Cmd.GO_HOME})


class Var(IntEnum):
    """Variable offsets (Get Variable)."""

    OPERATION_STATE = 0x00  # u8
    MISC_FLAGS = 0x01  # u8
    ERROR_STATUS = 0x02  # u16
    ERRORS_OCCURRED = 0x04  # u32
    PLANNING_MODE = 0x09  # u8
    TARGET_POSITION = 0x0A  # i32
    MAX_SPEED = 0x16  # u32
    MAX_ACCEL = 0x1E  # u32
    CURRENT_POSITION = 0x22  # i32
    CURRENT_VELOCITY = 0x26  # i32, microsteps per 10,000 s
    VIN_VOLTAGE = 0x33  # u16, mV
    ENCODER_POSITION = 0x39  # i32, encoder counts


class OperationState(IntEnum):
    RESET = 0
    DEENERGIZED = 2
    SOFT_ERROR = 4
    WAITING_FOR_ERR_LINE = 6
    STARTING_UP = 8
    NORMAL = 10


class MiscFlags(IntFlag):
    ENERGIZED = 1 << 0
    POSITION_UNCERTAIN = 1 << 1
    FORWARD_LIMIT_ACTIVE = 1 << 2
    REVERSE_LIMIT_ACTIVE = 1 << 3
    HOMING_ACTIVE = 1 << 4


class TicError(IntFlag):
    """Error status bits (u16 at 0x02)."""

    INTENTIONALLY_DEENERGIZED = 1 << 0
    MOTOR_DRIVER_ERROR = 1 << 1
    LOW_VIN = 1 << 2
    KILL_SWITCH = 1 << 3
    REQUIRED_INPUT_INVALID = 1 << 4
    SERIAL_ERROR = 1 << 5
    COMMAND_TIMEOUT = 1 << 6
    SAFE_START_VIOLATION = 1 << 7
    ERR_LINE_HIGH = 1 << 8


ERROR_NAMES = {
    TicError.INTENTIONALLY_DEENERGIZED: "intentionally de-energized",
    TicError.MOTOR_DRIVER_ERROR: "motor driver error",
    TicError.LOW_VIN: "low VIN",
    TicError.KILL_SWITCH: "kill switch active",
    TicError.REQUIRED_INPUT_INVALID: "required input invalid",
    TicError.SERIAL_ERROR: "serial error",
    TicError.COMMAND_TIMEOUT: "command timeout",
    TicError.SAFE_START_VIOLATION: "safe start violation",
    TicError.ERR_LINE_HIGH: "ERR line high",
}
KNOWN_ERROR_BITS = int(sum(ERROR_NAMES))
KNOWN_MISC_BITS = int(sum(MiscFlags))

SPEED_UNITS_PER_HZ = 10_000  # Tic speed unit: microsteps per 10,000 s
ACCEL_UNITS_PER_HZ2 = 100  # Tic acceleration unit: microsteps per 100 s^2
MAX_SPEED_UNITS = 500_000_000  # 50 kHz


class ProtocolError(ValueError):
    """A value cannot be encoded, or a reply cannot be a Tic's."""


def error_text(bits: int) -> str:
    """Names of the set error bits, e.g. "motor driver error, low VIN" ("none" for 0)."""
    names = [name for bit, name in ERROR_NAMES.items() if bits & bit]
    unknown = bits & ~KNOWN_ERROR_BITS
    if unknown:
        names.append(f"unknown bits 0x{unknown:04x}")
    return ", ".join(names) or "none"


def _header(cmd: int, device: int | None) -> bytes:
    if device is None:
        return bytes([cmd])
    if not 0 <= device <= 0x7F:
        raise ProtocolError(f"device number {device} outside 0-127")
    return bytes([POLOLU_START, device, cmd & 0x7F])


def encode_quick(cmd: Cmd, device: int | None = DEFAULT_DEVICE) -> bytes:
    if cmd not in QUICK:
        raise ProtocolError(f"{cmd.name} is not a quick command")
    return _header(cmd, device)


def encode_7bit(cmd: Cmd, value: int, device: int | None = DEFAULT_DEVICE) -> bytes:
    if cmd not in WRITE7:
        raise ProtocolError(f"{cmd.name} is not a 7-bit write")
    if not 0 <= value <= 0x7F:
        raise ProtocolError(f"{cmd.name}: {value} outside 0-127")
    return _header(cmd, device) + bytes([value])


def encode_32bit(cmd: Cmd, value: int, device: int | None = DEFAULT_DEVICE) -> bytes:
    """A 32-bit write; value is a signed or unsigned 32-bit integer."""
    if cmd not in WRITE32:
        raise ProtocolError(f"{cmd.name} is not a 32-bit write")
    if not -(2**31) <= value < 2**32:
        raise ProtocolError(f"{cmd.name}: {value} does not fit 32 bits")
    raw = struct.pack("<I", value & 0xFFFFFFFF)
    msbs = sum(((b >> 7) & 1) << i for i, b in enumerate(raw))
    return _header(cmd, device) + bytes([msbs, *(b & 0x7F for b in raw)])


def encode_get_variable(offset: int, length: int, device: int | None = DEFAULT_DEVICE) -> bytes:
    if not 0 <= offset <= 0x7F:
        raise ProtocolError(f"variable offset 0x{offset:x} outside 0-0x7f")
    if not 1 <= length <= MAX_BLOCK:
        raise ProtocolError(f"block length {length} outside 1-{MAX_BLOCK}")
    return _header(Cmd.GET_VARIABLE, device) + bytes([offset, length])


@dataclass(frozen=True)
class Block:
    """One Get Variable request: where and how much."""

    offset: int
    length: int


# What the preload driver reads each cycle: 0x00-0x03 (state, flags, errors),
# 0x22-0x29 (position, velocity); 0x39-0x3c (encoder) when an encoder is fitted.
STATUS_BLOCK = Block(Var.OPERATION_STATE, 4)
MOTION_BLOCK = Block(Var.CURRENT_POSITION, 8)
ENCODER_BLOCK = Block(Var.ENCODER_POSITION, 4)


@dataclass(frozen=True)
class TicStatus:
    """The Tic's variables the preload controller needs, decoded."""

    operation_state: int
    misc_flags: int
    error_status: int
    position: int  # microsteps, the Tic's own count
    velocity: int  # microsteps per 10,000 s
    encoder_position: int | None = None  # encoder counts (None: no encoder read)

    @property
    def energized(self) -> bool:
        return bool(self.misc_flags & MiscFlags.ENERGIZED)

    @property
    def position_uncertain(self) -> bool:
        return bool(self.misc_flags & MiscFlags.POSITION_UNCERTAIN)

    @property
    def homing_active(self) -> bool:
        return bool(self.misc_flags & MiscFlags.HOMING_ACTIVE)

    @property
    def reverse_limit_active(self) -> bool:
        return bool(self.misc_flags & MiscFlags.REVERSE_LIMIT_ACTIVE)

    @property
    def velocity_steps_s(self) -> float:
        return self.velocity / SPEED_UNITS_PER_HZ


def decode_status(status: bytes, motion: bytes, encoder: bytes | None = None) -> TicStatus:
    """TicStatus from the STATUS_BLOCK, MOTION_BLOCK and (optional) ENCODER_BLOCK answers."""
    if len(status) != STATUS_BLOCK.length or len(motion) != MOTION_BLOCK.length:
        raise ProtocolError(f"short variable block: {len(status)} + {len(motion)} bytes")
    op, misc, err = struct.unpack("<BBH", status)
    pos, vel = struct.unpack("<ii", motion)
    enc: int | None = None
    if encoder is not None:
        if len(encoder) != ENCODER_BLOCK.length:
            raise ProtocolError(f"short encoder block: {len(encoder)} bytes")
        (enc,) = struct.unpack("<i", encoder)
    return TicStatus(op, misc, err, pos, vel, enc)


def check_plausible(s: TicStatus, max_speed_units: int) -> str | None:
    """Why s cannot be a Tic's answer (garbage on the line), or None. A Tic never reports an
    unknown operation state, reserved flag or error bits, or a speed above its maximum."""
    if s.operation_state not in {int(v) for v in OperationState}:
        return f"operation state {s.operation_state} is not a Tic state"
    if s.misc_flags & ~KNOWN_MISC_BITS:
        return f"misc flags 0x{s.misc_flags:02x} has reserved bits set"
    if s.error_status & ~KNOWN_ERROR_BITS:
        return f"error status 0x{s.error_status:04x} has reserved bits set"
    if abs(s.velocity) > max(max_speed_units, 1) * 1.01 + SPEED_UNITS_PER_HZ:
        return f"velocity {s.velocity} beyond the max speed {max_speed_units}"
    return None


def speed_units(steps_per_s: float) -> int:
    """Tic speed units (microsteps per 10,000 s) for a speed in microsteps/s."""
    u = round(steps_per_s * SPEED_UNITS_PER_HZ)
    if not 0 <= u <= MAX_SPEED_UNITS:
        raise ProtocolError(f"speed {steps_per_s} microsteps/s outside 0-{MAX_SPEED_UNITS // SPEED_UNITS_PER_HZ}")
    return u


def accel_units(steps_per_s2: float) -> int:
    """Tic acceleration units (microsteps per 100 s^2) for microsteps/s^2 (the Tic's floor is 100)."""
    u = round(steps_per_s2 * ACCEL_UNITS_PER_HZ2)
    if not 100 <= u <= 0x7FFFFFFF:
        raise ProtocolError(f"acceleration {steps_per_s2} microsteps/s^2 outside the Tic's 1-21474836")
    return u
